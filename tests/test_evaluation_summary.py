"""The formation evaluator's per-episode summary and its aggregate, on hand-built metrics
(``baselines/learned/evaluation.py``): the numbers behind every eval.json and README row."""

import pytest

from baselines.learned.evaluation import _aggregate, _episode_summary


def _metrics(steady, collisions, resettling, settling=1.2, final=0.03):
    return {
        "settling_time": settling,
        "steady_state": {"rms_error": steady},
        "final_max_abs_error": final,
        "collisions": {"total": collisions},
        "events": [{"type": "spawn", "resettling_time": t} for t in resettling],
    }


def test_an_episode_summary_keeps_the_measures_and_counts_the_events_re_settled():
    row = _episode_summary(_metrics(0.015, 3, [0.8, None, 1.4]))
    assert row == {
        "settling_time": 1.2,
        "steady_rms": 0.015,
        "final_max_abs_error": 0.03,
        "collisions": 3,
        "events": 3,
        "resettled": 2,
        "resettling_times": [0.8, None, 1.4],
    }


def test_an_episode_without_sections_summarises_to_none_and_zero():
    row = _episode_summary({"events": None})
    assert row["steady_rms"] is None and row["collisions"] is None and row["final_max_abs_error"] is None
    assert (row["events"], row["resettled"], row["resettling_times"]) == (0, 0, [])


def test_the_aggregate_by_hand():
    rows = [
        _episode_summary(_metrics(0.010, 0, [0.5, None])),
        _episode_summary(_metrics(0.030, 4, [1.5], settling=None)),
        _episode_summary(_metrics(None, 1, [])),
    ]
    summary = _aggregate(rows)
    assert summary["episodes"] == 3
    assert summary["steady_rms_mean"] == pytest.approx(0.020)  # the episode without one left out
    assert summary["settling_time_mean"] == pytest.approx(1.2)
    assert summary["collision_steps_mean"] == pytest.approx(5 / 3)
    assert summary["episodes_with_collisions"] == 2  # 4 steps and 1 step: two episodes
    assert (summary["events"], summary["resettled"]) == (3, 2)
    assert summary["resettling_time_median"] == pytest.approx(1.0)  # median of 0.5 and 1.5


def test_an_aggregate_of_episodes_without_measures_is_none():
    summary = _aggregate([_episode_summary({})])
    assert summary["steady_rms_mean"] is None and summary["resettling_time_median"] is None
    assert summary["episodes_with_collisions"] == 0
