"""The shared policy's memoryless teacher (the gradient law on the encoded objects) and the
output dead zone every formation policy acts through."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.learned.config import FormationTrainConfig, LearnerTrainConfig, resolve
from baselines.learned.dead_zone import apply_dead_zone
from baselines.learned.envs import make_rows_env
from baselines.learned.evaluation import GradientLawPolicy, RowsPolicy
from baselines.learned.imitation import gradient_labeller, objects_gradient_law
from formation_env import parallel_env
from formation_env.config import ConfigError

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


def formation_config(**action) -> FormationTrainConfig:
    return FormationTrainConfig.model_validate(
        {
            "task": "formation",
            "scenario": "thesis/basic_4",
            "num_worlds": 1,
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


def test_the_manifest_carries_the_dead_zone_to_the_deployed_policy(tmp_path):
    from baselines.learned.model_io import save_model
    from baselines.learned.pipeline import manifest_of
    from baselines.learned.policy import SB3Policy
    from baselines.learned.sb3_backend import SB3Backend

    resolved, target = resolve(formation_config(dead_zone=0.05))
    backend = SB3Backend()
    backend.start(resolved, target, None, seed=0)
    manifest = manifest_of(resolved, target, 0)
    assert manifest["action"]["dead_zone"] == 0.05
    path = save_model(backend.model, tmp_path / "m.zip", manifest, backend.normalizer)
    backend.close()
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
