"""The reproduction report: the text of ``index.md`` from the experiments' metrics.

:func:`render_index` writes one summary table of every experiment, the estimator ablation's
table, and a section per experiment: its settling time, steady state, drift, final sensing
graph, separation, and one row per event (peak errors by edge group, re-settling,
displacement of the incumbents, rigidity at the window's end), then its figures.

Every number printed is a field of that experiment's ``metrics.json``, defined once in
``docs/metrics.md``, to 3 significant digits (magnitudes below 1e-12 print as 0). A field that
is ``null`` prints as ``n/a (reason)``, never bare: "did not re-settle before the next event, at
31.7 s", "every edge touches nexus_2 or its neighbours". A result that no longer matches its
inputs is marked out of date, with the reason.
"""

from __future__ import annotations

import json
import math
from typing import Any

from formation_env.config import ScenarioConfig

__all__ = ["render_index"]


def _fmt(value: Any, unit: str, why: str) -> str:
    """A number to 3 significant digits with its unit; ``n/a (why)`` for None or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return f"n/a ({why})"
    if isinstance(value, float):
        if abs(value) < 1e-12:
            return f"0{unit}"
        return f"{value:.3g}{unit}"
    return f"{value}{unit}"


def _t(value: float | None) -> str:
    """A simulated time, s, to 3 significant digits."""
    return _fmt(value, " s", "not recorded")


def _cell(text: str) -> str:
    """Text for a Markdown table cell (``|`` escaped)."""
    return text.replace("|", "\\|")


def _short(agent: str | None) -> str:
    return "-" if agent is None else agent.replace("nexus_", "")


#: Event types after which the formation has changed (re-settling is summarized for these).
_CHANGES = ("spawn", "join", "despawn", "exit_done")


def _resettled(event: dict[str, Any]) -> str:
    counts = event.get("edge_counts")
    if event.get("resettling_time") is None and counts is not None and not any(counts.values()):
        return _fmt(None, "", "no counted edges in the window")
    before = "the next event" if event.get("window_closed_by") == "next event" else "the end of the run"
    why = f"did not re-settle before {before}, at {_t(event.get('window_end'))}"
    return _fmt(event.get("resettling_time"), " s", why)


def _peaks(event: dict[str, Any]) -> list[str]:
    """Peak |e| on the event robot's edges, its neighbours' other edges and elsewhere."""
    agent = event["agent"] or "the event robot"
    neighbors_why = (
        "its neighbours have no other counted edges"
        if event["neighbors"]
        else f"{agent} had no neighbours at the event"
    )
    return [
        _fmt(
            event.get("peak_abs_error_agent_edges"),
            " m",
            f"{agent} has no counted edges in the window; a scripted robot's edges do not count",
        ),
        _fmt(event.get("peak_abs_error_neighbor_edges"), " m", neighbors_why),
        _fmt(event.get("peak_abs_error_remote_edges"), " m", f"every edge touches {agent} or its neighbours"),
    ]


def _graph(rigidity: dict[str, Any] | None) -> str:
    if rigidity is None:
        return _fmt(None, "", "no rows")
    verdict = "rigid" if rigidity["rigid"] else "not rigid"
    return (
        f"{rigidity['n']} robots, {rigidity['edges']} edges, rank {rigidity['rank']} of "
        f"{rigidity['required']}: {verdict}"
    )


def _moved(event: dict[str, Any]) -> str:
    moved = event.get("incumbent_max_displacement") or {}
    return ", ".join(f"{k} {_fmt(v, ' m', 'unknown')}" for k, v in moved.items()) or "no other robots"


def _settling(m: dict[str, Any]) -> str:
    end = m.get("settling_window_end")
    before = "the end of the run" if end == m.get("t_end") else "the first event"
    why = f"did not settle before {before}, at {_t(end)}" if end is not None else "empty run"
    return _fmt(m.get("settling_time"), " s", why)


def _resettling(m: dict[str, Any]) -> str:
    events = m.get("events", [])
    parts = [
        f"{e['type']} {_short(e['agent'])} at {_t(e['time'])}: {_resettled(e)}"
        for e in events
        if e["type"] in _CHANGES
    ]
    return ", ".join(parts) or ("no joins or removals" if events else "no events")


def _steady_why(m: dict[str, Any]) -> str:
    return f"no counted edges in the last {_t(m.get('window'))}"


def _event_table(m: dict[str, Any]) -> list[str]:
    events = m.get("events", [])
    if not events:
        return ["No events."]
    lines = [
        "Each event's window runs from the event to the next event or the end of the run.",
        "",
        "| event | at | neighbours | peak \\|e\\|: its own edges | its neighbours' other edges "
        "| elsewhere | re-settled after | incumbents moved (farthest) | graph at window end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in events:
        if e.get("executed") is False:  # scheduled, but it did not happen: nothing to measure
            what = f"{e.get('event', e['type'])} {e['agent'] or ''}".strip()
            cells = [f"{what} (not executed)", _t(e.get("due", e["time"])), e.get("reason", ""), *["-"] * 6]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
            continue
        cells = [
            f"{e['type']} {e['agent']}",
            _t(e["time"]),
            ", ".join(e["neighbors"]) or "none",
            *_peaks(e),
            _resettled(e),
            _moved(e),
            _graph(e.get("rigidity")),
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines


def _section(cfg: ScenarioConfig, m: dict[str, Any], stale: str | None) -> list[str]:
    steady, drift, sep = m.get("steady_state", {}), m.get("centroid", {}), m.get("separation", {})
    why = _steady_why(m)
    window = f"t = {_t(steady.get('window_start'))} to {_t(m.get('t_end'))}"
    pair = " and ".join(sep.get("pair") or [])
    lines = ["", f"## {cfg.name}", ""]
    if stale:
        lines += [f"**Out of date**: {stale}; run `formation-env reproduce --only {cfg.name}`.", ""]
    lines += [
        f"{cfg.description} Reproduces {cfg.reproduces}. Policy: `{m['policy']['name']}` "
        f"{json.dumps(m['policy']['options'])}.",
        "",
        f"* Settling time (max |e| <= {m.get('tol')} m from t = {_t(m.get('t_start'))} until "
        f"{_t(m.get('settling_window_end'))}): {_settling(m)}",
        f"* Steady state ({window}): RMS e {_fmt(steady.get('rms_error'), ' m', why)}, "
        f"max |e| {_fmt(steady.get('max_abs_error'), ' m', why)}, "
        f"mean e {_fmt(steady.get('mean_error'), ' m', why)}; as the robots perceive it: "
        f"RMS {_fmt(steady.get('perceived_rms_error'), ' m', 'no perception recorded')}, "
        f"max |e| {_fmt(steady.get('perceived_max_abs_error'), ' m', 'no perception recorded')}",
        f"* Centroid drift speed ({window}): {_fmt(drift.get('drift_speed'), ' m/s', why)}; "
        f"rotation {_fmt(drift.get('angular_velocity'), ' rad/s', why)}",
        f"* Final sensing graph (t = {_t(m.get('t_end'))}): {_graph(m.get('rigidity'))}",
        f"* Min gap {_fmt(sep.get('min_gap'), ' m', 'never two robots at once')}"
        + (f" ({pair} at t = {_t(sep['time'])})" if pair else "")
        + f"; {m.get('collisions', {}).get('total')} collisions",
        "",
        *_event_table(m),
        "",
        f"![perceived errors]({cfg.name}/perceived_errors.png)",
        f"![velocities]({cfg.name}/velocities.png)",
        f"![trajectories]({cfg.name}/trajectories.png)",
        f"![animation]({cfg.name}/animation.gif)",
    ]
    return lines


def render_index(
    experiments: list[tuple[ScenarioConfig, dict[str, Any], str | None]],
    ablation: list[tuple[str, dict[str, Any], str | None]],
    ablation_scenario: str,
) -> str:
    """The text of ``index.md``.

    Args:
        experiments: ``(config, metrics, out_of_date)`` per experiment; ``out_of_date`` is the
            reason a result no longer matches its inputs, or None.
        ablation: ``(label, metrics, out_of_date)`` per row of the estimator ablation.
        ablation_scenario: the scenario the ablation runs on.
    """
    lines = [
        "# Thesis reproduction",
        "",
        "Generated by `formation-env reproduce`. Every number is a field of the experiment's",
        "`metrics.json`, defined in formation_env's `docs/metrics.md`, to 3 significant digits.",
        "Times are simulated seconds; errors are ground-truth edge errors",
        "e_ij = |p_i - p_j| - mast_radius - d_i over the true sensing graph (m); the steady state",
        "and the drift are over the last 10 s. Event types: spawn (appears and joins), approach",
        "(appears under a scripted approach), join (approach done), exit (starts to be driven",
        "out), exit_done (removed), despawn (removed at once).",
        "",
        "| experiment | thesis reports | settling time (0.05 m) | re-settling after events "
        "| steady RMS / max \\|e\\| | drift speed | min gap | collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for cfg, m, stale in experiments:
        steady, why = m.get("steady_state", {}), _steady_why(m)
        cells = [
            f"[{cfg.name}](#{cfg.name})" + (" (out of date)" if stale else ""),
            cfg.reproduces,
            _settling(m),
            _resettling(m),
            f"{_fmt(steady.get('rms_error'), ' m', why)} / {_fmt(steady.get('max_abs_error'), ' m', why)}",
            _fmt(m.get("centroid", {}).get("drift_speed"), " m/s", why),
            _fmt(m.get("separation", {}).get("min_gap"), " m", "never two robots at once"),
            str(m.get("collisions", {}).get("total")),
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    lines += [
        "",
        f"## Estimator ablation ({ablation_scenario})",
        "",
        "| variant | steady drift speed of the centroid | final max \\|e\\| | min gap |",
        "|---|---|---|---|",
    ]
    for label, m, stale in ablation:
        why = _steady_why(m)
        cells = [
            label + (" (out of date)" if stale else ""),
            _fmt(m.get("centroid", {}).get("drift_speed"), " m/s", why),
            _fmt(m.get("final_max_abs_error"), " m", "no counted edges at the end"),
            _fmt(m.get("separation", {}).get("min_gap"), " m", "never two robots at once"),
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    for cfg, m, stale in experiments:
        lines += _section(cfg, m, stale)
    return "\n".join(lines) + "\n"
