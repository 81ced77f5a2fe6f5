"""The corrected estimator's bearing association by hand: a current neighbor keeps the first
(nearest) previous track it is given, even when another previous track is also within the
tolerance and still free (baselines/thesis/estimator.py ``_associate``)."""

from __future__ import annotations

import numpy as np

from baselines.thesis.estimator import _associate


def test_a_matched_neighbor_is_not_taken_over_by_a_later_free_track() -> None:
    # bearing differences, nearest first: (cur 0, prev 0) 0.0, (cur 0, prev 1) 0.1,
    # (cur 1, prev 1) 0.15, (cur 1, prev 0) 0.25: current 0 keeps track 0, current 1 gets 1
    previous = np.array([0.0, 0.1])
    current = np.array([0.0, 0.25])
    np.testing.assert_array_equal(_associate(previous, current, 0.35), [0, 1])
    # the same with the tracks listed the other way round
    np.testing.assert_array_equal(_associate(previous[::-1].copy(), current, 0.35), [1, 0])


def test_three_tracks_each_current_neighbor_once() -> None:
    # (cur 0, prev 0) 0.0; (cur 0, prev 1) 0.05 skipped (cur 0 matched); (cur 1, prev 1) 0.05;
    # (cur 2, prev 2) 0.1; every other pair uses a matched neighbor or a used track
    previous = np.array([1.0, 1.05, 1.3])
    current = np.array([1.0, 1.1, 1.2])
    out = _associate(previous, current, 0.35)
    assert out.dtype == np.int64
    np.testing.assert_array_equal(out, [0, 1, 2])
