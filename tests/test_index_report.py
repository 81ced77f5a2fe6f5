"""The reproduction's ``index.md`` text (:mod:`formation_env.experiments.report`) from metrics
written by hand: 3 significant digits, every ``n/a`` with its reason, ``|`` escaped in table
cells, out-of-date results marked, one row per event, the sections in order.

Every expected string here is worked out by hand from the metrics in this file (the field
meanings are those of ``docs/metrics.md``), not copied from the function's output.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from formation_env.experiments import report
from formation_env.experiments.report import render_index

# ---------------------------------------------------------------------- hand-built metrics
#: nexus_5 spawns at 20 s; its window is closed by the despawn at 31.7 s. No remote edges.
SPAWN = {
    "time": 20.0,
    "type": "spawn",
    "agent": "nexus_5",
    "executed": True,
    "window_end": 31.70000000000018,
    "window_closed_by": "next event",
    "neighbors": ["nexus_1", "nexus_2"],
    "peak_abs_error_agent_edges": 0.123456,
    "peak_abs_error_neighbor_edges": 0.0401,
    "peak_abs_error_remote_edges": None,
    "edge_counts": {"agent": 2, "neighbor": 3, "remote": 0},
    "resettling_time": 4.25,
    "incumbent_max_displacement": {"nexus_1": 0.01234, "nexus_2": 1e-13},
    "rigidity": {"rank": 7, "required": 7, "rigid": True, "n": 5, "edges": 8},
}
#: A scheduled exit of nexus_3 at 30 s that did not happen (the record's own type: skipped).
SKIPPED = {
    "time": 31.0,
    "type": "skipped",
    "agent": "nexus_3",
    "executed": False,
    "event": "exit",
    "due": 30.0,
    "reason": "blocked by nexus_4 | nexus_1",
    "window_end": math.nan,
    "window_closed_by": None,
    "neighbors": [],
    "peak_abs_error_agent_edges": math.nan,
    "peak_abs_error_neighbor_edges": math.nan,
    "peak_abs_error_remote_edges": math.nan,
    "edge_counts": {"agent": 0, "neighbor": 0, "remote": 0},
    "resettling_time": math.nan,
    "incumbent_max_displacement": {},
    "rigidity": None,
}
#: nexus_2 (scripted: no counted edges of its own, no neighbours) is removed at 31.7 s; the
#: formation does not re-settle before the run ends at 60 s.
DESPAWN = {
    "time": 31.70000000000018,
    "type": "despawn",
    "agent": "nexus_2",
    "executed": True,
    "window_end": 60.0,
    "window_closed_by": "end of run",
    "neighbors": [],
    "peak_abs_error_agent_edges": None,
    "peak_abs_error_neighbor_edges": None,
    "peak_abs_error_remote_edges": 0.0312,
    "edge_counts": {"agent": 0, "neighbor": 0, "remote": 4},
    "resettling_time": None,
    "incumbent_max_displacement": {},
    "rigidity": {"rank": 4, "required": 5, "rigid": False, "n": 4, "edges": 4},
}

ALPHA_CFG = SimpleNamespace(
    name="alpha", description="Four robots, one joins, one leaves.", reproduces="Fig. 13-15"
)
ALPHA = {
    "tol": 0.05,
    "window": 10.0,
    "t_start": 0.0,
    "t_end": 60.0,
    "settling_time": 12.34567,
    "settling_window_end": 20.0,
    "final_max_abs_error": 0.00456,
    "steady_state": {
        "window_start": 50.0,
        "rms_error": 0.001234,
        "max_abs_error": 0.0031,
        "mean_error": -0.0005,
        "perceived_rms_error": 0.002,
        "perceived_max_abs_error": 0.0042,
    },
    "events": [SPAWN, SKIPPED, DESPAWN],
    "centroid": {"drift_speed": 1e-14, "angular_velocity": 0.000123},
    "separation": {"min_gap": 0.21, "pair": ["nexus_1", "nexus_5"], "time": 20.5},
    "collisions": {"total": 0},
    "rigidity": {"rank": 5, "required": 5, "rigid": True, "n": 4, "edges": 5},
    "policy": {"name": "thesis", "options": {"v_min": 0.02}},
}
#: A short run with nothing counted: every number is n/a; its "thesis reports" holds a ``|``.
BETA_CFG = SimpleNamespace(name="beta", description="Two robots.", reproduces="Fig. 10 | Table 2")
BETA = {
    "tol": 0.05,
    "window": 10.0,
    "t_start": 0.0,
    "t_end": 5.0,
    "settling_time": None,
    "settling_window_end": 5.0,
    "final_max_abs_error": None,
    "steady_state": {
        "window_start": 0.0,
        "rms_error": None,
        "max_abs_error": None,
        "mean_error": None,
        "perceived_rms_error": None,
        "perceived_max_abs_error": None,
    },
    "events": [],
    "centroid": {"drift_speed": None, "angular_velocity": None},
    "separation": {"min_gap": None, "pair": None, "time": None},
    "collisions": {"total": 2},
    "rigidity": None,
    "policy": {"name": "gradient", "options": {}},
}
ABLATION_ROWS = [
    (
        "no estimator, dead zone on",
        {
            "window": 10.0,
            "centroid": {"drift_speed": 0.0123},
            "final_max_abs_error": 0.5,
            "separation": {"min_gap": 0.3},
        },
        None,
    ),
    (
        "corrected | x",
        {
            "window": 7.5,
            "centroid": {"drift_speed": None},
            "final_max_abs_error": None,
            "separation": {"min_gap": None},
        },
        "code (baselines) changed since the last run",
    ),
]

HEADER = """\
# Thesis reproduction

