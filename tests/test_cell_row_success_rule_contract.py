"""The success rule and the coercions of a benchmark cell's row (``benchmark.cells.cell_row``).

Pins (``docs/metrics.md``, "Benchmark cells", and the module docstring): ``success`` is 1
exactly when every scheduled event happened, the final sensing graph is rigid, the steady
max ``|e|`` is at most 0.05 m (the boundary itself succeeds) and no robot collided, and 0 when
any one of them fails or is unknown; ``success``, ``collisions`` and the event counts are
ints; sections given as ``None`` count as absent; entries of ``events`` that are not records
are no events at all; the event columns take the mean / the largest value over the executed
events. Every expected value is worked out by hand.
"""

from __future__ import annotations

import pytest

from formation_env.experiments.benchmark.cells import TOLERANCE, cell_row


def _good() -> dict:
    """A successful episode: no events, rigid, steady max |e| 0.01 m, no collision."""
    return {
        "steady_state": {"rms_error": 0.005, "max_abs_error": 0.01},
        "collisions": {"total": 0},
        "rigidity": {"rigid": True},
        "events": [],
    }


def test_the_documented_tolerance_is_five_centimetres():
    assert TOLERANCE == 0.05


def test_a_good_episode_succeeds_with_an_int_one():
    row = cell_row(_good())
    assert row["success"] == 1 and type(row["success"]) is int
    assert (row["events"], row["events_missed"], row["events_resettled"]) == (0, 0, 0)
    assert row["resettling_time"] is None and row["peak_displacement"] is None
    assert row["peak_edge_error"] is None


@pytest.mark.parametrize(("max_abs", "success"), [(0.05, 1), (0.0499, 1), (0.0501, 0), (0.5, 0), (0.0, 1)])
def test_the_steady_max_error_may_reach_the_tolerance_but_not_exceed_it(max_abs, success):
    metrics = _good()
    metrics["steady_state"]["max_abs_error"] = max_abs
    row = cell_row(metrics)
    assert row["success"] == success and type(row["success"]) is int
    assert row["steady_max_abs_error"] == max_abs


@pytest.mark.parametrize(
    "spoil",
    [
        {"collisions": {"total": 1}},
        {"rigidity": {"rigid": False}},
        {"rigidity": None},
        {"rigidity": {}},
        {"steady_state": {"rms_error": 0.005, "max_abs_error": None}},
        {"steady_state": {"rms_error": 0.005, "max_abs_error": float("nan")}},
        {"steady_state": None},
        {"events": [{"executed": False}]},
    ],
)
def test_any_one_condition_failing_or_unknown_fails_the_cell(spoil):
    assert cell_row({**_good(), **spoil})["success"] == 0


def test_collisions_are_an_int_count_and_zero_when_unknown():
    assert cell_row({**_good(), "collisions": {"total": 3.0}})["collisions"] == 3
    assert type(cell_row({**_good(), "collisions": {"total": 3.0}})["collisions"]) is int
    for unknown in ({"total": None}, {}, None):
        row = cell_row({**_good(), "collisions": unknown})
        assert row["collisions"] == 0 and type(row["collisions"]) is int


def test_sections_given_as_none_are_absent():
    row = cell_row(
        {
            "steady_state": None,
            "collisions": None,
            "rigidity": None,
            "separation": None,
            "centroid": None,
            "effort": None,
            "events": None,
        }
    )
    assert row["success"] == 0 and row["events"] == 0
    assert row["min_gap"] is None and row["drift_speed"] is None and row["effort"] is None
    assert row["steady_rms_error"] is None and row["steady_max_abs_error"] is None


def test_numbers_are_floats_from_their_sections():
    row = cell_row(
        {
            **_good(),
            "settling_time": 3,
            "final_max_abs_error": 0.25,
            "separation": {"min_gap": 1},
            "centroid": {"drift_speed": 0.5},
            "effort": {"total": 2},
        }
    )
    assert row["settling_time"] == 3.0 and type(row["settling_time"]) is float
    assert row["min_gap"] == 1.0 and type(row["min_gap"]) is float
    assert row["effort"] == 2.0 and type(row["effort"]) is float
    assert (row["final_max_abs_error"], row["drift_speed"]) == (0.25, 0.5)


def test_entries_of_events_that_are_not_records_are_no_events():
    metrics = {**_good(), "events": [None, "spawn", 3, {"executed": True, "resettling_time": 1.0}]}
    row = cell_row(metrics)
    assert (row["events"], row["events_missed"], row["events_resettled"]) == (1, 0, 1)
    assert row["success"] == 1


def test_event_columns_take_the_mean_and_the_largest_over_executed_events():
    events = [
        {
            "resettling_time": 1,
            "formation_max_displacement": {"nexus_1": 0.1, "nexus_2": 0.3},
            "peak_abs_error_neighbor_edges": 0.02,
            "peak_abs_error_remote_edges": 0.07,
        },
        {
            "executed": True,
            "resettling_time": 2,
            "formation_max_displacement": None,
            "peak_abs_error_neighbor_edges": 0.06,
        },
        {
            "executed": True,
            "resettling_time": 6,
            "formation_max_displacement": {"nexus_4": 0.2},
            "peak_abs_error_remote_edges": 0.01,
        },
        {"executed": True, "resettling_time": None},
        {  # missed: counted apart, none of its numbers used
            "executed": False,
            "resettling_time": 100.0,
            "formation_max_displacement": {"nexus_9": 9.0},
            "peak_abs_error_neighbor_edges": 9.0,
        },
    ]
    row = cell_row({**_good(), "events": events})
    assert (row["events"], row["events_missed"], row["events_resettled"]) == (4, 1, 3)
    assert row["resettling_time"] == pytest.approx(3.0)  # (1 + 2 + 6) / 3
    assert type(row["resettling_time"]) is float
    assert row["peak_displacement"] == pytest.approx(0.3)
    assert row["peak_edge_error"] == pytest.approx(0.07)
    assert row["success"] == 0  # the missed event


def test_negative_and_zero_values_are_kept():
    events = [
        {
            "resettling_time": 0.0,
            "formation_max_displacement": {"nexus_1": 0.0},
            "peak_abs_error_neighbor_edges": 0.0,
            "peak_abs_error_remote_edges": None,
        }
    ]
    row = cell_row({**_good(), "settling_time": 0.0, "events": events})
    assert row["settling_time"] == 0.0 and row["resettling_time"] == 0.0
    assert row["events_resettled"] == 1
    assert row["peak_displacement"] == 0.0 and row["peak_edge_error"] == 0.0
