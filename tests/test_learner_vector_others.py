"""Who acts for the incumbents of a LearnerVectorEnv, and the objects encoding of a scan whose
first object runs across ray 0. Truth: hand-worked geometry, and a policy object that records
what it was asked (formation_env/wrappers/learner_vector.py, wrappers/observation.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium import spaces

from formation_env.config import ConfigError
from formation_env.wrappers import SingleAgentEnv, SlotParallelEnv
from formation_env.wrappers.learner_vector import LearnerVectorEnv
from formation_env.wrappers.observation import encode_objects, encode_objects_batch, segment_objects

SHORT = ["max_time=1.5"]


class Drift:
    """A dict policy (no ``act_batch``): every incumbent commanded (0.1, 0) m/s; counts calls."""

    def __init__(self) -> None:
        self.calls = 0
        self.seeds: list[int | None] = []

    def reset(self, seed=None) -> None:
        self.seeds.append(seed)

    def act(self, observations):
        self.calls += 1
        return {name: np.array([0.1, 0.0]) for name in observations}


@pytest.mark.parametrize("worlds", [1, 2])
def test_a_policy_object_given_as_others_drives_the_incumbents(worlds) -> None:
    given = Drift()
    vector = LearnerVectorEnv(
        "join_near", num_worlds=worlds, seed=list(range(worlds)), others=given, overrides=SHORT
    )
    vector.reset()
    vector.step(np.zeros((worlds, 2)))
    assert not vector.batched_incumbents
    for env in vector.parallel_envs:
        incumbents = [n for n in env.agents if n != vector.learner]
        assert incumbents
        for name in incumbents:  # body-frame (0.1, 0) turned into the world frame: speed 0.1
            assert np.hypot(*env.last_commands[name]) == pytest.approx(0.1)
    # one world: the given object itself acts; several: a copy per world, the original idle
    assert (given.calls > 0) == (worlds == 1)
    assert (len(given.seeds) > 0) == (worlds == 1)


def test_bad_options_of_the_task_s_others_policy_name_the_task_config() -> None:
    with pytest.raises(ConfigError, match=r"invalid task config.*others"):
        LearnerVectorEnv(
            "join_near", num_worlds=2, overrides=[*SHORT, "others.options={no_such_option: 1}"]
        ).reset()


def _bearing(i: int, rays: int) -> float:
    return -math.pi + i * 2 * math.pi / rays


def test_an_object_across_ray_0_with_other_objects_by_hand() -> None:
    rays = 8
    scan = np.zeros(rays, np.float32)
    scan[[6, 7, 0]] = 1.0  # one object across index 0: bearings pi/2, 3 pi/4, -pi
    scan[3] = 2.0  # another at -pi/4
    scan[4] = 3.0  # a third one ray on, 1 m further (a range jump: a separate object)
    wrap = np.mean([[math.cos(_bearing(i, rays)), math.sin(_bearing(i, rays))] for i in (6, 7, 0)], axis=0)
    second = 2.0 * np.array([math.cos(_bearing(3, rays)), math.sin(_bearing(3, rays))])
    third = 3.0 * np.array([math.cos(_bearing(4, rays)), math.sin(_bearing(4, rays))])
    np.testing.assert_allclose(segment_objects(scan), [wrap, second, third], atol=1e-12)
    expected = np.array([1.0, *wrap, 1.0, *second, 1.0, *third, 0.0, 0.0, 0.0], np.float32)
    np.testing.assert_allclose(encode_objects(scan, 4), expected, atol=1e-6)
    batch = encode_objects_batch(np.stack([scan, np.roll(scan, 1), np.zeros(rays, np.float32)]), 4)
    np.testing.assert_array_equal(batch[0], encode_objects(scan, 4))
    np.testing.assert_array_equal(batch[1], encode_objects(np.roll(scan, 1), 4))
    assert not batch[2].any()


def test_others_that_is_neither_policy_nor_factory_is_named() -> None:
    message = r"^others: expected a policy, a factory or None, got int$"
    with pytest.raises(TypeError, match=message):
        SingleAgentEnv("join_near", others=42, overrides=SHORT).reset(seed=0)
    with pytest.raises(TypeError, match=message):
        LearnerVectorEnv("join_near", num_worlds=2, seed=[0, 1], others=42, overrides=SHORT).reset()


def test_slot_env_seeds_each_slot_s_action_space_and_renders_nothing() -> None:
    env = SlotParallelEnv("random_churn")
    assert env.render_mode is None and env.metadata["render_modes"] == []
    env.reset(seed=7)
    first = {a: env.action_space(a).sample() for a in env.possible_agents[:3]}
    for k, a in enumerate(env.possible_agents[:3]):  # slot k's space is seeded with seed + k
        box = spaces.Box(-env.vector.max_speed, env.vector.max_speed, (2,), np.float32)
        box.seed(7 + k)
        np.testing.assert_array_equal(first[a], box.sample())
    assert not np.array_equal(first["slot_0"], first["slot_1"])


def test_single_agent_actions_are_normalised_and_drawing_needs_an_episode() -> None:
    env = SingleAgentEnv("join_near", overrides=SHORT)
    assert env.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before render\(\)$"):
        env.render()


class OneNonFinite(Drift):
    """Sends NaN for one chosen incumbent and a finite command for the others."""

    def __init__(self, victim: str) -> None:
        super().__init__()
        self.victim = victim

    def act(self, observations):
        return {
            n: np.array([np.nan, 0.0]) if n == self.victim else np.array([0.1, 0.0]) for n in observations
        }


def test_a_non_finite_incumbent_command_names_its_world_and_robot_and_steps_nothing() -> None:
    probe = LearnerVectorEnv("join_near", num_worlds=1, seed=[0], overrides=SHORT)
    probe.reset()
    incumbents = [n for n in probe.parallel_envs[0].agents if n != probe.learner]
    victim = incumbents[-1]  # not the first row: the message must name the robot that sent it
    vector = LearnerVectorEnv(
        "join_near", num_worlds=1, seed=[0], others=OneNonFinite(victim), overrides=SHORT
    )
    vector.reset()
    before = vector.parallel_envs[0].time
    with pytest.raises(
        ValueError, match=rf"world 0: the incumbents' policy sent a non-finite action for '{victim}'"
    ):
        vector.step(np.zeros((1, 2)))
    assert vector.parallel_envs[0].time == before


class Shove(Drift):
    """Commands far beyond the speed bound: (+10, -10) m/s body frame to every incumbent."""

    def act(self, observations):
        return {n: np.array([10.0, -10.0]) for n in observations}


def _body(env, name: str) -> np.ndarray:
    """``name``'s last command turned back from the world frame into its body frame."""
    h = env.headings[name]
    c, s = math.cos(h), math.sin(h)
    vx, vy = env.last_commands[name]
    return np.array([c * vx + s * vy, -s * vx + c * vy])


