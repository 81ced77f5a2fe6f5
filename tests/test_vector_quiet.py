"""The vector env's quiet-world path (worlds stepped together) against the ParallelEnv.

A world in which nothing but motion can happen this step (no scripted robot, no event due,
not the last step, headings 0) is stepped through :class:`~formation_env.sim.batch.WorldBatch`
and, with an ideal sensor and enough worlds, scanned through one packed kernel call. The
reference is still one ParallelEnv per world, compared with ``==`` by ``test_vector``'s
lock-step runner; these cases use enough worlds for the packed scan, big worlds (whose
per-world commands go through ``pymunk.batch``), statics, rotated robots and events.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_vector import CASES, _lockstep

from formation_env.sim.batch import WorldBatch
from formation_env.sim.world import lattice_world
from formation_env.vector import FormationVectorEnv

QUIET_CASES = [
    ("basic_4", {"world": {"max_time": 3.0}}, 35),  # ideal sensor: the packed scan
    ("lattice_37", {"world": {"max_time": 1.5}}, 18),  # 37 robots: batch command path per world
    ("arena_obstacles", {"world": {"max_time": 2.0}}, 22),  # statics, noise: no packed scan
    # walls only, ideal sensor: the packed scan with segments
    ("basic_4", {"world": {"max_time": 2.0, "arena": {"width": 3.0, "height": 3.0}}}, 22),
    # a static circle, ideal sensor: circle centres are not the origins, no packed scan
    ("arena_obstacles", {"world": {"max_time": 2.0}, "lidar": {"noise_std": 0.0, "dropout": 0.0}}, 22),
    ("mixed_headings", {"world": {"max_time": 2.0}}, 22),  # rotated robots: never quiet
    CASES[-1],  # random churn with noise: quiet between events
    # random churn, ideal sensor: the packed scan over worlds of different robot counts
    (CASES[-1][0], {**CASES[-1][1], "lidar": {"noise_std": 0.0, "dropout": 0.0}}, CASES[-1][2]),
]


@pytest.mark.parametrize(("config", "overrides", "steps"), QUIET_CASES)
def test_quiet_worlds_equal_their_parallel_envs_bit_for_bit(config, overrides, steps):
    counts = _lockstep(config, overrides, steps, num_worlds=5)
    assert counts["episodes"] >= 1


def test_quiet_path_is_taken_and_left_when_an_event_is_due():
    overrides = {
        "world": {"max_time": 2.0},
        "events": [{"type": "spawn", "time": 0.5, "name": "nexus_5", "position": [1.6, 0.2]}],
    }
    vec = FormationVectorEnv("basic_4", num_worlds=4, seed=0, **overrides)
    vec.reset()
    zeros = np.zeros(vec.action_space.shape, np.float32)
    quiet_steps = []
    for _ in range(8):
        stepping = list(range(vec.num_worlds))
        quiet, _ = vec._split(stepping)
        quiet_steps.append(len(quiet))
        vec.step(zeros)
    # steps 1-4 quiet (t = 0.1 .. 0.4), step 5 has the spawn due at t = 0.5, then quiet again
    assert quiet_steps == [4, 4, 4, 4, 0, 4, 4, 4]
    # ideal sensor, 4 worlds: the packed scan, which the compiled kernel alone provides
    # (FORMATION_ENV_LIDAR=numpy, as under `make mutate`, steps the same worlds without it)
    assert (vec._quiet_scan() is not None) == (vec._lidar.backend == "numba")


def test_world_batch_equals_per_world_methods():
    worlds = [lattice_world(n) for n in (3, 7, 40)]
    twins = [lattice_world(n) for n in (3, 7, 40)]
    rng = np.random.default_rng(0)
    batch = WorldBatch(worlds, [list(reversed(w.names)) for w in worlds])
    for _ in range(5):
        commands = [rng.uniform(-0.3, 0.3, (len(w), 2)) for w in worlds]
        batch.set_commands(np.concatenate(commands))
        batch.step()
        for twin, c in zip(twins, commands, strict=True):
            twin.set_commands(list(reversed(twin.names)), c)
            twin.step()
        assert np.array_equal(batch.positions(), np.concatenate([t.positions() for t in twins]))
        assert np.array_equal(batch.contact_flags(), np.concatenate([t.contact_flags() for t in twins]))
        for world, twin in zip(worlds, twins, strict=True):
            assert world.time == twin.time and world.steps == twin.steps
            assert all(np.array_equal(world.robot(n).command, twin.robot(n).command) for n in world.names)
    worlds[1].remove_robot("nexus_1")
    assert not batch.valid()
