"""ParallelEnv contracts of its module docstring not pinned elsewhere, on small hand-built scenarios.

Pins: the action space (a float32 pair bounded by ``max_speed``); the ``step``-before-``reset``
message; truncation of every agent exactly in the step that reaches ``world.max_time``; the
env's ``metadata`` (name, render modes, parallelisable, fps) after ``reconfigure`` as on a fresh
env; the world built at reset uses the config's ``physics_substeps``; ``desired_distance`` is
each robot's own (a spawn's ``distance``, else the formation's); a non-real action dtype
(``bool``) is refused naming the agent and the dtype; and the isolation term of the reward
counts zero true neighbours for a robot despawned this step (it is no longer in the world),
with hand-worked rewards in the ParallelEnv and the vector env alike.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.env import FormationParallelEnv
from formation_env.vector import FormationVectorEnv

_TWO = [
    {"name": "nexus_1", "position": [0.0, 0.0]},
    {"name": "nexus_2", "position": [0.9, 0.0]},
]


def _cfg(**sections) -> dict:
    return {"name": "t", "agents": list(_TWO), "lidar": {"rays": 36}, **sections}


# ------------------------------------------------------------------ metadata and construction


def test_metadata_after_reconfigure_is_a_fresh_envs_metadata() -> None:
    env = FormationParallelEnv(_cfg())
    env.reconfigure(_cfg(world={"control_dt": 0.05}))
    fresh = FormationParallelEnv(_cfg(world={"control_dt": 0.05}))
    assert env.metadata == fresh.metadata
    assert env.metadata == {
        "name": "formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,  # round(1 / 0.05)
        "is_parallelizable": True,
    }


@pytest.mark.parametrize("substeps", [1, 3, 8])
def test_the_world_of_a_reset_steps_the_configured_physics_substeps(substeps) -> None:
    env = FormationParallelEnv(_cfg(world={"physics_substeps": substeps}))
    env.reset(seed=0)
    assert env.world.physics_substeps == substeps
    assert env.world.control_dt == pytest.approx(0.1)


def test_desired_distance_is_each_robots_own() -> None:
    env = FormationParallelEnv(
        _cfg(
            formation={"distance": 0.8},
            events=[
                {"type": "spawn", "time": 0.5, "name": "nexus_3", "position": [3.0, 3.0], "distance": 0.6}
            ],
        )
    )
    assert env.desired_distance("nexus_3") == 0.6
    assert env.desired_distance("nexus_1") == 0.8


@pytest.mark.parametrize("action", [np.array([True, False]), [True, False]])
def test_a_boolean_action_is_refused_naming_the_agent_and_its_dtype(action) -> None:
    env = FormationParallelEnv(_cfg())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action for 'nexus_2' is not a pair of numbers: .*dtype bool"):
        env.step({"nexus_1": (0.0, 0.0), "nexus_2": action})


# ------------------------------------------------------------------ the isolation term and a despawn

#: Three robots, nexus_3 a true neighbour of both others (an equilateral triangle of side
#: 0.85 m), despawned in the first step. Only the isolation term is on: w_n = 1, min 2.
_ISOLATION = {
    "name": "iso",
    "world": {"max_time": 1.0},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
        {"name": "nexus_3", "position": [0.425, 0.736]},
    ],
    "events": [{"type": "despawn", "time": 0.1, "name": "nexus_3"}],
    "formation": {"neighbor_range": 1.5},
    "lidar": {"rays": 36},
    "task": {
        "error_weight": 0.0,
        "effort_weight": 0.0,
        "collision_weight": 0.0,
        "isolation_weight": 1.0,
        "min_neighbors": 2,
    },
}


def test_a_robot_despawned_this_step_has_no_true_neighbour_in_its_reward() -> None:
    env = FormationParallelEnv(_ISOLATION)
    _, infos = env.reset(seed=0)
    assert sorted(infos["nexus_3"]["neighbors"]) == ["nexus_1", "nexus_2"]
    _, rewards, terminations, _, _ = env.step({})
    assert terminations == {"nexus_1": False, "nexus_2": False, "nexus_3": True}
    # nexus_1 and nexus_2 keep one neighbour each (1 missing), nexus_3 is gone: 2 missing.
    assert rewards == {"nexus_1": -1.0, "nexus_2": -1.0, "nexus_3": -2.0}


def test_the_vector_env_rewards_a_despawned_robots_isolation_the_same() -> None:
    vec = FormationVectorEnv(_ISOLATION, num_worlds=1, seed=0)
    vec.reset()
    assert vec.slot_agents(0) == ["nexus_1", "nexus_2", "nexus_3"]
    _, rewards, terminated, _, info = vec.step(np.zeros((1, 3, 2)))
    assert terminated.tolist() == [[False, False, True]]
    assert rewards.tolist() == [[-1.0, -1.0, -2.0]]
    assert info["active"].tolist() == [[True, True, True]]


def test_the_action_space_is_a_float32_pair_bounded_by_max_speed() -> None:
    env = FormationParallelEnv(_cfg(robot={"max_speed": 0.3}))
    for agent in env.possible_agents:
        box = env.action_space(agent)
        assert box.shape == (2,) and box.dtype == np.float32
        assert box.low.tolist() == [np.float32(-0.3)] * 2 and box.high.tolist() == [np.float32(0.3)] * 2


def test_step_before_reset_says_to_call_reset() -> None:
    env = FormationParallelEnv(_cfg())
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        env.step({})


def test_every_agent_is_truncated_in_the_step_that_reaches_max_time() -> None:
    env = FormationParallelEnv(_cfg(world={"control_dt": 0.1, "max_time": 0.3}))
    env.reset(seed=0)
    for expected_time in (0.1, 0.2):
        _, _, _, truncations, infos = env.step({})
        assert truncations == {"nexus_1": False, "nexus_2": False}
        assert infos["nexus_1"]["time"] == pytest.approx(expected_time)
    _, _, terminations, truncations, infos = env.step({})  # t = 0.3 s = max_time: 3 steps
    assert truncations == {"nexus_1": True, "nexus_2": True}
    assert terminations == {"nexus_1": False, "nexus_2": False}
    assert infos["nexus_1"]["time"] == pytest.approx(0.3)
    assert env.agents == []
