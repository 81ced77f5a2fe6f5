"""What a benchmarked policy is given (``experiments.benchmark.sandbox.PolicyEnvView``): the
robot facts of the module docstring's table, equal to the scenario's, as copies.

The scenario is ``bench/mixed_headings`` (headings 0, 1.5708, 3.4907 and 5.2360 rad in its
file), cut to a control step of 0.05 s so the step is not the default one.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import formation_env
from formation_env.experiments.benchmark import PolicyEnvView
from formation_env.experiments.benchmark.sandbox import observations_only

ROOT = Path(__file__).resolve().parent.parent
HEADINGS = {"nexus_1": 0.0, "nexus_2": 1.5708, "nexus_3": 3.4907, "nexus_4": 5.2360}


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    data = yaml.safe_load((ROOT / "configs" / "bench" / "mixed_headings.yaml").read_text())
    data["world"] = {**data.get("world", {}), "control_dt": 0.05, "max_time": 1.0}
    path = tmp_path_factory.mktemp("view") / "mixed.yaml"
    path.write_text(yaml.safe_dump(data))
    env = formation_env.parallel_env(str(path))
    yield env
    env.close()


def test_the_view_holds_the_scenarios_robot_facts(env):
    view = PolicyEnvView(env)
    assert view.possible_agents == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    assert view.possible_agents is not env.possible_agents
    assert view.control_dt == 0.05 and isinstance(view.control_dt, float)
    assert view.max_speed == env.max_speed and isinstance(view.max_speed, float)
    assert view.mast_radius == env.mast_radius and isinstance(view.mast_radius, float)
    assert dict(view.headings) == pytest.approx(HEADINGS)
    assert all(isinstance(h, float) for h in view.headings.values())
    with pytest.raises(TypeError):
        view.headings["nexus_1"] = math.pi  # read-only
    assert view.config.name == "mixed_headings"


def test_the_views_spaces_are_equal_copies_of_the_envs(env):
    view = PolicyEnvView(env)
    for agent in env.possible_agents:
        scan, act = view.observation_space(agent), view.action_space(agent)
        assert scan == env.observation_space(agent) and scan is not env.observation_space(agent)
        assert scan.shape == (env.lidar_spec.rays,) and scan.dtype == np.float32
        assert act == env.action_space(agent) and act is not env.action_space(agent)
        assert act.shape == (2,) and act.dtype == np.float32
        assert view.desired_distance(agent) == env.desired_distance(agent)
    assert view.lidar_spec == env.lidar_spec and view.lidar_spec is not env.lidar_spec
    with pytest.raises(KeyError):
        view.observation_space("nexus_9")


def test_observations_only_copies_each_scan():
    scans = {"nexus_1": np.arange(3, dtype=np.float32), "nexus_2": np.ones(3, np.float32)}
    given = observations_only(scans)
    assert given is not scans and set(given) == set(scans)
    for agent, scan in scans.items():
        assert np.array_equal(given[agent], scan) and given[agent].dtype == np.float32
        assert not np.shares_memory(given[agent], scan)
