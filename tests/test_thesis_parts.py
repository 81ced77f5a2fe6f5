"""Small parts of the thesis baseline by hand: the corrected estimator's bearing association
and the common-heading refusal's message (baselines/thesis/estimator.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.thesis.estimator import _associate, check_common_heading
from formation_env.config import ConfigError


def test_association_wraps_bearings_across_pi() -> None:
    previous = np.array([3.1, 0.0])
    current = np.array([-3.1, 0.2, 1.5])  # 0.083 rad from 3.1 across the cut; 0.2 from 0; none
    np.testing.assert_array_equal(_associate(previous, current, 0.35), [0, 1, -1])
    np.testing.assert_array_equal(_associate(previous, current, 0.15), [0, -1, -1])


def test_association_is_greedy_nearest_first_and_one_to_one() -> None:
    previous = np.array([0.0])
    np.testing.assert_array_equal(_associate(previous, np.array([0.1, 0.05]), 0.35), [-1, 0])
    previous = np.array([0.0, 0.3])
    # 0.12 is nearest to 0.0 (0.12) but 0.0 goes to 0.02 first; 0.12 then takes 0.3 (0.18 away)
    np.testing.assert_array_equal(_associate(previous, np.array([0.12, 0.02]), 0.35), [1, 0])
    assert _associate(np.zeros(0), np.array([1.0]), 0.35).tolist() == [-1]
    assert _associate(np.array([1.0]), np.zeros(0), 0.35).shape == (0,)


def test_every_robot_off_the_common_heading_is_listed() -> None:
    headings = {"nexus_1": 0.0, "nexus_2": 0.5, "nexus_3": 2 * math.pi, "nexus_4": 1.0, "nexus_5": -2.0}
    with pytest.raises(ConfigError) as exc:
        check_common_heading(headings, "corrected")
    assert exc.value.problems == [
        (
            "policy.options.estimator",
            "the mismatch estimator ('corrected') needs every robot to share one heading; "
            "nexus_2 (0.5 rad), nexus_4 (1 rad) and nexus_5 (-2 rad) differ from nexus_1 (0 rad)",
        )
    ]
    with pytest.raises(
        ConfigError, match=r"the mismatch estimator needs .* nexus_2 \(0\.5 rad\) differs from"
    ):
        check_common_heading({"nexus_1": 0.0, "nexus_2": 0.5})
    check_common_heading({})


def test_the_controller_acts_on_nobody_after_everyone_left() -> None:
    from baselines import ThesisController

    scan = np.zeros(360, np.float32)
    scan[269:272] = 1.0  # one neighbor at +pi/2, 1 m
    policy = ThesisController(0.8, backend="numpy")
    first = policy.act({"nexus_1": scan})
    assert first["nexus_1"][1] > 0  # too far: towards it
    assert policy.act({}) == {}
    again = policy.act({"nexus_1": scan})  # back: a fresh memory, the first command again
    np.testing.assert_array_equal(again["nexus_1"], first["nexus_1"])
