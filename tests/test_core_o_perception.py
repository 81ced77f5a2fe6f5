"""Robust perception's default cluster size, on an exact scan of one mast (``perceive``).

Pins: ``min_cluster_size`` defaults to 2 in ``robust`` mode (docstring), so a mast that two
rays hit is a neighbor, fitted at its centre's bearing with distance ``|c| - R``; asking for
3 rays drops it; ``thesis`` mode (default 1) keeps it too, at its minimum reading.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.thesis.perception import perceive

RAYS, RADIUS, CENTRE = 90, 0.05, 0.8
#: Halfway between rays 45 (bearing 0) and 46: exactly those two rays hit the mast.
BEARING = -math.pi + 45.5 * 2 * math.pi / RAYS


def _scan_of_one_mast() -> np.ndarray:
    """Exact readings of a mast of radius RADIUS centred CENTRE m away at BEARING; 0 elsewhere."""
    cx, cy = CENTRE * math.cos(BEARING), CENTRE * math.sin(BEARING)
    scan = np.zeros(RAYS, np.float32)
    for i in range(RAYS):
        b = -math.pi + i * 2 * math.pi / RAYS
        t = cx * math.cos(b) + cy * math.sin(b)
        disc = t * t - (cx * cx + cy * cy - RADIUS * RADIUS)
        if disc >= 0 and t > 0:
            scan[i] = t - math.sqrt(disc)
    return scan


def test_the_hand_made_scan_hits_the_mast_with_two_rays():
    assert np.flatnonzero(_scan_of_one_mast()).tolist() == [45, 46]


def test_robust_mode_keeps_a_two_ray_mast_by_default_at_its_fitted_centre():
    nb = perceive(_scan_of_one_mast(), "robust", mast_radius=RADIUS)
    assert len(nb) == 1
    assert nb.bearing[0] == pytest.approx(BEARING, abs=1e-6)
    assert nb.distance[0] == pytest.approx(CENTRE - RADIUS, abs=1e-6)


def test_robust_mode_drops_the_two_ray_mast_when_three_rays_are_asked():
    assert len(perceive(_scan_of_one_mast(), "robust", mast_radius=RADIUS, min_cluster_size=3)) == 0


def test_thesis_mode_keeps_the_two_ray_mast_at_its_minimum_reading():
    scan = _scan_of_one_mast()
    nb = perceive(scan, "thesis")
    assert len(nb) == 1 and nb.distance[0] == pytest.approx(float(scan[45]))
