"""The shared policy's memoryless teacher (the gradient law on the encoded objects) and the
output dead zone every formation policy acts through, with and without the memory of the
thesis controller's anti-shake rule (``action.dead_zone_memory``), checked against the
thesis's own ``limit`` and by hand."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.learned.config import FormationTrainConfig, LearnerTrainConfig, resolve
from baselines.learned.dead_zone import OutputDeadZone, apply_dead_zone
from baselines.learned.envs import make_rows_env
from baselines.learned.evaluation import GradientLawPolicy, RowsPolicy
from baselines.learned.imitation import gradient_labeller, objects_gradient_law
from baselines.learned.manifest import ManifestError, check_manifest
from baselines.thesis.gradient import DeadZoneMemory, limit
from formation_env import parallel_env
from formation_env.analysis.metrics import compute_metrics
from formation_env.config import ConfigError
from formation_env.experiments.benchmark.cells import cell_row
from formation_env.experiments.rollout import run_episode

LAW = {"distance": 0.8, "gain": 0.5, "cutoff": 1.2, "v_max": 0.2}


def objects(*points, k=4) -> np.ndarray:
    """One row of the objects_range encoding: [present, x, y, r] per object, padded."""
    rows = [[1.0, x, y, math.hypot(x, y)] for x, y in points]
    rows += [[0.0, 0.0, 0.0, 0.0]] * (k - len(rows))
    return np.array([rows], dtype=np.float32)


# --------------------------------------------------------------------------- the dead zone


def test_the_dead_zone_zeroes_small_components_only():
    commands = np.array([[0.01, -0.03], [0.0199, 0.02], [-0.0201, 0.0]], np.float32)
    out = apply_dead_zone(commands, 0.02)
    np.testing.assert_array_equal(out, np.array([[0.0, -0.03], [0.0, 0.02], [-0.0201, 0.0]], np.float32))
    assert out.dtype == np.float32
    assert apply_dead_zone(commands, 0.0) is commands


# --------------------------------------------------------------------------- the law


def test_the_law_is_gain_times_each_neighbours_error_along_its_bearing():
    # one neighbour 0.2 m too far on +x: 0.5 * 0.2 = 0.1 m/s toward it
    np.testing.assert_allclose(objects_gradient_law(objects((1.0, 0.0)), **LAW), [[0.1, 0.0]], atol=1e-7)
    # one 0.1 m too near on +x, one 0.1 m too far on +y
    got = objects_gradient_law(objects((0.7, 0.0), (0.0, 0.9)), **LAW)
    np.testing.assert_allclose(got, [[-0.05, 0.05]], atol=1e-7)


def test_objects_beyond_the_cutoff_or_absent_are_not_neighbours():
    row = objects((1.0, 0.0), (0.0, 1.3))
    np.testing.assert_allclose(objects_gradient_law(row, **LAW), [[0.1, 0.0]], atol=1e-7)
    row[0, 0, 0] = 0.0  # the first object marked absent: nothing left in range
    np.testing.assert_array_equal(objects_gradient_law(row, **LAW), [[0.0, 0.0]])


def test_the_law_saturates_at_v_max_keeping_its_direction():
    got = objects_gradient_law(objects((1.19, 0.0), (0.0, 1.19)), **LAW)[0]
    assert math.hypot(*got) == pytest.approx(0.2, abs=1e-6)
    assert got[0] == pytest.approx(got[1], abs=1e-7)


def test_the_labeller_reads_the_true_geometry_from_the_scan():
    """Ideal LIDAR: the labels are the law on the true mast distances (centre distance less the
    mast radius), to within the encoding's mean-hit-point depth (up to ~0.02 m per object)."""
    scenario = {
        "name": "three",
        "world": {"max_time": 1.0},
        "agents": [
            {"name": "nexus_1", "position": [0.0, 0.0]},
            {"name": "nexus_2", "position": [0.95, 0.0]},
            {"name": "nexus_3", "position": [0.0, -0.8]},
        ],
    }
    cfg = FormationTrainConfig.model_validate(
        {
            "task": "formation",
            "scenario": scenario,
            "num_worlds": 1,
            "observation": {"encoding": "objects_range", "objects": 4},
            "action": {"scale": 0.2},
            "imitation": {"teacher": "gradient", "rounds": 1, "samples_per_round": 10},
            "total_timesteps": 10,
        }
    )
    resolved, target = resolve(cfg)
    venv = make_rows_env(resolved, target)
    rows = venv.venv
    rows.reset()
    labels, active = gradient_labeller(rows, resolved, target)()
    mast = target.robot.mast_radius
    # nexus_1 (row 0): nexus_2 0.95 - 0.05 = 0.9 m (+0.1 m) on +x, nexus_3 0.75 m (-0.05) on -y
    want = 0.5 * np.array([0.95 - mast - 0.8, -(0.8 - mast - 0.8)]) / 0.2
    assert active[:3].all()
    np.testing.assert_allclose(labels[0], want, atol=0.5 * 0.02 / 0.2)
    assert labels[0, 0] > 0.2 and labels[0, 1] > 0.05  # toward nexus_2, away from nexus_3
    venv.close()


