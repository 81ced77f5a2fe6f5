"""The thesis controller: today's per-agent Python against the compiled, batched one.

One core: numba threads 1 for the controller and the scan. Worlds are triangular lattices
(spacing 0.85 m, as ``benchmarks/env_step.py``) of 7, 37, 100 and 1000 robots; the scans are
the env's own, taken after a few closed-loop steps of the thesis controller. Rows (medians of
interleaved rounds, :func:`benchmarks.timing.interleaved_medians`, every ratio from runs made
side by side):

* ``per_robot``: microseconds per robot-act of :class:`baselines.ReferenceThesisController`
  (``python``: the per-agent code as it was), of :class:`baselines.ThesisController` through
  the dict API (``act``) and through :meth:`~baselines.ThesisController.act_batch` on a
  ``(1, n, rays)`` array (``batch``), their speedups, and the env step they feed
  (``env_step_us``, ``lean_infos=True``) for scale. ``scaling`` is each compiled path's
  per-robot cost at ``n`` robots over its cost at 7.
* ``variants``: the same at 7 robots for robust perception and the two estimators.
* ``closed_loop``: steps/s of ``env.step(controller.act(obs))`` on a 1000-robot lattice, every
  robot under the thesis controller, for both controllers, with the median time of the act
  and of the env step of each iteration (the env step bounds the compiled loop).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from baselines import ReferenceThesisController, ThesisController
from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians, write_json_atomic
from formation_env.sim.ids import agent_index

SIZES = (7, 37, 100, 1000)
VARIANTS = {
    "robust": {"perception": "robust"},
    "appendix": {"estimator": "appendix"},
    "corrected": {"estimator": "corrected", "c2": 0.5},
}


def _rounds(quick: bool) -> dict:
    return {"rounds": 3 if quick else 5, "min_seconds": 0.1 if quick else 0.3}


def _settled_env(n: int, steps: int = 5):
    """A lattice env of ``n`` robots and its observations after ``steps`` thesis-controlled steps."""
    env = make_env(n, True, num_threads=1)
    obs = env.reset(seed=0)[0]
    controller = ThesisController.from_env(env)
    for _ in range(steps):
        obs = env.step(controller.act(obs))[0]
    return env, obs


def _per_robot_cases(env, obs, options: dict) -> dict:
    """The three ways to act on ``obs`` (dict of scans), as zero-argument callables."""
    names = list(obs)
    scans = np.stack([obs[a] for a in names])[None]
    active = np.ones(scans.shape[:2], dtype=bool)
    ids = np.array([[agent_index(a) for a in names]], dtype=np.int64)
    python = ReferenceThesisController.from_env(env, **options)
    fast = ThesisController.from_env(env, threads=1, **options)
    batch = ThesisController.from_env(env, threads=1, **options)
    return {
        "python": lambda: python.act(obs),
        "act": lambda: fast.act(obs),
        "batch": lambda: batch.act_batch(scans, active, ids),
    }


def _row(n: int, med: dict, label: str) -> dict:
    row = {"case": label, "robots": n}
    for key in ("python", "act", "batch"):
        row[f"{key}_us"] = med[key] / n * 1e6
    row["act_speedup"] = med["python"] / med["act"]
    row["batch_speedup"] = med["python"] / med["batch"]
    if "step" in med:
        row["env_step_us"] = med["step"] / n * 1e6
        row["act_over_step"] = med["act"] / med["step"]
    return row


def run(quick: bool = False) -> dict:
    """Measure every case; returns ``{"per_robot", "variants", "closed_loop", "targets"}``."""
    per_robot = []
    for n in SIZES:
        env, obs = _settled_env(n)
        cases = _per_robot_cases(env, obs, {})
        zeros = {a: np.zeros(2, np.float32) for a in env.agents}
        cases["step"] = lambda env=env, zeros=zeros: env.step(zeros)
        med = interleaved_medians(cases, **_rounds(quick))
        per_robot.append(_row(n, med, "thesis"))
    base = per_robot[0]
    for row in per_robot:
        row["act_scaling"] = row["act_us"] / base["act_us"]
        row["batch_scaling"] = row["batch_us"] / base["batch_us"]

    variants = []
    env, obs = _settled_env(7)
    for label, options in VARIANTS.items():
        med = interleaved_medians(_per_robot_cases(env, obs, options), **_rounds(quick))
        variants.append(_row(7, med, label))

    closed_loop = _closed_loop(quick)
    top = per_robot[-1]
    targets = [
        {
            "target": "per robot-act >= 20x the Python controller at 7 robots (act / batch)",
            "measured": f"{base['act_speedup']:.1f}x / {base['batch_speedup']:.1f}x",
            "met": base["act_speedup"] >= 20 and base["batch_speedup"] >= 20,
        },
        {
            "target": "per-robot cost within 1.5x from 7 to 1000 robots (act / batch)",
            "measured": f"{top['act_scaling']:.2f}x / {top['batch_scaling']:.2f}x",
            "met": top["act_scaling"] <= 1.5 and top["batch_scaling"] <= 1.5,
        },
        {
            "target": "1000 robots closed loop (env.step + act) >= 20 steps/s on one core",
            "measured": f"{closed_loop['compiled_steps_per_s']:.1f} steps/s",
            "met": closed_loop["compiled_steps_per_s"] >= 20,
        },
    ]
    return {"per_robot": per_robot, "variants": variants, "closed_loop": closed_loop, "targets": targets}


def _closed_loop(quick: bool) -> dict:
    """A 1000-robot lattice under each controller: steps/s of ``env.step(controller.act(obs))``
    and the median time of each part, rounds interleaved between the two controllers."""
    loops = {}
    for label, cls in (("compiled", ThesisController), ("python", ReferenceThesisController)):
        env = make_env(1000, True, num_threads=1)
        kw = {"threads": 1} if cls is ThesisController else {}
        loops[label] = (env, cls.from_env(env, **kw), {"obs": env.reset(seed=0)[0], "act": [], "step": []})
    seconds = 0.5 if quick else 2.0
    for _ in range(1 if quick else 3):
        for env, controller, state in loops.values():
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                t0 = time.perf_counter()
                actions = controller.act(state["obs"])
                t1 = time.perf_counter()
                state["obs"] = env.step(actions)[0]
                state["act"].append(t1 - t0)
                state["step"].append(time.perf_counter() - t1)
    row: dict = {"robots": 1000}
    for label, (_, _, state) in loops.items():
        act, step = statistics.median(state["act"]), statistics.median(state["step"])
        row[f"{label}_steps_per_s"] = 1.0 / (act + step)
        row[f"{label}_act_ms"] = act * 1e3
        row[f"{label}_env_step_ms"] = step * 1e3
    return row


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.controller [--quick] [--out FILE]``: this section alone."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer rounds (smoke run)")
    parser.add_argument("--out", type=Path, default=None, help="also write the results as JSON")
    args = parser.parse_args(argv)
    results = run(quick=args.quick)
    print(json.dumps(results, indent=1))
    if args.out is not None:
        write_json_atomic(args.out, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
