"""Per-robot headings: the config states them, the thesis controller takes any, and the mismatch
estimator (which splits edges by bearing in the robot frame) refuses mixed ones loudly
(docs/thesis.md, "The mismatch estimator")."""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env
from baselines import AppendixEstimator, CorrectedEstimator, ThesisController
from baselines.thesis.estimator import check_common_heading
from formation_env import ConfigError
from formation_env.cli import main
from formation_env.policies import make_policy

PI = math.pi
#: The message for headings 0, pi, 0, pi on mismatch_4.
MIXED = (
    r"policy\.options\.estimator: the mismatch estimator \('corrected'\) needs every robot to share "
    r"one heading; nexus_2 \(3\.14 rad\) and nexus_4 \(3\.14 rad\) differ from nexus_1 \(0 rad\)"
)


def _mismatch(headings, **sections) -> formation_env.FormationParallelEnv:
    """configs/examples/mismatch_4 with the given heading (rad) per robot."""
    base = formation_env.load_config("examples/mismatch_4")
    agents = [
        dict(a.model_dump(exclude_none=True), heading=h) for a, h in zip(base.agents, headings, strict=True)
    ]
    return formation_env.parallel_env("examples/mismatch_4", agents=agents, **sections)


def test_headings_are_config_facts_for_every_possible_agent():
    config = {
        "world": {"heading": 0.25},
        "agents": [
            {"name": "nexus_1", "position": [0.0, 0.0], "heading": 0.5},
            {"name": "nexus_2", "position": [0.85, 0.0]},
        ],
        "events": [
            {"type": "spawn", "time": 1.0, "name": "nexus_4", "position": [0.0, 2.0], "heading": -1.0},
            {"type": "random", "join_rate": 0.1, "max_joins": 1},
        ],
    }
    env = formation_env.parallel_env(config)
    expected = {"nexus_1": 0.5, "nexus_2": 0.25, "nexus_4": -1.0, "nexus_5": 0.25}  # nexus_5: a random join
    assert env.config.headings() == expected
    assert env.headings == expected
    lattice = formation_env.load_config({"agents": {"lattice": {"n": 3}}, "world": {"heading": 1.5}})
    assert lattice.headings() == {"nexus_1": 1.5, "nexus_2": 1.5, "nexus_3": 1.5}


@pytest.mark.parametrize(
    "estimator", ["corrected", "appendix", CorrectedEstimator(c2=0.5), AppendixEstimator()]
)
def test_an_estimator_refuses_robots_with_different_headings(estimator):
    env = _mismatch([0.0, PI, 0.0, PI])
    label = estimator if isinstance(estimator, str) else type(estimator).__name__
    with pytest.raises(ConfigError, match=MIXED.replace("corrected", label)):
        ThesisController.from_env(env, estimator=estimator, c2=0.5)


def test_the_registry_refuses_too_and_the_gradient_law_alone_does_not():
    env = _mismatch([PI / 2, -PI / 2, PI / 2, -PI / 2])
    with pytest.raises(
        ConfigError,
        match=r"\('appendix'\) .*; nexus_2 \(-1\.57 rad\) and nexus_4 \(-1\.57 rad\) differ from nexus_1 \(1\.57 rad\)",
    ):
        make_policy("thesis-estimator", env)
    assert make_policy("thesis", env).estimator is None


def test_a_spawned_robot_with_its_own_heading_is_named():
    spawn = {"type": "spawn", "time": 5.0, "name": "nexus_5", "position": [3.0, 0.0], "heading": 0.5}
    env = _mismatch([0.0] * 4, events=[spawn])
    with pytest.raises(ConfigError, match=r"; nexus_5 \(0\.5 rad\) differs from nexus_1 \(0 rad\)$"):
        ThesisController.from_env(env, estimator="corrected", c2=0.5)


def test_headings_equal_modulo_two_pi_are_one_heading():
    env = _mismatch([0.3, 0.3 + 2 * PI, 0.3 - 4 * PI, 0.3])
    assert ThesisController.from_env(env, estimator="corrected", c2=0.5).estimator is not None
    check_common_heading({"nexus_1": PI, "nexus_2": -PI})  # the same direction
    with pytest.raises(ConfigError, match=r"nexus_2 \(1e-06 rad\) differs"):
        check_common_heading({"nexus_1": 0.0, "nexus_2": 1e-6})


def test_cli_run_with_mixed_headings_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "examples/mismatch_4", "--policy", "thesis-estimator", "--out", str(out), "--quiet"]
    args += ["--set", f"agents[1].heading={PI}", "--set", f"agents[3].heading={PI}"]
    assert main(args) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (
        "formation-env: error: invalid scenario config: policy.options.estimator: the mismatch estimator "
        "('corrected') needs every robot to share one heading; nexus_2 (3.14 rad) and nexus_4 (3.14 rad) "
        "differ from nexus_1 (0 rad)"
    )
    assert not out.exists() and not list(tmp_path.iterdir())


def _drift(headings) -> float:
    """Centroid speed (m/s) from 50 to 60 s, read from infos, of mismatch_4 under the corrected
    estimator (c2 = c = 0.5, no dead zone) built without the heading check."""
    env = _mismatch(headings, world={"max_time": 60.0})
    policy = ThesisController(
        env.desired_distance, control_dt=env.control_dt, estimator="corrected", c2=0.5, v_min=0.0
    )  # no headings given: unchecked
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    centroids = {}
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs))
        if round(env.time, 6) in (50.0, 60.0):
            centroids[round(env.time)] = np.mean([info["position"] for info in infos.values()], axis=0)
    return float(np.linalg.norm(centroids[60] - centroids[50])) / 10.0


def test_why_the_estimator_refuses_mixed_headings():
    # A common heading: exactly one end estimates each edge and the mismatch stops drifting.
    assert _drift([0.0] * 4) < 1e-5
    # Headings pi apart: both ends, or neither, estimate an edge; the pair drifts.
    assert _drift([0.0, PI, 0.0, PI]) > 0.01
