"""benchmarks/: the kernel's analytic ray counts, and the optional sections skipping cleanly.

The benchmarks themselves are not run here (``make bench`` runs them); these checks are fast.
"""

import json
import math
import sys

import numpy as np
import pytest

from benchmarks import kernel_throughput, run, vector_env, vmas_reference
from benchmarks.kernel_throughput import exact_tests, rays_rasterised
from formation_env.sensors.lidar import cast
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import World


def _tiny_world() -> World:
    """Six robots, some turned, at irregular spacings, three nearly in a line (no walls)."""
    world = World()
    poses = [
        ((0.0, 0.0), 0.0),
        ((0.9, 0.1), 0.7),
        ((-0.6, 0.8), -2.0),
        ((0.3, -1.4), 3.0),
        ((2.6, 1.9), 1.1),
        ((1.8, 0.2), -0.4),
    ]
    for k, (position, heading) in enumerate(poses):
        world.add_robot(f"nexus_{k + 1}", position, heading)
    return world


def _brute_force_rasterised(geometry, spec: LidarSpec) -> int:
    """Every ray of every robot against every other circle: is its bearing within the circle's
    angular half-width (plus the kernel's margin) of the circle's centre bearing?"""
    step = 2.0 * math.pi / spec.rays
    tolerance = kernel_throughput._margin(spec) * step
    total = 0
    for i, (origin, heading) in enumerate(zip(geometry.origins, geometry.headings, strict=True)):
        for centre, radius, owner in zip(
            geometry.circle_centers, geometry.circle_radii, geometry.circle_owner, strict=True
        ):
            if owner == i:
                continue
            dx, dy = centre - origin
            dist = math.hypot(dx, dy)
            if dist > spec.range_max + radius + 1e-6:
                continue
            half = math.asin(min(radius / dist, 1.0))
            bearing = math.atan2(dy, dx)
            for k in range(spec.rays):
                ray = -math.pi + k * step + heading
                off = (ray - bearing + math.pi) % (2.0 * math.pi) - math.pi
                total += abs(off) <= half + tolerance
    return total


@pytest.mark.parametrize(
    "spec",
    [LidarSpec(), LidarSpec(rays=90, range_max=1.2), LidarSpec(rays=720, range_max=3.0)],
    ids=["default", "short_range", "dense"],
)
def test_rays_rasterised_matches_a_brute_force_count(spec):
    geometry = _tiny_world().geometry()
    assert geometry.rotated
    assert rays_rasterised(geometry, spec) == _brute_force_rasterised(geometry, spec) > 0


def test_exact_tests_lie_between_the_unoccludable_pairs_and_the_rasterised_rays():
    # A triple whose circle is nearer than the ray's final hit is tested in any order; none
    # beyond the rasterised ones can be.
    spec = LidarSpec()
    geometry = _tiny_world().geometry()
    final = cast(geometry, spec, backend="numpy")
    c = kernel_throughput._candidates(geometry, spec)
    unoccludable = 0
    for robot, first, count, nearest in zip(c["robot"], c["first"], c["count"], c["nearest"], strict=True):
        rays = (first + np.arange(count)) % spec.rays
        unoccludable += int(np.count_nonzero(final[robot, rays] > nearest))
    tests = exact_tests(geometry, spec)
    assert unoccludable <= tests <= rays_rasterised(geometry, spec)
    assert tests < rays_rasterised(geometry, spec)  # the robots in a line hide one another


def test_exact_tests_follow_the_kernels_order():
    # a, b, c in a line 1 m apart; masts of 0.05 m cover 5 rays at 1 m and 3 rays at 2 m. The
    # kernel takes candidates by grid cell (a and b share one), so a meets b before c and skips
    # c's 3 rays, all behind b; c meets a before b, and b is nearer, so c skips nothing.
    world = World()
    for name, x in (("a", 0.0), ("b", 1.0), ("c", 2.0)):
        world.add_robot(name, (x, 0.0))
    geometry = world.geometry()
    assert rays_rasterised(geometry, LidarSpec()) == (5 + 3) + (5 + 5) + (3 + 5)
    assert exact_tests(geometry, LidarSpec()) == 26 - 3  # nearest-first order would skip 6


def test_two_robots_cannot_occlude_each_other():
    world = World()
    world.add_robot("a", (0.0, 0.0))
    world.add_robot("b", (1.0, 0.5))
    geometry = world.geometry()
    assert exact_tests(geometry, LidarSpec()) == rays_rasterised(geometry, LidarSpec()) > 0


