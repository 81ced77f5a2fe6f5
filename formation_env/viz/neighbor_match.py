"""Which true robot each perceived neighbour is, so that perceived and true error figures agree.

A robot's perception reports its neighbours in scan order (``Recording.perceived_error`` and
``perceived_bearing``, slot ``k`` = the k-th cluster of its scan), so slot 1 is a different
robot from one robot to the next and even from one step to the next. The perceived-error
figure labels a line by the robot it shows instead, found from ground truth (which plots may
use; policies never do):

1. the perceived neighbour's mast centre, world frame, m:
   ``q = p_i + (e_k + d_i + mast_radius) * (cos(b_k + h_i), sin(b_k + h_i))``, with ``p_i`` the
   robot's true position, ``h_i`` its heading, ``b_k`` the perceived bearing (robot frame),
   ``e_k + d_i`` the perceived reading (distance to the mast surface);
2. the true robot ``j != i`` present at that step whose centre is nearest to ``q``, if it is
   closer than :data:`MATCH_RADIUS_BODIES` body radii (``meta["body_radius"]``, 0.2 m by
   default). Bodies never overlap, so centres are at least two body radii apart and at most
   one robot is that close; a wall or obstacle return puts ``q`` inside the wall or obstacle,
   at least a body radius from every robot centre, so it matches nobody;
3. otherwise the slot is *unmatched* (:data:`~formation_env.viz.style.UNMATCHED_LABEL`).

Perception errors are far below the radius: the thesis perception is off by up to 0.9 mm in
range and 0.9 deg in bearing (16 mm at 1.2 m), the lab sensor model by about 1 % of the range.

When one robot is reported twice in one scan (the thesis perception splits a robot straight
behind, on the scan's reference point, into two neighbours), the report nearest to it is
``rank`` 0 and the other ``rank`` 1. A robot whose heading the recording does not know (a
version-1 recording) cannot be matched: :func:`perceived_lines` returns None for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_env.analysis.recording import Recording

__all__ = ["MATCH_RADIUS_BODIES", "UNMATCHED", "PerceivedLine", "match_perceived", "perceived_lines"]

#: A perceived mast centre matches a robot within this many body radii of the robot's centre.
MATCH_RADIUS_BODIES = 1.0
#: :func:`match_perceived` value of a slot that matches no robot.
UNMATCHED = -1
#: ... and of an empty slot (no report, robot absent, or heading unknown).
_EMPTY = -2


def match_perceived(rec: Recording) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """The true robot of every perception slot, and how far the report is from it.

    Returns ``(match, gap)``, both ``(T, N, K)``: ``match`` holds column indices into
    ``rec.agents``, :data:`UNMATCHED` (-1) where the slot holds a report that matches no robot,
    -2 where the slot is empty (NaN) or the reporting robot's heading is unknown; ``gap`` is the
    distance (m) from the reported mast centre to the matched robot's centre (NaN otherwise).
    See the module docstring.
    """
    t, n, k = rec.perceived_error.shape
    match = np.full((t, n, k), _EMPTY, dtype=np.intp)
    gap = np.full((t, n, k), np.nan)
    if t == 0 or n == 0 or k == 0:
        return match, gap
    mast = float(rec.meta.get("mast_radius") or 0.05)
    radius = MATCH_RADIUS_BODIES * float(rec.meta.get("body_radius") or 0.2)
    reach = rec.perceived_error + rec.desired[None, :, None] + mast  # (T, N, K) centre distance, m
    angle = rec.perceived_bearing + rec.headings[None, :, None]  # world frame, rad
    reported = np.isfinite(reach) & np.isfinite(angle) & rec.present[:, :, None]
    never_self = np.eye(n, dtype=bool)[:, None, :]  # (N, 1, N)
    for row in np.flatnonzero(reported.any(axis=(1, 2))).tolist():
        p = rec.positions[row]  # (N, 2), NaN where absent
        q = p[:, None, :] + reach[row, :, :, None] * np.stack(
            [np.cos(angle[row]), np.sin(angle[row])], axis=-1
        )
        d = np.linalg.norm(q[:, :, None, :] - p[None, None, :, :], axis=-1)  # (N, K, N)
        d = np.where(never_self | np.isnan(d), np.inf, d)
        nearest = np.argmin(d, axis=-1)
        dist = np.take_along_axis(d, nearest[..., None], axis=-1)[..., 0]
        ok = reported[row]
        close = ok & (dist < radius)
        match[row][ok] = UNMATCHED
        match[row][close] = nearest[close]
        gap[row][close] = dist[close]
    return match, gap


@dataclass(frozen=True)
class PerceivedLine:
    """One line of a robot's perceived-error panel.

    Attributes:
        neighbor: column (into ``rec.agents``) of the true robot the line shows, or None for
            unmatched reports (walls, obstacles, noise).
        rank: 0 for the neighbour's report nearest to it at each step; 1, 2, ... for further
            reports of the same neighbour in one scan (or further unmatched reports, in scan
            order).
        error: ``(T,)`` perceived error ``e = reading - d_i``, m; NaN where there is none.
    """

    neighbor: int | None
    rank: int
    error: NDArray[np.float64]


def perceived_lines(rec: Recording, order: list[int]) -> dict[int, list[PerceivedLine] | None]:
    """The lines of every robot's perceived-error panel: ``{column: lines}``.

    ``lines`` is None for a robot whose heading is unknown. Otherwise matched lines come first,
    in ``order`` of their neighbour (figure order, :func:`~formation_env.viz.style.robot_order`),
    then by rank; unmatched lines last. Only lines with at least one finite value appear.
    """
    match, gap = match_perceived(rec)
    position = {c: p for p, c in enumerate(order)}
    out: dict[int, list[PerceivedLine] | None] = {}
    for col in range(rec.n_agents):
        if not np.isfinite(rec.headings[col]):
            out[col] = None
            continue
        lines: dict[tuple[int, int], NDArray[np.float64]] = {}
        for row in np.flatnonzero((match[:, col] != _EMPTY).any(axis=1)).tolist():
            keys, errors = match[row, col], rec.perceived_error[row, col]
            for key in np.unique(keys[keys != _EMPTY]).tolist():
                mine = np.flatnonzero(keys == key)
                if key != UNMATCHED:
                    mine = mine[np.argsort(gap[row, col, mine], kind="stable")]
                for rank, slot in enumerate(mine.tolist()):
                    lines.setdefault((key, rank), np.full(rec.n_steps, np.nan))[row] = errors[slot]
        keys = sorted(lines, key=lambda kr: (kr[0] == UNMATCHED, position.get(kr[0], len(order)), kr[1]))
        out[col] = [
            PerceivedLine(None if key == UNMATCHED else key, rank, lines[(key, rank)]) for key, rank in keys
        ]
    return out
