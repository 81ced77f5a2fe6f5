"""A benchmark cell's row from one episode's metrics (``experiments.benchmark.cells.cell_row``):
every column of ``docs/metrics.md`` ("Benchmark cells") worked out by hand from a metrics
dict whose fields all differ, so each column is seen to come from its own field; undefined
(None, NaN) values empty; a row run by :func:`run_cell` carries the cell's identity.
"""

from __future__ import annotations

import math

import pytest

from formation_env.experiments.benchmark import cells
from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS, cell_row

NAN = float("nan")


def _metrics() -> dict:
    return {
        "settling_time": 7.5,
        "final_max_abs_error": 0.012,
        "steady_state": {"rms_error": 0.004, "max_abs_error": 0.009, "mean_error": -0.001},
        "collisions": {"total": 0},
        "rigidity": {"rigid": True},
        "separation": {"min_gap": 0.21},
        "centroid": {"drift_speed": 0.0031, "angular_velocity": 0.5},
        "effort": {"total": 2.75},
        "events": [
            {  # re-settled after 2 s; the others moved up to 0.05 m; their edges up to 0.08 m
                "executed": True,
                "resettling_time": 2.0,
                "formation_max_displacement": {"nexus_1": 0.05, "nexus_2": 0.01},
                "peak_abs_error_neighbor_edges": 0.08,
                "peak_abs_error_remote_edges": 0.02,
                "peak_abs_error_agent_edges": 9.0,  # the event robot's own edges do not count
            },
            {  # re-settled after 5 s; moved 0.4 m; only remote edges, 0.03 m
                "resettling_time": 5.0,
                "formation_max_displacement": {"nexus_3": 0.4},
                "peak_abs_error_neighbor_edges": None,
                "peak_abs_error_remote_edges": 0.03,
            },
            {  # never re-settled; nobody else to move; no other edges
                "executed": True,
                "resettling_time": NAN,
                "formation_max_displacement": {},
                "peak_abs_error_neighbor_edges": NAN,
                "peak_abs_error_remote_edges": None,
            },
        ],
    }


def test_every_column_comes_from_its_own_field():
    row = cell_row(_metrics())
    assert list(row) == list(METRICS)
    assert row == {
        "success": 1,
        "settling_time": 7.5,
        "steady_rms_error": 0.004,
        "steady_max_abs_error": 0.009,
        "final_max_abs_error": 0.012,
        "collisions": 0,
        "min_gap": 0.21,
        "drift_speed": 0.0031,
        "effort": 2.75,
        "events": 3,
        "events_missed": 0,
        "events_resettled": 2,
        "resettling_time": 3.5,  # mean of 2 and 5 s, the NaN left out
        "peak_displacement": 0.4,
        "peak_edge_error": 0.08,
    }


def test_missed_events_count_apart_and_fail_the_cell():
    metrics = _metrics()
    metrics["events"].append(
        {"executed": False, "resettling_time": 1.0, "formation_max_displacement": {"x": 9.0}}
    )
    row = cell_row(metrics)
    assert row["success"] == 0 and row["events_missed"] == 1 and row["events"] == 3
    assert row["resettling_time"] == 3.5 and row["peak_displacement"] == 0.4  # not from the missed one


def test_undefined_fields_are_empty():
    metrics = {
        "settling_time": None,
        "final_max_abs_error": NAN,
        "steady_state": {"rms_error": math.inf, "max_abs_error": None},
        "separation": {"min_gap": None},
        "centroid": {"drift_speed": NAN},
        "effort": {},
        "events": [{"executed": True, "resettling_time": None}],
    }
    row = cell_row(metrics)
    for name in (
        "settling_time",
        "steady_rms_error",
        "steady_max_abs_error",
        "final_max_abs_error",
        "min_gap",
        "drift_speed",
        "effort",
        "resettling_time",
        "peak_displacement",
        "peak_edge_error",
    ):
        assert row[name] is None, name
    assert row["success"] == 0 and row["collisions"] == 0
    assert row["events"] == 1 and row["events_resettled"] == 0
    empty = cell_row({})
    assert empty["success"] == 0 and empty["events"] == 0 and empty["settling_time"] is None


def test_a_run_cell_row_leads_with_the_cells_identity(monkeypatch):
    class _Env:
        def __init__(self, config, num_threads=None):
            self.threads = num_threads

        def close(self):
            pass

    monkeypatch.setattr(cells, "FormationParallelEnv", _Env)
    monkeypatch.setattr(cells, "build_policy", lambda spec, options, env: object())
    monkeypatch.setattr(cells, "run_episode", lambda env, policy, seed, perception=True: "recording")
    monkeypatch.setattr(cells, "compute_metrics", lambda recording: _metrics())
    cell = cells.Cell("thesis:v_min=0.02", "thesis", {"v_min": 0.02}, "square", None, 4, "k" * 64)
    row = cells.run_cell(cell)
    assert list(row) == list(ROW_FIELDS)
    assert row["policy"] == "thesis:v_min=0.02" and row["scenario"] == "square"
    assert row["seed"] == 4 and row["key"] == "k" * 64
    assert row["drift_speed"] == pytest.approx(0.0031)