def test_core_limit_states_its_assumption(tmp_path):
    flags = tmp_path / "cpuinfo"
    flags.write_text("processor : 0\nflags : fpu sse2 avx avx2 fma\n")
    assert kernel_throughput._simd_lanes(flags) == (4, "AVX2")
    flags.write_text("flags : sse2 avx2 avx512f\n")
    assert kernel_throughput._simd_lanes(flags) == (8, "AVX-512")
    assert kernel_throughput._simd_lanes(tmp_path / "missing")[0] == 2
    limit = kernel_throughput.core_limit()
    assert limit["tests_per_s_limit"] == limit["float64_lanes"] * 3e9 / 10
    assert "GHz" in limit["assumption"]


def test_vmas_section_skips_without_vmas(monkeypatch):
    monkeypatch.setitem(sys.modules, "vmas", None)  # `import vmas` now raises ImportError
    assert vmas_reference.run(quick=True) == {"skipped": vmas_reference.SKIP_NOTE}
    assert vmas_reference.SKIP_NOTE == "vmas not installed: pip install '.[bench]'"


def test_vector_section_skips_without_the_vector_env(monkeypatch):
    monkeypatch.setitem(sys.modules, "formation_env.vector", None)
    assert vector_env.run(quick=True) == {"skipped": vector_env.SKIP_NOTE}


def test_vector_targets_from_rows():
    rows = [
        {
            "threads": "1",
            "worlds": m,
            "us_per_world_step": us,
            "vs_parallel_env": ratio,
            "agent_steps_per_s": rate,
        }
        for m, us, ratio, rate in (
            (1, 90.0, 1.5, 7e4),
            (16, 30.0, 4.0, 2e5),
            (64, 25.0, 6.0, 3e5),
            (256, 27.0, 5.5, 2.8e5),
        )
    ]
    rejected = {"threads": "all", "error": "TypeError: num_threads"}
    (line,) = vector_env.targets([*rows, rejected], vmas_best=1e4)
    assert line["flatness_16_256"] == pytest.approx(30.0 / 25.0)
    assert line["flat_ok"] and line["parallel_ok"]
    assert line["vs_vmas_best_at_64"] == pytest.approx(30.0) and line["vmas_ok"]
    (line,) = vector_env.targets(rows, vmas_best=None)
    assert isinstance(line["vmas_ok"], str)


def test_the_vector_case_steps_the_vector_env():
    cls = pytest.importorskip("formation_env.vector").FormationVectorEnv
    env, actions = vector_env.make_vector_env(cls, 2, None)
    assert actions.shape == (2, env.num_slots, 2) == (2, 7, 2)
    obs, rewards, *_ = env.step(actions)
    assert obs.shape == (2, 7, 360) and rewards.shape == (2, 7)


def test_run_writes_every_section_and_prints_the_skip_notes(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "vmas", None)
    monkeypatch.setattr(run.world_lidar, "run", lambda quick: [{"robots": 7, "naive_scan_ms": 4.2}])
    monkeypatch.setattr(run.env_step, "run", lambda quick: [{"agent_steps_per_s": 7.0, "steps_per_s": 1.0}])
    monkeypatch.setattr(run.kernel_throughput, "run", lambda quick: {"skipped": "no kernel"})
    monkeypatch.setattr(run.vector_env, "run", lambda quick, vmas_best: {"skipped": vector_env.SKIP_NOTE})
    # the sections that train or time controllers have their own tests; here only their place
    monkeypatch.setattr(run.sb3_adapter, "run", lambda quick: [{"robot_steps_per_s": 1.0}])
    one = {"per_robot": [{"robots": 7}], "variants": [{}], "closed_loop": {}, "targets": [{}]}
    monkeypatch.setattr(run.controller, "run", lambda quick: one)
    monkeypatch.setattr(run.learner_env, "run", lambda quick: {"steps": [{}], "training": [{}]})
    out = tmp_path / "results.json"
    assert run.main(["--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert vmas_reference.SKIP_NOTE in printed and vector_env.SKIP_NOTE in printed
    results = json.loads(out.read_text())
    assert results["vmas_reference"] == {"skipped": vmas_reference.SKIP_NOTE}
    assert set(results) >= {
        "world_lidar",
        "env_step",
        "kernel_throughput",
        "vector_env",
        "controller",
        "learner_env",
    }
