"""Gradient law, saturation and anti-shake dead zone (Algorithm 7) on hand-worked numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.thesis.gradient import (
    DeadZoneMemory,
    GradientLaw,
    formation_errors,
    gradient_velocity,
    limit,
)
from baselines.thesis.perception import Neighbors


def nbrs(*pairs: tuple[float, float]) -> Neighbors:
    """Neighbors from (distance m, bearing rad) pairs."""
    d = np.array([p[0] for p in pairs], dtype=float)
    b = np.array([p[1] for p in pairs], dtype=float)
    return Neighbors.from_polar(d, b, np.zeros(len(pairs), dtype=int))


def test_one_neighbor_too_far_moves_towards_it():
    # distance 1.0, d = 0.8: e = 0.2; u = 0.5 * 0.2 * (cos 60, sin 60) = (0.05, 0.0866)
    law = GradientLaw()
    u, e = law(nbrs((1.0, math.pi / 3)), 0.8, DeadZoneMemory())
    np.testing.assert_allclose(e, [0.2])
    np.testing.assert_allclose(u, [0.05, 0.1 * math.sqrt(3) / 2], atol=1e-12)


def test_one_neighbor_too_close_moves_away():
    # distance 0.6 straight ahead, d = 0.8: u = 0.5 * (-0.2) * (1, 0) = (-0.1, 0)
    u, e = GradientLaw()(nbrs((0.6, 0.0)), 0.8, DeadZoneMemory())
    np.testing.assert_allclose(e, [-0.2])
    np.testing.assert_allclose(u, [-0.1, 0.0], atol=1e-12)


def test_two_neighbors_hand_worked():
    # ahead at 1.0 (e = 0.2) and left at 0.6 (e = -0.2): u = 0.5 * (0.2, -0.2) = (0.1, -0.1)
    u = gradient_velocity(nbrs((1.0, 0.0), (0.6, math.pi / 2)), np.array([0.2, -0.2]), c=0.5)
    np.testing.assert_allclose(u, [0.1, -0.1], atol=1e-12)
    # opposite neighbors with equal errors cancel
    u = gradient_velocity(nbrs((1.0, 0.0), (1.0, -math.pi)), np.array([0.2, 0.2]), c=0.5)
    np.testing.assert_allclose(u, [0.0, 0.0], atol=1e-12)


def test_gain_scales_linearly():
    n = nbrs((1.1, 0.4), (0.7, -2.0))
    e = formation_errors(n, 0.9)
    np.testing.assert_allclose(gradient_velocity(n, e, c=1.5), 3 * gradient_velocity(n, e, c=0.5))


def test_no_neighbor_commands_zero_and_is_remembered():
    memory = DeadZoneMemory(u_prev=np.array([0.1, -0.1]), u_prev2=np.array([0.05, 0.05]))
    u, e = GradientLaw()(Neighbors.empty(), 0.8, memory)
    np.testing.assert_array_equal(u, [0.0, 0.0])
    assert e.shape == (0,)
    np.testing.assert_array_equal(memory.u_prev, [0.0, 0.0])
    np.testing.assert_array_equal(memory.u_prev2, [0.1, -0.1])


def test_saturation_per_component():
    memory = DeadZoneMemory()
    np.testing.assert_allclose(limit(np.array([0.35, -0.5]), memory), [0.2, -0.2])
    # distance 1.2 ahead, d = 0.5: raw u = 0.5 * 0.7 = 0.35 -> 0.2; y untouched (dead zone: 0)
    u, _ = GradientLaw()(nbrs((1.2, 0.0)), 0.5, DeadZoneMemory())
    np.testing.assert_allclose(u, [0.2, 0.0], atol=1e-12)


def test_clipped_component_ignores_dead_zone():
    # raw 0.25 with memory -0.2, -0.05: the sum 0.0 is inside the dead zone, but the component
    # is clipped, so it saturates to 0.2 instead of being zeroed.
    memory = DeadZoneMemory(u_prev=np.array([-0.2, -0.2]), u_prev2=np.array([-0.05, -0.05]))
    np.testing.assert_allclose(limit(np.array([0.25, 0.24]), memory), [0.2, 0.2])
    # at exactly v_max the component is "within the clip" and the dead zone applies
    memory = DeadZoneMemory(u_prev=np.array([-0.2, 0.0]), u_prev2=np.array([0.0, 0.0]))
    np.testing.assert_allclose(limit(np.array([0.2, 0.2]), memory, v_max=0.2), [0.0, 0.2])


def test_dead_zone_sequence_uses_output_commands():
    # x component, v_min = 0.02, memory starts at zero:
    #   step 1: raw  0.05, sum  0.05 + 0    + 0     =  0.05 -> keep  0.05
    #   step 2: raw -0.04, sum -0.04 + 0.05 + 0     =  0.01 -> zero
    #   step 3: raw -0.04, sum -0.04 + 0    + 0.05  =  0.01 -> zero
    #           (with raw commands in memory it would be -0.04 - 0.04 + 0.05 = -0.03: keep)
    #   step 4: raw -0.04, sum -0.04 + 0    + 0     = -0.04 -> keep -0.04
    # y component: raw 0.015 every step: |0.015| < 0.02 -> zero every time
    memory = DeadZoneMemory()
    outputs = [
        limit(np.array([raw, 0.015]), memory, v_max=0.2, v_min=0.02) for raw in (0.05, -0.04, -0.04, -0.04)
    ]
    np.testing.assert_allclose(outputs, [[0.05, 0.0], [0.0, 0.0], [0.0, 0.0], [-0.04, 0.0]], atol=1e-15)
    np.testing.assert_allclose(memory.u_prev, [-0.04, 0.0])
    np.testing.assert_allclose(memory.u_prev2, [0.0, 0.0])


def test_dead_zone_inequalities_are_strict():
    # sum exactly +-v_min is outside the dead zone (values exact in binary)
    np.testing.assert_array_equal(
        limit(np.array([0.25, -0.25]), DeadZoneMemory(), v_max=1.0, v_min=0.25), [0.25, -0.25]
    )
    np.testing.assert_array_equal(
        limit(np.array([0.125, -0.125]), DeadZoneMemory(), v_max=1.0, v_min=0.25), [0.0, 0.0]
    )


def test_v_min_zero_disables_dead_zone():
    memory = DeadZoneMemory()
    np.testing.assert_array_equal(limit(np.array([1e-4, -1e-9]), memory, v_min=0.0), [1e-4, -1e-9])
    np.testing.assert_array_equal(limit(np.array([0.0, 0.0]), memory, v_min=0.0), [0.0, 0.0])


def test_parameter_validation():
    with pytest.raises(ValueError, match=r"v_max must be > 0 m/s, got 0\.0"):
        GradientLaw(v_max=0.0)
    with pytest.raises(ValueError, match=r"v_min must be >= 0 m/s .*got -0\.1"):
        GradientLaw(v_min=-0.1)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.25, 1.2), st.floats(-math.pi, math.pi, exclude_max=True)),
        min_size=1,
        max_size=6,
    ),
    st.floats(0.3, 1.1),
    st.floats(0.1, 2.0),
)
def test_gradient_matches_independent_sum(pairs, d, c):
    n = nbrs(*pairs)
    e = formation_errors(n, d)
    expected = np.zeros(2)
    for dist, bearing in pairs:
        expected += c * (dist - d) * np.array([math.cos(bearing), math.sin(bearing)])
    np.testing.assert_allclose(gradient_velocity(n, e, c), expected, atol=1e-12)
