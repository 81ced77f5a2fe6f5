"""Where one object of a scan ends (``wrappers.observation.segment_objects``).

Pins the range-jump boundary of the module docstring: consecutive rays stay one object when
their readings differ by *less than* :data:`MAX_JUMP`; a difference of exactly ``MAX_JUMP``
(0.25 m to 0.45 m is exactly 0.2 m in float64) starts a new object. Each object is the mean
hit point of its rays (robot frame: ray ``i`` at bearing ``-pi + i * 2 pi / rays``).
"""

from __future__ import annotations

import math

import numpy as np

from formation_env.wrappers.observation import MAX_JUMP, segment_objects

RAYS = 36


def _point(i: int, r: float) -> list[float]:
    bearing = -math.pi + i * 2 * math.pi / RAYS
    return [r * math.cos(bearing), r * math.sin(bearing)]


def _scan(near: float, far: float) -> np.ndarray:
    scan = np.zeros(RAYS)
    scan[10], scan[11] = near, far
    return scan


def test_a_jump_of_exactly_max_jump_between_neighbouring_rays_splits_the_object():
    assert 0.45 - 0.25 == MAX_JUMP
    np.testing.assert_allclose(
        segment_objects(_scan(0.25, 0.45)), [_point(10, 0.25), _point(11, 0.45)], atol=1e-12
    )


def test_a_jump_just_below_max_jump_keeps_one_object_at_the_mean_hit_point():
    far = float(np.nextafter(0.45, 0.0))
    mean = np.mean([_point(10, 0.25), _point(11, far)], axis=0)
    np.testing.assert_allclose(segment_objects(_scan(0.25, far)), [mean], atol=1e-12)
