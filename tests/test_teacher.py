"""The privileged slot teacher and DAgger on a learner task (the joiner cloned from it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.config import ConfigError
from formation_env.experiments.learner_eval import (
    ScanPolicyDriver,
    TeacherDriver,
    comparison_drivers,
    run_episode,
)
from formation_env.scenario.tasks.episodes import EpisodePlan, SlotRef, slot_position
from formation_env.scenario.tasks.teacher import choose_exit_gap, gap_teacher_command, slot_teacher_command
from formation_env.wrappers import SingleAgentEnv

SPACING = 1.0
#: first at the origin, second on +x: the slot on side +1 is the apex above the edge.
APEX = np.array([0.5, math.sqrt(3) / 2])


SLOT = SlotRef("nexus_2", "nexus_3", 1.0, SPACING)


def plan(slot: SlotRef | None = SLOT) -> EpisodePlan:
    return EpisodePlan(
        config=None,  # the teacher reads only the names and the slot
        learner="nexus_1",
        incumbents=["nexus_2", "nexus_3"],
        slot=slot,
        noise_level=0.0,
        start=np.zeros(2),
    )


NAMES = ["nexus_1", "nexus_2", "nexus_3"]


def positions(learner) -> np.ndarray:
    return np.array([learner, [0.0, 0.0], [1.0, 0.0]], float)


# --------------------------------------------------------------------------- the command


def test_the_apex_is_the_hand_worked_slot():
    np.testing.assert_allclose(slot_position(plan().slot, [0, 0], [1, 0]), APEX, atol=1e-15)


def test_near_the_slot_the_command_is_gain_times_the_offset():
    learner = APEX - np.array([0.01, -0.02])
    command = slot_teacher_command(plan(), NAMES, positions(learner), np.zeros(3), 0.6, gain=5.0)
    np.testing.assert_allclose(command, [0.05, -0.10], atol=1e-12)
    assert np.allclose(slot_teacher_command(plan(), NAMES, positions(APEX), np.zeros(3), 0.6), 0.0)


def test_the_command_is_in_the_robot_frame():
    # world velocity (0.05, 0); a robot facing +y sees it on its right: body (0, -0.05)
    learner = APEX - np.array([0.01, 0.0])
    headings = np.array([math.pi / 2, 0.0, 0.0])
    command = slot_teacher_command(plan(), NAMES, positions(learner), headings, 0.6, gain=5.0)
    np.testing.assert_allclose(command, [0.0, -0.05], atol=1e-12)


def test_far_from_the_slot_the_command_saturates_at_top_speed_toward_it():
    learner = APEX + np.array([3.0, 4.0])  # 5 m off, along (3, 4)
    command = slot_teacher_command(plan(), NAMES, positions(learner), np.zeros(3), 0.6, gain=5.0)
    np.testing.assert_allclose(command, [-0.36, -0.48], atol=1e-12)
    assert math.hypot(*command) == pytest.approx(0.6, abs=1e-12)


def test_the_other_side_is_the_mirror_apex():
    other = plan(SlotRef("nexus_2", "nexus_3", -1.0, SPACING))
    learner = np.array([0.5, -math.sqrt(3) / 2 + 0.01])
    command = slot_teacher_command(other, NAMES, positions(learner), np.zeros(3), 0.6, gain=2.0)
    np.testing.assert_allclose(command, [0.0, -0.02], atol=1e-12)


def test_a_slot_robot_that_left_gives_no_command():
    command = slot_teacher_command(plan(), NAMES[:2], positions(APEX)[:2], np.zeros(2), 0.6)
    assert np.array_equal(command, np.zeros(2))


def test_bad_teacher_input_is_refused_by_name():
    with pytest.raises(ValueError, match="needs a join task"):
        slot_teacher_command(plan(None), NAMES, positions(APEX), np.zeros(3), 0.6)
    with pytest.raises(ValueError, match="gain must be > 0"):
        slot_teacher_command(plan(), NAMES, positions(APEX), np.zeros(3), 0.6, gain=0.0)


# --------------------------------------------------------------------------- the gap teacher


def hexagon(extra=None):
    """The learner at the origin, six robots at 1 m on bearings 0, 60, ... 300 deg, and
    optionally more robots beyond."""
    names = ["nexus_1"] + [f"nexus_{k}" for k in range(2, 8)]
    points = [[0.0, 0.0]] + [
        [math.cos(math.radians(a)), math.sin(math.radians(a))] for a in range(0, 360, 60)
    ]
    for k, p in enumerate(extra or []):
        names.append(f"nexus_{8 + k}")
        points.append(p)
    return names, np.array(points)


def at(bearing_deg: float, r: float) -> list[float]:
    return [r * math.cos(math.radians(bearing_deg)), r * math.sin(math.radians(bearing_deg))]


def test_the_exit_gap_is_the_first_clear_one_from_bearing_minus_pi():
    # ring by bearing: -120 (nexus_6), -60 (nexus_7), 0 (nexus_2), 60, 120, 180 (nexus_5)
    names, p = hexagon()
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_6", "nexus_7")
    # a robot beyond that gap (bearing -90, 2 m) sends the leaver through the next one
    names, p = hexagon([at(-90, 2.0)])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_7", "nexus_2")
    # robots beyond every gap but one: the open one
    names, p = hexagon([at(b, 2.0) for b in (-150, -90, -30, 30, 90)])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_4", "nexus_5")
    with pytest.raises(ValueError, match="a gap needs two"):
        choose_exit_gap("nexus_1", names[:2], p[:2])


def test_the_gap_command_is_speed_along_the_normal_and_gain_back_to_the_bisector():
    names = ["nexus_1", "nexus_2", "nexus_3"]
    p = np.array([[0.1, 0.02], [0.5, -0.425], [0.5, 0.425]])
    gap = ("nexus_2", "nexus_3")
    command = gap_teacher_command(gap, np.zeros(2), "nexus_1", names, p, np.zeros(3), 0.6, 0.55, 8.0)
    np.testing.assert_allclose(command, [0.55, -0.16], atol=1e-12)  # normal (1, 0), lateral 0.02 m
    p[0, 1] = 0.1  # 0.1 m off the bisector: (0.55, -0.8) saturates at 0.6 m/s
    command = gap_teacher_command(gap, np.zeros(2), "nexus_1", names, p, np.zeros(3), 0.6, 0.55, 8.0)
    np.testing.assert_allclose(command, np.array([0.55, -0.8]) * 0.6 / math.hypot(0.55, 0.8), atol=1e-12)
    # the normal points away from the start whichever order the pair is given in
    flipped = gap_teacher_command(gap[::-1], np.zeros(2), "nexus_1", names, p, np.zeros(3), 0.6, 0.55, 8.0)
    np.testing.assert_allclose(flipped, command, atol=1e-12)
    # a gap robot gone: straight on, away from the start
    gone = gap_teacher_command(gap, np.zeros(2), "nexus_1", names[:2], p[:2], np.zeros(2), 0.6, 0.5, 8.0)
    np.testing.assert_allclose(gone, 0.5 * p[0] / np.hypot(*p[0]), atol=1e-12)
    with pytest.raises(ValueError, match="speed must be > 0"):
        gap_teacher_command(gap, np.zeros(2), "nexus_1", names, p, np.zeros(3), 0.6, 0.0, 8.0)


def test_the_gap_teacher_leaves_the_interior_without_contact():
    env = SingleAgentEnv("leave_interior")
    for seed in range(3):
        result = run_episode(env, TeacherDriver("gap"), seed)
        assert result.success and result.collision_steps == 0, seed
    # the episode's gap is kept: the same two robots at every step
    env.reset(seed=0)
    env.teacher_action("gap")
    first = env._teacher_gap
    for _ in range(5):
        env.step(env.teacher_action("gap"))
        assert env._teacher_gap == first
    join = SingleAgentEnv("join_near")
    join.reset(seed=0)
    with pytest.raises(ValueError, match="gap teacher needs a leave task"):
        join.teacher_action("gap")


# --------------------------------------------------------------------------- in the env


def test_the_teacher_takes_the_slot_and_disturbs_less_than_the_controller():
    """Closed loop on join_near: the teacher's episodes succeed, end on the true slot, and move
    the incumbents less than the thesis controller driving the learner on the same episodes."""
    env = SingleAgentEnv("join_near")
    thesis = [run_episode(env, ScanPolicyDriver("thesis"), seed) for seed in range(4)]
    taught = [run_episode(env, TeacherDriver("slot", 5.0), seed) for seed in range(4)]
    assert all(r.success and r.collision_steps == 0 for r in taught)
    # the last (teacher's) episode ends at its slot (ground truth from the world, not the success rule)
    world, slot = env.parallel_env.world, env.plan.slot
    row = {n: k for k, n in enumerate(world.names)}
    p = world.positions()
    target = slot_position(slot, p[row[slot.first]], p[row[slot.second]])
    assert np.hypot(*(p[row[env.learner]] - target)) < env.task.success.tolerance
    assert np.mean([r.peak_displacement for r in taught]) < np.mean([r.peak_displacement for r in thesis])


def test_teacher_action_thesis_is_the_controller_on_the_learners_scan():
    env = SingleAgentEnv("join_near")
    env.reset(seed=3)
    driver = ScanPolicyDriver("thesis")
    driver.begin(env, 3)
    for _ in range(5):
        want = driver.action(env, None)
        np.testing.assert_array_equal(env.teacher_action("thesis"), want)
        env.step(want)


def test_teacher_action_is_normalised_and_checked():
    env = SingleAgentEnv("join_near")
    with pytest.raises(RuntimeError, match="reset"):
        env.teacher_action()
    env.reset(seed=0)
    action = env.teacher_action("slot")
    assert action.dtype == np.float32 and action.shape == (2,) and np.abs(action).max() <= 1.0
    with pytest.raises(ValueError, match="'oracle'"):
        env.teacher_action("oracle")
    leave = SingleAgentEnv("leave")
    leave.reset(seed=0)
    with pytest.raises(ValueError, match="needs a join task"):
        leave.teacher_action("slot")


def test_a_teacher_is_a_comparison_only_of_a_run_of_its_kind_cloned_from_it():
    join, leave = SingleAgentEnv("join_near").task, SingleAgentEnv("leave").task
    assert list(comparison_drivers(join)) == ["thesis"]
    assert list(comparison_drivers(join, TeacherDriver("slot"))) == ["thesis", "slot-teacher"]
    assert list(comparison_drivers(leave, TeacherDriver("slot"))) == ["thesis", "scripted-exit"]
    assert list(comparison_drivers(leave, TeacherDriver("gap"))) == ["thesis", "scripted-exit", "gap-teacher"]
    assert list(comparison_drivers(join, TeacherDriver("gap"))) == ["thesis"]
    assert list(comparison_drivers(join, TeacherDriver("thesis"))) == ["thesis"]


# --------------------------------------------------------------------------- DAgger on a learner task

sb3 = pytest.importorskip("stable_baselines3")


def joiner_config(**fields):
    from baselines.learned.config import LearnerTrainConfig

    base = {
        "task": "join_near",
        "task_overrides": ["observation.encoding=objects_range", "max_time=4"],
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "network": {"net_arch": [32, 32], "log_std_init": -3.0},
        "normalize": {"observations": True, "rewards": False},
        "imitation": {
            "teacher": "slot",
            "rounds": 2,
            "samples_per_round": 128,
            "epochs": 2,
            "batch_size": 64,
        },
        "total_timesteps": 256,
        "n_envs": 2,
        "vec_env": "dummy",
        "evaluation": {"every": 128, "validation_seeds": [10000, 10002], "test_seeds": [20000, 20002]},
    }
    base.update(fields)
    return LearnerTrainConfig.model_validate(base)


def test_round_zero_acts_with_the_teacher_and_labels_every_env():
    from baselines.learned.config import resolve
    from baselines.learned.sb3_backend import SB3Backend

    resolved, task = resolve(joiner_config())
    backend = SB3Backend()
    backend.start(resolved, task, None, seed=0)
    dagger = backend.dagger
    inner = backend.venv.venv
    sent, asked = [], []
    original_step, original_label = inner.step_async, dagger.labeller.__call__
    inner.step_async = lambda a: (sent.append(np.array(a)), original_step(a))

    def labelled():
        labels, active = original_label()
        asked.append(labels)
        return labels, active

    dagger.labeller = labelled
    seen = dagger.collect()
    assert seen >= 128 and active_rows(dagger) == seen
    # round 0 (beta ** 0 = 1) sends exactly the teacher's labels of every env
    assert len(sent) == len(asked) and all(np.array_equal(a, b) for a, b in zip(sent, asked, strict=True))
    assert all(len(b) == 2 for b in asked)
    backend.close()


def active_rows(dagger) -> int:
    return sum(len(o) for o in dagger.observations)


def test_env_labeller_reads_each_envs_teacher():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.learned.imitation import EnvLabeller

    envs = [SingleAgentEnv("join_near"), SingleAgentEnv("join_near")]
    venv = DummyVecEnv([lambda e=e: e for e in envs])
    venv.seed(5)
    venv.reset()
    labels, active = EnvLabeller(venv, "slot", 5.0)()
    assert labels.shape == (2, 2) and active.all()
    for k, env in enumerate(envs):
        np.testing.assert_array_equal(labels[k], env.teacher_action("slot", 5.0))
    assert not np.array_equal(labels[0], labels[1])  # two episodes, two slots
    venv.close()


def test_a_dagger_joiner_trains_exports_and_warm_starts_exactly(tmp_path):
    from baselines.learned.model_io import load_model
    from baselines.learned.pipeline import run_training
    from baselines.learned.sb3_backend import SB3Backend

    run = tmp_path / "run"
    result = run_training(joiner_config(), run, SB3Backend(), echo=None)
    assert list(result.report["summaries"]) == ["learned", "thesis", "slot-teacher"]
    assert result.timesteps == 256
    model = load_model(run / "model.zip")
    # init_from on a learner task: the new model acts as the cloned one at step 0
    from baselines.learned.config import resolve

    fresh, task = resolve(joiner_config(imitation=None, init_from=str(run / "model.zip"), seed=3))
    backend = SB3Backend()
    backend.start(fresh, task, None, seed=3)
    obs = np.random.default_rng(0).normal(0, 1, (32, model.observation_size)).astype(np.float32)
    np.testing.assert_array_equal(backend.predict(obs), model.predict(obs))
    backend.close()


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"num_worlds": 4, "n_envs": 1}, "imitation"),
        ({"imitation": {"teacher": "oracle"}}, "imitation.teacher"),
        ({"imitation": {"teacher": "slot", "gain": -1.0}}, "imitation.gain"),
        ({"imitation": {"teacher": "gap", "speed": 0.0}}, "imitation.speed"),
    ],
)
def test_bad_learner_imitation_is_a_config_error_naming_the_field(fields, field):
    with pytest.raises((ConfigError, ValueError), match=field.replace(".", r"\.")):
        joiner_config(**fields)


def test_a_slot_teacher_is_refused_for_a_leave_task_and_for_formation():
    from baselines.learned.config import FormationTrainConfig, resolve
    from baselines.learned.sb3_backend import SB3Backend

    resolved, task = resolve(
        joiner_config(task="leave", task_overrides=["observation.encoding=objects_range"])
    )
    problems = SB3Backend().problems(resolved, task)
    assert problems and problems[0][0] == "imitation.teacher" and "'leave'" in problems[0][1]
    gap = joiner_config(imitation={"teacher": "gap", "rounds": 1, "samples_per_round": 64})
    resolved, task = resolve(gap)
    problems = SB3Backend().problems(resolved, task)
    assert problems and problems[0][0] == "imitation.teacher" and "teaches a leave" in problems[0][1]
    with pytest.raises(ValueError, match=r"imitation\.teacher"):
        FormationTrainConfig.model_validate(
            {"task": "formation", "imitation": {"teacher": "slot", "samples_per_round": 10}}
        )


def test_the_exit_gap_scores_weigh_the_robots_beyond_by_closeness_within_the_clearance():
    """Each gap's score sums ``1 / (1 + distance beyond its midpoint)`` over the robots within
    0.6 m of its ray: the lowest sum wins, whatever the frame's origin."""
    gaps = {-90: ("nexus_6", "nexus_7"), -30: ("nexus_7", "nexus_2"), 30: ("nexus_2", "nexus_3")}
    gaps |= {90: ("nexus_3", "nexus_4"), 150: ("nexus_4", "nexus_5"), -150: ("nexus_5", "nexus_6")}
    for open_gap, pair in gaps.items():
        # one robot 2 m out beyond every gap (1 / (1 + 1.13) each), two at 4 and 5 m beyond
        # ``open_gap`` (1 / 4.13 + 1 / 5.13 = 0.44 < 0.47): the far pair blocks less
        blockers = [at(b, 2.0) for b in gaps if b != open_gap] + [at(open_gap, 4.0), at(open_gap, 5.0)]
        names, p = hexagon(blockers)
        assert choose_exit_gap("nexus_1", names, p) == pair, open_gap
        assert choose_exit_gap("nexus_1", names, p + np.array([5.0, -3.0])) == pair, open_gap  # translated
    # the wrap-around gap (bearing 180 to -120) is returned counter-clockwise too
    names, p = hexagon([at(b, 2.0) for b in (-90, -30, 30, 90, 150)])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_5", "nexus_6")
    # a robot 0.65 m beside the ray of the gap at bearing 90 does not count (clearance 0.6 m);
    # 0.55 m beside it does: every gap then scores alike and the first from -pi wins
    names, p = hexagon([*(at(b, 2.0) for b in (-150, -90, -30, 30, 150)), [0.65, 2.0]])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_3", "nexus_4")
    names, p = hexagon([*(at(b, 2.0) for b in (-150, -90, -30, 30, 150)), [0.55, 2.0]])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_6", "nexus_7")


def test_the_exit_gap_ring_is_the_six_nearest_and_positions_may_be_integers():
    # a seventh robot at 1.5 m between nexus_7 and nexus_2 is not in the ring: it only blocks
    names, p = hexagon([at(-30, 1.5)])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_6", "nexus_7")
    names, p = hexagon([at(-30, 1.5), at(-90, 2.0)])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_2", "nexus_3")
    # integer positions (a list), the leaver not first: ring by bearing nexus_5 (-90),
    # nexus_2 (0), nexus_3 (90), nexus_4 (180); nothing beyond any gap: the first one
    names = ["nexus_2", "nexus_3", "nexus_1", "nexus_4", "nexus_5"]
    square = [[2, 0], [0, 2], [0, 0], [-2, 0], [0, -2]]
    assert choose_exit_gap("nexus_1", names, square) == ("nexus_5", "nexus_2")


@pytest.mark.parametrize("others", [0, 1])
def test_a_gap_needs_two_other_robots_and_says_how_many_there_are(others):
    names, p = hexagon()
    with pytest.raises(ValueError, match=rf"^'nexus_1' has {others} other robot\(s\); a gap needs two$"):
        choose_exit_gap("nexus_1", names[: others + 1], p[: others + 1])
