"""``to_readings`` on hand-worked distances (formation_env/sensors/lidar.py): the documented
order range noise -> quantisation -> range limits -> dropout, inclusive range limits,
``no_return`` for misses and invalid readings, float32 output, the caller's array untouched,
and the refusal of a noisy spec without a generator. A stand-in generator whose normal draws
are all +1 (and whose uniform draws are given) makes the noisy path exact:
``r + (noise_std + noise_rel * r)``."""

from __future__ import annotations

import re

import numpy as np
import pytest

from formation_env.sensors.lidar import to_readings
from formation_env.sim.specs import LidarSpec

INF = np.inf


class _Draws:
    """A generator whose standard normals are all ``normal`` and whose uniforms are ``uniform``."""

    def __init__(self, normal=1.0, uniform=None):
        self.normal, self.uniform = normal, uniform

    def standard_normal(self, shape):
        return np.full(shape, self.normal)

    def random(self, shape):
        return np.broadcast_to(np.asarray(self.uniform, dtype=np.float64), shape).copy()


@pytest.mark.parametrize("backend", [None, "numpy", "auto"])  # None: the default, "auto"
def test_an_ideal_sensor_keeps_readings_within_the_inclusive_limits(backend):
    spec = LidarSpec(range_min=0.2, range_max=5.0, no_return=-1.0)
    distances = np.array([[0.1, 0.2, 3.0, 5.0, 5.1, INF], [0.19999, 0.0, 1.0, 4.99999, 5.00001, 12.0]])
    before = distances.copy()
    out = to_readings(distances, spec) if backend is None else to_readings(distances, spec, backend=backend)
    assert out.dtype == np.float32 and out.shape == (2, 6)
    np.testing.assert_array_equal(
        out,
        np.array([[-1.0, 0.2, 3.0, 5.0, -1.0, -1.0], [-1.0, -1.0, 1.0, 4.99999, -1.0, -1.0]], np.float32),
    )
    np.testing.assert_array_equal(distances, before)


def test_quantisation_alone_needs_no_generator_and_is_range_checked_after_rounding():
    spec = LidarSpec(range_min=0.2, range_max=5.0, resolution=0.1)
    distances = np.array([[1.234, 0.149, 0.151, 5.04, 5.06, INF, 0.25]])
    before = distances.copy()
    out = to_readings(distances, spec)  # rng None: quantisation is not random
    # 0.149 -> 0.1 < 0.2 (lost), 0.151 -> 0.2 (kept), 5.04 -> 5.0 (kept), 5.06 -> 5.1 (lost)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out[0], [1.2, 0.0, 0.2, 5.0, 0.0, 0.0, 0.2], atol=1e-6)
    np.testing.assert_array_equal(distances, before)


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        # sigma = noise_std + noise_rel * r, one +1 draw per ray
        ({"noise_std": 0.1}, [1.1, 2.1, 0.0, 0.0, 0.3]),
        ({"noise_rel": 0.1}, [1.1, 2.2, 0.0, 0.0, 0.22]),
        ({"noise_std": 0.1, "noise_rel": 0.1}, [1.2, 2.3, 0.0, 0.0, 0.32]),
    ],
)
def test_range_noise_is_absolute_plus_proportional_and_misses_stay_misses(fields, expected):
    spec = LidarSpec(range_min=0.15, range_max=5.0, **fields)
    distances = np.array([[1.0, 2.0, INF, 4.95, 0.2]])  # 4.95 + noise leaves the range
    if "noise_rel" in fields:
        distances[0, 3] = 4.7  # 4.7 * 1.1 = 5.17 and 4.7 + 0.1 + 0.47: out of range too
    out = to_readings(distances, spec, _Draws())
    assert out.dtype == np.float32 and np.isfinite(out).all()
    np.testing.assert_allclose(out[0], expected, atol=1e-6)
    # a -1 draw brings 0.2 m below range_min 0.15 for the absolute term
    low = to_readings(np.array([[0.2, 1.0]]), spec, _Draws(normal=-1.0))
    sigma = fields.get("noise_std", 0.0) + fields.get("noise_rel", 0.0) * np.array([0.2, 1.0])
    reading = np.array([0.2, 1.0]) - sigma
    np.testing.assert_allclose(low[0], np.where(reading >= 0.15, reading, 0.0), atol=1e-6)


def test_noise_then_quantisation_then_limits():
    spec = LidarSpec(noise_std=0.04, resolution=0.1, range_min=0.3, range_max=2.0)
    # 0.23 + 0.04 = 0.27 -> 0.3 (kept: limits apply after rounding); 1.93 + 0.04 -> 2.0 (kept);
    # 2.02 + 0.04 = 2.06 -> 2.1 (lost)
    out = to_readings(np.array([[0.23, 1.93, 2.02]]), spec, _Draws())
    np.testing.assert_allclose(out[0], [0.3, 2.0, 0.0], atol=1e-6)


def test_dropout_loses_a_valid_return_when_its_uniform_draw_is_below_the_probability():
    spec = LidarSpec(dropout=0.3, no_return=-2.0)
    distances = np.array([[1.0, 1.0, 1.0, INF, 20.0]])
    out = to_readings(distances, spec, _Draws(uniform=[0.29, 0.3, 0.9, 0.9, 0.9]))
    # 0.29 < 0.3: lost; 0.3 is not below 0.3: kept; the miss and the out-of-range stay lost
    np.testing.assert_array_equal(out[0], np.array([-2.0, 1.0, 1.0, -2.0, -2.0], np.float32))
    assert out.dtype == np.float32
    everything = to_readings(np.ones((3, 4)), LidarSpec(dropout=1.0), np.random.default_rng(0))
    np.testing.assert_array_equal(everything, np.zeros((3, 4), np.float32))


@pytest.mark.parametrize("fields", [{"noise_std": 0.01}, {"noise_rel": 0.01}, {"dropout": 0.1}])
def test_a_noisy_spec_without_a_generator_is_refused(fields):
    message = "lidar: a noisy sensor spec needs a numpy Generator (rng)"
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        to_readings(np.ones((1, 3)), LidarSpec(**fields))
