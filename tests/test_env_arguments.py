"""The env's own arguments are checked at construction: ``render_rays_of`` and ``lidar_backend``."""

from __future__ import annotations

import pytest

import formation_env
from formation_env.sensors import lidar_kernel
from formation_env.sensors.lidar import resolve_backend

ALL_BACKENDS = "'auto', 'numba', 'numpy'"  # and 'pymunk', named separately below


def test_render_rays_of_must_be_a_possible_agent():
    with pytest.raises(
        ValueError,
        match=r"^render_rays_of: 'nexus_9' is not a robot of this scenario "
        r"\(possible agents: nexus_1, nexus_2, nexus_3, nexus_4\)$",
    ):
        formation_env.parallel_env("basic_4", render_rays_of="nexus_9")


def test_render_rays_of_may_name_a_robot_that_joins_later():
    env = formation_env.parallel_env("addition", render_rays_of="nexus_2")  # spawns at 30 s
    env.reset(seed=0)
    assert "nexus_2" in env.possible_agents and "nexus_2" not in env.agents


def test_unknown_lidar_backend_lists_every_accepted_value():
    with pytest.raises(
        ValueError, match=r"^lidar_backend: 'cuda' is not one of 'auto', 'numba', 'numpy', 'pymunk'$"
    ):
        formation_env.parallel_env("basic_4", lidar_backend="cuda")


def test_resolve_backend_error_lists_every_accepted_value():
    with pytest.raises(
        ValueError, match=rf"^lidar backend: 'cuda' is not one of {ALL_BACKENDS} \(or 'pymunk'"
    ):
        resolve_backend("cuda")


def test_unknown_lidar_environment_variable_is_an_error(monkeypatch):
    monkeypatch.setenv("FORMATION_ENV_LIDAR", "nupmy")
    with pytest.raises(ValueError, match=rf"^FORMATION_ENV_LIDAR: 'nupmy' is not one of {ALL_BACKENDS}"):
        resolve_backend("auto")
    monkeypatch.setenv("FORMATION_ENV_LIDAR", " NumPy ")
    assert resolve_backend("auto") == "numpy"
    monkeypatch.setenv("FORMATION_ENV_LIDAR", "auto")
    assert resolve_backend("auto") == ("numba" if lidar_kernel.AVAILABLE else "numpy")
    assert resolve_backend("numpy") == "numpy"  # an explicit backend wins over the variable
