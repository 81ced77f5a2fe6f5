""":class:`~formation_env.scenario.tasks.learner.LearnerMeasures` of many worlds in one call.

:class:`BatchMeasures` keeps the measures of M learner episodes (one per world, each with its
own formation size and layout) and updates them all from the worlds' true positions with a
few vectorised numpy operations instead of M Python passes. Every snapshot is bit for bit the
one ``LearnerMeasures`` gives for that world: the same float64 operations in the same order
(squared distances ``dx * dx + dy * dy`` and ``sqrt`` as the sensing graph computes them,
``numpy.hypot`` where the measures use it, sums of the learner's edge terms accumulated in
edge order), which the learner vector env's tests check against ``SingleAgentEnv`` over whole
episodes. Sums over more than :data:`_PADDED_MAX` neighbours fall back to one ``numpy.sum``
per world (numpy switches to pairwise summation there).

Robots must not join or leave during an episode (learner tasks have no events).
"""

from __future__ import annotations

import numpy as np

from formation_env.config.learner import LearnerTaskConfig
from formation_env.scenario.tasks.episodes import EpisodePlan
from formation_env.scenario.tasks.learner import _CLEARANCE_CAP, LearnerMeasures, MeasuresSnapshot

__all__ = ["BatchMeasures"]

#: Up to this many other robots per world, the learner's edge sums run as one row-wise
#: reduction of a zero-padded (M, W) array (numpy adds fewer than 8 terms in order).
_PADDED_MAX = 7


class _Episode:
    """Rows (in the world's ``names`` order) and state of one world's episode."""

    __slots__ = (
        "coef",
        "first",
        "hold_start",
        "incumbents",
        "last",
        "learner",
        "n",
        "others",
        "reference",
        "second",
    )

    def __init__(self, measures: LearnerMeasures, names: list[str]) -> None:
        plan = measures.plan
        row = {n: k for k, n in enumerate(names)}
        self.n = len(names)
        self.learner = row[plan.learner]
        self.others = np.array([k for k in range(self.n) if k != self.learner], np.intp)
        present = [a for a in plan.incumbents if a in row]
        self.incumbents = np.array([row[a] for a in present], np.intp)
        self.reference = np.array([measures._reference[a] for a in present]).reshape(-1, 2)
        slot = plan.slot
        if slot is not None:
            self.first, self.second = row[slot.first], row[slot.second]
            self.coef = slot.side * (np.sqrt(3) / 2) * slot.spacing
        else:
            self.first = self.second = -1
            self.coef = 0.0
        self.hold_start = measures._hold_start
        self.last: MeasuresSnapshot = measures.last


class _Index:
    """Flat indices over the concatenated robots of every world (rebuilt when a world starts)."""

    def __init__(self, episodes: list[_Episode], d: float) -> None:
        m = len(episodes)
        sizes = np.array([e.n for e in episodes])
        self.starts = np.concatenate([[0], np.cumsum(sizes)])
        off = self.starts[:-1]
        src, dst, world = [], [], []
        for w, e in enumerate(episodes):
            inc = e.incumbents + off[w]
            src.append(np.repeat(inc, len(inc)))
            dst.append(np.tile(inc, len(inc)))
            world.append(np.full(len(inc) * len(inc), w))
        src, dst, world = np.concatenate(src), np.concatenate(dst), np.concatenate(world)
        keep = src != dst
        self.pair_src, self.pair_dst, self.pair_world = src[keep], dst[keep], world[keep]
        self.width = max(len(e.others) for e in episodes)
        self.learner = np.array([e.learner for e in episodes]) + off
        cols = np.zeros((m, self.width), np.intp)
        self.valid = np.zeros((m, self.width), dtype=bool)
        for w, e in enumerate(episodes):
            cols[w, : len(e.others)] = e.others + off[w]
            self.valid[w, : len(e.others)] = True
        self.cols = cols
        self.inc_rows = np.concatenate([e.incumbents + off[w] for w, e in enumerate(episodes)])
        self.inc_world = np.concatenate([np.full(len(e.incumbents), w) for w, e in enumerate(episodes)])
        self.reference = np.concatenate([e.reference for e in episodes])
        self.has_incumbents = np.array([len(e.incumbents) > 0 for e in episodes])
        join = np.array([e.first >= 0 for e in episodes])
        self.join = join
        self.first = np.where(join, [e.first for e in episodes], 0) + off
        self.second = np.where(join, [e.second for e in episodes], 0) + off
        self.coef = np.array([e.coef for e in episodes])
        # which column of the learner's row holds the slot's robots (-1: none)
        self.first_col = np.array([_col(e, e.first) for e in episodes])
        self.second_col = np.array([_col(e, e.second) for e in episodes])
        self.d = d


