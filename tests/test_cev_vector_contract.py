"""FormationVectorEnv contracts of its module docstring beyond the lockstep suite.

Pins: four worlds or more (the batched-scan and quiet-world paths) stay equal world by world
to their ParallelEnvs for every scan backend, the pymunk reference included; rows of idle
slots are ignored even when they hold finite speeds (a robot that joins commanded nothing in
the step it joins, so it pays no effort); ``info["position"]`` is each robot's world-frame
centre; the constructor's documented arguments, defaults and messages
(``metadata["autoreset_mode"]``, ``slots`` and its bound, ``seed``, ``autoreset_mode``, one
world with one slot), its spaces beside the ParallelEnv's per-agent ones, and the section
keywords and backend arguments reaching every world; contact flags and collision rewards in
the robots' slots whether or not idle slots sit among them.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env import ConfigError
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


# --------------------------------------------------------------------------- the constructor
def test_constructor_defaults_are_the_documented_ones() -> None:
    """``FormationVectorEnv(config)``: one world, ``len(possible_agents)`` slots, next-step
    autoreset, no positions, the ParallelEnv's agents; nothing seeded before reset."""
    vec = FormationVectorEnv(_CONFIG)
    assert vec.num_worlds == 1 and vec.num_slots == 3
    assert vec.autoreset_mode == "next-step" and vec.info_positions is False
    assert vec.num_threads is None and vec.render_mode is None
    assert vec.possible_agents == ["nexus_1", "nexus_2", "nexus_3"]
    assert vec.world_seeds == [None]
    assert len(vec.worlds) == 1 and isinstance(vec.worlds[0], FormationParallelEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (1, 3, 36) and "position" not in info


def test_spaces_are_the_parallel_envs_per_slot_spaces_stacked() -> None:
    """Observations in [min(0, no_return), max(range_max, no_return)] m, actions in
    [-max_speed, max_speed] m/s, both float32 of shape (M, K, .)."""
    config = dict(_CONFIG, lidar={"rays": 36, "range_max": 5.0}, robot={"max_speed": 0.4})
    vec = FormationVectorEnv(config, num_worlds=3, slots=4)
    ref = FormationParallelEnv(config)
    assert vec.single_observation_space == ref.observation_space("nexus_1")
    assert vec.single_action_space == ref.action_space("nexus_1")
    obs, act = vec.observation_space, vec.action_space
    assert obs.shape == (3, 4, 36) and obs.dtype == np.float32
    assert (obs.low == 0.0).all() and (obs.high == 5.0).all()
    assert act.shape == (3, 4, 2) and act.dtype == np.float32
    assert (act.low == np.float32(-0.4)).all() and (act.high == np.float32(0.4)).all()
    assert vec.max_speed == 0.4 and vec.control_dt == ref.config.world.control_dt
    first, _ = vec.reset(seed=1)
    assert obs.contains(first) and not first[:, 3].any()  # the fourth slot is idle


def test_each_world_is_its_own_parallel_env_of_the_config() -> None:
    vec = FormationVectorEnv(_CONFIG, num_worlds=3, lidar_backend="numpy", num_threads=1)
    assert len({id(env) for env in vec.worlds}) == 3
    assert all(env.config == vec.config for env in vec.worlds)
    assert all(env.lidar.backend == "numpy" and env.lidar.threads == 1 for env in vec.worlds)
    assert vec.num_threads == 1 and vec.world_seeds == [None, None, None]


def test_sections_override_the_config_as_for_parallel_env() -> None:
    vec = FormationVectorEnv(_CONFIG, lidar={"rays": 24})
    assert vec.config.lidar.rays == 24 and vec.observation_space.shape == (1, 3, 24)


@pytest.mark.parametrize("seed", [True, 1.5, "3", -1])
def test_a_bad_constructor_seed_is_named(seed) -> None:
    with pytest.raises(ValueError, match=rf"^seed: must be a non-negative integer or None, got {seed!r}$"):
        FormationVectorEnv(_CONFIG, seed=seed)


@pytest.mark.parametrize("seed", [0, np.int64(7)])
def test_a_constructor_seed_is_the_first_resets_seed(seed) -> None:
    obs, _ = FormationVectorEnv(_CONFIG, num_worlds=2, seed=seed).reset()
    ref, _ = FormationVectorEnv(_CONFIG, num_worlds=2).reset(seed=int(seed))
    np.testing.assert_array_equal(obs, ref)


def test_a_bad_autoreset_mode_is_named_with_the_accepted_ones() -> None:
    with pytest.raises(
        ValueError, match=r"^autoreset_mode: 'NEXT-STEP' is not one of 'next-step', 'same-step'$"
    ):
        FormationVectorEnv(_CONFIG, autoreset_mode="NEXT-STEP")


def test_too_few_slots_are_refused_naming_the_bound_and_its_robots() -> None:
    message = (
        "slots: 2 is too few for scenario 'churn_small': up to 3 robots can be under policy "
        "control at once (2 initial, the rest from spawn events and random joins: "
        "nexus_1, nexus_2, nexus_3)"
    )
    with pytest.raises(ConfigError) as caught:
        FormationVectorEnv(_CONFIG, slots=2)
    assert str(caught.value) == f"invalid scenario config: {message}"
    assert FormationVectorEnv(_CONFIG, slots=3).num_slots == 3  # the bound itself is enough
    assert FormationVectorEnv(_CONFIG, slots=np.int64(5)).observation_space.shape == (1, 5, 36)


@pytest.mark.parametrize("slots", [None, 3])
def test_collisions_reach_the_robots_slots_with_or_without_idle_slots(slots) -> None:
    """nexus_1 drives at 0.6 m/s into nexus_2, 0.2 m away body to body (radii 0.2 m): within
    8 steps both touch. Every step's collision flags and rewards equal the ParallelEnv's, with
    one slot per robot (the scan is the answer) and with an idle third slot (a gather)."""
    config = {
        "name": "bump",
        "lidar": {"rays": 36},
        "task": {"collision_weight": 1.0},
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.6, 0.0]}],
    }
    vec = FormationVectorEnv(config, num_worlds=1, slots=slots, seed=0)
    ref = FormationParallelEnv(config)
    vec.reset()
    ref.reset(seed=vec.world_seeds[0])
    actions = np.zeros(vec.action_space.shape)
    actions[0, 0] = (0.6, 0.0)
    touched = 0
    for _ in range(8):
        _, rewards, _, _, info = vec.step(actions)
        _, ref_rewards, _, _, ref_infos = ref.step({"nexus_1": (0.6, 0.0), "nexus_2": (0.0, 0.0)})
        for s, agent in enumerate(("nexus_1", "nexus_2")):
            assert info["collision"][0, s] == ref_infos[agent]["collision"]
            assert rewards[0, s] == ref_rewards[agent]
        touched += bool(info["collision"][0, :2].all())
        assert info["collision"][0, 2:].sum() == 0 and rewards[0, 2:].sum() == 0
    assert touched >= 1