def test_commands_are_clipped_to_the_speed_bound_and_the_learner_s_scaled_by_it() -> None:
    """Every robot's body-frame command is clipped component-wise to ``[-max_speed,
    max_speed]`` (an incumbent sent (10, -10) m/s moves at (max_speed, -max_speed)), and the
    learner's normalised action is scaled by ``max_speed`` (module docstring, "Actions")."""
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=[0, 1], others=Shove(), overrides=SHORT)
    vector.reset()
    bound = vector.max_speed
    actions = np.array([[0.5, -0.25], [-2.0, 0.75]], np.float32)  # world 1's vx is clipped to -1
    vector.step(actions)
    expected_learner = [[0.5 * bound, -0.25 * bound], [-bound, 0.75 * bound]]
    for m, env in enumerate(vector.parallel_envs):
        np.testing.assert_allclose(_body(env, vector.learner), expected_learner[m], atol=1e-12)
        incumbents = [n for n in env.agents if n != vector.learner]
        assert incumbents
        for name in incumbents:
            np.testing.assert_allclose(_body(env, name), [bound, -bound], atol=1e-12)


def test_a_non_finite_command_in_a_later_world_names_that_world_robot_and_command() -> None:
    """A factory ``others`` (called per world and episode, world 0 first): world 1's policy
    sends NaN for its second incumbent; the message names world 1, that robot and the
    command, and no world is stepped."""
    victims: list[str] = []

    def factory(env):
        if not victims and len(built) == 1:  # the second call: world 1's first episode
            victims.append([n for n in env.agents if n != "nexus_1"][1])
            return OneNonFinite(victims[0])
        built.append(env)
        return Drift()

    built: list = []
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=[0, 1], others=factory, overrides=SHORT)
    vector.reset()
    with pytest.raises(
        ValueError,
        match=rf"^world 1: the incumbents' policy sent a non-finite action for '{victims[0]}': \[nan, 0\.0\]$",
    ):
        vector.step(np.zeros((2, 2)))
    assert [env.time for env in vector.parallel_envs] == [0.0, 0.0]


def test_step_before_reset_says_to_call_reset() -> None:
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=[0, 1], overrides=SHORT)
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        vector.step(np.zeros((2, 2)))
