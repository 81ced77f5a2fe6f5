"""The SB3 adapter's throughput beside the ParallelEnv (``make bench``).

``SB3VecEnv`` over M worlds of the 7-robot lattice (:func:`benchmarks.vector_env.config`; K = 7
slots, all active): robot-steps/s through SB3's ``step_async``/``step_wait`` (rows x steps /
time), against the ParallelEnv's agent-steps/s (lean infos) in the same interleaved rounds.
The adapter adds the per-row info dicts SB3 requires on top of the vector env.
"""

from __future__ import annotations

import numpy as np

from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians
from benchmarks.vector_env import ROBOTS, config

WORLDS = (1, 16, 64)


def run(quick: bool = False) -> list[dict]:
    """One row per number of worlds."""
    from formation_env.integrations.sb3 import SB3VecEnv

    parallel = make_env(ROBOTS, True)
    zeros = {a: np.zeros(2, np.float32) for a in parallel.agents}
    cases = {"parallel": lambda: parallel.step(zeros)}
    envs = {}
    for m in WORLDS:
        env = envs[m] = SB3VecEnv(config(), num_worlds=m, seed=0, num_threads=1)
        env.reset()
        actions = np.zeros((env.num_envs, 2), np.float32)
        cases[f"sb3_{m}"] = lambda env=env, actions=actions: env.step(actions)
    med = interleaved_medians(cases, rounds=3 if quick else 5, min_seconds=0.1 if quick else 0.3)
    reference = ROBOTS / med["parallel"]
    rows = []
    for m in WORLDS:
        rate = envs[m].num_envs / med[f"sb3_{m}"]
        rows.append(
            {
                "worlds": m,
                "rows": envs[m].num_envs,
                "step_ms": med[f"sb3_{m}"] * 1e3,
                "robot_steps_per_s": rate,
                "parallel_env_agent_steps_per_s": reference,
                "vs_parallel_env": rate / reference,
            }
        )
    return rows
