"""The numpy LIDAR kernel (``cast(..., backend="numpy")``) against a per-ray brute force.

Pins the whole closed-form geometry of the numpy kernel: every ray of every robot, against
every circle (robots' own excluded) and every segment, with and without headings and bearing
jitter, with the hit-or-miss boundaries (a surface exactly at ``range_max``, a ray grazing a
circle, an origin inside a circle, a segment seen end-on, segments behind the robot), and the
scan convention of ``docs/conventions.md`` (ray ``i`` at bearing ``-pi + 2 pi i / G`` in the
robot frame). The reference intersects each ray with each shape by the textbook quadratic and
2-D cross products, one ray at a time, no rasterisation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.sensors.lidar import cast
from formation_env.sim.specs import LidarSpec
from formation_env.sim.world import WorldGeometry


def _geometry(origins, headings, centers=(), radii=(), owner=(), seg_a=(), seg_b=(), rotated=None):
    headings = np.asarray(headings, dtype=np.float64)
    return WorldGeometry(
        origins=np.asarray(origins, dtype=np.float64).reshape(-1, 2),
        headings=headings,
        circle_centers=np.asarray(centers, dtype=np.float64).reshape(-1, 2),
        circle_radii=np.asarray(radii, dtype=np.float64),
        circle_owner=np.asarray(owner, dtype=np.int64),
        segment_a=np.asarray(seg_a, dtype=np.float64).reshape(-1, 2),
        segment_b=np.asarray(seg_b, dtype=np.float64).reshape(-1, 2),
        rotated=bool(np.any(headings != 0.0)) if rotated is None else rotated,
    )


def _reference(g: WorldGeometry, rays: int, range_max: float, jitter=None) -> np.ndarray:
    """First hit along every ray, one ray and one shape at a time."""
    n = len(g.origins)
    out = np.full((n, rays), np.inf)
    for i in range(n):
        o = g.origins[i]
        for k in range(rays):
            angle = -math.pi + 2.0 * math.pi * k / rays + g.headings[i]
            if jitter is not None:
                angle += jitter[i, k]
            u = np.array([math.cos(angle), math.sin(angle)])
            best = math.inf
            for c, r, own in zip(g.circle_centers, g.circle_radii, g.circle_owner, strict=True):
                if own == i:
                    continue
                m = c - o
                b = float(u @ m)
                disc = b * b - (float(m @ m) - r * r)
                if disc < 0 or b <= 0:
                    continue
                t = b - math.sqrt(disc)
                if 0 <= t <= range_max:
                    best = min(best, t)
            for a, bb in zip(g.segment_a, g.segment_b, strict=True):
                e = bb - a
                denom = u[0] * e[1] - u[1] * e[0]
                if denom == 0:
                    continue
                w = a - o
                t = (w[0] * e[1] - w[1] * e[0]) / denom
                s = (w[0] * u[1] - w[1] * u[0]) / denom
                if 0 <= t <= range_max and 0 <= s <= 1:
                    best = min(best, t)
            out[i, k] = best
    return out


def _assert_same(got: np.ndarray, want: np.ndarray) -> None:
    assert got.dtype == np.float64
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    finite = np.isfinite(want)
    np.testing.assert_allclose(got[finite], want[finite], rtol=1e-9, atol=1e-9)


def _scene(seed: int, n: int, rotated: bool):
    rng = np.random.default_rng(seed)
    origins = rng.uniform(-3.0, 3.0, (n, 2))
    headings = rng.uniform(-math.pi, math.pi, n) if rotated else np.zeros(n)
    # each robot's own mast, plus static discs of several sizes
    statics = rng.uniform(-3.5, 3.5, (5, 2))
    centers = np.vstack([origins, statics])
    radii = np.concatenate([np.full(n, 0.05), rng.uniform(0.05, 0.6, 5)])
    owner = np.concatenate([np.arange(n), np.full(5, -1)])
    # a closed arena (four walls) and loose segments in both orientations
    walls_a = [(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)]
    walls_b = [(4.0, -4.0), (4.0, 4.0), (-4.0, 4.0), (-4.0, -4.0)]
    loose_a = rng.uniform(-3.0, 3.0, (4, 2))
    loose_b = loose_a + rng.uniform(-1.5, 1.5, (4, 2))
    seg_a = np.vstack([walls_a, loose_a])
    seg_b = np.vstack([walls_b, loose_b])
    return _geometry(origins, headings, centers, radii, owner, seg_a, seg_b, rotated=rotated)


@pytest.mark.parametrize("rays", [360, 37, 8])
@pytest.mark.parametrize("rotated", [False, True])
@pytest.mark.parametrize("range_max", [12.0, 1.5])
def test_every_ray_of_a_cluttered_scene_is_the_first_hit_of_the_brute_force(rays, rotated, range_max):
    g = _scene(seed=rays * 7 + rotated, n=6, rotated=rotated)
    spec = LidarSpec(rays=rays, range_max=range_max)
    _assert_same(cast(g, spec, backend="numpy"), _reference(g, rays, range_max))


@pytest.mark.parametrize("scale", [0.02, 0.3])
def test_bearing_jitter_moves_every_ray_as_the_brute_force_does(scale):
    g = _scene(seed=11, n=5, rotated=True)
    spec = LidarSpec(rays=90, range_max=6.0)
    jitter = scale * np.random.default_rng(3).standard_normal((5, 90))
    _assert_same(cast(g, spec, jitter, backend="numpy"), _reference(g, 90, 6.0, jitter))


def test_jitter_on_unrotated_robots_is_relative_to_the_world_frame():
    g = _scene(seed=5, n=4, rotated=False)
    spec = LidarSpec(rays=72, range_max=8.0)
    jitter = 0.05 * np.random.default_rng(9).standard_normal((4, 72))
    _assert_same(cast(g, spec, jitter, backend="numpy"), _reference(g, 72, 8.0, jitter))


def test_no_robot_gives_an_empty_scan_of_rays_columns():
    g = _geometry(np.zeros((0, 2)), [], [(1.0, 0.0)], [0.5], [-1])
    out = cast(g, LidarSpec(rays=16), backend="numpy")
    assert out.shape == (0, 16)
    assert out.dtype == np.float64


def test_nothing_to_hit_gives_inf_everywhere():
    g = _geometry([(0.0, 0.0), (50.0, 0.0)], [0.0, 1.0], [(0.0, 0.0), (50.0, 0.0)], [0.05, 0.05], [0, 1])
    out = cast(g, LidarSpec(rays=12, range_max=5.0), backend="numpy")
    assert out.shape == (2, 12)
    assert np.all(np.isinf(out))


def test_a_disc_ahead_is_hit_at_its_surface_by_the_rays_it_covers():
    # robot at the origin, heading 0, 8 rays: ray 4 points along +x (bearing 0).
    g = _geometry([(0.0, 0.0)], [0.0], [(2.0, 0.0)], [0.5], [-1])
    out = cast(g, LidarSpec(rays=8, range_max=12.0), backend="numpy")
    want = np.full(8, np.inf)
    want[4] = 1.5
    np.testing.assert_allclose(out[0], want)


def test_heading_turns_the_scan_with_the_robot():
    # heading pi/2: the robot's ahead ray (index 4 of 8) points along world +y
    g = _geometry([(0.0, 0.0)], [math.pi / 2], [(0.0, 3.0)], [1.0], [-1])
    out = cast(g, LidarSpec(rays=8, range_max=12.0), backend="numpy")
    assert out[0, 4] == pytest.approx(2.0)
    assert np.isinf(np.delete(out[0], 4)).all()


def test_a_surface_at_exactly_range_max_is_a_hit_and_beyond_is_not():
    g = _geometry([(0.0, 0.0)], [0.0], [(3.0, 0.0), (-3.25, 0.0)], [1.0, 1.0], [-1, -1])
    out = cast(g, LidarSpec(rays=8, range_max=2.0), backend="numpy")
    assert out[0, 4] == 2.0  # ahead: surface at 2.0 = range_max
    assert np.isinf(out[0, 0])  # behind: surface at 2.25 > range_max


def test_a_wall_at_exactly_range_max_is_a_hit_and_beyond_is_not():
    seg_a = [(2.0, -1.0), (-2.5, -1.0)]
    seg_b = [(2.0, 1.0), (-2.5, 1.0)]
    g = _geometry([(0.0, 0.0)], [0.0], seg_a=seg_a, seg_b=seg_b)
    out = cast(g, LidarSpec(rays=8, range_max=2.0), backend="numpy")
    assert out[0, 4] == 2.0
    assert np.isinf(out[0, 0])


def test_an_origin_inside_a_disc_sees_nothing_of_it():
    g = _geometry([(0.0, 0.0)], [0.0], [(0.2, 0.0)], [1.0], [-1])
    out = cast(g, LidarSpec(rays=16, range_max=5.0), backend="numpy")
    assert np.isinf(out).all()


def test_a_disc_behind_the_ray_is_not_hit_backwards():
    # rays 0 (back) and 4 (ahead) of 8 share a line; only the back one meets the disc
    g = _geometry([(0.0, 0.0)], [0.0], [(-2.0, 0.0)], [0.3], [-1])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 0] == pytest.approx(1.7)
    assert np.isinf(out[0, 4])


def test_a_grazing_ray_touches_the_disc_at_the_tangent_distance():
    # ray 4 of 8 runs along +x; a disc of radius 0.5 centred 0.5 above it touches it at x = 3
    g = _geometry([(0.0, 0.0)], [0.0], [(3.0, 0.5)], [0.5], [-1])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 4] == pytest.approx(3.0)
    # 1 um further away from the ray line, it is missed
    g = _geometry([(0.0, 0.0)], [0.0], [(3.0, 0.500001)], [0.5], [-1])
    assert np.isinf(cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")[0, 4])


def test_a_wide_disc_covers_every_ray_of_its_angular_extent():
    # a disc of radius 0.99 at distance 2 spans +-29.7 deg: rays -20..20 deg of a 36-ray scan
    g = _geometry([(0.0, 0.0)], [0.0], [(2.0, 0.0)], [0.99], [-1])
    out = cast(g, LidarSpec(rays=36, range_max=5.0), backend="numpy")
    bearings = np.degrees(-math.pi + 2 * math.pi * np.arange(36) / 36)
    inside = np.abs(bearings) < 29.0
    assert inside.sum() == 5
    assert np.isfinite(out[0, inside]).all()
    assert np.isinf(out[0, ~inside]).all()
    _assert_same(out, _reference(g, 36, 5.0))


def test_a_disc_straddling_ray_zero_is_hit_on_both_ends_of_the_scan():
    g = _geometry([(0.0, 0.0)], [0.0], [(-2.0, 0.0)], [0.99], [-1])
    out = cast(g, LidarSpec(rays=36, range_max=5.0), backend="numpy")
    assert np.isfinite(out[0, [0, 1, 2, 34, 35]]).all()
    _assert_same(out, _reference(g, 36, 5.0))


def test_a_robots_own_circles_are_invisible_to_it_but_not_to_others():
    g = _geometry([(0.0, 0.0), (2.0, 0.0)], [0.0, 0.0], [(0.0, 0.0), (2.0, 0.0)], [0.1, 0.1], [0, 1])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 4] == pytest.approx(1.9)
    assert out[1, 0] == pytest.approx(1.9)
    assert np.isinf(np.delete(out[0], 4)).all()
    assert np.isinf(np.delete(out[1], 0)).all()


def test_an_owned_circle_off_the_robots_centre_is_still_invisible_to_its_owner():
    # robot 0 owns a disc 1 m ahead of it (not centred on it): robot 0 sees through it,
    # robot 1 (behind robot 0) is hidden by it
    centers = [(1.0, 0.0)]
    g = _geometry([(0.0, 0.0), (-1.0, 0.0)], [0.0, 0.0], centers, [0.25], [0], [(3.0, -1.0)], [(3.0, 1.0)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 4] == pytest.approx(3.0)
    assert out[1, 4] == pytest.approx(1.75)


def test_the_nearest_of_several_shapes_on_one_ray_wins():
    centers = [(4.0, 0.0), (2.0, 0.0), (3.0, 0.0)]
    g = _geometry([(0.0, 0.0)], [0.0], centers, [0.2, 0.2, 0.2], [-1, -1, -1], [(1.0, -1.0)], [(1.0, 1.0)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 4] == pytest.approx(1.0)
    g = _geometry([(0.0, 0.0)], [0.0], centers, [0.2, 0.2, 0.2], [-1, -1, -1], [(2.5, -1.0)], [(2.5, 1.0)])
    assert cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")[0, 4] == pytest.approx(1.8)


def test_segment_end_points_bound_the_hit_and_either_direction_counts():
    # a segment from (1, 0) up to (1, 1): the 45-deg ray hits its far end point, the
    # 0-deg ray its near one; reversed end points give the same scan
    for a, b in [((1.0, 0.0), (1.0, 1.0)), ((1.0, 1.0), (1.0, 0.0))]:
        g = _geometry([(0.0, 0.0)], [0.0], seg_a=[a], seg_b=[b])
        out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
        assert out[0, 4] == pytest.approx(1.0)
        assert out[0, 5] == pytest.approx(math.sqrt(2.0))
        assert np.isinf(out[0, [0, 1, 2, 3, 6, 7]]).all()


def test_a_segment_seen_end_on_is_missed_and_one_behind_is_not_hit_backwards():
    # a segment along the ray's own line (denominator 0), and one behind the robot
    g = _geometry([(0.0, 0.0)], [0.0], seg_a=[(1.0, 0.0)], seg_b=[(3.0, 0.0)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert np.isinf(out[0, 4])
    g = _geometry([(0.0, 0.0)], [0.0], seg_a=[(-1.0, -0.5)], seg_b=[(-1.0, 0.5)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 0] == pytest.approx(1.0)
    assert np.isinf(out[0, 4])


def test_a_segment_wrapping_past_the_back_ray_is_hit_on_both_ends_of_the_scan():
    # a wall behind the robot from bearing 135 to -135 deg (through 180 deg)
    g = _geometry([(0.0, 0.0)], [0.0], seg_a=[(-1.0, 1.2)], seg_b=[(-1.0, -1.2)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    assert out[0, 0] == pytest.approx(1.0)
    assert out[0, 1] == pytest.approx(math.sqrt(2.0))
    assert out[0, 7] == pytest.approx(math.sqrt(2.0))
    assert np.isinf(out[0, 2:7]).all()
    _assert_same(out, _reference(g, 8, 5.0))


def test_a_rotated_robot_sees_segments_in_its_own_frame():
    g = _geometry([(1.0, 1.0)], [-math.pi / 2], seg_a=[(-1.5, -1.0)], seg_b=[(3.5, -1.0)])
    out = cast(g, LidarSpec(rays=8, range_max=5.0), backend="numpy")
    # heading -90 deg: ahead (ray 4) points along world -y, to the wall 2 m away
    assert out[0, 4] == pytest.approx(2.0)
    assert out[0, 3] == pytest.approx(2.0 * math.sqrt(2.0))
    assert out[0, 5] == pytest.approx(2.0 * math.sqrt(2.0))
    _assert_same(out, _reference(g, 8, 5.0))


def test_segments_out_of_reach_are_skipped_and_in_reach_ones_kept():
    # a wall 2 m ahead: in reach of range_max 2.0 (exact), out of reach of 1.9
    seg = dict(seg_a=[(2.0, -3.0)], seg_b=[(2.0, 3.0)])
    g = _geometry([(0.0, 0.0)], [0.0], **seg)
    assert cast(g, LidarSpec(rays=8, range_max=2.0), backend="numpy")[0, 4] == 2.0
    assert np.isinf(cast(g, LidarSpec(rays=8, range_max=1.9), backend="numpy")).all()
