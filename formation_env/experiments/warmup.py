"""Compile every numba kernel once, so that the first real run does not pay for it.

``python -m formation_env.experiments.warmup`` (``make setup`` runs it) drives, for a few
simulated seconds each, the code paths that the reproduction, the benchmark and training take:

* the ParallelEnv on ``thesis/basic_4`` (LIDAR kernel, sensing graph, noise) with the thesis
  controller in both perceptions, with the appendix and the corrected estimator, the registry
  building each policy as ``formation-env run --policy`` would;
* the lab-noise scenario (the noisy sensor model);
* the vector env over several worlds of ``examples/lattice_7`` (the many-world scan);
* one 100-robot lattice scan on every core (the threaded kernel driver).

numba caches what it compiles next to the package (``cache=True``), so later processes,
worker processes of ``reproduce --jobs`` and ``benchmark --jobs`` included, load the machine
code instead of compiling it. Without numba this does nothing but run the numpy paths once.
The run prints one line per step and how long it took; it writes nothing else.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np

from formation_env.config import load_config
from formation_env.env import FormationParallelEnv
from formation_env.policies import make_policy
from formation_env.vector import FormationVectorEnv

__all__ = ["WARMUPS", "main", "warm_up"]

#: Simulated seconds each closed-loop warm-up runs.
SECONDS = 2.0

#: ``(policy name, options)`` run on ``thesis/basic_4``.
POLICIES: tuple[tuple[str, dict], ...] = (
    ("thesis", {}),
    ("thesis", {"perception": "robust"}),
    ("thesis-estimator", {"estimator": "appendix"}),
    ("thesis-estimator", {"estimator": "corrected", "c2": 0.5, "perception": "robust"}),
)


def _closed_loop(config: str, name: str, options: dict) -> None:
    env = FormationParallelEnv(load_config(config, overrides=[f"world.max_time={SECONDS}"]))
    policy = make_policy(name, env, **options)
    observations, _ = env.reset(seed=0)
    policy.reset(0)
    while env.agents:
        observations, *_ = env.step(policy.act(observations))
        getattr(policy, "last_errors", None)  # the recorders' view of the perception
    env.close()


def _policies() -> None:
    for name, options in POLICIES:
        _closed_loop("thesis/basic_4", name, options)


def _lab_noise() -> None:
    _closed_loop("thesis/basic_4_lab", "thesis", {})


def _vector() -> None:
    env = FormationVectorEnv("examples/lattice_7", num_worlds=8, seed=0)
    env.reset()
    for _ in range(5):
        env.step(np.zeros((env.num_worlds, env.num_slots, 2)))
    env.close()


def _threaded_scan() -> None:
    env = FormationParallelEnv("examples/lattice_7", agents={"lattice": {"n": 100}}, world={"max_time": 1.0})
    env.reset(seed=0)
    env.step({})
    env.close()


#: The warm-ups in order: ``(label, function)``.
WARMUPS: tuple[tuple[str, Callable[[], None]], ...] = (
    ("thesis controller, both perceptions and estimators", _policies),
    ("lab-noise sensor", _lab_noise),
    ("vector env, 8 worlds", _vector),
    ("100-robot threaded scan", _threaded_scan),
)


def warm_up(log: Callable[[str], None] = print) -> float:
    """Run :data:`WARMUPS`; one line each on ``log``. Returns the total wall time, s."""
    start = time.perf_counter()
    for label, run in WARMUPS:
        t0 = time.perf_counter()
        run()
        log(f"warm-up: {label} ({time.perf_counter() - t0:.1f} s)")
    return time.perf_counter() - start


def main() -> int:
    """Entry point of ``python -m formation_env.experiments.warmup``."""
    total = warm_up(lambda line: print(line, file=sys.stderr, flush=True))
    print(f"warm-up: compiled kernels cached ({total:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
