"""Perception (Algorithms 1-6, thesis and robust modes) on hand-built and exact synthetic scans."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.thesis.perception import Neighbors, Perception, perceive, thesis_index_bearing
from formation_env.sim.specs import LidarSpec

G = 360
DEG = math.pi / 180.0
R_MAST = 0.05


def bearing_of(index: int, rays: int = G) -> float:
    return -math.pi + index * 2.0 * math.pi / rays


def hand_scan(readings: dict[int, float], rays: int = G) -> np.ndarray:
    scan = np.zeros(rays, dtype=np.float32)
    for i, r in readings.items():
        scan[i] = r
    return scan


def exact_scan(centres: list[tuple[float, float]], radius: float = R_MAST, rays: int = G):
    """Closed-form ray-circle intersection: first hit of each ray from the origin, 0 if none."""
    theta = -math.pi + np.arange(rays) * (2.0 * math.pi / rays)
    ux, uy = np.cos(theta), np.sin(theta)
    best = np.full(rays, np.inf)
    for cx, cy in centres:
        b = ux * cx + uy * cy  # projection of the centre on the ray
        disc = b * b - (cx * cx + cy * cy - radius * radius)
        t = b - np.sqrt(np.where(disc >= 0, disc, 0.0))
        hit = (disc >= 0) & (t > 0)
        best = np.where(hit & (t < best), t, best)
    return np.where(np.isfinite(best), best, 0.0).astype(np.float32)


def polar(d: float, phi: float) -> tuple[float, float]:
    return d * math.cos(phi), d * math.sin(phi)


def angle_diff(a: float, b: float) -> float:
    return math.remainder(a - b, 2.0 * math.pi)


# --------------------------------------------------------------------------- thesis mode


def test_one_neighbor_hand_built():
    scan = hand_scan({268: 0.9, 269: 0.85, 270: 0.8, 271: 0.85, 272: 0.9})
    nb = perceive(scan, "thesis")
    assert len(nb) == 1
    assert nb.indices.tolist() == [270]
    assert nb.distance[0] == pytest.approx(0.8, abs=1e-7)
    assert nb.bearing[0] == pytest.approx(math.pi / 2)  # index 270 is to the left (+y)
    assert nb.x[0] == pytest.approx(0.0, abs=1e-12)
    assert nb.y[0] == pytest.approx(0.8, abs=1e-7)
    assert nb.clusters[0].tolist() == [268, 269, 270, 271, 272]
    np.testing.assert_allclose(nb.unit, [[0.0, 1.0]], atol=1e-12)


def test_two_neighbors_round_half_to_even():
    # Cluster {100, 101}: mean 100.5 -> 100 (half to even; half up would give 101).
    # Cluster {201, 202}: mean 201.5 -> 202.  Distance is the minimum reading.
    scan = hand_scan({100: 1.0, 101: 0.7, 201: 0.5, 202: 0.6})
    nb = perceive(scan, "thesis")
    assert nb.indices.tolist() == [100, 202]
    np.testing.assert_allclose(nb.distance, [0.7, 0.5], atol=1e-7)
    np.testing.assert_allclose(nb.bearing, [bearing_of(100), bearing_of(202)])
    np.testing.assert_allclose(nb.x, np.cos(nb.bearing) * [0.7, 0.5], atol=1e-7)
    np.testing.assert_allclose(nb.y, np.sin(nb.bearing) * [0.7, 0.5], atol=1e-7)


def test_six_neighbors_in_scan_order():
    centres = [30, 90, 150, 210, 270, 330]
    dists = [0.8, 0.9, 1.0, 1.1, 0.7, 0.6]
    readings = {}
    for i, d in zip(centres, dists, strict=True):
        readings.update({i - 1: d + 0.02, i: d, i + 1: d + 0.02})
    nb = perceive(hand_scan(readings), "thesis")
    assert nb.indices.tolist() == centres
    np.testing.assert_allclose(nb.distance, dists, atol=1e-7)
    # bearings: index 30 -> -150 deg, 90 -> -90 deg (to the right), ...
    np.testing.assert_allclose(np.degrees(nb.bearing), [-150, -90, -30, 30, 90, 150])
    np.testing.assert_allclose(nb.x[1], 0.0, atol=1e-9)
    np.testing.assert_allclose(nb.y[1], -0.9, atol=1e-7)


def test_gap_rule_splits_above_ten():
    # indices differing by exactly 10 stay together, by 11 split.
    together = perceive(hand_scan({50: 0.6, 60: 0.7}), "thesis")
    assert together.indices.tolist() == [55]
    assert together.distance[0] == pytest.approx(0.6, abs=1e-7)
    apart = perceive(hand_scan({50: 0.6, 61: 0.7}), "thesis")
    assert apart.indices.tolist() == [50, 61]
    wider = perceive(hand_scan({50: 0.6, 61: 0.7}), "thesis", gap=11)
    assert wider.indices.tolist() == [56]  # mean 55.5 -> 56 (even)


def test_straddling_index_zero_thesis_two_robust_one():
    # A mast straight behind the robot (bearing -pi) covers indices 357..359 and 0..3.
    scan = exact_scan([polar(0.9, math.pi)])
    hits = np.flatnonzero(scan)
    assert 0 in hits and G - 1 in hits
    thesis = perceive(scan, "thesis")
    assert len(thesis) == 2
    assert thesis.indices[0] < 10 and thesis.indices[1] > G - 10
    robust = perceive(scan, "robust")
    assert len(robust) == 1
    assert abs(angle_diff(robust.bearing[0], math.pi)) < 1e-6
    assert robust.distance[0] == pytest.approx(0.9 - R_MAST, abs=1e-6)
    assert robust.indices.tolist() == [0]
    assert sorted(robust.clusters[0].tolist()) == sorted(hits.tolist())


def test_robust_keeps_separate_first_and_last_clusters():
    # Two masts near index 0 but more than `gap` rays apart stay two neighbors.
    scan = exact_scan([polar(0.9, math.pi - 20 * DEG), polar(0.9, -math.pi + 20 * DEG)])
    robust = perceive(scan, "robust")
    assert len(robust) == 2
    np.testing.assert_allclose(np.sort(np.degrees(robust.bearing)), [-160, 160], atol=1e-5)


def test_empty_scans():
    for scan in (
        np.zeros(G, dtype=np.float32),
        hand_scan({10: 0.2, 20: 1.3, 30: 0.249, 40: 1.2001}),  # all out of range
    ):
        for mode in ("thesis", "robust"):
            nb = perceive(scan, mode)
            assert len(nb) == 0
            assert nb.distance.shape == nb.bearing.shape == nb.x.shape == (0,)
            assert nb.indices.shape == (0,) and nb.unit.shape == (0, 2)


def test_range_limits_are_inclusive():
    scan = hand_scan({100: 0.25, 200: 1.2, 150: 0.2499, 250: 1.2001})
    nb = perceive(scan, "thesis")
    assert nb.indices.tolist() == [100, 200]
    np.testing.assert_allclose(nb.distance, [0.25, 1.2], atol=1e-6)
    # the same at float64 precision
    nb64 = perceive(scan.astype(np.float64), "thesis", max_range=float(np.float32(1.2)))
    assert nb64.indices.tolist() == [100, 200]


def test_no_return_value_is_never_kept():
    scan = hand_scan({100: 0.5, 101: 0.5, 200: 0.7})
    assert perceive(scan, "thesis", no_return=0.7).indices.tolist() == [100]  # 100.5 -> 100


def test_isolated_noise_spikes():
    mast = exact_scan([polar(0.8, 0.3)])
    scan = mast.copy()
    scan[45] = 0.5  # one-ray returns far from anything
    scan[300] = 1.0
    thesis = perceive(scan, "thesis")
    assert len(thesis) == 3  # the thesis counts every cluster
    assert 45 in thesis.indices and 300 in thesis.indices
    robust = perceive(scan, "robust")
    assert len(robust) == 1  # min_cluster_size=2 drops the spikes
    assert robust.distance[0] == pytest.approx(0.75, abs=1e-6)
    assert robust.bearing[0] == pytest.approx(0.3, abs=1e-6)
    # min_cluster_size=1 makes robust count them too
    assert len(perceive(scan, "robust", min_cluster_size=1)) == 3


def test_spike_inside_a_cluster():
    scan = exact_scan([polar(0.9, -1.0)])
    hits = np.flatnonzero(scan)
    scan[hits[2]] -= 0.3  # a short spurious reading inside the mast's cluster
    thesis = perceive(scan, "thesis")
    assert thesis.distance[0] == pytest.approx(scan[hits[2]], abs=1e-7)  # the minimum
    robust = perceive(scan, "robust")
    assert len(robust) == 1
    assert robust.distance[0] == pytest.approx(0.85, abs=1e-5)
    assert robust.bearing[0] == pytest.approx(-1.0, abs=1e-5)


def test_unknown_mode_and_bad_parameters():
    with pytest.raises(ValueError, match="perception mode"):
        perceive(np.zeros(G, dtype=np.float32), "fancy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"0 <= min_range < max_range, got 1\.0, 0\.5"):
        Perception(min_range=1.0, max_range=0.5)


def test_perception_object_and_spec():
    spec = LidarSpec(rays=G, no_return=0.0)
    p = Perception.from_spec(spec, mode="robust")
    scan = exact_scan([polar(1.0, 2.0)])
    a, b = p(scan), perceive(scan, "robust")
    np.testing.assert_array_equal(a.distance, b.distance)
    np.testing.assert_array_equal(a.bearing, b.bearing)


def test_other_ray_counts():
    rays = 720
    scan = exact_scan([polar(0.7, 1.0)], rays=rays)
    thesis = perceive(scan, "thesis")
    assert len(thesis) == 1
    assert abs(thesis.bearing[0] - 1.0) <= 2 * math.pi / rays  # midpoint + rounding: one ray
    robust = perceive(scan, "robust")
    assert robust.bearing[0] == pytest.approx(1.0, abs=1e-6)
    assert robust.distance[0] == pytest.approx(0.65, abs=1e-6)


# --------------------------------------------------------------------------- accuracy


def _accuracy(mode: str, trials: int = 400, seed: int = 0) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    d_err, b_err = [], []
    for _ in range(trials):
        # away from index 0, where thesis mode splits the robot in two
        phi = rng.uniform(-math.pi + 0.2, math.pi - 0.2)
        dist = rng.uniform(0.5, 1.15)
        nb = perceive(exact_scan([polar(dist, phi)]), mode)
        assert len(nb) == 1
        d_err.append(nb.distance[0] - (dist - R_MAST))
        b_err.append(angle_diff(nb.bearing[0], phi))
    d, b = np.abs(d_err), np.degrees(np.abs(b_err))
    return {"d_mean": d.mean(), "d_max": d.max(), "b_mean": b.mean(), "b_max": b.max()}


def test_robust_accuracy_beats_thesis_by_four(capsys):
    thesis, robust = _accuracy("thesis"), _accuracy("robust")
    with capsys.disabled():
        print(
            "\nperception accuracy on exact scans (distance mm, bearing deg):"
            f"\n  thesis: d mean {thesis['d_mean'] * 1e3:.3f} max {thesis['d_max'] * 1e3:.3f}"
            f" | b mean {thesis['b_mean']:.3f} max {thesis['b_max']:.3f}"
            f"\n  robust: d mean {robust['d_mean'] * 1e3:.2e} max {robust['d_max'] * 1e3:.2e}"
            f" | b mean {robust['b_mean']:.2e} max {robust['b_max']:.2e}"
        )
    for key in thesis:
        assert robust[key] <= 0.25 * thesis[key], key
    # the thesis's own errors: closest ray within half a ray of the centre, rounded index
    assert 0.0 < thesis["d_max"] < 1.5e-3
    assert 0.0 < thesis["b_max"] <= 1.0 + 1e-9
    assert robust["d_max"] < 1e-6 and robust["b_max"] < 1e-5


def test_robust_hexagon_of_masts():
    phis = np.radians([-150, -90, -30, 30, 90, 150]) + 0.0123
    dists = [0.85, 0.9, 0.95, 1.0, 0.8, 1.1]
    scan = exact_scan([polar(d, p) for d, p in zip(dists, phis, strict=True)])
    nb = perceive(scan, "robust")
    assert len(nb) == 6
    np.testing.assert_allclose(nb.bearing, phis, atol=1e-6)
    np.testing.assert_allclose(nb.distance, np.array(dists) - R_MAST, atol=1e-6)
    np.testing.assert_allclose(nb.x, nb.distance * np.cos(phis), atol=1e-6)


def test_robust_is_less_biased_under_range_noise():
    rng = np.random.default_rng(1)
    err = {"thesis": [], "robust": []}
    for _ in range(100):
        phi, dist = rng.uniform(-2.5, 2.5), rng.uniform(0.6, 1.0)
        scan = exact_scan([polar(dist, phi)])
        hit = scan > 0
        scan[hit] += rng.normal(0.0, 0.005, hit.sum()).astype(np.float32)
        for mode in err:
            nb = perceive(scan, mode)
            assert len(nb) == 1
            err[mode].append(nb.distance[0] - (dist - R_MAST))
    # the minimum of noisy readings is biased low; the circle fit is not
    assert np.mean(err["thesis"]) < -0.003
    assert abs(np.mean(err["robust"])) < 0.002
    assert np.mean(np.abs(err["robust"])) < np.mean(np.abs(err["thesis"]))


# --------------------------------------------------------------------------- properties


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, G - 1), min_size=0, max_size=40, unique=True), st.data())
def test_thesis_clusters_follow_the_gap_rule(idx, data):
    readings = {i: data.draw(st.floats(0.25, float(np.float32(1.2)), width=32)) for i in idx}
    scan = hand_scan(readings)
    nb = perceive(scan, "thesis")
    kept = sorted(idx)
    expected = 0 if not kept else 1 + sum(b - a > 10 for a, b in itertools.pairwise(kept))
    assert len(nb) == expected
    assert np.all(np.diff(nb.indices) > 0)
    assert sorted(np.concatenate(nb.clusters).tolist() if nb.clusters else []) == kept
    for k, cluster in enumerate(nb.clusters):
        assert nb.distance[k] == pytest.approx(scan[cluster].min())
        assert nb.indices[k] == int(np.round(np.mean(cluster)))
    assert isinstance(nb, Neighbors)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, G - 1), min_size=0, max_size=60, unique=True), st.data())
def test_robust_stays_sane_on_arbitrary_returns(idx, data):
    # Garbage returns (not masts): every neighbor still has a distance within its readings and a
    # bearing inside its cluster's angular extent (the fit falls back when it goes astray).
    readings = {i: data.draw(st.floats(0.25, float(np.float32(1.2)), width=32)) for i in idx}
    nb = perceive(hand_scan(readings), "robust")
    assert np.all(np.isfinite(nb.distance)) and np.all(nb.distance > 0)
    assert np.all(nb.bearing >= -math.pi) and np.all(nb.bearing < math.pi)
    step = 2 * math.pi / G
    for k, cluster in enumerate(nb.clusters):
        assert cluster.size >= 2
        # angular extent, unwrapped across index 0 if the cluster straddles it
        theta = -math.pi + cluster * step
        if np.any(np.diff(cluster) < 0):
            theta = np.where(cluster > G // 2, theta - 2 * math.pi, theta)
        lo, hi = theta.min() - step - 1e-9, theta.max() + step + 1e-9
        b = nb.bearing[k]
        assert lo <= b <= hi or lo <= b - 2 * math.pi <= hi, (b, lo, hi)
        values = [readings[int(i)] for i in cluster]
        assert min(values) - 0.05 - 1e-9 <= nb.distance[k] <= max(values) + 1e-9


def test_bearings_match_the_thesis_expression_bit_for_bit():
    # Algorithm 5: theta = (index - 180) * 2 * pi / 360 (Algorithm 8 branches on its signs)
    expected = (np.arange(G) - 180) * 2 * np.pi / 360
    np.testing.assert_array_equal(thesis_index_bearing(np.arange(G), G), expected)
    scan = hand_scan({89: 0.5, 90: 0.5, 91: 0.5, 269: 0.6, 270: 0.6, 271: 0.6})
    nb = perceive(scan, "thesis")
    np.testing.assert_array_equal(nb.bearing, expected[[90, 270]])
    np.testing.assert_array_equal(nb.x, np.cos(expected[[90, 270]]) * nb.distance)


# --------------------------------------------------------------------------- defaults and inputs


def test_defaults_are_thesis_mode_ranges_0_25_to_1_2_and_no_return_0():
    """``perceive(scan)`` is the thesis mode with ``min_range`` 0.25 m, ``max_range`` 1.2 m and
    ``no_return`` 0.0 (a reading of exactly 1.0 m is a return)."""
    scan = hand_scan({40: 0.26, 120: 1.0, 200: 1.19, 280: 1.21, 330: 0.24})
    nb = perceive(scan)
    assert nb.indices.tolist() == [40, 120, 200]
    np.testing.assert_allclose(nb.distance, [0.26, 1.0, 1.19], rtol=1e-6)
    np.testing.assert_allclose(nb.bearing, [bearing_of(i) for i in (40, 120, 200)])
    # the robust mode's defaults: clusters of >= 2 rays, masts of radius 0.05 m
    mast = exact_scan([polar(0.9, 0.5)])
    robust = perceive(mast, "robust")
    assert robust.distance[0] == pytest.approx(0.9 - R_MAST, abs=1e-6)
    lone = hand_scan({100: 0.8})
    assert len(perceive(lone, "robust")) == 0 and len(perceive(lone, "robust", min_cluster_size=1)) == 1


def test_one_kept_ray_is_one_neighbor_in_both_modes():
    nb = perceive(hand_scan({77: 0.6}))
    assert nb.indices.tolist() == [77] and nb.distance.tolist() == [pytest.approx(0.6)]
    assert [c.tolist() for c in nb.clusters] == [[77]]
    robust = perceive(hand_scan({77: 0.6}), "robust", min_cluster_size=1)
    assert robust.indices.tolist() == [77]


def test_robust_index_is_the_ray_nearest_the_fitted_bearing_at_any_ray_count():
    # bearing 1.0 rad: (1 + pi) / (2 pi / G) = 237.30 (360 rays), 474.59 (720 rays)
    assert perceive(exact_scan([polar(0.7, 1.0)]), "robust").indices.tolist() == [237]
    assert perceive(exact_scan([polar(0.7, 1.0)], rays=720), "robust").indices.tolist() == [475]
    # bearing -2.5 rad: (pi - 2.5) / (2 pi / 360) = 36.76 -> 37; 180 rays: 18.38 -> 18
    assert perceive(exact_scan([polar(0.8, -2.5)]), "robust").indices.tolist() == [37]
    assert perceive(exact_scan([polar(0.8, -2.5)], rays=180), "robust").indices.tolist() == [18]


def test_integer_2d_and_empty_scans_are_read_as_float_rays():
    ints = np.zeros(G, np.int64)
    ints[[90, 91]] = 1  # 1 m returns
    nb = perceive(ints)
    assert nb.indices.tolist() == [90] and nb.distance.dtype == np.float64  # 90.5 -> 90 (even)
    assert nb.distance.tolist() == [1.0]
    scan = exact_scan([polar(0.9, -1.0), polar(0.6, 2.0)])
    for mode in ("thesis", "robust"):
        flat, row = perceive(scan, mode), perceive(scan[None, :], mode)
        np.testing.assert_array_equal(flat.indices, row.indices)
        np.testing.assert_array_equal(flat.distance, row.distance)
        assert len(perceive(np.zeros(0, np.float32), mode)) == 0


def test_an_unknown_mode_is_named_with_the_two_known_ones():
    for mode in ("fancy", "Thesis"):
        with pytest.raises(
            ValueError, match=rf"^unknown perception mode '{mode}'; expected 'thesis' or 'robust'$"
        ):
            perceive(np.zeros(G, dtype=np.float32), mode)  # type: ignore[arg-type]
