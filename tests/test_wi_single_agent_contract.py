"""``SingleAgentEnv``'s documented edges (``formation_env/wrappers/single_agent.py``):

* ``end_flags`` on hand-built snapshots: a time-out truncates only an episode that does not
  terminate in that step; success terminates ``success.settle`` s after it was reached; a
  collision ends the episode with ``end_on_collision``;
* ``load_task`` refusals are ``ConfigError``s of a "task config"; the task's ``others``
  options reach the registry (a bad one is refused naming ``others``);
* the env's ``render_fps`` follows the task's control period; ``lidar_backend`` reaches every
  episode's ParallelEnv;
* the exact messages of a bad action shape and of stepping before ``reset()``;
* a saturated slot teacher's action has norm 1 (``max_speed``).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from formation_env.config import ConfigError
from formation_env.wrappers.single_agent import SingleAgentEnv, end_flags, load_task

SHORT = ["max_time=2"]


def _snapshot(time: float, succeeded_now: bool = False, collided: bool = False, success: bool = False):
    """The fields of a ``MeasuresSnapshot`` that ``end_flags`` reads."""
    return SimpleNamespace(time=time, succeeded_now=succeeded_now, collided=collided, success=success)


def test_a_time_out_truncates_an_episode_that_does_not_end_otherwise() -> None:
    task = load_task("join_near")
    assert end_flags(task, _snapshot(20.0), None, True) == (False, True, None)
    assert end_flags(task, _snapshot(5.0), None, False) == (False, False, None)


def test_success_with_no_settle_terminates_at_once_and_beats_a_time_out() -> None:
    task = load_task("join_near")
    assert task.success.settle == 0.0
    assert end_flags(task, _snapshot(4.0, succeeded_now=True), None, True) == (True, False, 4.0)


def test_success_terminates_settle_seconds_later_and_is_latched() -> None:
    task = load_task("join_near", ["success.settle=1.0"])
    assert end_flags(task, _snapshot(2.0, succeeded_now=True, success=True), None, False) == (
        False,
        False,
        2.0,
    )
    assert end_flags(task, _snapshot(2.9, success=True), 2.0, False) == (False, False, 2.0)
    assert end_flags(task, _snapshot(2.9, success=True), 2.0, True) == (False, True, 2.0)
    assert end_flags(task, _snapshot(3.0, success=True), 2.0, True) == (True, False, 2.0)


def test_a_collision_ends_the_episode_only_with_end_on_collision() -> None:
    hit = _snapshot(1.0, collided=True)
    assert end_flags(load_task("join_near"), hit, None, False) == (False, False, None)
    ending = load_task("join_near", ["end_on_collision=true"])
    assert end_flags(ending, hit, None, True) == (True, False, None)
    assert end_flags(ending, _snapshot(1.0, collided=True, success=True), 0.5, False) == (True, False, 0.5)


@pytest.mark.parametrize(
    ("task", "message"),
    [
        ("no_such_task", r"^invalid task config: unknown config 'no_such_task'"),
        (
            {"kind": "join", "start": {"mode": "near"}, "bogus": 1},
            r"^invalid task config: bogus: unknown key$",
        ),
    ],
)
def test_load_task_refusals_are_task_config_errors(task, message) -> None:
    with pytest.raises(ConfigError, match=message):
        load_task(task)


def test_the_tasks_others_options_reach_the_policy_registry() -> None:
    env = SingleAgentEnv("join_near", overrides=[*SHORT, "others.options={no_such_option: 1}"])
    with pytest.raises(ConfigError, match=r"invalid task config.*others"):
        env.reset(seed=0)


def test_render_fps_is_one_over_the_control_period() -> None:
    assert SingleAgentEnv("join_near").metadata["render_fps"] == 10
    fast = SingleAgentEnv("join_near", overrides=["scenario.world.control_dt=0.05"])
    assert fast.metadata == {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    assert SingleAgentEnv.metadata["render_fps"] == 10  # the class's own is left alone


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_the_lidar_backend_reaches_each_episodes_parallel_env(backend) -> None:
    env = SingleAgentEnv("join_near", lidar_backend=backend, overrides=SHORT)
    env.reset(seed=0)
    assert env.parallel_env.lidar.backend == backend
    assert env.parallel_env.lean_infos is True  # the learner env reads no per-robot infos
    env.reset()
    assert env.parallel_env.lidar.backend == backend and env.parallel_env.lean_infos is True


def test_reset_with_a_seed_draws_the_same_episode_in_a_new_env() -> None:
    runs = []
    for _ in range(2):
        env = SingleAgentEnv("join_near", overrides=SHORT)
        obs, info = env.reset(seed=11)
        runs.append(
            (obs, env.plan.incumbents, env.parallel_env.world.positions().copy(), info["noise_level"])
        )
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1] and runs[0][3] == runs[1][3]
    np.testing.assert_array_equal(runs[0][2], runs[1][2])


def test_bad_action_shape_and_early_step_messages() -> None:
    env = SingleAgentEnv("join_near", overrides=SHORT)
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action for 'nexus_1': expected shape \(2,\), got \(3,\)$"):
        env.step(np.zeros(3))


def test_a_saturated_slot_teacher_sends_a_unit_norm_action() -> None:
    """A very high gain saturates the slot teacher at ``max_speed``: a normalised action of
    norm 1, inside the unit box."""
    env = SingleAgentEnv("join_far", overrides=SHORT)
    for seed in range(3):
        env.reset(seed=seed)
        action = env.teacher_action("slot", gain=1e4)
        assert action.dtype == np.float32 and action.shape == (2,)
        assert np.all(np.abs(action) <= 1.0)
        assert float(np.hypot(*action)) == pytest.approx(1.0, abs=1e-6)


def test_observation_layout_of_a_shipped_task() -> None:
    """join_near: one frame of the raw 360-ray scan and the last action (ObservationHistory);
    readings in [0, range_max] m with 0 for no return."""
    env = SingleAgentEnv("join_near", overrides=SHORT)
    env.reset(seed=0)
    layout = env.observation_layout()
    assert layout == {
        "rays": 360,
        "history": 1,
        "last_action": True,
        "encoding": "scan",
        "objects": 6,
        "no_return": 0.0,
        "size": 362,
        "low": 0.0,
        "high": float(env.parallel_env.config.lidar.range_max),
    }
    assert env.observation_space.shape == (layout["size"],)
    objects = SingleAgentEnv("join_near", overrides=["observation.encoding=objects", "observation.history=2"])
    assert objects.observation_layout()["size"] == 2 * 18 + 2
    assert objects.observation_layout()["history"] == 2


def test_after_success_the_learner_is_held_still_for_the_settle_time() -> None:
    """The slot teacher brings the learner in; from the step success is reached the learner is
    commanded zero whatever the action, and the episode terminates ``settle`` s later."""
    overrides = ["success.hold=0.3", "success.settle=0.5", "incumbents=[3,3]", "max_time=8"]
    env = SingleAgentEnv("join_near", overrides=overrides)
    env.reset(seed=0)
    reached = None
    for _ in range(60):
        action = env.teacher_action("slot") if reached is None else np.array([1.0, -1.0], np.float32)
        _, _, terminated, truncated, info = env.step(action)
        if reached is None:
            if info["is_success"]:
                reached = info["time"]
        else:
            np.testing.assert_array_equal(env.parallel_env.last_commands[env.learner], [0.0, 0.0])
        if terminated or truncated:
            break
    assert reached is not None and terminated and not truncated
    assert info["time"] == pytest.approx(reached + 0.5)


def test_stepping_to_max_time_truncates_the_episode() -> None:
    env = SingleAgentEnv("join_far", overrides=["max_time=0.3"])
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, np.float32))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_the_thesis_teacher_sends_a_normalised_action_repeatably() -> None:
    actions = []
    for _ in range(2):
        env = SingleAgentEnv("join_near", overrides=SHORT)
        env.reset(seed=4)
        action = env.teacher_action("thesis")
        assert action.dtype == np.float32 and action.shape == (2,)
        assert np.all(np.abs(action) <= 1.0) and np.abs(action).max() > 0.0
        actions.append(action)
    np.testing.assert_array_equal(actions[0], actions[1])


def test_the_gap_teacher_steers_a_leaver_and_refuses_a_join_task() -> None:
    env = SingleAgentEnv("leave", overrides=SHORT)
    env.reset(seed=2)
    action = env.teacher_action("gap")
    assert action.dtype == np.float32 and action.shape == (2,)
    assert np.all(np.abs(action) <= 1.0) and np.abs(action).max() > 0.0
    assert env.teacher_action("gap").tolist() == action.tolist()  # the gap chosen once, world unchanged
    join = SingleAgentEnv("join_near", overrides=SHORT)
    join.reset(seed=2)
    with pytest.raises(ValueError, match=r"^the gap teacher needs a leave task; task 'join_near' is a join$"):
        join.teacher_action("gap")