# --------------------------------------------------------------------------- acting through it


def formation_config(scenario: str = "thesis/basic_4", num_worlds: int = 1, **action) -> FormationTrainConfig:
    return FormationTrainConfig.model_validate(
        {
            "task": "formation",
            "scenario": scenario,
            "num_worlds": num_worlds,
            "observation": {"encoding": "objects_range", "objects": 6},
            "action": {"scale": 0.2, **action},
            "imitation": {"teacher": "gradient", "rounds": 1, "samples_per_round": 10},
            "total_timesteps": 10,
        }
    )


def test_every_formation_policy_acts_through_the_dead_zone():
    config = formation_config(dead_zone=0.03)
    env = parallel_env("thesis/basic_4")
    observations, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    small = RowsPolicy(lambda rows: rng.uniform(-0.3, 0.3, (len(rows), 2)).astype(np.float32), env, config)
    teacher = GradientLawPolicy(env, config)
    for policy in (small, teacher):
        actions = np.stack(list(policy.act(observations).values()))
        assert np.all((actions == 0) | (np.abs(actions) >= 0.03))
    env.close()


def saved_untrained_model(tmp_path, config: FormationTrainConfig) -> tuple[Any, Any, dict]:
    """``(resolved config, model path, manifest)`` of an untrained model of ``config``."""
    from baselines.learned.model_io import save_model
    from baselines.learned.pipeline import manifest_of
    from baselines.learned.sb3_backend import SB3Backend

    resolved, target = resolve(config)
    backend = SB3Backend()
    backend.start(resolved, target, None, seed=0)
    manifest = manifest_of(resolved, target, 0)
    path = save_model(backend.model, tmp_path / "m.zip", manifest, backend.normalizer)
    backend.close()
    return resolved, path, manifest


def test_the_manifest_carries_the_dead_zone_to_the_deployed_policy(tmp_path):
    from baselines.learned.policy import SB3Policy

    resolved, path, manifest = saved_untrained_model(tmp_path, formation_config(dead_zone=0.05))
    assert manifest["action"]["dead_zone"] == 0.05
    env = parallel_env("thesis/basic_4")
    observations, _ = env.reset(seed=0)
    deployed = SB3Policy(path, env)
    rows = RowsPolicy(deployed.model.predict, env, resolved)
    a, b = deployed.act(observations), rows.act(observations)
    for agent in observations:
        np.testing.assert_array_equal(a[agent], b[agent])
        assert np.all((a[agent] == 0) | (np.abs(a[agent]) >= 0.05))
    env.close()


@pytest.mark.parametrize(
    ("model", "fields", "field"),
    [
        (LearnerTrainConfig, {"task": "join_near", "action": {"dead_zone": 0.02}}, "action.dead_zone"),
        (
            LearnerTrainConfig,
            {"task": "join_near", "imitation": {"teacher": "gradient"}},
            "imitation.teacher",
        ),
        (FormationTrainConfig, {"task": "formation", "action": {"dead_zone": -0.1}}, "action.dead_zone"),
    ],
)
def test_bad_dead_zones_and_teachers_name_the_field(model, fields, field):
    with pytest.raises((ConfigError, ValueError), match=field.replace(".", r"\.")):
        model.model_validate(fields)


# --------------------------------------------------------------------------- with memory