def _col(episode: _Episode, row: int) -> int:
    if row < 0:
        return -1
    return int(np.flatnonzero(episode.others == row)[0])


class BatchMeasures:
    """The measures of ``num_worlds`` learner episodes (module docstring).

    Args:
        task: the task (success rule, kind) every world runs.
        num_worlds: M.
    """

    def __init__(self, task: LearnerTaskConfig, num_worlds: int) -> None:
        self.task = task
        self._episodes: list[_Episode | None] = [None] * num_worlds
        self._index: _Index | None = None
        self._geometry: tuple[float, float, float] | None = None

    def start(
        self,
        world: int,
        plan: EpisodePlan,
        names: list[str],
        positions: np.ndarray,
        collided: dict,
        time: float,
    ) -> MeasuresSnapshot:
        """Start world ``world``'s episode ``plan`` from robots ``names`` at ``positions``
        ((n, 2) m) at ``time`` (s); returns its first snapshot (``LearnerMeasures.reset``)."""
        measures = LearnerMeasures(plan, self.task)
        snapshot = measures.reset(names, positions, collided, time)
        self._episodes[world] = _Episode(measures, names)
        cfg = plan.config
        geometry = (cfg.robot.mast_radius, cfg.formation.neighbor_range, cfg.formation.distance)
        if self._geometry is not None and geometry != self._geometry:
            raise ValueError("every world of a learner task must share mast radius, range and distance")
        self._geometry = geometry
        self._index = None
        return snapshot

    def update(
        self, positions: np.ndarray, collided: np.ndarray, times: np.ndarray
    ) -> list[MeasuresSnapshot]:
        """Measure every world after one step.

        Args:
            positions: (N, 2) m, the worlds' robots concatenated in world order, each world's
                rows in its ``names`` order.
            collided: (M,) bool, the learner touches something now.
            times: (M,) simulated time of each world, s.
        """
        episodes = self._episodes
        if self._index is None:
            self._index = _Index(episodes, self._geometry[2])
        ix = self._index
        mast, rng, d = self._geometry
        task = self.task
        m = len(episodes)
        reach = rng + mast
        reach2 = reach * reach
        p = positions
        # incumbent-incumbent edges of the true sensing graph: peak |e| per world
        dx = p[ix.pair_dst, 0] - p[ix.pair_src, 0]
        dy = p[ix.pair_dst, 1] - p[ix.pair_src, 1]
        d2 = dx * dx + dy * dy
        edge = d2 <= reach2
        peak_now = np.zeros(m)
        np.maximum.at(peak_now, ix.pair_world[edge], np.abs(np.sqrt(d2[edge]) - mast - d))
        # incumbents' displacement from t = 0
        moved = p[ix.inc_rows] - ix.reference
        dist = np.hypot(moved[:, 0], moved[:, 1])
        displacement_now = np.zeros(m)
        np.maximum.at(displacement_now, ix.inc_world, dist)
        # the learner's edges, one padded row per world, in edge (row) order
        lx, ly = p[ix.learner, 0][:, None], p[ix.learner, 1][:, None]
        dx = p[ix.cols, 0] - lx
        dy = p[ix.cols, 1] - ly
        d2 = dx * dx + dy * dy
        neighbor = ix.valid & (d2 <= reach2)
        e = np.where(neighbor, np.sqrt(d2) - mast - d, 0.0)
        count = neighbor.sum(axis=1)
        within = (neighbor & (np.abs(e) < task.success.tolerance)).sum(axis=1)
        if ix.width <= _PADDED_MAX:
            squared = np.add.reduce(e * e, axis=1)
            absolute = np.add.reduce(np.abs(e), axis=1)
        else:
            squared = np.array([np.sum(e[w][neighbor[w]] ** 2) for w in range(m)])
            absolute = np.array([np.sum(np.abs(e[w][neighbor[w]])) for w in range(m)])
        learner = p[ix.learner]
        if task.kind == "join":
            pf, ps = p[ix.first], p[ix.second]
            hf = np.hypot(*(pf - learner).T)
            hs = np.hypot(*(ps - learner).T)
            rows = np.arange(m)
            out_f = ~neighbor[rows, np.maximum(ix.first_col, 0)]
            out_s = ~neighbor[rows, np.maximum(ix.second_col, 0)]
            slot_error = np.where(out_f, np.abs(hf - mast - d), 0.0)
            slot_error = slot_error + np.where(out_s, np.abs(hs - mast - d), 0.0)
            edge_v = ps - pf
            length = np.maximum(np.hypot(edge_v[:, 0], edge_v[:, 1]), 1e-12)
            normal = np.stack([-edge_v[:, 1], edge_v[:, 0]], axis=1) / length[:, None]
            slot_xy = (pf + ps) / 2 + ix.coef[:, None] * normal
            target = np.hypot(*(learner - slot_xy).T)
            target = np.where(ix.join, target, 0.0)
        else:
            slot_error = np.zeros(m)
            gap = p[ix.inc_rows] - learner[ix.inc_world]
            nearest = np.full(m, np.inf)
            np.minimum.at(nearest, ix.inc_world, np.hypot(gap[:, 0], gap[:, 1]))
            cap = rng + _CLEARANCE_CAP
            target = np.where(ix.has_incumbents, np.minimum(nearest - mast, cap), cap)
        return [
            self._snapshot(
                w,
                float(times[w]),
                bool(collided[w]),
                float(peak_now[w]),
                float(displacement_now[w]),
                int(count[w]),
                int(within[w]),
                float(squared[w]),
                float(absolute[w]),
                float(slot_error[w]),
                float(target[w]),
            )
            for w in range(m)
        ]

    def _snapshot(
        self,
        w: int,
        time: float,
        collided: bool,
        edge_peak_now: float,
        displacement_now: float,
        neighbors: int,
        within: int,
        squared: float,
        absolute: float,
        slot_error: float,
        target: float,
    ) -> MeasuresSnapshot:
        """The scalar bookkeeping of ``LearnerMeasures._measure`` for world ``w``."""
        task, ep = self.task, self._episodes[w]
        previous = ep.last
        collision_steps = previous.collision_steps + int(collided)
        if task.kind == "join":
            condition = within >= task.success.min_neighbors and edge_peak_now < task.success.tolerance
        else:
            condition = neighbors == 0 and collision_steps == 0
        if not condition:
            ep.hold_start = None
        elif ep.hold_start is None:
            ep.hold_start = time
        was = previous.success
        success = was
        if not was and condition:
            needed = task.success.hold if task.kind == "join" else 0.0
            success = time - ep.hold_start >= needed - 1e-9
        time_to_success = previous.time_to_success
        if success and not was:
            time_to_success = ep.hold_start
        peak_displacement = max(displacement_now, previous.peak_displacement)
        peak_edge = max(edge_peak_now, previous.peak_edge_error)
        progress = previous.target - target if task.kind == "join" else target - previous.target
        ep.last = MeasuresSnapshot(
            time=time,
            condition=bool(condition),
            success=bool(success),
            succeeded_now=bool(success and not was),
            time_to_success=time_to_success,
            peak_displacement=peak_displacement,
            peak_edge_error=peak_edge,
            displacement_growth=peak_displacement - previous.peak_displacement,
            edge_peak_growth=peak_edge - previous.peak_edge_error,
            learner_neighbors=neighbors,
            learner_within=within,
            learner_squared_error=squared,
            learner_abs_error=absolute,
            slot_error=slot_error,
            collided=collided,
            collision_steps=collision_steps,
            target=target,
            progress=float(progress),
        )
        return ep.last
