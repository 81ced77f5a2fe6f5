"""Policy protocol, per-agent bookkeeping, trivial policies, registry and the thesis controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import (
    AppendixEstimator,
    CorrectedEstimator,
    PerAgentPolicy,
    Policy,
    RandomPolicy,
    ThesisController,
    ZeroPolicy,
)
from formation_env.policies import make_policy, policy_names
from formation_env.sim.specs import LidarSpec

G = 360


class FakeEnv:
    """Exposes only what a policy may read; any other attribute access fails loudly."""

    __slots__ = ("_d", "control_dt", "headings", "lidar_spec", "max_speed", "possible_agents")

    def __init__(self, d: dict[str, float] | None = None, control_dt: float = 0.1):
        self._d = d or {"nexus_1": 0.8, "nexus_2": 0.8, "nexus_3": 1.0}
        self.lidar_spec = LidarSpec(rays=G)
        self.control_dt = control_dt
        self.max_speed = 0.6
        self.possible_agents = list(self._d)
        self.headings = dict.fromkeys(self._d, 0.0)  # one common heading, as the thesis assumes

    def desired_distance(self, agent_id: str) -> float:
        return self._d[agent_id]


def scan_with(readings: dict[int, float]) -> np.ndarray:
    scan = np.zeros(G, dtype=np.float32)
    for i, r in readings.items():
        scan[i] = r
    return scan


LEFT_AT_1M = scan_with({269: 1.0, 270: 1.0, 271: 1.0})  # one neighbor at bearing +pi/2, 1.0 m
EMPTY = np.zeros(G, dtype=np.float32)


# --------------------------------------------------------------------------- trivial policies


def test_policies_satisfy_protocol():
    env = FakeEnv()
    for name in ("thesis", "thesis-estimator", "zero", "random"):
        policy = make_policy(name, env)
        assert isinstance(policy, Policy)
        assert isinstance(policy, PerAgentPolicy)


def test_zero_policy():
    policy = ZeroPolicy.from_env(FakeEnv())
    policy.reset(seed=3)
    actions = policy.act({"nexus_1": EMPTY, "nexus_2": LEFT_AT_1M})
    assert set(actions) == {"nexus_1", "nexus_2"}
    for a in actions.values():
        assert a.shape == (2,) and a.dtype == np.float32
        np.testing.assert_array_equal(a, [0.0, 0.0])


def test_random_policy_shape_box_and_determinism():
    env = FakeEnv()
    obs = {a: EMPTY for a in env.possible_agents}

    def run(seed: int, steps: int = 20):
        policy = RandomPolicy.from_env(env)
        policy.reset(seed=seed)
        return [policy.act(obs) for _ in range(steps)]

    a, b, c = run(7), run(7), run(8)
    for step_a, step_b in zip(a, b, strict=True):
        for agent in obs:
            assert step_a[agent].shape == (2,) and step_a[agent].dtype == np.float32
            np.testing.assert_array_equal(step_a[agent], step_b[agent])
    stacked = np.array([s[agent] for s in a for agent in obs])
    assert np.all(np.abs(stacked) <= env.max_speed)
    assert stacked.std() > 0.2  # spread over the box, not constant
    assert not np.array_equal(stacked, np.array([s[agent] for s in c for agent in obs]))


def test_random_policy_per_agent_streams():
    env = FakeEnv()
    policy = RandomPolicy.from_env(env)
    policy.reset(seed=11)
    alone = [policy.act({"nexus_2": EMPTY})["nexus_2"] for _ in range(3)]
    policy.reset(seed=11)
    together = [policy.act({"nexus_1": EMPTY, "nexus_2": EMPTY})["nexus_2"] for _ in range(3)]
    np.testing.assert_array_equal(alone, together)  # independent of the other agents
    # a new id starts fresh: nexus_3 appearing late draws its stream's first values
    policy.reset(seed=11)
    first_of_3 = policy.act({"nexus_3": EMPTY})["nexus_3"]
    policy.reset(seed=11)
    for _ in range(4):
        policy.act({"nexus_1": EMPTY})
    np.testing.assert_array_equal(policy.act({"nexus_3": EMPTY})["nexus_3"], first_of_3)


def test_vanished_id_is_dropped_and_restarts_fresh():
    policy = RandomPolicy.from_env(FakeEnv())
    policy.reset(seed=5)
    first = policy.act({"nexus_1": EMPTY, "nexus_2": EMPTY})["nexus_1"]
    policy.act({"nexus_1": EMPTY, "nexus_2": EMPTY})
    assert set(policy.states) == {"nexus_1", "nexus_2"}
    policy.act({"nexus_2": EMPTY})
    assert set(policy.states) == {"nexus_2"}
    np.testing.assert_array_equal(policy.act({"nexus_1": EMPTY})["nexus_1"], first)
    assert set(policy.states) == {"nexus_1"}


def test_reset_clears_state():
    policy = ZeroPolicy()
    policy.act({"nexus_1": EMPTY})
    policy.reset()
    assert dict(policy.states) == {}


# --------------------------------------------------------------------------- registry


def test_make_policy_unknown_name():
    with pytest.raises(ValueError, match="'thesys'") as info:
        make_policy("thesys", FakeEnv())
    message = str(info.value)
    assert "'thesys'" in message
    for name in ("thesis", "thesis-estimator", "zero", "random"):
        assert name in message


def test_registry_names_and_estimator_choice():
    assert {"thesis", "thesis-estimator", "zero", "random"} <= set(policy_names())
    env = FakeEnv()
    assert make_policy("thesis", env).estimator is None
    assert isinstance(make_policy("thesis-estimator", env).estimator, AppendixEstimator)
    corrected = make_policy("thesis-estimator", env, estimator="corrected", c2=1.0)
    assert isinstance(corrected.estimator, CorrectedEstimator) and corrected.estimator.c2 == 1.0
    with pytest.raises(ValueError, match="needs an estimator"):
        make_policy("thesis-estimator", env, estimator=None)
    assert isinstance(make_policy("zero", env), ZeroPolicy)
    assert isinstance(make_policy("random", env), RandomPolicy)


# --------------------------------------------------------------------------- thesis controller


def test_thesis_controller_hand_worked_command():
    # neighbor at bearing +pi/2, 1.0 m; d = 0.8 -> e = 0.2, u = 0.5 * 0.2 * (0, 1) = (0, 0.1)
    # nexus_3 wants 1.0 m -> e = 0 -> zero command
    policy = ThesisController.from_env(FakeEnv())
    policy.reset()
    actions = policy.act({"nexus_1": LEFT_AT_1M, "nexus_3": LEFT_AT_1M, "nexus_2": EMPTY})
    assert actions["nexus_1"].dtype == np.float32 and actions["nexus_1"].shape == (2,)
    np.testing.assert_allclose(actions["nexus_1"], [0.0, 0.1], atol=1e-7)
    np.testing.assert_allclose(actions["nexus_3"], [0.0, 0.0], atol=1e-7)
    np.testing.assert_array_equal(actions["nexus_2"], [0.0, 0.0])  # no neighbor: zero
    # what each robot perceived in that call
    assert set(policy.last_perception) == {"nexus_1", "nexus_2", "nexus_3"}
    assert policy.last_perception["nexus_1"].indices.tolist() == [270]
    np.testing.assert_allclose(policy.last_errors["nexus_1"], [0.2], atol=1e-7)
    np.testing.assert_allclose(policy.last_errors["nexus_3"], [0.0], atol=1e-7)
    assert policy.last_errors["nexus_2"].shape == (0,)
    policy.act({"nexus_1": LEFT_AT_1M})
    assert set(policy.last_perception) == {"nexus_1"}


def test_thesis_controller_dead_zone_state_per_agent():
    # raw y command = 0.5 * e for a neighbor to the left. nexus_1 first sends +0.1 (1.0 m,
    # e = 0.2); then its neighbor reads 0.62 m: raw -0.09, sum -0.09 + 0.1 + 0 = 0.01 < 0.02
    # -> zeroed. nexus_2, fresh, sees the same scan: sum -0.09 -> kept.
    close = scan_with({269: 0.62, 270: 0.62, 271: 0.62})
    policy = ThesisController.from_env(FakeEnv())
    policy.act({"nexus_1": LEFT_AT_1M})
    out = policy.act({"nexus_1": close, "nexus_2": close})
    np.testing.assert_allclose(out["nexus_1"], [0.0, 0.0], atol=1e-7)  # memory +0.1 cancels
    np.testing.assert_allclose(out["nexus_2"], [0.0, -0.09], atol=1e-6)  # fresh memory
    # nexus_1 vanishes and comes back: fresh memory again
    policy.act({"nexus_2": EMPTY})
    out = policy.act({"nexus_1": close})
    np.testing.assert_allclose(out["nexus_1"], [0.0, -0.09], atol=1e-6)


def test_thesis_controller_v_min_zero_and_saturation():
    far = scan_with({269: 1.2, 270: 1.2, 271: 1.2})
    env = FakeEnv({"nexus_1": 0.25})  # e = 0.95 -> raw 0.475 -> saturated at v_max
    out = ThesisController.from_env(env, v_max=0.3).act({"nexus_1": far})
    np.testing.assert_allclose(out["nexus_1"], [0.0, 0.3], atol=1e-7)
    nearly = scan_with({269: 0.81, 270: 0.81, 271: 0.81})  # raw 0.005 < v_min
    assert ThesisController.from_env(FakeEnv()).act({"nexus_1": nearly})["nexus_1"][1] == 0.0
    out = ThesisController.from_env(FakeEnv(), v_min=0.0).act({"nexus_1": nearly})
    assert out["nexus_1"][1] == pytest.approx(0.005, abs=1e-6)


def test_thesis_controller_estimator_uses_control_dt():
    # corrected estimator, neighbor at +pi/2 (estimated), e = 0.2, raw y = 0.1:
    # dt 0.1: mu = 0.04,  u = 0.1 - 2.9 * 0.04  = -0.016 -> dead zone (|-0.016| < 0.02): 0
    #         mu = 0.072, u = 0.1 - 2.9 * 0.072 = -0.1088 (sum -0.1088 + 0 + 0): kept
    # dt 0.05: mu = 0.02, u = 0.1 - 0.058 = 0.042: kept
    policy = ThesisController.from_env(FakeEnv(control_dt=0.1), estimator="corrected")
    y = [policy.act({"nexus_1": LEFT_AT_1M})["nexus_1"][1] for _ in range(2)]
    np.testing.assert_allclose(y, [0.0, -0.1088], atol=1e-6)
    np.testing.assert_allclose(policy.last_estimates["nexus_1"].mu_hat, [0.072], atol=1e-7)
    policy = ThesisController.from_env(FakeEnv(control_dt=0.05), estimator="corrected")
    assert policy.act({"nexus_1": LEFT_AT_1M})["nexus_1"][1] == pytest.approx(0.042, abs=1e-6)


def test_thesis_controller_robust_perception_and_mast_radius():
    class EnvWithMast(FakeEnv):
        __slots__ = ("mast_radius",)

    env = EnvWithMast()
    env.mast_radius = 0.07
    policy = ThesisController.from_env(env, perception="robust")
    assert policy.perception.mode == "robust" and policy.perception.mast_radius == 0.07
    assert ThesisController.from_env(FakeEnv()).perception.mast_radius == 0.05


def test_thesis_controller_rejects_wrong_scan_shape():
    policy = ThesisController.from_env(FakeEnv())
    with pytest.raises(ValueError, match="nexus_1"):
        policy.act({"nexus_1": np.zeros(G + 1, dtype=np.float32)})


def test_thesis_controller_reads_desired_distance_when_first_seen():
    distances = {"nexus_1": 0.8}

    class LateEnv(FakeEnv):
        __slots__ = ()

        def desired_distance(self, agent_id: str) -> float:
            return distances[agent_id]

    policy = ThesisController.from_env(LateEnv())
    policy.act({"nexus_1": LEFT_AT_1M})
    distances["nexus_7"] = 0.9  # a robot the env only knows about later
    out = policy.act({"nexus_1": LEFT_AT_1M, "nexus_7": LEFT_AT_1M})
    np.testing.assert_allclose(out["nexus_7"], [0.0, 0.05], atol=1e-7)
    assert policy.states["nexus_7"].d == 0.9
    assert math.isclose(policy.states["nexus_1"].d, 0.8)


def test_a_model_path_goes_to_the_learned_policy(tmp_path):
    # baselines.learned loads it (tests/test_policy_specs.py: models, role mappings, no 'train' extra)
    pytest.importorskip("stable_baselines3")
    model = tmp_path / "model.zip"
    model.write_bytes(b"PK")
    with pytest.raises(ValueError, match=r"model\.zip: not a zip archive"):
        make_policy(str(model), FakeEnv())