def test_a_moving_robot_keeps_moving_until_three_commands_sum_below_the_dead_zone():
    # worked by hand, v_min 0.02 m/s, one robot, x component (y stays 0):
    #   0.030            -> 0.030 (|0.030| >= 0.02)
    #   0.010 + 0.030    -> 0.010 (0.040)
    #   0.005 + 0.010 + 0.030 -> 0.005 (0.045)
    #   0.004 + 0.005 + 0.010 -> 0     (0.019 < 0.02)
    #   0.001 + 0 + 0.005     -> 0     (0.006)
    #   0.015 + 0 + 0         -> 0     (at rest again: needs 0.02 on its own)
    zone = OutputDeadZone(0.02, memory=2)
    got = [
        zone(["a"], np.array([[u, 0.0]], np.float32))[0, 0] for u in (0.03, 0.01, 0.005, 0.004, 0.001, 0.015)
    ]
    np.testing.assert_allclose(got, [0.03, 0.01, 0.005, 0.0, 0.0, 0.0], atol=1e-7)
    # the memoryless rule stops at once: 0.010 and 0.005 are already below 0.02
    flat = OutputDeadZone(0.02, memory=0)
    got = [flat(["a"], np.array([[u, 0.0]], np.float32))[0, 0] for u in (0.03, 0.01, 0.005)]
    np.testing.assert_allclose(got, [0.03, 0.0, 0.0], atol=1e-7)


def test_memory_two_is_the_thesis_controllers_own_rule():
    rng = np.random.default_rng(3)
    zone = OutputDeadZone(0.02, memory=2)
    memories = {a: DeadZoneMemory() for a in ("a", "b", "c")}
    for _ in range(300):
        commands = rng.choice([-1, 1], (3, 2)) * rng.uniform(0.0, 0.04, (3, 2))  # within v_max 0.2
        got = zone(list(memories), commands)
        want = np.stack([limit(u, memories[a], 0.2, 0.02) for a, u in zip(memories, commands, strict=True)])
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_memory_zero_is_the_memoryless_rule_and_zero_dead_zone_is_off():
    commands = np.array([[0.01, -0.03], [0.0199, 0.02]], np.float32)
    np.testing.assert_array_equal(OutputDeadZone(0.02)(["a", "b"], commands), apply_dead_zone(commands, 0.02))
    assert OutputDeadZone(0.0, memory=2)(["a", "b"], commands) is commands


def test_each_robot_has_its_own_past_and_one_that_leaves_is_forgotten():
    zone = OutputDeadZone(0.02, memory=2)
    zone(["a", "b"], np.array([[0.03, 0.0], [0.0, 0.0]]))
    # a keeps moving at 0.01 (0.01 + 0.03); b, at rest, does not start at 0.01
    np.testing.assert_allclose(
        zone(["a", "b"], np.array([[0.01, 0.0], [0.01, 0.0]])), [[0.01, 0.0], [0.0, 0.0]]
    )
    zone(["b"], np.array([[0.0, 0.0]]))  # a left
    # an "a" that comes back is a new robot: at rest
    np.testing.assert_allclose(zone(["a"], np.array([[0.01, 0.0]])), [[0.0, 0.0]])
    # without forgetting, one robot's call leaves the others' past alone
    zone(["x", "y"], np.array([[0.03, 0.0], [0.03, 0.0]]))
    zone(["x"], np.array([[0.01, 0.0]]), forget_others=False)
    np.testing.assert_allclose(zone(["y"], np.array([[0.01, 0.0]])), [[0.01, 0.0]])
    zone.reset()
    np.testing.assert_allclose(zone(["y"], np.array([[0.01, 0.0]])), [[0.0, 0.0]])


@pytest.mark.parametrize(("dead_zone", "memory"), [(-0.1, 0), (0.02, -1), (0.02, 1.5)])
def test_bad_dead_zones_are_refused(dead_zone, memory):
    with pytest.raises(ValueError, match="dead_zone"):
        OutputDeadZone(dead_zone, memory)


def test_a_memory_without_a_dead_zone_names_the_field():
    with pytest.raises(ValueError, match=r"action\.dead_zone"):
        formation_config("thesis/addition", 2, dead_zone_memory=2)
    with pytest.raises(ValueError, match="dead_zone_memory"):
        formation_config("thesis/addition", 2, dead_zone=0.02, dead_zone_memory=11)