Generated by `formation-env reproduce`. Every number is a field of the experiment's
`metrics.json`, defined in formation_env's `docs/metrics.md`, to 3 significant digits.
Times are simulated seconds; errors are ground-truth edge errors
e_ij = |p_i - p_j| - mast_radius - d_i over the true sensing graph (m); the steady state
and the drift are over the last 10 s. Event types: spawn (appears and joins), approach
(appears under a scripted approach), join (approach done), exit (starts to be driven
out), exit_done (removed), despawn (removed at once).

| experiment | thesis reports | settling time (0.05 m) | re-settling after events \
| steady RMS / max \\|e\\| | drift speed | min gap | collisions |
|---|---|---|---|---|---|---|---|
"""

NA_STEADY = "n/a (no counted edges in the last 10 s)"
SPAWN_ROW = (
    "| spawn nexus_5 | 20 s | nexus_1, nexus_2 | 0.123 m | 0.0401 m "
    "| n/a (every edge touches nexus_5 or its neighbours) | 4.25 s | nexus_1 0.0123 m, nexus_2 0 m "
    "| 5 robots, 8 edges, rank 7 of 7: rigid |"
)
SKIPPED_ROW = (
    "| exit nexus_3 (not executed) | 30 s | blocked by nexus_4 \\| nexus_1 | - | - | - | - | - | - |"
)
DESPAWN_ROW = (
    "| despawn nexus_2 | 31.7 s | none "
    "| n/a (nexus_2 has no counted edges in the window; a scripted robot's edges do not count) "
    "| n/a (nexus_2 had no neighbours at the event) | 0.0312 m "
    "| n/a (did not re-settle before the end of the run, at 60 s) | no other robots "
    "| 4 robots, 4 edges, rank 4 of 5: not rigid |"
)
EVENT_TABLE_HEAD = [
    "Each event's window runs from the event to the next event or the end of the run.",
    "",
    "| event | at | neighbours | peak \\|e\\|: its own edges | its neighbours' other edges "
    "| elsewhere | re-settled after | incumbents moved (farthest) | graph at window end |",
    "|---|---|---|---|---|---|---|---|---|",
]


def _figures(name: str) -> list[str]:
    return [
        f"![perceived errors]({name}/perceived_errors.png)",
        f"![velocities]({name}/velocities.png)",
        f"![trajectories]({name}/trajectories.png)",
        f"![animation]({name}/animation.gif)",
    ]


# ---------------------------------------------------------------------- numbers
@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (None, "n/a (why)"),
        (math.nan, "n/a (why)"),
        (0.0, "0 m"),
        (1e-13, "0 m"),
        (-9.9e-13, "0 m"),
        (1e-12, "1e-12 m"),  # the threshold itself is printed
        (31.70000000000018, "31.7 m"),
        (0.012345, "0.0123 m"),
        (-0.0005, "-0.0005 m"),
        (12345.0, "1.23e+04 m"),
        (20.0, "20 m"),
        (12345, "12345 m"),  # an int is printed whole
        (0, "0 m"),
    ],
)
def test_fmt_three_significant_digits_or_na_with_the_reason(value, expected):
    assert report._fmt(value, " m", "why") == expected


def test_fmt_unit_is_appended_as_given():
    assert report._fmt(0.5, "", "x") == "0.5"
    assert report._fmt(2, " rad/s", "x") == "2 rad/s"
    assert report._fmt(1e-20, " s", "x") == "0 s"


def test_times_are_seconds_or_not_recorded():
    assert report._t(31.70000000000018) == "31.7 s"
    assert report._t(None) == "n/a (not recorded)"
    assert report._t(math.nan) == "n/a (not recorded)"


def test_cell_escapes_every_pipe():
    assert report._cell("a | b|c") == "a \\| b\\|c"
    assert report._cell("plain") == "plain"


def test_short_names_drop_the_nexus_prefix():
    assert report._short("nexus_12") == "12"
    assert report._short(None) == "-"


# ---------------------------------------------------------------------- per-event cells
def test_resettled_time_or_why_not():
    assert report._resettled(SPAWN) == "4.25 s"
    assert report._resettled(DESPAWN) == "n/a (did not re-settle before the end of the run, at 60 s)"
    closed = {**SPAWN, "resettling_time": None}
    assert report._resettled(closed) == "n/a (did not re-settle before the next event, at 31.7 s)"
    nothing = {**DESPAWN, "edge_counts": {"agent": 0, "neighbor": 0, "remote": 0}}
    assert report._resettled(nothing) == "n/a (no counted edges in the window)"


def test_resettled_without_edge_counts_gives_the_window_reason():
    event = {"resettling_time": None, "window_closed_by": "end of run", "window_end": 8.0}
    assert report._resettled(event) == "n/a (did not re-settle before the end of the run, at 8 s)"
    assert report._resettled({"resettling_time": None}) == (
        "n/a (did not re-settle before the end of the run, at n/a (not recorded))"
    )


def test_resettled_time_is_shown_even_with_no_counted_edges():
    event = {**SPAWN, "resettling_time": 0.0, "edge_counts": {"agent": 0, "neighbor": 0, "remote": 0}}
    assert report._resettled(event) == "0 s"


def test_peaks_by_edge_group_with_reasons():
    assert report._peaks(SPAWN) == [
        "0.123 m",
        "0.0401 m",
        "n/a (every edge touches nexus_5 or its neighbours)",
    ]
    assert report._peaks(DESPAWN) == [
        "n/a (nexus_2 has no counted edges in the window; a scripted robot's edges do not count)",
        "n/a (nexus_2 had no neighbours at the event)",
        "0.0312 m",
    ]


def test_peaks_of_a_robot_with_neighbours_but_no_other_edges():
    event = {**SPAWN, "peak_abs_error_neighbor_edges": math.nan}
    assert report._peaks(event)[1] == "n/a (its neighbours have no other counted edges)"


def test_peaks_without_an_agent_name_the_event_robot():
    event = {"agent": None, "neighbors": []}
    assert report._peaks(event) == [
        "n/a (the event robot has no counted edges in the window; a scripted robot's edges do not count)",
        "n/a (the event robot had no neighbours at the event)",
        "n/a (every edge touches the event robot or its neighbours)",
    ]


def test_graph_rigid_or_not_or_no_rows():
    assert report._graph({"rank": 7, "required": 7, "rigid": True, "n": 5, "edges": 8}) == (
        "5 robots, 8 edges, rank 7 of 7: rigid"
    )
    assert report._graph({"rank": 2, "required": 3, "rigid": False, "n": 3, "edges": 2}) == (
        "3 robots, 2 edges, rank 2 of 3: not rigid"
    )
    assert report._graph(None) == "n/a (no rows)"


def test_moved_lists_each_incumbent_in_order():
    assert report._moved(SPAWN) == "nexus_1 0.0123 m, nexus_2 0 m"
    assert report._moved({"incumbent_max_displacement": {"nexus_4": None}}) == "nexus_4 n/a (unknown)"
    assert report._moved(DESPAWN) == "no other robots"
    assert report._moved({}) == "no other robots"
    assert report._moved({"incumbent_max_displacement": None}) == "no other robots"


# ---------------------------------------------------------------------- per-experiment summaries
def test_settling_time_or_the_window_it_missed():
    assert report._settling(ALPHA) == "12.3 s"
    assert report._settling(BETA) == "n/a (did not settle before the end of the run, at 5 s)"
    before_event = {"settling_time": None, "settling_window_end": 20.0, "t_end": 60.0}
    assert report._settling(before_event) == "n/a (did not settle before the first event, at 20 s)"
    assert report._settling({"settling_time": None, "settling_window_end": None}) == "n/a (empty run)"
    assert report._settling({}) == "n/a (empty run)"


def test_resettling_summarizes_the_changes_only():
    assert report._resettling(ALPHA) == (
        "spawn 5 at 20 s: 4.25 s, despawn 2 at 31.7 s: "
        "n/a (did not re-settle before the end of the run, at 60 s)"
    )
    assert report._resettling({"events": [SKIPPED]}) == "no joins or removals"
    approach = {**SPAWN, "type": "approach"}
    assert report._resettling({"events": [approach]}) == "no joins or removals"
    assert report._resettling({"events": []}) == "no events"
    assert report._resettling({}) == "no events"


@pytest.mark.parametrize("kind", ["spawn", "join", "despawn", "exit_done"])
def test_every_change_of_the_formation_is_summarized(kind):
    event = {**SPAWN, "type": kind, "agent": "nexus_7", "time": 3.5}
    assert report._resettling({"events": [event]}) == f"{kind} 7 at 3.5 s: 4.25 s"


def test_resettling_of_an_event_without_agent():
    event = {**SPAWN, "agent": None}
    assert report._resettling({"events": [event]}) == "spawn - at 20 s: 4.25 s"


def test_steady_why_names_the_window():
    assert report._steady_why({"window": 10.0}) == "no counted edges in the last 10 s"
    assert report._steady_why({}) == "no counted edges in the last n/a (not recorded)"


# ---------------------------------------------------------------------- the event table
def test_event_table_one_row_per_event_in_order():
    assert report._event_table(ALPHA) == [*EVENT_TABLE_HEAD, SPAWN_ROW, SKIPPED_ROW, DESPAWN_ROW]


def test_event_table_without_events():
    assert report._event_table(BETA) == ["No events."]
    assert report._event_table({}) == ["No events."]


def test_not_executed_event_falls_back_to_its_type_and_time():
    event = {"time": 12.5, "type": "spawn_failed", "agent": None, "executed": False}
    assert report._event_table({"events": [event]})[-1] == (
        "| spawn_failed (not executed) | 12.5 s |  | - | - | - | - | - | - |"
    )


def test_an_event_without_executed_flag_is_measured():
    event = {k: v for k, v in SPAWN.items() if k != "executed"}
    assert report._event_table({"events": [event]})[-1] == SPAWN_ROW


# ---------------------------------------------------------------------- the whole page
ALPHA_SUMMARY = (
    "| [alpha](#alpha) | Fig. 13-15 | 12.3 s | spawn 5 at 20 s: 4.25 s, despawn 2 at 31.7 s: "
    "n/a (did not re-settle before the end of the run, at 60 s) | 0.00123 m / 0.0031 m | 0 m/s "
    "| 0.21 m | 0 |"
)
BETA_SUMMARY = (
    "| [beta](#beta) (out of date) | Fig. 10 \\| Table 2 "
    "| n/a (did not settle before the end of the run, at 5 s) | no events "
    f"| {NA_STEADY} / {NA_STEADY} | {NA_STEADY} | n/a (never two robots at once) | 2 |"
)
ABLATION_TABLE = [
    "",
    "## Estimator ablation (estimator_mismatch)",
    "",
    "| variant | steady drift speed of the centroid | final max \\|e\\| | min gap |",
    "|---|---|---|---|",
    "| no estimator, dead zone on | 0.0123 m/s | 0.5 m | 0.3 m |",
    "| corrected \\| x (out of date) | n/a (no counted edges in the last 7.5 s) "
    "| n/a (no counted edges at the end) | n/a (never two robots at once) |",
]
ALPHA_SECTION = [
    "",
    "## alpha",
    "",
    'Four robots, one joins, one leaves. Reproduces Fig. 13-15. Policy: `thesis` {"v_min": 0.02}.',
    "",
    "* Settling time (max |e| <= 0.05 m from t = 0 s until 20 s): 12.3 s",
    "* Steady state (t = 50 s to 60 s): RMS e 0.00123 m, max |e| 0.0031 m, mean e -0.0005 m; "
    "as the robots perceive it: RMS 0.002 m, max |e| 0.0042 m",
    "* Centroid drift speed (t = 50 s to 60 s): 0 m/s; rotation 0.000123 rad/s",
    "* Final sensing graph (t = 60 s): 4 robots, 5 edges, rank 5 of 5: rigid",
    "* Min gap 0.21 m (nexus_1 and nexus_5 at t = 20.5 s); 0 collisions",
    "",
    *EVENT_TABLE_HEAD,
    SPAWN_ROW,
    SKIPPED_ROW,
    DESPAWN_ROW,
    "",
    *_figures("alpha"),
]
BETA_SECTION = [
    "",
    "## beta",
    "",
    "**Out of date**: config changed since the last run; run `formation-env reproduce --only beta`.",
    "",
    "Two robots. Reproduces Fig. 10 | Table 2. Policy: `gradient` {}.",
    "",
    "* Settling time (max |e| <= 0.05 m from t = 0 s until 5 s): "
    "n/a (did not settle before the end of the run, at 5 s)",
    f"* Steady state (t = 0 s to 5 s): RMS e {NA_STEADY}, max |e| {NA_STEADY}, mean e {NA_STEADY}; "
    "as the robots perceive it: RMS n/a (no perception recorded), max |e| n/a (no perception recorded)",
    f"* Centroid drift speed (t = 0 s to 5 s): {NA_STEADY}; rotation {NA_STEADY}",
    "* Final sensing graph (t = 5 s): n/a (no rows)",
    "* Min gap n/a (never two robots at once); 2 collisions",
    "",
    "No events.",
    "",
    *_figures("beta"),
]


def test_index_page_golden():
    text = render_index(
        [(ALPHA_CFG, ALPHA, None), (BETA_CFG, BETA, "config changed since the last run")],
        ABLATION_ROWS,
        "estimator_mismatch",
    )
    expected = "\n".join(
        [*HEADER.splitlines(), ALPHA_SUMMARY, BETA_SUMMARY, *ABLATION_TABLE, *ALPHA_SECTION, *BETA_SECTION]
    )
    assert text == expected + "\n"


def test_section_of_an_up_to_date_result_has_no_out_of_date_note():
    assert report._section(ALPHA_CFG, ALPHA, None) == ALPHA_SECTION
    assert report._section(ALPHA_CFG, ALPHA, "") == ALPHA_SECTION


def test_index_with_nothing_is_the_header_and_an_empty_ablation_table():
    text = render_index([], [], "somewhere")
    assert (
        text
        == "\n".join(
            [*HEADER.splitlines(), "", "## Estimator ablation (somewhere)", "", *ABLATION_TABLE[3:5]]
        )
        + "\n"
    )


def test_metrics_without_optional_sections_still_print():
    """Only the policy is required: each missing section prints n/a with its reason."""
    bare = {"policy": {"name": "thesis", "options": {}}}
    cfg = SimpleNamespace(name="bare", description="D.", reproduces="R")
    lines = render_index([(cfg, bare, None)], [("row", bare, None)], "s").splitlines()
    na_window = "n/a (no counted edges in the last n/a (not recorded))"
    head = len(HEADER.splitlines())
    assert lines[head].startswith(
        f"| [bare](#bare) | R | n/a (empty run) | no events | {na_window} / {na_window} | {na_window} "
        "| n/a (never two robots at once) | "
    )
    assert lines[head + 6] == (
        f"| row | {na_window} | n/a (no counted edges at the end) | n/a (never two robots at once) |"
    )
    section = lines[lines.index("## bare") :]
    assert section[4] == (
        "* Settling time (max |e| <= None m from t = n/a (not recorded) until n/a (not recorded)): "
        "n/a (empty run)"
    )
    assert section[5].startswith("* Steady state (t = n/a (not recorded) to n/a (not recorded)): RMS e ")
    assert section[7] == "* Final sensing graph (t = n/a (not recorded)): n/a (no rows)"
    assert section[8].startswith("* Min gap n/a (never two robots at once); ")
    assert section[10] == "No events."
