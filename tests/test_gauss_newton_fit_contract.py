"""The batched known-radius circle fit ``baselines.thesis.perception._gauss_newton``.

Its docstring: rows of weighted points (weight 1: a used hit, 0: padding or an outlier), a
start centre per row; it minimises ``sum w (|p - c| - radius)^2`` per row and returns the
centres ``(m, 2)`` and a success mask ``(m,)``. Pinned here on hand-made rows: points exactly
on circles are fitted to their centres (from starts a few centimetres off, in every
direction, within the iteration budget), zero-weight points do not pull the fit wherever they
are, rows are independent of each other, the start array is left untouched, and rows without
enough geometry (no used point, all used points at one spot) are reported as failures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.thesis.perception import _gauss_newton

R = 0.05


def _arc(centre, radius, angles):
    """Points of the circle around ``centre`` at the given angles (seen from the centre)."""
    a = np.asarray(angles, float)
    return centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)


def _rows(rows):
    """Pad rows of (px, py, w) to one (m, L) batch with zero-weight copies of the last point."""
    length = max(len(px) for px, _, _ in rows)
    m = len(rows)
    PX, PY, W = np.zeros((m, length)), np.zeros((m, length)), np.zeros((m, length))
    for j, (px, py, w) in enumerate(rows):
        n = len(px)
        PX[j, :n], PY[j, :n], W[j, :n] = px, py, w
        PX[j, n:], PY[j, n:] = px[-1], py[-1]
    return PX, PY, W


def test_points_on_circles_are_fitted_to_their_centres_row_by_row() -> None:
    centres = [np.array([0.8, 0.1]), np.array([-0.3, 0.45]), np.array([0.2, -1.0])]
    # the near side of each mast as a LIDAR at the origin sees it: an arc facing the origin
    rows = []
    for c, span in zip(centres, (0.9, 0.5, 1.2), strict=True):
        facing = math.atan2(-c[1], -c[0])
        angles = facing + np.linspace(-span, span, 7 if span < 1 else 11)
        px, py = _arc(c, R, angles)
        rows.append((px, py, np.ones(len(px))))
    px, py, w = _rows(rows)
    start = np.array(
        [c + off for c, off in zip(centres, ([0.02, 0.0], [0.0, -0.015], [-0.01, 0.01]), strict=True)]
    )
    before = start.copy()
    out, ok = _gauss_newton(px, py, w, start, R)
    assert out.shape == (3, 2) and ok.shape == (3,) and ok.dtype == bool
    assert ok.all()
    np.testing.assert_allclose(out, np.array(centres), atol=1e-9)
    np.testing.assert_array_equal(start, before)  # the start is not modified in place


@pytest.mark.parametrize("direction", [0.0, 1.3, 2.6, 3.9, 5.2])
def test_the_fit_converges_from_a_start_off_in_any_direction(direction: float) -> None:
    c = np.array([0.0, 0.9])
    px, py = _arc(c, R, -math.pi / 2 + np.linspace(-1.0, 1.0, 9))
    start = c + 0.03 * np.array([math.cos(direction), math.sin(direction)])
    out, ok = _gauss_newton(px[None], py[None], np.ones((1, 9)), start[None], R)
    assert ok[0]
    np.testing.assert_allclose(out[0], c, atol=1e-9)


def test_zero_weight_points_do_not_pull_the_fit() -> None:
    c = np.array([0.6, -0.2])
    px, py = _arc(c, R, math.pi + np.linspace(-0.8, 0.8, 8))
    px = np.append(px, [0.1, 5.0, -3.0])  # outliers anywhere, weight 0
    py = np.append(py, [0.7, -2.0, 0.0])
    w = np.array([1.0] * 8 + [0.0] * 3)
    out, ok = _gauss_newton(px[None], py[None], w[None], (c + np.array([0.01, 0.01]))[None], R)
    assert ok[0]
    np.testing.assert_allclose(out[0], c, atol=1e-9)
    # the same outliers with weight 1 do pull it
    pulled, _ = _gauss_newton(px[None], py[None], np.ones((1, 11)), (c + np.array([0.01, 0.01]))[None], R)
    assert np.hypot(*(pulled[0] - c)) > 1e-3


def test_a_row_with_no_used_point_or_one_spot_fails_and_leaves_the_others_alone() -> None:
    c = np.array([0.5, 0.5])
    good_x, good_y = _arc(c, R, math.atan2(-0.5, -0.5) + np.linspace(-0.9, 0.9, 6))
    px = np.stack([good_x, np.full(6, 0.3), good_x])
    py = np.stack([good_y, np.full(6, 0.2), good_y])
    w = np.stack([np.ones(6), np.ones(6), np.zeros(6)])  # row 1: one spot; row 2: nothing used
    start = np.stack([c + np.array([0.01, -0.01]), [0.3, 0.25], c])
    out, ok = _gauss_newton(px, py, w, start, R)
    assert ok.tolist() == [True, False, False]
    np.testing.assert_allclose(out[0], c, atol=1e-9)


def test_degenerate_rows_fail_quietly() -> None:
    """A used point exactly at the start centre (|p - c| = 0) or a row with nothing used
    divides by zero inside the fit: the row fails, without a numpy RuntimeWarning."""
    import warnings

    px = np.array([[0.5, 0.55, 0.5], [0.2, 0.2, 0.2]])
    py = np.array([[0.5, 0.5, 0.55], [0.1, 0.1, 0.1]])
    w = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    start = np.array([[0.5, 0.5], [0.2, 0.1]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out, ok = _gauss_newton(px, py, w, start, R)
    assert ok.tolist() == [False, False]
    assert out.shape == (2, 2)
