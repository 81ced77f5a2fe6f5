"""Formation metrics on hand-built trajectories with known answers."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from formation_env.analysis.edges import edge_errors, edge_series, max_abs_error, rigidity, rigidity_matrix
from formation_env.analysis.metrics import (
    centroid,
    centroid_drift,
    collision_count,
    compute_metrics,
    control_effort,
    event_metrics,
    min_separation,
    settling_time,
    steady_state,
)
from formation_env.analysis.recording import AgentRow, Recording, RecordingBuilder
from formation_env.sim.graph import sensing_graph

NAN = math.nan
MAST = 0.05
META = {"mast_radius": MAST, "neighbor_range": 1.2, "body_radius": 0.2, "control_dt": 0.1}


def make_recording(
    times,
    positions,
    desired,
    *,
    velocities=None,
    commands=None,
    controlled=None,
    collisions=None,
    events=(),
    meta=None,
) -> Recording:
    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float)
    t, n, _ = positions.shape
    present = np.isfinite(positions).all(-1)
    return Recording(
        times=times,
        agents=[f"nexus_{i + 1}" for i in range(n)],
        positions=positions,
        velocities=np.zeros((t, n, 2)) if velocities is None else velocities,
        commands=np.full((t, n, 2), NAN) if commands is None else commands,
        controlled=present if controlled is None else controlled & present,
        collisions=np.zeros((t, n), bool) if collisions is None else collisions,
        desired=np.broadcast_to(np.asarray(desired, dtype=float), (n,)),
        perceived_error=np.full((t, n, 0), NAN),
        perceived_bearing=np.full((t, n, 0), NAN),
        events=list(events),
        meta=dict(META if meta is None else meta),
    )


def triangle(side: float) -> np.ndarray:
    """(3, 2) equilateral triangle with the given side (m)."""
    return np.array([[0.0, 0.0], [side, 0.0], [side / 2, side * math.sqrt(3) / 2]])


# ---------------------------------------------------------------------- edges
def test_edge_errors_hand_worked():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0], [NAN, NAN]])
    i, j, e = edge_errors(p, [0.8, 0.9, 0.8, 0.8], MAST, 1.2)
    np.testing.assert_array_equal(i, [0, 1])
    np.testing.assert_array_equal(j, [1, 0])
    # e_ij = |p_i - p_j| - mast - d_i: 1 - 0.05 - 0.8 and 1 - 0.05 - 0.9
    np.testing.assert_allclose(e, [0.15, 0.05])
    # Excluding robot 1 through the mask leaves no edge.
    i, _, _ = edge_errors(p, [0.8] * 4, MAST, 1.2, present=[True, False, True, True])
    assert i.size == 0


def test_edge_range_is_inclusive_on_the_reading():
    p = np.array([[0.0, 0.0], [1.25, 0.0]])  # reading 1.25 - 0.25 = 1.0 exactly
    assert edge_errors(p, [0.5, 0.5], 0.25, 1.0)[0].size == 2
    assert edge_errors(p, [0.5, 0.5], 0.25, 0.999)[0].size == 0


def test_edges_just_beyond_range_are_not_neighbors_as_in_the_env():
    # (0.75, 1) is 1.25 m away (3-4-5): the reading 1.25 - 0.05 is exactly the 1.2 m range.
    exact = np.array([[0.0, 0.0], [0.75, 1.0]])
    assert edge_errors(exact, [1.0, 1.0], MAST, 1.2)[0].size == 2
    # One ulp farther in x: x^2 + 1 > 1.5625 = 1.25^2, so the reading exceeds 1.2 m. The env's
    # sensing graph drops the pair; the metrics must not count it either.
    beyond = np.array([[0.0, 0.0], [np.nextafter(0.75, 1.0), 1.0]])
    assert edge_errors(beyond, [1.0, 1.0], MAST, 1.2)[0].size == 0
    assert rigidity(beyond, MAST, 1.2)["edges"] == 0
    assert sensing_graph(beyond, np.ones(2), MAST, 1.2).source.size == 0


def test_edges_of_a_large_crowd_are_sorted_and_complete():
    # 700 robots: beyond the sizes the env's graph handles with its compiled or dense loops.
    p = np.random.default_rng(4).uniform(0.0, 25.0, (700, 2))
    i, j, e = edge_errors(p, np.full(700, 1.0), MAST, 1.2)
    assert np.all((np.diff(i) > 0) | ((np.diff(i) == 0) & (np.diff(j) > 0)))  # i, then j
    brute = {(a, b) for a in range(700) for b in range(700) if a != b and math.dist(p[a], p[b]) <= 1.25}
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == brute
    np.testing.assert_allclose(e, [math.dist(p[a], p[b]) - MAST - 1.0 for a, b in zip(i, j, strict=True)])


def test_scripted_robot_edges_do_not_count():
    # nexus_3 (scripted) sits 0.3 m too far from nexus_1; the counted pair is exact.
    p = np.array([[[0.0, 0.0], [0.85, 0.0], [0.0, 1.15]]] * 2)
    controlled = np.array([[True, True, False]] * 2)
    rec = make_recording([0.0, 0.1], p, [0.8, 0.75, 0.8], controlled=controlled)
    # e_01 = 0.85 - 0.05 - 0.8 = 0, e_10 = 0.85 - 0.05 - 0.75 = 0.05 (robot 1 wants closer)
    np.testing.assert_allclose(max_abs_error(rec), [0.05, 0.05])
    np.testing.assert_allclose(max_abs_error(rec, include_scripted=True), [0.3, 0.3])
    es = edge_series(rec)
    assert es.row.size == 8  # 2 rows x 4 directed edges (0-1, 0-2)
    assert es.controlled.sum() == 4
    first = es.row == 0
    np.testing.assert_array_equal(es.i[first], [0, 0, 1, 2])
    np.testing.assert_array_equal(es.j[first], [1, 2, 0, 0])
    np.testing.assert_allclose(es.error[first], [0.0, 0.3, 0.05, 0.3], atol=1e-12)
    np.testing.assert_allclose(es.distance[first], [0.85, 1.15, 0.85, 1.15])


def test_no_edges_gives_nan():
    p = np.array([[[0.0, 0.0], [5.0, 0.0]]])
    assert np.isnan(max_abs_error(make_recording([0.0], p, 0.8))).all()


# ---------------------------------------------------------------------- settling
def test_settling_time_unit_cases():
    t = np.arange(6.0)
    err = np.array([0.2, 0.01, 0.2, 0.01, 0.01, 0.01])
    assert settling_time(t, err, 0.05) == 3.0
    assert math.isnan(settling_time(t, err, 0.05, start=1.0, end=3.0))  # ends above tol
    assert settling_time(t, err, 0.05, start=3.0) == 0.0
    assert settling_time(t, err, 0.05, start=0.5, end=2.0) == 0.5  # row 1 at t = 1
    assert settling_time([0.0, 1.0, 2.0], [0.2, NAN, 0.01], 0.05) == 2.0
    assert math.isnan(settling_time([0.0, 1.0], [NAN, NAN]))
    assert math.isnan(settling_time([0.0, 1.0], [0.01, 0.2]))


def test_exponential_triangle_settling_and_steady_state():
    e0, tau, tol, dt = 0.3, 2.0, 0.05, 0.1
    t = np.round(np.arange(0, 201) * dt, 10)  # 0 .. 20 s
    e = e0 * np.exp(-t / tau)
    p = np.stack([triangle(0.8 + MAST + ek) for ek in e])
    rec = make_recording(t, p, 0.8)
    np.testing.assert_allclose(max_abs_error(rec), e, atol=1e-12)
    st = compute_metrics(rec, tol=tol)["settling_time"]
    exact = tau * math.log(e0 / tol)  # 3.5835 s
    assert exact <= st <= exact + dt
    assert st == pytest.approx(3.6)  # e(3.5) = 0.0521 > tol, e(3.6) = 0.0496
    ss = steady_state(rec, window=10.0)
    assert ss["window_start"] == pytest.approx(10.0)
    assert ss["max_abs_error"] == pytest.approx(e0 * math.exp(-5.0))
    tail = e[t >= 10.0]
    assert ss["rms_error"] == pytest.approx(math.sqrt(np.mean(tail**2)))
    assert ss["mean_error"] == pytest.approx(tail.mean())
    assert math.isnan(ss["perceived_rms_error"])  # K = 0: nothing perceived


def test_never_settles_reports_none():
    p = np.stack([triangle(0.8 + MAST + 0.1)] * 5)
    m = compute_metrics(make_recording(np.arange(5) * 0.1, p, 0.8))
    assert m["settling_time"] is None
    assert m["final_max_abs_error"] == pytest.approx(0.1)


def test_perceived_steady_state():
    p = np.stack([triangle(0.85)] * 3)
    rec = make_recording([0.0, 1.0, 2.0], p, 0.8)
    perr = np.full((3, 3, 2), NAN)
    perr[:, :, 0] = 0.02
    perr[2, 0, 1] = -0.04
    rec = Recording(**{**vars(rec), "perceived_error": perr, "perceived_bearing": perr})
    ss = steady_state(rec, window=1.0)  # rows at t = 1 and 2
    assert ss["perceived_max_abs_error"] == pytest.approx(0.04)
    assert ss["perceived_rms_error"] == pytest.approx(math.sqrt((6 * 0.02**2 + 0.04**2) / 7))


# ---------------------------------------------------------------------- centroid
def test_translation_gives_drift_velocity():
    v = np.array([0.03, -0.02])
    t = np.arange(0, 31) * 0.5  # 0 .. 15 s
    square = np.array([[0.0, 0.0], [0.85, 0.0], [0.85, 0.85], [0.0, 0.85]])
    p = square[None] + t[:, None, None] * v
    # A scripted robot racing away must not move the centroid.
    runner = np.stack([10 + 2 * t, np.zeros_like(t)], axis=1)[:, None]
    p = np.concatenate([p, runner], axis=1)
    vel = np.broadcast_to(np.concatenate([np.tile(v, (4, 1)), [[2.0, 0.0]]]), p.shape)
    controlled = np.array([[True] * 4 + [False]] * t.size)
    rec = make_recording(t, p, 0.8, velocities=vel, controlled=controlled)
    np.testing.assert_allclose(centroid(rec)[0], [0.425, 0.425])
    d = centroid_drift(rec, window=10.0)
    assert d["window_start"] == pytest.approx(5.0)
    np.testing.assert_allclose(d["drift_velocity"], v, atol=1e-12)
    assert d["drift_speed"] == pytest.approx(math.hypot(0.03, 0.02))
    np.testing.assert_allclose(d["displacement"], 10.0 * v, atol=1e-12)
    assert d["displacement_norm"] == pytest.approx(10.0 * math.hypot(0.03, 0.02))
    assert d["angular_velocity"] == pytest.approx(0.0, abs=1e-12)
    d_all = centroid_drift(rec, window=10.0, include_scripted=True)
    assert d_all["drift_velocity"][0] == pytest.approx((4 * 0.03 + 2.0) / 5)


def test_rigid_rotation_gives_angular_velocity():
    omega, c0 = 0.2, np.array([1.0, 2.0])
    t = np.arange(0, 101) * 0.1
    r0 = triangle(0.85) - triangle(0.85).mean(axis=0)
    ang = omega * t
    rot = np.stack([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]]).transpose(2, 0, 1)
    r = np.einsum("tab,nb->tna", rot, r0)
    vel = omega * np.stack([-r[..., 1], r[..., 0]], axis=-1)
    rec = make_recording(t, c0 + r, 0.8, velocities=vel)
    d = centroid_drift(rec, window=5.0)
    assert d["angular_velocity"] == pytest.approx(omega)
    assert d["drift_speed"] == pytest.approx(0.0, abs=1e-12)
    assert d["displacement_norm"] == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------- rigidity
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
CYCLE = ([0, 1, 2, 3], [1, 2, 3, 0])


def test_rigidity_matrix_square_and_diagonal():
    r = rigidity_matrix(SQUARE, *CYCLE)
    assert r.shape == (4, 8)
    np.testing.assert_array_equal(r[0], [-1, 0, 1, 0, 0, 0, 0, 0])  # p_0 - p_1 = (-1, 0)
    assert np.linalg.matrix_rank(r) == 4  # < 2n - 3 = 5: the square can shear
    r5 = rigidity_matrix(SQUARE, [*CYCLE[0], 0], [*CYCLE[1], 2])
    assert np.linalg.matrix_rank(r5) == 5


def test_rigidity_of_sensing_graphs():
    # Square of side 1: sides read 0.95 <= 1.2, diagonals read 1.36 > 1.2.
    assert rigidity(SQUARE, MAST, 1.2) == {
        "rank": 4,
        "required": 5,
        "rigid": False,
        "n": 4,
        "edges": 4,
    }
    # 60-degree rhombus of side 1: one diagonal is 1 (sensed), the other 1.73 (not).
    rhombus = np.array([[0.0, 0.0], [1.0, 0.0], [1.5, math.sqrt(3) / 2], [0.5, math.sqrt(3) / 2]])
    assert rigidity(rhombus, MAST, 1.2) == {
        "rank": 5,
        "required": 5,
        "rigid": True,
        "n": 4,
        "edges": 5,
    }
    tri = rigidity(triangle(0.85), MAST, 1.2)
    assert (tri["rank"], tri["required"], tri["rigid"]) == (3, 3, True)
    # Collinear triangle (flat, 3 edges): infinitesimally flexible, even with 1e-12 jitter.
    flat = np.array([[0.0, 0.0], [0.5, 1e-12], [1.0, 0.0]])
    assert rigidity(flat, MAST, 1.2)["rank"] == 2
    # The node mask drops robots (and their edges).
    assert rigidity(SQUARE, MAST, 1.2, nodes=[True, True, False, False])["rank"] == 1
    assert rigidity(SQUARE[:1], MAST, 1.2)["rigid"] is True  # one robot: vacuous


# ---------------------------------------------------------------------- events
def _event_scenario() -> Recording:
    """nexus_4 - nexus_1 - nexus_2 - nexus_3 on a line, 0.85 m apart (error 0, d = 0.8).

    t = 1.0: nexus_5 spawns 1.0 m above nexus_2 (own edge error 0.15), whose only true
             neighbor it is.
    t = 1.5: nexus_2 lurches 0.1 m right (its edges to 1 and 3: +-0.1, to 5: 0.155) and
             nexus_4 drifts 0.02 m left (edge 4-1, another part of the formation: 0.02).
    t = 2.0: all at equilibrium, nexus_5 0.85 m above nexus_2.
    t = 3.0: nexus_3 starts a scripted exit; at t = 3.5 it is 1.0 m from nexus_2 (error
             0.15, not counted).
    """
    home = np.array([[0.0, 0.0], [0.85, 0.0], [1.7, 0.0], [-0.85, 0.0], [NAN, NAN]])
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    p = np.stack([home] * t.size)
    p[2:4, 4] = [0.85, 1.0]
    p[4:, 4] = [0.85, 0.85]
    p[3, 1] = [0.95, 0.0]
    p[3, 3] = [-0.87, 0.0]
    p[7, 2] = [1.85, 0.0]
    controlled = np.ones((t.size, 5), bool)
    controlled[6:, 2] = False
    events = [
        {"time": 1.0, "type": "spawn", "agent": "nexus_5"},
        {"time": 3.0, "type": "exit", "agent": "nexus_3"},
    ]
    return make_recording(
        t, p, 0.8, controlled=controlled, events=events, meta={**META, "neighbor_range": 1.0}
    )


def test_event_peaks_split_by_neighbors():
    rec = _event_scenario()
    spawn, exit_ = event_metrics(rec, tol=0.05)
    assert spawn["neighbors"] == ["nexus_2"]
    assert spawn["window_end"] == 3.0
    assert spawn["peak_abs_error_neighbor_edges"] == pytest.approx(0.1)  # edges 2-1 and 2-3
    assert spawn["peak_abs_error_remote_edges"] == pytest.approx(0.02)  # edge 4-1
    assert spawn["peak_abs_error_agent_edges"] == pytest.approx(math.hypot(0.1, 1.0) - 0.85)
    assert spawn["peak_abs_error_all_edges"] == pytest.approx(math.hypot(0.1, 1.0) - 0.85)
    assert spawn["resettling_time"] == pytest.approx(1.0)  # back at t = 2.0
    # Window ends at t = 2.5: 5 robots, tree of 4 edges (4-1, 1-2, 2-3, 2-5).
    assert spawn["rigidity"] == {"rank": 4, "required": 7, "rigid": False, "n": 5, "edges": 4}
    # Farthest each other robot got from where it was at the spawn (t = 1.0 .. 2.5).
    assert spawn["incumbent_max_displacement"] == pytest.approx(
        {"nexus_1": 0.0, "nexus_2": 0.1, "nexus_3": 0.0, "nexus_4": 0.02}
    )

    assert exit_["neighbors"] == ["nexus_2"]
    assert exit_["window_end"] == 3.5
    assert math.isnan(exit_["peak_abs_error_agent_edges"])  # its edges are not counted
    assert exit_["peak_abs_error_all_edges"] == pytest.approx(0.0, abs=1e-12)
    assert exit_["resettling_time"] == 0.0
    assert exit_["rigidity"]["n"] == 4  # the exiting robot is not part of the formation
    assert "nexus_3" not in exit_["incumbent_max_displacement"]
    assert exit_["incumbent_max_displacement"]["nexus_2"] == 0.0

    with_scripted = event_metrics(rec, include_scripted=True)[1]
    assert with_scripted["peak_abs_error_agent_edges"] == pytest.approx(0.15)


def test_event_neighbors_are_read_where_the_robot_is_present():
    # nexus_3 (scripted) passes nexus_1 at t = 0, nexus_2 at t = 1 and is gone at t = 2;
    # nexus_4 appears at t = 1 next to nexus_1 although its spawn event says t = 0.5.
    p = np.full((3, 4, 2), NAN)
    p[:, 0], p[:, 1] = [0.0, 0.0], [5.0, 0.0]
    p[0, 2], p[1, 2] = [0.0, 0.85], [5.0, 0.85]
    p[1, 3], p[2, 3] = [0.0, -0.85], [5.0, -0.85]
    controlled = np.array([[True, True, False, False]] * 3)
    events = [
        {"time": 2.0, "type": "despawn", "agent": "nexus_3"},
        {"time": 0.5, "type": "spawn", "agent": "nexus_4"},
        {"time": 1.0, "type": "marker", "agent": None},
    ]
    rec = make_recording([0.0, 1.0, 2.0], p, 0.8, controlled=controlled, events=events)
    despawn, spawn, marker = event_metrics(rec)
    assert despawn["neighbors"] == ["nexus_2"]  # last present row before the event
    assert spawn["neighbors"] == ["nexus_1"]  # first present row after the event
    assert spawn["window_end"] == 1.0  # the marker is the next event
    assert marker["neighbors"] == [] and math.isnan(marker["peak_abs_error_neighbor_edges"])


# A hand-made run, built step by step, where every event metric is worked out by hand.
# d = 0.8 m, mast 0.05 m: zero error at a centre distance of 0.85 m; neighbors within a centre
# distance of 1.05 m. Row k is at t_k = 0.1 + 0.1 + ... (summed as a simulator does, so
# t_3 = 0.30000000000000004 and t_7 - t_5 = 0.19999999999999996).
# A = nexus_1, B = nexus_2, C = nexus_3, D = nexus_4 on a line (chain A-B-C-D), E = nexus_5.
#   rows 0-2   B at x = 0.93: e_AB = +0.08, e_BC = -0.08; rows 3-4 all at home (e = 0)
#   row 5      spawn E at (0, 0.95): its only neighbor is A (e_AE = 0.10; E-B 1.27 m apart)
#   row 6      A at x = -0.02: e_AE = hypot(0.02, 0.95) - 0.85 = 0.10021, e_AB = 0.02
#   row 7      E at (0, 0.89): e_AE = hypot(0.02, 0.89) - 0.85 = 0.04022 (<= tol);
#              D at x = 2.59: e_CD = 0.04
#   rows 8-11  A, D home, E at (0, 0.85): all errors 0
#   row 12     exit of D (scripted from here, its edges uncounted): D at 2.65, 2.75, 2.85
#   row 13     C at x = 1.73: e_BC = 0.03
#   row 15     exit_done of D (gone; at row 14 it was 1.15 m from C: no neighbors)
#   row 17     despawn of E; B at x = 0.95 and C at 1.80 to the end (row 20): e_AB = 0.10
HOME = {"nexus_1": (0.0, 0.0), "nexus_2": (0.85, 0.0), "nexus_3": (1.7, 0.0), "nexus_4": (2.55, 0.0)}
MOVES = {  # row -> {robot: position} departing from HOME (E from its spawn on)
    0: {"nexus_2": (0.93, 0.0)},
    1: {"nexus_2": (0.93, 0.0)},
    2: {"nexus_2": (0.93, 0.0)},
    5: {"nexus_5": (0.0, 0.95)},
    6: {"nexus_1": (-0.02, 0.0), "nexus_5": (0.0, 0.95)},
    7: {"nexus_1": (-0.02, 0.0), "nexus_5": (0.0, 0.89), "nexus_4": (2.59, 0.0)},
    12: {"nexus_4": (2.65, 0.0)},
    13: {"nexus_4": (2.75, 0.0), "nexus_3": (1.73, 0.0)},
    14: {"nexus_4": (2.85, 0.0)},
}


def _built_run() -> tuple[Recording, list[float]]:
    builder = RecordingBuilder(meta=dict(META, neighbor_range=1.0))
    times, t = [], 0.0
    for k in range(21):
        rows = {}
        for name in ["nexus_1", "nexus_2", "nexus_3", "nexus_4", "nexus_5"]:
            if (name == "nexus_4" and k >= 15) or (name == "nexus_5" and not 5 <= k < 17):
                continue
            position = MOVES.get(k, {}).get(name, HOME.get(name, (0.0, 0.85)))
            if k >= 17 and name in ("nexus_2", "nexus_3"):
                position = {"nexus_2": (0.95, 0.0), "nexus_3": (1.80, 0.0)}[name]
            scripted = name == "nexus_4" and k >= 12
            rows[name] = AgentRow(position=position, controlled=not scripted, desired=0.8)
        builder.append(t, rows)
        times.append(t)
        t += 0.1
    for row, kind, agent in [(5, "spawn", "nexus_5"), (12, "exit", "nexus_4"), (15, "exit_done", "nexus_4")]:
        builder.add_event(times[row], kind, agent)
    builder.add_event(times[17], "despawn", "nexus_5")
    return builder.build(), times


def test_event_metrics_of_a_hand_made_run():
    rec, times = _built_run()
    assert times[7] - times[5] != 0.2 and times[3] != 0.3  # summed steps are off the grid
    spawn, exit_, done, despawn = compute_metrics(rec, tol=0.05, window=0.35)["events"]

    assert spawn["neighbors"] == ["nexus_1"]
    assert spawn["peak_abs_error_agent_edges"] == pytest.approx(math.hypot(0.02, 0.95) - 0.85, abs=1e-12)
    assert spawn["peak_abs_error_neighbor_edges"] == pytest.approx(0.02, abs=1e-12)  # A-B
    assert spawn["peak_abs_error_remote_edges"] == pytest.approx(0.04, abs=1e-12)  # C-D
    assert spawn["peak_abs_error_all_edges"] == spawn["peak_abs_error_agent_edges"]
    assert spawn["edge_counts"] == {"agent": 1, "neighbor": 1, "remote": 2}
    assert spawn["resettling_time"] == 0.2  # above tol last at row 6, within from row 7: on the grid
    assert (spawn["window_end"], spawn["window_closed_by"]) == (times[12], "next event")
    assert spawn["incumbent_max_displacement"] == pytest.approx(
        {"nexus_1": 0.02, "nexus_2": 0.0, "nexus_3": 0.0, "nexus_4": 0.04}, abs=1e-12
    )
    assert spawn["rigidity"] == {"rank": 4, "required": 7, "rigid": False, "n": 5, "edges": 4}

    assert exit_["neighbors"] == ["nexus_3"]  # C-D is a true edge, though not counted
    assert exit_["peak_abs_error_agent_edges"] is None and exit_["edge_counts"]["agent"] == 0
    assert exit_["peak_abs_error_neighbor_edges"] == pytest.approx(0.03, abs=1e-12)  # B-C
    assert exit_["peak_abs_error_remote_edges"] == pytest.approx(0.0, abs=1e-12)  # A-B, A-E
    assert exit_["resettling_time"] == 0.0  # never above tol
    assert exit_["incumbent_max_displacement"]["nexus_3"] == pytest.approx(0.03, abs=1e-12)

    assert done["neighbors"] == []  # read at row 14, D 1.15 m from C
    assert done["peak_abs_error_neighbor_edges"] is None
    assert done["edge_counts"] == {"agent": 0, "neighbor": 0, "remote": 3}

    assert despawn["neighbors"] == ["nexus_1"]  # read at row 16, E's last row
    assert despawn["peak_abs_error_agent_edges"] is None
    assert despawn["peak_abs_error_neighbor_edges"] == pytest.approx(0.1, abs=1e-12)  # A-B
    assert despawn["resettling_time"] is None  # e_AB = 0.1 to the last row
    assert (despawn["window_end"], despawn["window_closed_by"]) == (times[20], "end of run")
    assert despawn["incumbent_max_displacement"] == pytest.approx(
        {"nexus_1": 0.0, "nexus_2": 0.0, "nexus_3": 0.0}, abs=1e-12
    )


def test_settling_and_steady_state_of_a_hand_made_run():
    rec, times = _built_run()
    m = compute_metrics(rec, tol=0.05, window=0.35)
    assert m["settling_time"] == 0.3  # B within tol from row 3 on, up to the spawn
    assert m["settling_window_end"] == times[5]
    assert m["final_max_abs_error"] == pytest.approx(0.1, abs=1e-12)
    # Rows 17-20: edges A-B (e = 0.1 both ways) and B-C (0 both ways).
    steady = m["steady_state"]
    assert steady["window_start"] == times[17]
    assert steady["rms_error"] == pytest.approx(math.sqrt(0.005), abs=1e-12)
    assert steady["max_abs_error"] == pytest.approx(0.1, abs=1e-12)
    assert steady["mean_error"] == pytest.approx(0.05, abs=1e-12)
    assert m["rigidity"] == {"rank": 2, "required": 3, "rigid": False, "n": 3, "edges": 2}


def test_an_event_that_did_not_happen_is_listed_counted_and_bounds_no_window():
    rec = _event_scenario()
    failed = {
        "time": 2.0,
        "type": "spawn_failed",
        "agent": "nexus_6",
        "event": "spawn",
        "due": 1.5,
        "waited": 0.5,
        "blocked_by": ["nexus_2"],
        "reason": "blocked by nexus_2 for 0.5 s (max_wait 0.5 s); gave up at 2.0 s",
    }
    rec = dataclasses.replace(rec, events=[rec.events[0], failed, rec.events[1]])
    spawn, listed, exit_ = event_metrics(rec, tol=0.05)
    assert spawn["executed"] and exit_["executed"]
    assert spawn["window_end"] == 3.0  # the exit, not the spawn that did not happen at 2.0
    assert spawn["rigidity"]["n"] == 5  # read at t = 2.5, as without the record
    assert listed["executed"] is False
    assert {k: listed[k] for k in failed} == failed
    assert math.isnan(listed["peak_abs_error_all_edges"]) and listed["neighbors"] == []
    assert compute_metrics(rec)["event_counts"] == {"executed": 2, "not_executed": 1}


def test_compute_metrics_is_json_with_none_for_nan():
    m = compute_metrics(_event_scenario(), tol=0.05, window=1.0)
    text = json.dumps(m, allow_nan=False)  # raises on NaN or numpy types
    assert json.loads(text) == m
    for key in (
        "tol",
        "window",
        "t_start",
        "t_end",
        "n_steps",
        "agents",
        "settling_time",
        "settling_window_end",
        "final_max_abs_error",
        "steady_state",
        "events",
        "centroid",
        "separation",
        "collisions",
        "effort",
        "rigidity",
    ):
        assert key in m, key
    assert m["events"][1]["peak_abs_error_agent_edges"] is None
    assert m["events"][0]["neighbors"] == ["nexus_2"]
    assert m["settling_time"] == 0.0  # within tol before the spawn at t = 1.0
    assert m["settling_window_end"] == 1.0
    assert m["effort"]["total"] == 0.0  # commands are NaN: nothing commanded
    assert isinstance(m["separation"]["min_distance"], float)
    assert m["rigidity"]["n"] == 4


def test_missing_geometry_is_named():
    rec = make_recording([0.0], np.zeros((1, 1, 2)), 0.8, meta={"mast_radius": 0.05})
    with pytest.raises(ValueError, match=r"meta\.neighbor_range"):
        compute_metrics(rec)
    assert compute_metrics(rec, neighbor_range=1.2)["rigidity"]["rigid"] is True


# ---------------------------------------------------------------------- safety and effort
def test_min_separation():
    # nexus_1 fixed, nexus_2 approaching then backing off; nexus_3 scripted, absent at t = 0.
    gaps = [1.0, 0.5, 0.45, 0.6]
    p = np.array([[[0.0, 0.0], [g, 0.0], [0.0, 3.0]] for g in gaps])
    p[0, 2] = NAN
    rec = make_recording(np.arange(4) * 0.1, p, 0.8, controlled=np.zeros((4, 3), bool))
    s = min_separation(rec)
    assert s["min_distance"] == pytest.approx(0.45)
    assert s["min_gap"] == pytest.approx(0.45 - 0.4)
    assert s["pair"] == ["nexus_1", "nexus_2"]
    assert s["time"] == pytest.approx(0.2)
    assert min_separation(rec, body_radius=0.1)["min_gap"] == pytest.approx(0.25)
    no_body = make_recording(np.arange(4) * 0.1, p, 0.8, meta={"mast_radius": 0.05})
    assert math.isnan(min_separation(no_body)["min_gap"])


def test_collision_count_counts_rising_edges():
    flags = np.array(
        [
            [False, True, False],
            [True, False, True],
            [True, False, True],
            [False, False, False],
            [True, False, False],
            [False, True, False],
        ]
    )
    p = np.zeros((6, 3, 2))
    p[:, 1, 0] = 5.0
    p[:, 2, 1] = 5.0
    p[0, 2] = NAN  # nexus_3 appears at row 1 already colliding: one rising edge
    rec = make_recording(np.arange(6) * 0.1, p, 0.8, collisions=flags)
    c = collision_count(rec)
    assert c["per_agent"] == {"nexus_1": 2, "nexus_2": 2, "nexus_3": 1}
    assert c["total"] == 5


def test_control_effort_constant_command():
    t = np.round(np.arange(0, 21) * 0.1, 10)  # reset row at 0, then 20 steps to 2 s
    p = np.zeros((21, 3, 2))
    p[:, 1, 0] = 5.0
    p[:, 2, 1] = 5.0
    u = np.zeros((21, 3, 2))
    u[:] = [0.1, 0.2]  # |u|^2 = 0.05 m^2/s^2
    u[0] = NAN  # nothing commanded at reset
    controlled = np.ones((21, 3), bool)
    controlled[:, 1] = False  # scripted: not policy effort
    controlled[11:, 2] = False  # controlled for rows 1..10 only (1 s)
    rec = make_recording(t, p, 0.8, commands=u, controlled=controlled)
    eff = control_effort(rec)
    assert eff["per_agent"]["nexus_1"] == pytest.approx(0.05 * 2.0)
    assert eff["per_agent"]["nexus_2"] == 0.0
    assert eff["per_agent"]["nexus_3"] == pytest.approx(0.05 * 1.0)
    assert eff["total"] == pytest.approx(0.15)
    # Row 0 commanded too: it is held for control_dt.
    u[0] = [0.1, 0.2]
    rec = make_recording(t, p, 0.8, commands=u, controlled=controlled)
    assert control_effort(rec)["per_agent"]["nexus_1"] == pytest.approx(0.05 * 2.1)
    assert control_effort(rec, control_dt=0.5)["per_agent"]["nexus_1"] == pytest.approx(0.125)


def test_formation_displacement_leaves_out_robots_on_a_script():
    rec = _event_scenario()
    controlled = rec.controlled.copy()
    controlled[:, 3] = False  # nexus_4 is on a scripted approach the whole time
    scripted = make_recording(
        rec.times,
        rec.positions,
        0.8,
        controlled=controlled,
        events=rec.events,
        meta={**META, "neighbor_range": 1.0},
    )
    spawn = event_metrics(scripted, tol=0.05)[0]
    assert spawn["incumbent_max_displacement"]["nexus_4"] == pytest.approx(0.02)
    assert spawn["formation_max_displacement"] == pytest.approx(
        {"nexus_1": 0.0, "nexus_2": 0.1, "nexus_3": 0.0}
    )
