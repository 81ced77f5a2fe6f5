"""FormationVectorEnv contracts of its module docstring beyond the lockstep suite.

Pins: four worlds or more (the batched-scan and quiet-world paths) stay equal world by world
to their ParallelEnvs for every scan backend, the pymunk reference included; rows of idle
slots are ignored even when they hold finite speeds (a robot that joins commanded nothing in
the step it joins, so it pays no effort); ``info["position"]`` is each robot's world-frame
centre; the constructor's documented arguments and messages (``metadata["autoreset_mode"]``,
``slots``, one world with one slot).
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.env import FormationParallelEnv
from formation_env.vector import FormationVectorEnv

_CONFIG = {
    "name": "churn_small",
    "world": {"max_time": 1.2},
    "lidar": {"rays": 36},
    "task": {"effort_weight": 1.0},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.9, 0.0]},
    ],
    "events": [
        {"type": "spawn", "time": 0.3, "name": "nexus_3", "position": [0.45, 0.78]},
        {"type": "despawn", "time": 0.7, "name": "nexus_2"},
    ],
}


def _slot(info: dict, m: int, name: str) -> int:
    (slots,) = np.nonzero(info["agent_id"][m] == int(name.split("_")[1]))
    assert len(slots) == 1
    return int(slots[0])


def _lockstep(num_worlds: int, backend: str, steps: int = 11) -> None:
    vec = FormationVectorEnv(
        _CONFIG, num_worlds=num_worlds, seed=3, info_positions=True, lidar_backend=backend
    )
    refs = [FormationParallelEnv(_CONFIG, lidar_backend=backend) for _ in range(num_worlds)]
    obs, info = vec.reset()
    for m, ref in enumerate(refs):
        ref_obs, ref_infos = ref.reset(seed=vec.world_seeds[m])
        for agent, scan in ref_obs.items():
            s = _slot(info, m, agent)
            np.testing.assert_array_equal(obs[m, s], scan)
            np.testing.assert_array_equal(info["position"][m, s], ref_infos[agent]["position"])
    rng = np.random.default_rng(0)
    for _ in range(steps):
        # idle rows hold a finite speed: it must be ignored, as the docstring says
        actions = np.full((num_worlds, vec.num_slots, 2), 0.5)
        commands = []
        for m, ref in enumerate(refs):
            act = {a: rng.uniform(-0.3, 0.3, 2) for a in ref.agents}
            for agent, a in act.items():
                actions[m, _slot(info, m, agent)] = a
            commands.append(act)
        obs, rewards, term, trunc, info = vec.step(actions)
        for m, ref in enumerate(refs):
            ref_obs, ref_rewards, ref_term, ref_trunc, ref_infos = ref.step(commands[m])
            assert sorted(info["agent_id"][m][info["active"][m]].tolist()) == sorted(
                int(a.split("_")[1]) for a in ref_obs
            )
            for agent, scan in ref_obs.items():
                s = _slot(info, m, agent)
                np.testing.assert_array_equal(obs[m, s], scan, err_msg=f"world {m} {agent}")
                assert rewards[m, s] == ref_rewards[agent], f"world {m} {agent}"
                assert term[m, s] == ref_term[agent] and trunc[m, s] == ref_trunc[agent]
                assert info["collision"][m, s] == ref_infos[agent]["collision"]
                if "position" in ref_infos[agent]:
                    np.testing.assert_array_equal(info["position"][m, s], ref_infos[agent]["position"])
            idle = ~info["active"][m]
            assert not obs[m, idle].any() and not rewards[m, idle].any()


@pytest.mark.parametrize("backend", ["numpy", "numba", "pymunk"])
def test_four_worlds_equal_their_parallel_envs_for_every_scan_backend(backend) -> None:
    _lockstep(4, backend)


def test_two_worlds_equal_their_parallel_envs_with_finite_idle_rows() -> None:
    _lockstep(2, "numpy")


def test_a_joining_robot_pays_no_effort_for_its_idle_slot_row() -> None:
    """Effort weight 1, no other robot near it: in the step nexus_3 joins its slot's row held
    (0.5, 0.5) while idle, but it commanded nothing, so its reward has no effort term."""
    config = {
        "name": "join_alone",
        "lidar": {"rays": 36},
        "task": {"effort_weight": 1.0, "error_weight": 0.0, "collision_weight": 0.0},
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}],
        "events": [{"type": "spawn", "time": 0.1, "name": "nexus_2", "position": [5.0, 5.0]}],
    }
    vec = FormationVectorEnv(config, num_worlds=1, seed=0)
    vec.reset()
    actions = np.full((1, vec.num_slots, 2), 0.5)
    actions[0, 0] = (0.1, 0.0)
    _, rewards, _, _, info = vec.step(actions)
    assert info["agent_id"][0].tolist() == [1, 2]
    assert rewards[0, 1] == 0.0
    assert rewards[0, 0] == pytest.approx(-0.01)  # -w_u |a|^2 = -(0.1^2)


def test_info_position_is_the_world_frame_centre() -> None:
    vec = FormationVectorEnv(_CONFIG, num_worlds=1, seed=0, info_positions=True)
    _, info = vec.reset()
    assert info["position"].shape == (1, vec.num_slots, 2) and info["position"].dtype == np.float64
    np.testing.assert_allclose(info["position"][0, 0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(info["position"][0, 1], [0.9, 0.0], atol=1e-9)
    assert not info["position"][0, 2].any()


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_metadata_names_the_autoreset_mode(mode) -> None:
    vec = FormationVectorEnv(_CONFIG, autoreset_mode=mode)
    assert vec.metadata["autoreset_mode"] == mode
    assert vec.metadata["name"] == "formation_vector_v0"


def test_one_world_with_one_slot_is_accepted() -> None:
    config = {"name": "one", "lidar": {"rays": 36}, "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}]}
    vec = FormationVectorEnv(config, num_worlds=1, slots=1)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (1, 1, 36) and info["agent_id"].tolist() == [[1]]


@pytest.mark.parametrize("slots", [0, -2, 1.5, True])
def test_a_bad_slot_count_is_named(slots) -> None:
    with pytest.raises(ValueError, match=rf"^slots: must be an integer >= 1, got {slots!r}$"):
        FormationVectorEnv(_CONFIG, slots=slots)


@pytest.mark.parametrize("num_worlds", [0, 2.0, False])
def test_a_bad_world_count_is_named(num_worlds) -> None:
    with pytest.raises(ValueError, match=rf"^num_worlds: must be an integer >= 1, got {num_worlds!r}$"):
        FormationVectorEnv(_CONFIG, num_worlds=num_worlds)
