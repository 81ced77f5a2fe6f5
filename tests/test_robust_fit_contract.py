"""The robust perception's circle fit (``baselines.thesis.perception``, ``mode="robust"``).

Pins the module docstring's promises for the fit as a whole: on exact (closed-form, float32)
scans the reported distance is ``|c| - R`` and the bearing that of the centre, for masts at
very different distances in one scan (clusters of very different lengths fitted together),
for the ``mast_radius`` given (not the default), at another ray count, and across index 0;
and when the fit is refused (no two hits within ``outlier_tol`` of the initial circle) the
cluster is reported with the midpoint bearing of its extent and its minimum reading.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_perception import angle_diff, bearing_of, exact_scan, polar

from baselines.thesis.perception import perceive


def test_masts_at_different_distances_in_one_scan_are_each_fitted_exactly() -> None:
    truth = [(0.35, -2.5), (1.1, -1.2), (0.6, 0.0), (0.9, 1.3), (0.45, 2.6)]
    scan = exact_scan([polar(d, phi) for d, phi in truth])
    nb = perceive(scan, "robust")
    assert len(nb) == len(truth)
    sizes = sorted(len(c) for c in nb.clusters)
    assert sizes[0] < sizes[-1] / 2  # clusters of very different lengths
    order = np.argsort(nb.bearing)
    for (d, phi), k in zip(sorted(truth, key=lambda t: t[1]), order, strict=True):
        assert nb.distance[k] == pytest.approx(d - 0.05, abs=1e-5)
        assert abs(angle_diff(nb.bearing[k], phi)) < 1e-5


@pytest.mark.parametrize(("radius", "rays"), [(0.2, 360), (0.08, 720), (0.03, 360)])
def test_the_given_mast_radius_is_the_one_fitted(radius: float, rays: int) -> None:
    scan = exact_scan([polar(0.9, -2.0), polar(0.7, 1.0)], radius=radius, rays=rays)
    nb = perceive(scan, "robust", mast_radius=radius)
    assert len(nb) == 2
    k = int(np.argmin(nb.bearing))
    assert nb.distance[k] == pytest.approx(0.9 - radius, abs=1e-5)
    assert nb.bearing[k] == pytest.approx(-2.0, abs=1e-5)
    assert nb.distance[1 - k] == pytest.approx(0.7 - radius, abs=1e-5)
    assert nb.bearing[1 - k] == pytest.approx(1.0, abs=1e-5)


def test_a_mast_straight_behind_is_fitted_across_index_zero() -> None:
    scan = exact_scan([polar(0.8, math.pi - 0.02), polar(0.5, 0.4)])
    nb = perceive(scan, "robust")
    assert len(nb) == 2
    k = int(np.argmax(np.abs(nb.bearing)))
    assert abs(angle_diff(nb.bearing[k], math.pi - 0.02)) < 1e-5
    assert nb.distance[k] == pytest.approx(0.75, abs=1e-5)
    assert -math.pi <= nb.bearing[k] < math.pi
    assert nb.distance[1 - k] == pytest.approx(0.45, abs=1e-5)


def test_a_refused_fit_reports_the_midpoint_bearing_and_the_minimum_reading() -> None:
    scan = exact_scan([polar(0.9, 0.7)])
    hits = np.flatnonzero(scan)
    nb = perceive(scan, "robust", outlier_tol=1e-9)  # no hit lies on the initial circle
    assert len(nb) == 1
    assert nb.distance[0] == pytest.approx(float(scan[hits].min()), abs=1e-7)
    assert nb.bearing[0] == pytest.approx(bearing_of((hits[0] + hits[-1]) / 2), abs=1e-9)
    assert abs(nb.bearing[0] - 0.7) > 1e-3  # not the fitted centre's bearing
    # the default tolerance fits it
    fitted = perceive(scan, "robust")
    assert fitted.distance[0] == pytest.approx(0.85, abs=1e-6)
    assert fitted.bearing[0] == pytest.approx(0.7, abs=1e-6)


def test_a_spike_beyond_the_tolerance_is_left_out_of_the_fit() -> None:
    scan = exact_scan([polar(0.7, -0.4)])
    hits = np.flatnonzero(scan)
    scan[hits[len(hits) // 2]] += 0.04  # a long central reading, 4 cm inside the mast
    nb = perceive(scan, "robust", outlier_tol=0.02)
    assert nb.distance[0] == pytest.approx(0.65, abs=1e-5)
    assert nb.bearing[0] == pytest.approx(-0.4, abs=1e-5)
    # with the default tolerance (0.05 m) the spike is an inlier and pulls the fit away
    kept = perceive(scan, "robust")
    assert abs(kept.distance[0] - 0.65) > 1e-3
