"""The default thread count on a busy machine: another process burns one core meanwhile.

A child process spinning in a Python loop, pinned to the last core this process may use,
runs for the whole section (it is ended when the section ends). Beside it, in interleaved
rounds:

* ``vector_env``: ``FormationVectorEnv`` of 64 worlds of 7 robots (as
  :mod:`benchmarks.vector_env`) with the default ``num_threads=None`` and with
  ``num_threads=1``, and the ParallelEnv's 7-robot step (lean infos) for the ratio the issue
  quotes (vector env / ParallelEnv agent-steps/s);
* ``env_step_1000``: ``env.step`` of the 1000-robot lattice (lean infos), default and
  ``num_threads=1``.

Target: the default never loses to one thread (``default_vs_one`` >= 1 within the run's
noise; ``default_ok`` allows 5 %). On a machine with one core, and in ``--quick`` runs of
:mod:`benchmarks.run`, the section is skipped.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians
from benchmarks.vector_env import ROBOTS, TARGET_WORLDS, make_vector_env

#: Why ``--quick`` runs skip the section (a smoke run should not keep a core busy).
QUICK_NOTE = "busy-machine section skipped in --quick runs (it keeps one core busy for about a minute)"

#: Allowed slowdown of the default against one thread before ``default_ok`` is False.
TOLERANCE = 1.05

_BURNER = "import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True:\n    pass\n"


def _burner() -> subprocess.Popen | None:
    """A child spinning on the last core this process may use; None with one core."""
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) < 2:
        return None
    child = subprocess.Popen([sys.executable, "-c", _BURNER, str(cores[-1])])
    time.sleep(0.5)  # let it start spinning
    return child


def run(quick: bool = False) -> dict:
    """Rows per case (module docstring), measured while the burner runs."""
    from formation_env.vector import FormationVectorEnv

    rounds = {"rounds": 3 if quick else 7, "min_seconds": 0.1 if quick else 0.3}
    vectors = {t: make_vector_env(FormationVectorEnv, TARGET_WORLDS, t) for t in (None, 1)}
    parallel = make_env(ROBOTS, lean=True, num_threads=None)
    still = {a: np.zeros(2, np.float32) for a in parallel.agents}
    big = {t: make_env(1000, True, num_threads=t) for t in (None, 1)}
    zeros = {a: np.zeros(2, np.float32) for a in big[1].agents}
    for env, actions in vectors.values():  # compile and warm outside the measurement
        env.step(actions)
    child = _burner()
    if child is None:
        return {"skipped": "one core: no second core to keep busy"}
    try:
        cases = {f"vec_{t}": (lambda e=e, a=a: e.step(a)) for t, (e, a) in vectors.items()}
        cases["parallel"] = lambda: parallel.step(still)
        med = interleaved_medians(cases, **rounds)
        cases = {f"big_{t}": (lambda e=e: e.step(zeros)) for t, e in big.items()}
        big_med = interleaved_medians(cases, **rounds)
    finally:
        child.kill()
        child.wait()
    parallel_rate = ROBOTS / med["parallel"]
    rows = []
    for label, key in (("default", "vec_None"), ("1", "vec_1")):
        rate = TARGET_WORLDS * ROBOTS / med[key]
        rows.append(
            {
                "case": "vector_env",
                "worlds": TARGET_WORLDS,
                "threads": label,
                "step_ms": med[key] * 1e3,
                "agent_steps_per_s": rate,
                "vs_parallel_env": rate / parallel_rate,
            }
        )
    rows.append(
        {
            "case": "env_step_1000",
            "robots": 1000,
            "default_ms": big_med["big_None"] * 1e3,
            "one_thread_ms": big_med["big_1"] * 1e3,
        }
    )
    checks = [
        {
            "case": "vector_env",
            "default_vs_one": med["vec_1"] / med["vec_None"],
            "default_ok": med["vec_None"] <= med["vec_1"] * TOLERANCE,
        },
        {
            "case": "env_step_1000",
            "default_vs_one": big_med["big_1"] / big_med["big_None"],
            "default_ok": big_med["big_None"] <= big_med["big_1"] * TOLERANCE,
        },
    ]
    return {"rows": rows, "targets": checks, "burner_core": sorted(os.sched_getaffinity(0))[-1]}