def test_the_training_rows_follow_each_robot_through_joins_and_restarts():
    """EncodedRows against the thesis's limit per robot, tracked independently from the
    rows' owners: a joiner's row starts at rest, a restarted world starts at rest."""
    resolved, scenario = resolve(formation_config("thesis/addition", 2, dead_zone=0.02, dead_zone_memory=2))
    timed = make_rows_env(resolved, scenario)
    rows, venv = timed.venv, timed.venv.venv
    rows.reset()
    rng = np.random.default_rng(0)
    memories: dict[tuple[int, int, int], DeadZoneMemory] = {}
    episodes = np.zeros(venv.num_worlds, int)
    joined = restarted = 0
    k = venv.num_slots
    for step in range(700):  # addition: a join at 10 s; episodes of 30 s restart the worlds
        actions = rng.uniform(-0.2, 0.2, (venv.num_envs, 2)).astype(np.float32)
        owners = [(i, int(episodes[i // k]), int(venv.agent_id[i])) for i in range(venv.num_envs)]
        before = venv.active.copy()
        rows.step_async(actions)
        sent = venv._actions.copy()
        want = np.stack(
            [
                limit(a * np.float32(0.2), memories.setdefault(o, DeadZoneMemory()), 0.2, 0.02)
                for a, o in zip(actions, owners, strict=True)
            ]
        )
        np.testing.assert_allclose(sent, want, atol=1e-6, err_msg=f"step {step}")
        rows.step_wait()
        joined += int((venv.active & ~before).sum())
        restarted += int(venv.world_reset.sum())
        episodes += venv.world_reset
    timed.close()
    assert joined > 0 and restarted > 0  # both cases were exercised


def test_the_deployed_model_acts_as_in_evaluation_step_after_step(tmp_path):
    from baselines.learned.policy import SB3Policy

    config = formation_config("thesis/addition", 2, dead_zone=0.02, dead_zone_memory=2)
    resolved, path, manifest = saved_untrained_model(tmp_path, config)
    assert manifest["action"]["dead_zone_memory"] == 2
    env = parallel_env("thesis/addition")
    observations, _ = env.reset(seed=0)
    deployed = SB3Policy(path, env)
    # commands of ~0.02 m/s that vary with the scan, so the dead zone and its memory matter
    deployed.model.predict = lambda rows: (
        0.15 * np.sin(7.0 * rows[:, :2] + rows.sum(1, keepdims=True))
    ).astype(np.float32)
    evaluated = RowsPolicy(deployed.model.predict, env, resolved)
    moving = resting = 0
    for _ in range(40):
        a, b = deployed.act(observations), evaluated.act(observations)
        for agent in observations:
            np.testing.assert_array_equal(a[agent], b[agent])
        commands = np.stack(list(a.values()))
        moving += int(np.sum((commands != 0) & (np.abs(commands) < 0.02)))  # kept by the memory
        resting += int(np.sum(commands == 0))
        observations, *_ = env.step(a)
    assert moving > 0 and resting > 0
    env.close()


def test_a_bad_memory_in_a_manifest_names_the_field():
    import json
    import zipfile

    from baselines.learned.manifest import MANIFEST_MEMBER
    from baselines.pretrained import MODELS

    with zipfile.ZipFile(MODELS["formation_dagger"]) as archive:
        manifest = json.loads(archive.read(MANIFEST_MEMBER))
    for bad in (-1, 1.5, True, "2"):
        manifest["action"]["dead_zone_memory"] = bad
        with pytest.raises(ManifestError, match=r"action\.dead_zone_memory"):
            check_manifest(manifest)
    manifest["action"]["dead_zone_memory"] = 2
    assert check_manifest(manifest)["action"]["dead_zone_memory"] == 2


def test_with_the_thesis_rule_the_memoryless_law_completes_basic_4():
    """The gradient law on ideal scans: the memoryless dead zone freezes edge errors of
    ~0.04 m in place (no success), the thesis's rule brings every edge within tolerance."""
    results = {}
    for memory in (0, 2):
        resolved, _ = resolve(formation_config(dead_zone=0.02, dead_zone_memory=memory))
        env = parallel_env("thesis/basic_4")
        results[memory] = cell_row(compute_metrics(run_episode(env, GradientLawPolicy(env, resolved), 0)))
        env.close()
    assert not results[0]["success"] and results[0]["steady_max_abs_error"] > 0.05
    assert results[2]["success"] and results[2]["steady_rms_error"] < 0.6 * results[0]["steady_rms_error"]
