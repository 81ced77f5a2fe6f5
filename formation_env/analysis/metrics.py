"""Formation metrics from a recorded run (:class:`formation_env.analysis.recording.Recording`).

Settling, steady state, events, centroid drift, separation, collisions and effort, computed on
the edges of :mod:`formation_env.analysis.edges`. **Every metric is defined once, in
``docs/metrics.md``**; this page lists the functions and the fields they return, with units.

Pure numpy, ground truth only: every metric here reads positions, velocities, commands and
flags from the recording, never what the robots perceived (except the ``perceived_*`` entries
of :func:`steady_state`, which summarize the robots' own error readings). Units: m, s, m/s, rad.

==========================  =================================================================
function                    returns
==========================  =================================================================
:func:`settling_time`       s from the window start until the max error stays within ``tol``
:func:`steady_state`        edge-error statistics over the final window, m
:func:`event_metrics`       per event: peak errors by edge group (m), re-settling time (s),
                            displacement of the incumbents (m), rigidity
:func:`centroid_drift`      centroid displacement (m), drift velocity (m/s), rotation (rad/s)
:func:`min_separation`      closest approach, m
:func:`collision_count`     rising edges of the collision flags
:func:`collision_partners`  who hit what at each of them (robot ids, obstacles, the arena)
:func:`control_effort`      ``integral |u|^2 dt``, m^2/s
:func:`compute_metrics`     all of the above as one JSON-serializable dict (``metrics.json``)
==========================  =================================================================

Settling and re-settling times are reported on the control grid: a whole number of
``meta["control_dt"]`` steps, so accumulated floating-point time (``13.399999999999968``)
never shows. Geometry (``mast_radius``, ``neighbor_range``, ``body_radius``, ``control_dt``) is
read from ``rec.meta`` unless passed explicitly. NaN where a metric is undefined (``None`` in
:func:`compute_metrics`); ``docs/metrics.md`` says when, and the reproduction report prints why.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_env.analysis.edges import EdgeSeries, edge_series, meta_float, rigidity
from formation_env.analysis.recording import Recording
from formation_env.sim.geometry import obstacle_clearance

__all__ = [
    "NOT_EXECUTED",
    "centroid",
    "centroid_drift",
    "collision_count",
    "collision_partners",
    "compute_metrics",
    "control_effort",
    "event_counts",
    "event_metrics",
    "min_separation",
    "on_grid",
    "settling_time",
    "steady_state",
]

_TIME_EPS = 1e-9  # s: slack when comparing recorded times with window bounds

#: Event types that record a scheduled event that was not carried out (the env's
#: ``formation_env.scenario.events.NOT_EXECUTED``).
NOT_EXECUTED = ("spawn_failed", "skipped")
#: Keys a not-executed record carries over into its :func:`event_metrics` entry.
_NOT_EXECUTED_KEYS = ("event", "due", "waited", "blocked_by", "reason")


# ---------------------------------------------------------------------- helpers


def _nanmax(x: NDArray[np.float64]) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _final_rows(times: NDArray[np.float64], window: float) -> NDArray[np.intp]:
    if times.size == 0:
        return np.empty(0, dtype=np.intp)
    return np.flatnonzero(times >= times[-1] - window - _TIME_EPS)


def _jsonify(obj: Any) -> Any:
    """Python floats/ints/lists/dicts only; NaN and inf become ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonify(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonify(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonify(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


# ---------------------------------------------------------------------- settling
def on_grid(value: float, grid: float | None) -> float:
    """``value`` (s) rounded to the nearest multiple of ``grid`` (s) and to 1e-9 s.

    Recorded times are sums of control steps, so a difference of two of them carries
    floating-point noise (``13.399999999999968``); on the grid it reads ``13.4``. ``grid`` None
    or non-positive rounds to 1e-9 s only; NaN stays NaN.
    """
    if not math.isfinite(value):
        return value
    if grid is not None and grid > 0:
        value = round(value / grid) * grid
    return round(value, 9) + 0.0  # + 0.0: no -0.0


def settling_time(
    times: ArrayLike,
    errors: ArrayLike,
    tol: float = 0.05,
    start: float | None = None,
    end: float | None = None,
    grid: float | None = None,
) -> float:
    """Time (s, from ``start``) after which ``errors`` stays ``<= tol`` until the window's end.

    The window is the rows with ``start <= t < end`` (``start`` default ``times[0]``; ``end``
    default: through the last row, inclusive). NaN errors impose no constraint. Returns
    ``times[k] - start`` for the first finite-error row k after the last row above ``tol``
    (the first finite row if none is above), or NaN if the last finite row is above ``tol``
    or no row is finite; rounded with :func:`on_grid` to ``grid`` (s, the control step).
    """
    t = np.asarray(times, dtype=np.float64)
    err = np.asarray(errors, dtype=np.float64)
    if t.shape != err.shape or t.ndim != 1:
        raise ValueError(f"errors: expected shape {t.shape} like times, got {err.shape}")
    if t.size == 0:
        return math.nan
    t0 = float(t[0]) if start is None else float(start)
    sel = t >= t0 - _TIME_EPS
    if end is not None:
        sel &= t < float(end) - _TIME_EPS
    rows = np.flatnonzero(sel)
    finite = rows[np.isfinite(err[rows])]
    if finite.size == 0:
        return math.nan
    above = finite[err[finite] > tol]
    after = finite if above.size == 0 else finite[finite > above[-1]]
    if after.size == 0:
        return math.nan
    return on_grid(float(t[after[0]] - t0), grid)


def steady_state(
    rec: Recording,
    window: float = 10.0,
    *,
    include_scripted: bool = False,
    edges: EdgeSeries | None = None,
    mast_radius: float | None = None,
    neighbor_range: float | None = None,
) -> dict[str, float]:
    """Edge-error statistics (m) over the final ``window`` s, pooled over rows and edges.

    Keys: ``window_start``, ``window_end`` (s), ``rms_error``, ``max_abs_error``,
    ``mean_error`` (true counted edges), ``perceived_rms_error``,
    ``perceived_max_abs_error`` (the counted robots' own readings). NaN where undefined.
    """
    es = (
        edges
        if edges is not None
        else edge_series(rec, mast_radius=mast_radius, neighbor_range=neighbor_range)
    )
    rows = _final_rows(rec.times, window)
    out = dict.fromkeys(
        (
            "window_start",
            "window_end",
            "rms_error",
            "max_abs_error",
            "mean_error",
            "perceived_rms_error",
            "perceived_max_abs_error",
        ),
        math.nan,
    )
    if rows.size == 0:
        return out
    out["window_start"], out["window_end"] = float(rec.times[rows[0]]), float(rec.times[-1])
    e = es.error[es.counted(include_scripted) & (es.row >= rows[0])]
    if e.size:
        out["rms_error"] = float(np.sqrt(np.mean(e**2)))
        out["max_abs_error"] = float(np.abs(e).max())
        out["mean_error"] = float(e.mean())
    who = rec.present if include_scripted else rec.controlled
    pe = rec.perceived_error[rows][who[rows]]
    pe = pe[np.isfinite(pe)]
    if pe.size:
        out["perceived_rms_error"] = float(np.sqrt(np.mean(pe**2)))
        out["perceived_max_abs_error"] = float(np.abs(pe).max())
    return out


# ---------------------------------------------------------------------- events
def _event_row(rec: Recording, col: int, time: float) -> int | None:
    """Row where the event robot's neighbors are read (see the module docstring)."""
    present = np.flatnonzero(rec.present[:, col])
    if present.size == 0:
        return None
    at = present[np.abs(rec.times[present] - time) <= _TIME_EPS]
    if at.size:
        return int(at[0])
    before = present[rec.times[present] < time]
    return int(before[-1]) if before.size else int(present[0])


def _edge_count(es: EdgeSeries, mask: NDArray[np.bool_]) -> int:
    """Number of distinct undirected edges (robot pairs) among the selected directed edges."""
    lo, hi = np.minimum(es.i[mask], es.j[mask]), np.maximum(es.i[mask], es.j[mask])
    return len(set(zip(lo.tolist(), hi.tolist(), strict=True)))


def _incumbent_displacement(
    rec: Recording, rows: NDArray[np.intp], col: int | None, *, controlled_only: bool = False
) -> dict[str, float]:
    """``{id: m}``: farthest each robot present at ``rows[0]`` (but ``col``) gets from there;
    ``controlled_only``: only the robots under policy control at ``rows[0]``."""
    if rows.size == 0:
        return {}
    among = rec.controlled[rows[0]] if controlled_only else rec.present[rows[0]]
    offsets = rec.positions[rows] - rec.positions[rows[0]][None]
    d2 = np.sum(offsets**2, axis=-1)
    farthest = np.where(np.isnan(d2), -1.0, d2).max(axis=0)
    return {
        name: math.sqrt(farthest[k])
        for k, name in enumerate(rec.agents)
        if k != col and among[k] and farthest[k] >= 0
    }


def event_metrics(
    rec: Recording,
    tol: float = 0.05,
    *,
    include_scripted: bool = False,
    edges: EdgeSeries | None = None,
    mast_radius: float | None = None,
    neighbor_range: float | None = None,
    control_dt: float | None = None,
    rank_rtol: float = 1e-6,
) -> list[dict[str, Any]]:
    """Per-event peak errors, re-settling, displacement and rigidity (``docs/metrics.md``).

    Returns one dict per event in ``rec.events`` order:

    * ``time`` (s), ``type``, ``agent`` (the event robot's id or None): the event;
    * ``executed``: False for the types in :data:`NOT_EXECUTED` (a scheduled event that did not
      happen), whose entries hold the record's ``event``, ``due``, ``waited``, ``blocked_by``,
      ``reason`` and NaN / empty values below; such an event bounds no other event's window;
    * ``window_end`` (s) and ``window_closed_by`` (``"next event"`` or ``"end of run"``);
    * ``neighbors``: ids of the event robot's true neighbors at its event row;
    * ``peak_abs_error_agent_edges``, ``peak_abs_error_neighbor_edges``,
      ``peak_abs_error_remote_edges``, ``peak_abs_error_all_edges`` (m): ``max |e|`` over the
      window on the event robot's own edges, on its neighbors' other edges, on the remaining
      edges, and on all of them; ``edge_counts`` ``{"agent", "neighbor", "remote"}``: how many
      counted robot pairs each group had in the window (0: that peak is NaN);
    * ``resettling_time`` (s from the event, on the control grid);
    * ``incumbent_max_displacement`` (``{id: m}``): every other robot present at the event;
      ``formation_max_displacement`` (``{id: m}``): the same for the other robots under policy
      control at the event (the formation, without robots on a scripted approach or exit);
    * ``rigidity`` at the window's last row (dict, or None for an empty window).
    """
    mast = meta_float(rec, "mast_radius", mast_radius)
    sensing_range = meta_float(rec, "neighbor_range", neighbor_range)
    grid = meta_float(rec, "control_dt", control_dt, required=False)
    es = edges if edges is not None else edge_series(rec, mast_radius=mast, neighbor_range=sensing_range)
    counted = es.counted(include_scripted)
    series = es.row_max_abs(counted)
    nodes = rec.present if include_scripted else rec.controlled
    event_times = np.array([ev["time"] for ev in rec.events if _executed(ev)], dtype=np.float64)
    t_last = float(rec.times[-1]) if rec.n_steps else math.nan
    absval = np.abs(es.error)
    out: list[dict[str, Any]] = []
    for ev in rec.events:
        if not _executed(ev):
            out.append(_not_executed_entry(ev))
            continue
        t_ev = float(ev["time"])
        later = event_times[event_times > t_ev + _TIME_EPS]
        t_next = float(later.min()) if later.size else None
        in_window = rec.times >= t_ev - _TIME_EPS
        if t_next is not None:
            in_window &= rec.times < t_next - _TIME_EPS
        rows = np.flatnonzero(in_window)
        col = rec.agents.index(ev["agent"]) if ev["agent"] in rec.agents else None
        neighbors: list[int] = []
        if col is not None:
            r = _event_row(rec, col, t_ev)
            if r is not None:
                at = (es.row == r) & (es.i == col)
                neighbors = sorted(int(x) for x in es.j[at])
        sel = counted & in_window[es.row]
        own = (es.i == col) | (es.j == col) if col is not None else np.zeros_like(sel)
        near = (np.isin(es.i, neighbors) | np.isin(es.j, neighbors)) & ~own
        groups = {"agent": sel & own, "neighbor": sel & near, "remote": sel & ~near & ~own}
        out.append(
            {
                "time": t_ev,
                "type": ev["type"],
                "agent": ev["agent"],
                "executed": True,
                "window_end": t_next if t_next is not None else t_last,
                "window_closed_by": "next event" if t_next is not None else "end of run",
                "neighbors": [rec.agents[k] for k in neighbors],
                **{f"peak_abs_error_{name}_edges": _nanmax(absval[mask]) for name, mask in groups.items()},
                "peak_abs_error_all_edges": _nanmax(absval[sel]),
                "edge_counts": {name: _edge_count(es, mask) for name, mask in groups.items()},
                "resettling_time": settling_time(rec.times, series, tol, t_ev, t_next, grid),
                "incumbent_max_displacement": _incumbent_displacement(rec, rows, col),
                "formation_max_displacement": _incumbent_displacement(rec, rows, col, controlled_only=True),
                "rigidity": (
                    rigidity(rec.positions[rows[-1]], mast, sensing_range, nodes[rows[-1]], rank_rtol)
                    if rows.size
                    else None
                ),
            }
        )
    return out


def _executed(event: Mapping[str, Any]) -> bool:
    """Whether a recorded event happened (its type is not in :data:`NOT_EXECUTED`)."""
    return event["type"] not in NOT_EXECUTED


def _not_executed_entry(event: Mapping[str, Any]) -> dict[str, Any]:
    """The :func:`event_metrics` entry of an event that did not happen: no error metrics."""
    entry: dict[str, Any] = {
        "time": float(event["time"]),
        "type": event["type"],
        "agent": event["agent"],
        "executed": False,
    }
    entry.update((key, event[key]) for key in _NOT_EXECUTED_KEYS if key in event)
    entry.update(
        window_end=math.nan,
        window_closed_by=None,
        neighbors=[],
        peak_abs_error_agent_edges=math.nan,
        peak_abs_error_neighbor_edges=math.nan,
        peak_abs_error_remote_edges=math.nan,
        peak_abs_error_all_edges=math.nan,
        edge_counts={"agent": 0, "neighbor": 0, "remote": 0},
        resettling_time=math.nan,
        incumbent_max_displacement={},
        formation_max_displacement={},
        rigidity=None,
    )
    return entry


def event_counts(rec: Recording) -> dict[str, int]:
    """``{"executed": n, "not_executed": m}``: recorded events that happened and scheduled
    ones that did not (:data:`NOT_EXECUTED`)."""
    done = sum(1 for ev in rec.events if _executed(ev))
    return {"executed": done, "not_executed": len(rec.events) - done}


# ---------------------------------------------------------------------- centroid
def centroid(rec: Recording, *, include_scripted: bool = False) -> NDArray[np.float64]:
    """(T, 2) world-frame mean position (m) of the counted robots; NaN where there are none."""
    who = rec.present if include_scripted else rec.controlled
    pos = np.where(who[..., None], rec.positions, 0.0)
    count = who.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count[:, None] > 0, pos.sum(axis=1) / count[:, None], np.nan)


def centroid_drift(rec: Recording, window: float = 10.0, *, include_scripted: bool = False) -> dict[str, Any]:
    """Centroid motion and formation rotation over the final ``window`` s.

    Keys: ``window_start`` (s), ``displacement`` [dx, dy] and ``displacement_norm`` (m),
    ``drift_velocity`` [vx, vy] (m/s, least-squares slope) and ``drift_speed`` (m/s),
    ``angular_velocity`` (rad/s, counter-clockwise positive). NaN where undefined.
    """
    rows = _final_rows(rec.times, window)
    c = centroid(rec, include_scripted=include_scripted)
    nan2 = [math.nan, math.nan]
    out: dict[str, Any] = {
        "window_start": float(rec.times[rows[0]]) if rows.size else math.nan,
        "displacement": nan2,
        "displacement_norm": math.nan,
        "drift_velocity": nan2,
        "drift_speed": math.nan,
        "angular_velocity": math.nan,
    }
    rows = rows[np.isfinite(c[rows]).all(axis=1)]
    if rows.size == 0:
        return out
    disp = c[rows[-1]] - c[rows[0]]
    out["displacement"] = [float(disp[0]), float(disp[1])]
    out["displacement_norm"] = float(np.hypot(*disp))
    t = rec.times[rows]
    dt = t - t.mean()
    if np.sum(dt**2) > 0:
        slope = (dt[:, None] * (c[rows] - c[rows].mean(axis=0))).sum(axis=0) / np.sum(dt**2)
        out["drift_velocity"] = [float(slope[0]), float(slope[1])]
        out["drift_speed"] = float(np.hypot(*slope))
    who = rec.present if include_scripted else rec.controlled
    omegas = []
    for k in rows:
        m = who[k]
        r = rec.positions[k, m] - c[k]
        v = rec.velocities[k, m]
        den = float(np.sum(r**2))
        num = float(np.sum(r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]))
        if den > 0 and math.isfinite(num):
            omegas.append(num / den)
    if omegas:
        out["angular_velocity"] = float(np.mean(omegas))
    return out


# ---------------------------------------------------------------------- safety and effort
def min_separation(rec: Recording, *, body_radius: float | None = None) -> dict[str, Any]:
    """Closest approach of any two robots present at the same row, over the whole run.

    Keys: ``min_distance`` (centre to centre, m), ``min_gap`` (``min_distance - 2 *
    body_radius``, m; NaN if the body radius is unknown), ``pair`` [id, id] or ``None``,
    ``time`` (s). NaN when no row has two robots.
    """
    body = meta_float(rec, "body_radius", body_radius, required=False)
    best, pair, when = math.inf, None, math.nan
    present = rec.present
    for t in range(rec.n_steps):
        idx = np.flatnonzero(present[t])
        if idx.size < 2:
            continue
        q = rec.positions[t, idx]
        dist = np.hypot(q[:, None, 0] - q[None, :, 0], q[:, None, 1] - q[None, :, 1])
        dist[np.tril_indices(idx.size)] = np.inf
        k = int(np.argmin(dist))
        a, b = divmod(k, idx.size)
        if dist[a, b] < best:
            best, pair, when = float(dist[a, b]), [rec.agents[idx[a]], rec.agents[idx[b]]], t
    if pair is None:
        return {"min_distance": math.nan, "min_gap": math.nan, "pair": None, "time": math.nan}
    return {
        "min_distance": best,
        "min_gap": best - 2 * body if body is not None else math.nan,
        "pair": pair,
        "time": float(rec.times[when]),
    }


def collision_count(rec: Recording) -> dict[str, Any]:
    """Rising edges of each robot's collision flag: ``{"total": int, "per_agent": {id: int}}``."""
    flags = rec.collisions & rec.present
    prev = np.vstack([np.zeros((1, rec.n_agents), dtype=bool), flags[:-1]])
    rising = (flags & ~prev).sum(axis=0)
    return {
        "total": int(rising.sum()),
        "per_agent": {a: int(n) for a, n in zip(rec.agents, rising, strict=True)},
    }


#: How far apart (m) two surfaces may be and still be the pair a contact flag is about: the
#: world flags a contact under 1 mm of separation; the margin covers the recorded positions.
CONTACT_MARGIN = 5e-3


def collision_partners(rec: Recording, *, body_radius: float | None = None) -> list[dict[str, Any]]:
    """Who hit what: one entry per rising edge of a collision flag (as :func:`collision_count`
    counts them), ``{"time": s, "agent": id, "with": [...]}``, in time order.

    ``with`` names what the robot's body touches at that row: other robots (their ids, centre
    distance within ``2 * body_radius + CONTACT_MARGIN``), ``world.obstacles[k]`` (surface
    within ``body_radius + CONTACT_MARGIN``) and ``world.arena`` (a wall as close); if nothing
    is that close, the nearest of them. Positions and the static geometry come from the
    recording; ``body_radius`` (m) from the argument or ``meta["body_radius"]``; without it,
    ``with`` is empty.
    """
    body = meta_float(rec, "body_radius", body_radius, required=False)
    flags = rec.collisions & rec.present
    prev = np.vstack([np.zeros((1, rec.n_agents), dtype=bool), flags[:-1]])
    out = []
    for k, i in np.argwhere(flags & ~prev):
        partners = [] if body is None else _touching(rec, int(k), int(i), body)
        out.append({"time": float(rec.times[k]), "agent": rec.agents[i], "with": partners})
    return out


def _touching(rec: Recording, k: int, i: int, body: float) -> list[str]:
    p = rec.positions[k, i]
    gaps: list[tuple[float, str]] = []
    for j in np.flatnonzero(rec.present[k]):
        if j != i:
            gaps.append((float(np.hypot(*(rec.positions[k, j] - p))) - 2 * body, rec.agents[j]))
    for n, obstacle in enumerate(rec.obstacles):
        gaps.append((obstacle_clearance(p, obstacle) - body, f"world.obstacles[{n}]"))
    if rec.arena is not None:
        half = np.array([rec.arena.width, rec.arena.height]) / 2
        gaps.append((float(np.min(half - np.abs(p - np.asarray(rec.arena.center)))) - body, "world.arena"))
    close = [name for gap, name in gaps if gap <= CONTACT_MARGIN]
    return close or ([min(gaps)[1]] if gaps else [])


def control_effort(rec: Recording, *, control_dt: float | None = None) -> dict[str, Any]:
    """``integral |u|^2 dt`` (m^2/s) over controlled rows: ``{"total", "per_agent": {id: v}}``.

    Row k's command is held over ``(t_{k-1}, t_k]``; row 0 uses ``control_dt`` (argument, then
    ``meta["control_dt"]``, then ``t_1 - t_0``, then 0).
    """
    dt0 = meta_float(rec, "control_dt", control_dt, required=False)
    if dt0 is None:
        dt0 = float(rec.times[1] - rec.times[0]) if rec.n_steps > 1 else 0.0
    dts = np.diff(rec.times, prepend=rec.times[:1] - dt0) if rec.n_steps else np.empty(0)
    u2 = np.sum(rec.commands**2, axis=-1)
    u2 = np.where(rec.controlled & np.isfinite(u2), u2, 0.0)
    per = (u2 * dts[:, None]).sum(axis=0)
    return {
        "total": float(per.sum()),
        "per_agent": {a: float(v) for a, v in zip(rec.agents, per, strict=True)},
    }


# ---------------------------------------------------------------------- all together
def compute_metrics(
    rec: Recording,
    tol: float = 0.05,
    window: float = 10.0,
    *,
    include_scripted: bool = False,
    mast_radius: float | None = None,
    neighbor_range: float | None = None,
    body_radius: float | None = None,
    control_dt: float | None = None,
    rank_rtol: float = 1e-6,
) -> dict[str, Any]:
    """Every metric of this module for ``rec``, as a JSON-serializable dict (NaN -> ``None``).

    Keys (definitions in ``docs/metrics.md``): ``tol`` (m), ``window`` (s), ``t_start``,
    ``t_end`` (s), ``n_steps``, ``agents``, ``settling_time`` (s from ``t_start``, on the
    control grid) within the settling window that ends at ``settling_window_end`` (s: the first
    executed event after ``t_start``, else ``t_end``), ``final_max_abs_error`` (m, last row),
    ``steady_state`` (:func:`steady_state`), ``events`` (:func:`event_metrics`),
    ``event_counts`` (:func:`event_counts`), ``centroid``
    (:func:`centroid_drift`), ``separation`` (:func:`min_separation`), ``collisions``
    (:func:`collision_count`), ``collision_partners`` (:func:`collision_partners`), ``effort`` (:func:`control_effort`), ``rigidity``
    (:func:`rigidity` at the last row, ``None`` for an empty recording).
    """
    mast = meta_float(rec, "mast_radius", mast_radius)
    sensing_range = meta_float(rec, "neighbor_range", neighbor_range)
    es = edge_series(rec, mast_radius=mast, neighbor_range=sensing_range)
    series = es.row_max_abs(es.counted(include_scripted))
    t_start = float(rec.times[0]) if rec.n_steps else math.nan
    t_end = float(rec.times[-1]) if rec.n_steps else math.nan
    later = [ev["time"] for ev in rec.events if _executed(ev) and ev["time"] > t_start + _TIME_EPS]
    settling_end = min(later) if later else None
    nodes = rec.present if include_scripted else rec.controlled
    grid = meta_float(rec, "control_dt", control_dt, required=False)
    result = {
        "tol": tol,
        "window": window,
        "t_start": t_start,
        "t_end": t_end,
        "n_steps": rec.n_steps,
        "agents": list(rec.agents),
        "settling_time": settling_time(rec.times, series, tol, end=settling_end, grid=grid),
        "settling_window_end": t_end if settling_end is None else settling_end,
        "final_max_abs_error": float(series[-1]) if rec.n_steps else math.nan,
        "steady_state": steady_state(rec, window, include_scripted=include_scripted, edges=es),
        "events": event_metrics(
            rec,
            tol,
            include_scripted=include_scripted,
            edges=es,
            mast_radius=mast,
            neighbor_range=sensing_range,
            control_dt=control_dt,
            rank_rtol=rank_rtol,
        ),
        "event_counts": event_counts(rec),
        "centroid": centroid_drift(rec, window, include_scripted=include_scripted),
        "separation": min_separation(rec, body_radius=body_radius),
        "collisions": collision_count(rec),
        "collision_partners": collision_partners(rec, body_radius=body_radius),
        "effort": control_effort(rec, control_dt=control_dt),
        "rigidity": (
            rigidity(rec.positions[-1], mast, sensing_range, nodes[-1], rank_rtol) if rec.n_steps else None
        ),
    }
    return _jsonify(result)
