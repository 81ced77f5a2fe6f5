"""Mismatch estimator: appendix quirks on worked examples, corrected variant's edge ownership."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.thesis.estimator import (
    AppendixEstimator,
    CorrectedEstimator,
    estimates_neighbor,
    make_estimator,
)
from baselines.thesis.perception import Neighbors

DT = 0.1


def from_xy(*points: tuple[float, float]) -> Neighbors:
    """Neighbors at exact relative positions (m), in the given (scan) order."""
    x = np.array([p[0] for p in points], dtype=float)
    y = np.array([p[1] for p in points], dtype=float)
    return Neighbors(
        distance=np.hypot(x, y),
        bearing=np.arctan2(y, x),
        x=x,
        y=y,
        indices=np.zeros(len(points), dtype=int),
    )


# Worked example A (n = 2): first (-0.6, -0.8) at 1.0 m, last (-0.3, 0.4) at 0.5 m, d = 0.9 m.
# x0 < 0, y0 < 0, xL < 0, yL > 0 -> estimate the last one. e = (0.1, -0.4).
# reset each scan: mu = 0 + 2 * (-0.4 - 0) * 0.1 = -0.08
# compensation = -2.9 * (-0.6, 0.8) * (-0.08) = (-0.1392, 0.1856)
TWO = from_xy((-0.6, -0.8), (-0.3, 0.4))
E_TWO = np.array([0.1, -0.4])

# Worked example B (n = 3): first (-0.6, -0.8) 1.0 m, penultimate (0.4, 0.3) 0.5 m,
# last (-0.8, 0.6) 1.0 m; xP > 0 -> estimate last (slot 0) and penultimate (slot 1).
# e = (0.1, -0.4, 0.1); mu = (2 * 0.1 * 0.1, 2 * -0.4 * 0.1) = (0.02, -0.08)
# rows M = [[-0.8, 0.6], [0.8, 0.6]]
# transpose bug:  M @ mu   = (-0.064, -0.032) -> compensation (0.1856, 0.0928)
# intended:       M.T @ mu = (-0.08, -0.036)  -> compensation (0.232, 0.1044)
THREE = from_xy((-0.6, -0.8), (0.4, 0.3), (-0.8, 0.6))
E_THREE = np.array([0.1, -0.4, 0.1])


def test_appendix_two_neighbors_estimates_last():
    est = AppendixEstimator()
    out = est(TWO, E_TWO, DT, est.new_state())
    assert out.estimated.tolist() == [1]
    np.testing.assert_allclose(out.mu_hat, [-0.08])
    np.testing.assert_allclose(out.compensation, [-0.1392, 0.1856], atol=1e-12)


def test_appendix_two_neighbors_estimates_first_otherwise():
    # flip the last neighbor's y: the condition fails -> the first one (e = 0.1) is estimated
    # mu = 2 * 0.1 * 0.1 = 0.02; compensation = -2.9 * (-0.6, -0.8) * 0.02 = (0.0348, 0.0464)
    est = AppendixEstimator()
    out = est(from_xy((-0.6, -0.8), (-0.3, -0.4)), E_TWO, DT, est.new_state())
    assert out.estimated.tolist() == [0]
    np.testing.assert_allclose(out.compensation, [0.0348, 0.0464], atol=1e-12)


def test_appendix_reset_each_scan():
    est = AppendixEstimator(reset_each_scan=True)
    state = est.new_state()
    first = est(TWO, E_TWO, DT, state)
    second = est(TWO, E_TWO, DT, state)
    np.testing.assert_allclose(second.mu_hat, [-0.08])
    np.testing.assert_allclose(second.compensation, first.compensation)
    # without the reset the estimate integrates: -0.08 + 2 * (-0.4 + 0.08) * 0.1 = -0.144
    est = AppendixEstimator(reset_each_scan=False)
    state = est.new_state()
    est(TWO, E_TWO, DT, state)
    out = est(TWO, E_TWO, DT, state)
    np.testing.assert_allclose(out.mu_hat, [-0.144])
    np.testing.assert_allclose(out.compensation, -2.9 * np.array([-0.6, 0.8]) * -0.144)


def test_appendix_dt_is_the_control_period():
    est = AppendixEstimator()
    out = est(TWO, E_TWO, 0.05, est.new_state())
    np.testing.assert_allclose(out.mu_hat, [-0.04])  # 2 * -0.4 * 0.05


def test_appendix_transpose_bug():
    est = AppendixEstimator(transpose_bug=True)
    out = est(THREE, E_THREE, DT, est.new_state())
    assert out.estimated.tolist() == [2, 1]
    np.testing.assert_allclose(out.mu_hat, [0.02, -0.08])
    np.testing.assert_allclose(out.compensation, [0.1856, 0.0928], atol=1e-12)
    fixed = AppendixEstimator(transpose_bug=False)
    out = fixed(THREE, E_THREE, DT, fixed.new_state())
    np.testing.assert_allclose(out.compensation, [0.232, 0.1044], atol=1e-12)


def test_appendix_first_only_with_three_neighbors():
    # penultimate x < 0: only the first one is estimated, in a 2-slot mu_hat.
    # mu = (0.02, 0); transpose bug: M = [[-0.6, -0.8], [0, 0]], M @ mu = (-0.012, 0)
    # -> compensation (0.0348, 0): the y part is lost. Intended: -2.9 * (-0.6, -0.8) * 0.02.
    three = from_xy((-0.6, -0.8), (-0.3, 0.4), (-0.8, 0.6))
    out = AppendixEstimator()(three, E_THREE, DT, AppendixEstimator().new_state())
    assert out.estimated.tolist() == [0]
    np.testing.assert_allclose(out.compensation, [0.0348, 0.0], atol=1e-12)
    fixed = AppendixEstimator(transpose_bug=False)
    out = fixed(three, E_THREE, DT, fixed.new_state())
    np.testing.assert_allclose(out.compensation, [0.0348, 0.0464], atol=1e-12)


def test_appendix_line19_bug():
    # scan 1 (example B) leaves mu = (0.02, -0.08) with reset_each_scan=False.
    # scan 2 takes the "first only" branch (penultimate x < 0), e0 = 0.1:
    #   mu0 = 0.02 + 2 * (0.1 - 0.02) * 0.1 = 0.036
    #   line 19: mu1 = -0.08 + 2 * (-0.08) * 0.1 = -0.096 (grows); fixed: held at 0
    #   transpose bug: M = [[-0.6, -0.8], [0, 0]], M @ mu = (-0.6*0.036 - 0.8*mu1, 0)
    first_only = from_xy((-0.6, -0.8), (-0.3, 0.4), (-0.8, 0.6))
    for bug, mu1 in ((True, -0.096), (False, 0.0)):
        est = AppendixEstimator(reset_each_scan=False, line19_bug=bug)
        state = est.new_state()
        est(THREE, E_THREE, DT, state)
        out = est(first_only, E_THREE, DT, state)
        np.testing.assert_allclose(state.mu_hat, [0.036, mu1], atol=1e-12)
        expected_x = -2.9 * (-0.6 * 0.036 - 0.8 * mu1)
        np.testing.assert_allclose(out.compensation, [expected_x, 0.0], atol=1e-12)


def test_appendix_slot_change_resets_without_reset_each_scan():
    est = AppendixEstimator(reset_each_scan=False)
    state = est.new_state()
    est(THREE, E_THREE, DT, state)  # 2 slots
    out = est(TWO, E_TWO, DT, state)  # 1 slot: re-created at zero
    np.testing.assert_allclose(out.mu_hat, [-0.08])


def test_appendix_fewer_than_two_neighbors_estimates_nothing():
    est = AppendixEstimator()
    for n in (Neighbors.empty(), from_xy((0.0, 1.0))):
        out = est(n, np.full(len(n), 0.3), DT, est.new_state())
        assert out.estimated.size == 0
        np.testing.assert_array_equal(out.compensation, [0.0, 0.0])


# --------------------------------------------------------------------------- corrected


def test_corrected_persists_and_integrates():
    # one neighbor to the left at 1.0 m (bearing pi/2: estimated), e = 0.1, rate 2, dt 0.1:
    # mu = 0.02, then 0.02 + 0.2 * (0.1 - 0.02) = 0.036; compensation = -2.9 * (0, 1) * mu
    est = CorrectedEstimator()
    state = est.new_state()
    out1 = est(from_xy((0.0, 1.0)), np.array([0.1]), DT, state)
    out2 = est(from_xy((0.01, 1.0)), np.array([0.1]), DT, state)  # moved a little
    np.testing.assert_allclose(out1.mu_hat, [0.02])
    np.testing.assert_allclose(out2.mu_hat, [0.036])
    np.testing.assert_allclose(out1.compensation, [0.0, -0.058], atol=1e-12)
    unit = np.array([0.01, 1.0]) / math.hypot(0.01, 1.0)
    np.testing.assert_allclose(out2.compensation, -2.9 * unit * 0.036, atol=1e-12)


def test_corrected_selects_bearings_in_upper_half_open_interval():
    # bearings 0 (ahead), pi/2 (left) estimated; -pi/2 (right), -pi (behind) not
    n = from_xy((1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, -0.0))
    out = CorrectedEstimator()(n, np.zeros(4), DT, CorrectedEstimator().new_state())
    assert out.estimated.tolist() == [0, 1]
    # perception bearings -pi + i * 2 pi / 360 at i = 0 and i = 180
    n = Neighbors.from_polar(np.array([1.0, 1.0]), np.array([-math.pi, 0.0]), np.array([0, 180]))
    assert estimates_neighbor(n.x, n.y).tolist() == [False, True]


def test_corrected_association_by_nearest_bearing():
    est = CorrectedEstimator(match_tol=0.35)
    state = est.new_state()
    est(from_xy((1.0, 0.1), (-1.0, 0.5)), np.array([0.1, -0.1]), DT, state)
    np.testing.assert_allclose(state.mu_hat, [0.02, -0.02])
    # the second neighbor vanished, the first moved by ~0.1 rad, a new one appears at pi/2
    out = est(from_xy((1.0, 0.2), (0.0, 1.0)), np.array([0.1, 0.3]), DT, state)
    np.testing.assert_allclose(out.mu_hat, [0.036, 0.06])  # kept, and fresh: 2 * 0.3 * 0.1
    # a jump larger than match_tol starts fresh
    out = est(from_xy((1.0, 1.0), (0.0, 1.0)), np.array([0.1, 0.3]), DT, state)
    np.testing.assert_allclose(out.mu_hat[0], 0.02)


def test_make_estimator():
    assert isinstance(make_estimator("appendix", c2=1.0), AppendixEstimator)
    assert make_estimator("corrected", c2=1.5).c2 == 1.5
    with pytest.raises(ValueError, match="estimator variant"):
        make_estimator("gain-independent")  # type: ignore[arg-type]


def triangular_lattice(rows: int, cols: int, spacing: float, angle: float, offset):
    pts = []
    for r in range(rows):
        for c in range(cols):
            pts.append((c * spacing + (r % 2) * spacing / 2, r * spacing * math.sqrt(3) / 2))
    p = np.array(pts)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return p @ rot.T + np.asarray(offset)


@settings(max_examples=60, deadline=None)
@given(
    rows=st.integers(1, 4),
    cols=st.integers(2, 4),
    spacing=st.floats(0.5, 1.5),
    angle=st.one_of(
        st.sampled_from([0.0, math.pi / 6, math.pi / 3, math.pi / 2, math.pi]),
        st.floats(-math.pi, math.pi),
    ),
    offset=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
)
def test_corrected_every_edge_has_exactly_one_estimator(rows, cols, spacing, angle, offset):
    p = triangular_lattice(rows, cols, spacing, angle, offset)
    m = len(p)
    est = CorrectedEstimator()
    estimated: set[tuple[int, int]] = set()
    edges = set()
    for i in range(m):
        others = [j for j in range(m) if j != i and np.hypot(*(p[j] - p[i])) < 1.05 * spacing]
        # scan order: by bearing from -pi, as the perception reports them
        others.sort(key=lambda j: math.atan2(p[j][1] - p[i][1], p[j][0] - p[i][0]))
        edges |= {(min(i, j), max(i, j)) for j in others}
        n = from_xy(*[tuple(p[j] - p[i]) for j in others])
        out = est(n, np.zeros(len(others)), DT, est.new_state())
        estimated |= {(i, others[k]) for k in out.estimated.tolist()}
    assert edges, "lattice has edges"
    for i, j in edges:
        assert ((i, j) in estimated) != ((j, i) in estimated), (i, j)


def test_appendix_estimates_integrate_across_scans_without_reset_each_scan():
    # Example B twice, the state kept: scan 1 leaves mu = (0.02, -0.08); scan 2, same errors:
    #   mu0 = 0.02 + 2 * (0.1 - 0.02) * 0.1 = 0.036;  mu1 = -0.08 + 2 * (-0.4 + 0.08) * 0.1 = -0.144
    #   transpose bug: M @ mu = (-0.8*0.036 + 0.6*-0.144, 0.8*0.036 + 0.6*-0.144) = (-0.1152, -0.0576)
    #   -> compensation -2.9 x that = (0.33408, 0.16704)
    est = AppendixEstimator(reset_each_scan=False)
    state = est.new_state()
    est(THREE, E_THREE, DT, state)
    out = est(THREE, E_THREE, DT, state)
    np.testing.assert_allclose(state.mu_hat, [0.036, -0.144], atol=1e-12)
    np.testing.assert_allclose(out.compensation, [0.33408, 0.16704], atol=1e-12)
    # Example A twice: mu = -0.08, then -0.08 + 2 * (-0.4 + 0.08) * 0.1 = -0.144;
    # compensation -2.9 * (-0.6, 0.8) * -0.144 = (-0.25056, 0.33408)
    state = est.new_state()
    est(TWO, E_TWO, DT, state)
    out = est(TWO, E_TWO, DT, state)
    np.testing.assert_allclose(out.mu_hat, [-0.144], atol=1e-12)
    np.testing.assert_allclose(out.compensation, [-0.25056, 0.33408], atol=1e-12)


def test_appendix_gains_slots_and_outputs_are_its_own():
    """``c2`` and ``rate`` are the constants of ``-c2 * unit * mu`` and ``mu' = rate (e - mu)``;
    ``state.slots`` records 0, 1 or 2 slots (a change zeroes ``mu_hat``); the output's arrays
    are copies (int indices, float estimates), errors may be any sequence."""
    est = AppendixEstimator(c2=1.5, rate=4.0, reset_each_scan=False)
    state = est.new_state()
    # example A with rate 4: mu = 4 * (-0.4) * 0.1 = -0.16; compensation -1.5 * (-0.6, 0.8) * -0.16
    out = est(TWO, [0.1, -0.4], DT, state)
    assert state.slots == 1 and out.estimated.dtype.kind == "i" and out.estimated.tolist() == [1]
    np.testing.assert_allclose(out.mu_hat, [-0.16], atol=1e-12)
    np.testing.assert_allclose(out.compensation, [-0.144, 0.192], atol=1e-12)
    out.mu_hat[0] = 99.0  # the caller's copy
    np.testing.assert_allclose(state.mu_hat, [-0.16, 0.0], atol=1e-12)
    # example B (2 slots): a slot change, so from zero: mu = (4 * 0.1 * 0.1, 4 * -0.4 * 0.1)
    out = est(THREE, E_THREE.tolist(), DT, state)
    assert state.slots == 2 and out.estimated.tolist() == [2, 1]
    np.testing.assert_allclose(out.mu_hat, [0.04, -0.16], atol=1e-12)
    # transpose bug: M @ mu = (-0.8 * 0.04 + 0.6 * -0.16, 0.8 * 0.04 + 0.6 * -0.16) = (-0.128, -0.064)
    np.testing.assert_allclose(out.compensation, [0.192, 0.096], atol=1e-12)
    # fewer than two neighbors: no slot, the estimates are dropped
    out = est(from_xy((0.0, 1.0)), [0.3], DT, state)
    assert state.slots == 0 and out.estimated.size == 0 and out.mu_hat.size == 0
    np.testing.assert_array_equal(state.mu_hat, [0.0, 0.0])
    np.testing.assert_array_equal(out.compensation, [0.0, 0.0])
