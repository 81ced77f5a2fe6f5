"""Recorded runs: the :class:`Recording` container, its on-disk format and an incremental builder.

A recording is everything the metrics (:mod:`formation_env.analysis.metrics`), the plots and the
benchmark need to judge a run after the fact, in the world frame and in simulated time. It holds
ground truth (positions, velocities, collisions) next to what each robot's own perception
reported, so that a plot can show both.

Fields
------
``T`` recorded steps, ``N`` robots (every id that appeared in the run, in order of first
appearance), ``K`` perception slots (the most neighbors any robot reported, or a fixed maximum).
A robot that is not in the world at a step has NaN position, velocity and command at that step.

===================== ========= ======= ==================================================
field                 shape     dtype   meaning (units, frame)
===================== ========= ======= ==================================================
``times``             (T,)      float64 simulated time after each recorded step, s;
                                        non-decreasing. Row 0 may be the reset state, t=0.
``agents``            [N]       str     robot ids, column order, e.g. ``"nexus_1"``.
``positions``         (T, N, 2) float64 centre position, world frame, m; NaN where absent.
``velocities``        (T, N, 2) float64 velocity, world frame, m/s; NaN where absent.
``commands``          (T, N, 2) float64 velocity commanded at that step (policy or
                                        scripted), world frame, m/s; NaN where absent or
                                        not commanded (e.g. the reset row).
``controlled``        (T, N)    bool    under policy control (in ``env.agents``); a
                                        scripted approach/exit robot is in the world but
                                        not controlled. Implies present.
``collisions``        (T, N)    bool    the body touches a body, a wall or an obstacle.
``desired``           (N,)      float64 desired distance d_i, m: a LIDAR reading to a
                                        neighbor's mast surface (centre distance
                                        d_i + mast_radius).
``perceived_error``   (T, N, K) float64 the robot's own per-neighbor error
                                        e_k = distance_k - d_i, m, scan order, NaN padded.
``perceived_bearing`` (T, N, K) float64 bearing of each perceived neighbor, robot frame,
                                        rad, scan order, NaN padded.
``events``            [E]       dict    ``{"time": s, "type": str, "agent": id | None}``
                                        plus any extra keys; env types: ``"spawn"``,
                                        ``"despawn"``, ``"exit"``, ``"exit_done"``, ...
``meta``              --        dict    JSON-serializable run description: ``config``,
                                        ``seed``, ``policy``, ``mast_radius``,
                                        ``body_radius``, ``neighbor_range``,
                                        ``control_dt``, anything else.
``headings``          (N,)      float64 each robot's fixed heading, rad, counter-clockwise
                                        from world +x; NaN = unknown (a version-1 file).
``arena``             --        Arena   the arena walls (:class:`~formation_env.sim.specs.Arena`,
                                        m), or None (no walls, or a version-1 file).
``obstacles``         [O]       spec    the static obstacles
                                        (:data:`~formation_env.sim.specs.Obstacle`: circle,
                                        segment, polygon; world frame, m); empty in a
                                        version-1 file.
===================== ========= ======= ==================================================

``present`` (derived, (T, N) bool) is "all position components finite".

The arena, the obstacles and the headings are what the pictures need to draw the world as
``env.render()`` does (:mod:`formation_env.viz.animation`, :mod:`formation_env.viz.trajectories`).

On-disk format (version 2)
--------------------------
One ``.npz`` file (a zip of ``.npy`` arrays, zlib-compressed, lossless: NaN payloads and every
bit of every float survive a round trip). It contains the arrays above under their field names
plus ``header``, a 0-d unicode array holding one JSON object::

    {"format": "formation_env.analysis.recording", "version": 2,
     "agents": [...], "events": [...], "meta": {...},
     "world": {"arena": {"width": ..., "height": ..., "center": [x, y]} | null,
               "obstacles": [{"type": "circle", "center": [x, y], "radius": r}, ...]}}

Version-1 files (no ``headings`` array, no ``world``) still load: headings NaN, no arena, no
obstacles.

It loads without pickle (``numpy.load(path, allow_pickle=False)``), so it is safe to open files
from elsewhere and readable from any numpy-capable tool. :meth:`Recording.save` writes
atomically: to a temporary file in the target directory, flushed and fsync'ed, then
``os.replace``'d over the target, so a reader never sees a half-written file.

Building a recording step by step
---------------------------------
>>> b = RecordingBuilder(meta={"mast_radius": 0.05, "neighbor_range": 1.2})
>>> b.append(0.0, {"nexus_1": AgentRow(position=(0.0, 0.0), desired=0.8)})
>>> b.append(0.1, {"nexus_1": AgentRow(position=(0.0, 0.01), desired=0.8),
...                "nexus_2": AgentRow(position=(0.85, 0.0), desired=0.8, controlled=False)})
>>> b.add_event(0.1, "spawn", "nexus_2")
>>> rec = b.build()
>>> rec.positions.shape
(2, 2, 2)

Version history
---------------
* 1: initial format.
* 2: ``headings``, ``arena`` and ``obstacles`` (the world's static geometry).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import TypeAdapter, ValidationError

from formation_env.sim.specs import Arena, Obstacle
from formation_env.util.atomic import atomic_path

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "AgentRow", "Recording", "RecordingBuilder"]

FORMAT_NAME = "formation_env.analysis.recording"
FORMAT_VERSION = 2
#: Versions :meth:`Recording.load` reads.
_READABLE_VERSIONS = (1, 2)
_OBSTACLE = TypeAdapter(Obstacle)

_ARRAY_FIELDS = (
    "times",
    "positions",
    "velocities",
    "commands",
    "controlled",
    "collisions",
    "desired",
    "perceived_error",
    "perceived_bearing",
)


def _json_default(obj: Any) -> Any:
    """Convert numpy scalars and arrays so that ``json.dumps`` accepts them."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def _float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: cannot convert to a float64 array ({exc})") from exc
    return arr


def _bool_array(name: str, value: ArrayLike) -> NDArray[np.bool_]:
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        return arr
    if arr.dtype.kind in "iu" and np.isin(arr, (0, 1)).all():
        return arr.astype(bool)
    raise ValueError(f"{name}: expected a bool array, got dtype {arr.dtype}")


def _check_shape(name: str, arr: np.ndarray, expected: tuple[int | None, ...]) -> None:
    ok = arr.ndim == len(expected) and all(
        e is None or e == s for e, s in zip(expected, arr.shape, strict=False)
    )
    if not ok:
        dims = ["?" if e is None else str(e) for e in expected]
        want = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")


def _rows_of(
    names: Sequence[str],
    positions: ArrayLike,
    velocities: ArrayLike,
    commands: ArrayLike,
    controlled: ArrayLike,
    collisions: ArrayLike,
    desired: ArrayLike,
    headings: ArrayLike,
    perceived_error: Sequence[ArrayLike] | None,
    perceived_bearing: Sequence[ArrayLike] | None,
) -> dict[str, AgentRow]:
    """The :class:`AgentRow` of each robot of :meth:`RecordingBuilder.append_arrays`'s arrays
    (for its per-row checks); arrays of another length than ``names`` raise ``ValueError``."""
    columns = {
        "positions": positions,
        "velocities": velocities,
        "commands": commands,
        "controlled": controlled,
        "collisions": collisions,
        "desired": desired,
        "headings": headings,
        "perceived_error": perceived_error,
        "perceived_bearing": perceived_bearing,
    }
    for field_name, value in columns.items():
        if value is not None and len(value) != len(names):
            raise ValueError(f"{field_name}: expected one entry per robot ({len(names)}), got {len(value)}")
    return {
        name: AgentRow(
            position=positions[k],
            velocity=velocities[k],
            command=commands[k],
            controlled=bool(controlled[k]),
            collision=bool(collisions[k]),
            desired=desired[k],
            perceived_error=() if perceived_error is None else perceived_error[k],
            perceived_bearing=() if perceived_bearing is None else perceived_bearing[k],
            heading=headings[k],
        )
        for k, name in enumerate(names)
    }


def _bulk_ok(
    names: Sequence[str],
    positions: ArrayLike,
    velocities: ArrayLike,
    commands: ArrayLike,
    desired: ArrayLike,
    headings: ArrayLike,
) -> bool:
    """Whether :meth:`RecordingBuilder.append_arrays` can take its arrays as they are: right
    shapes, finite positions and desired distances, finite-or-NaN headings, str ids."""
    m = len(names)
    try:
        p, v, u = (np.asarray(a, dtype=np.float64) for a in (positions, velocities, commands))
        d, h = np.asarray(desired, dtype=np.float64), np.asarray(headings, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return (
        all(isinstance(n, str) for n in names)
        and p.shape == (m, 2)
        and v.shape == (m, 2)
        and u.shape == (m, 2)
        and d.shape == (m,)
        and h.shape == (m,)
        and bool(np.isfinite(p).all())
        and bool(np.isfinite(d).all())
        and not bool(np.isinf(h).any())
    )


def _check_statics(arena: Any, obstacles: Any) -> tuple[Arena | None, list[Obstacle]]:
    """``arena`` and ``obstacles`` as specs; raises ``ValueError`` naming the bad one."""
    if arena is not None and not isinstance(arena, Arena):
        raise ValueError(f"arena: expected an Arena or None, got {type(arena).__name__}")
    if isinstance(obstacles, (str, Mapping)):
        raise ValueError("obstacles: expected a list of obstacle specs")
    out = []
    for k, obstacle in enumerate(obstacles):
        try:
            out.append(_OBSTACLE.validate_python(obstacle))
        except ValidationError as exc:
            raise ValueError(f"obstacles[{k}]: not an obstacle spec ({exc})") from exc
    return arena, out


@dataclass(eq=False)
class Recording:
    """A recorded run; see the module docstring for every field's shape, units and frame.

    Arrays are converted to their documented dtypes on construction and every shape is checked
    against ``T = len(times)``, ``N = len(agents)`` and ``K = perceived_error.shape[2]``; a
    mismatch raises ``ValueError`` naming the field.
    """

    times: NDArray[np.float64]
    agents: list[str]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    commands: NDArray[np.float64]
    controlled: NDArray[np.bool_]
    collisions: NDArray[np.bool_]
    desired: NDArray[np.float64]
    perceived_error: NDArray[np.float64]
    perceived_bearing: NDArray[np.float64]
    events: list[dict[str, Any]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    headings: NDArray[np.float64] | None = None
    arena: Arena | None = None
    obstacles: list[Obstacle] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = _float_array("times", self.times)
        _check_shape("times", self.times, (None,))
        if not np.isfinite(self.times).all():
            raise ValueError("times: must be finite")
        if np.any(np.diff(self.times) < 0):
            raise ValueError("times: must be non-decreasing")
        if isinstance(self.agents, str) or not all(isinstance(a, str) for a in self.agents):
            raise ValueError("agents: expected a list of str ids")
        self.agents = list(self.agents)
        if len(set(self.agents)) != len(self.agents):
            raise ValueError("agents: ids must be unique")
        t, n = self.times.shape[0], len(self.agents)
        for name in ("positions", "velocities", "commands"):
            arr = _float_array(name, getattr(self, name))
            _check_shape(name, arr, (t, n, 2))
            setattr(self, name, arr)
        for name in ("controlled", "collisions"):
            arr = _bool_array(name, getattr(self, name))
            _check_shape(name, arr, (t, n))
            setattr(self, name, arr)
        self.desired = _float_array("desired", self.desired)
        _check_shape("desired", self.desired, (n,))
        if not np.isfinite(self.desired).all():
            raise ValueError("desired: must be finite")
        self.perceived_error = _float_array("perceived_error", self.perceived_error)
        _check_shape("perceived_error", self.perceived_error, (t, n, None))
        k = self.perceived_error.shape[2]
        self.perceived_bearing = _float_array("perceived_bearing", self.perceived_bearing)
        _check_shape("perceived_bearing", self.perceived_bearing, (t, n, k))
        if np.any(self.controlled & ~self.present):
            ti, ni = np.argwhere(self.controlled & ~self.present)[0]
            raise ValueError(f"controlled: {self.agents[ni]} is controlled at row {ti} but has no position")
        self.events = [self._check_event(i, ev) for i, ev in enumerate(self.events)]
        if not isinstance(self.meta, Mapping):
            raise ValueError("meta: expected a dict")
        self.meta = dict(self.meta)
        self.headings = (
            np.full(n, np.nan) if self.headings is None else _float_array("headings", self.headings)
        )
        _check_shape("headings", self.headings, (n,))
        if np.isinf(self.headings).any():
            raise ValueError("headings: must be finite or NaN (unknown)")
        self.arena, self.obstacles = _check_statics(self.arena, self.obstacles)

    @staticmethod
    def _check_event(i: int, ev: Any) -> dict[str, Any]:
        if not isinstance(ev, Mapping):
            raise ValueError(f"events[{i}]: expected a dict, got {type(ev).__name__}")
        ev = dict(ev)
        for key in ("time", "type", "agent"):
            if key not in ev:
                raise ValueError(f"events[{i}]: missing key {key!r}")
        try:
            ev["time"] = float(ev["time"])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"events[{i}].time: expected a number") from exc
        if not math.isfinite(ev["time"]):
            raise ValueError(f"events[{i}].time: must be finite")
        if not isinstance(ev["type"], str):
            raise ValueError(f"events[{i}].type: expected a str")
        if ev["agent"] is not None and not isinstance(ev["agent"], str):
            raise ValueError(f"events[{i}].agent: expected a str id or None")
        return ev

    # ------------------------------------------------------------------ derived views
    @property
    def n_steps(self) -> int:
        """Number of recorded rows ``T``."""
        return int(self.times.shape[0])

    @property
    def n_agents(self) -> int:
        """Number of robot columns ``N``."""
        return len(self.agents)

    @property
    def present(self) -> NDArray[np.bool_]:
        """(T, N) bool: the robot is in the world (its position is finite)."""
        return np.isfinite(self.positions).all(axis=-1)

    def index(self, agent: str) -> int:
        """Column of ``agent``; raises ``KeyError`` if it never appeared."""
        try:
            return self.agents.index(agent)
        except ValueError:
            raise KeyError(agent) from None

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the recording to ``path`` (one ``.npz`` file, format above), atomically.

        The data go to a temporary file in the same directory, are flushed and fsync'ed, and
        the file is then renamed over ``path`` with ``os.replace``. The name is used as given
        (no suffix is appended). Returns the path written.
        """
        path = Path(path)
        header = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "agents": self.agents,
            "events": self.events,
            "meta": self.meta,
            "world": {
                "arena": None if self.arena is None else self.arena.model_dump(mode="json"),
                "obstacles": [o.model_dump(mode="json") for o in self.obstacles],
            },
        }
        try:
            header_json = json.dumps(header, default=_json_default)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"meta/events: not JSON serializable ({exc})") from exc
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        arrays["headings"] = self.headings
        arrays["header"] = np.array(header_json)
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Recording:
        """Read a recording written by :meth:`save` (no pickle involved).

        Reads versions 1 and 2; a version-1 file has no headings (NaN) and no static geometry.
        Raises ``ValueError`` if the file is not a formation_env recording or has an unknown
        format version, and the usual shape errors if its arrays are inconsistent.
        """
        with np.load(path, allow_pickle=False) as npz:
            if "header" not in npz.files:
                raise ValueError(f"{path}: not a formation_env recording (no header)")
            header = json.loads(str(npz["header"]))
            if header.get("format") != FORMAT_NAME:
                raise ValueError(f"{path}: not a formation_env recording")
            version = header.get("version")
            if version not in _READABLE_VERSIONS:
                raise ValueError(f"{path}: unsupported recording version {version!r}")
            names = _ARRAY_FIELDS + (("headings",) if version >= 2 else ())
            missing = [name for name in names if name not in npz.files]
            if missing:
                raise ValueError(f"{path}: missing arrays {missing}")
            arrays = {name: npz[name] for name in names}
        world = header.get("world") or {}
        try:
            arena = None if world.get("arena") is None else Arena.model_validate(world["arena"])
            obstacles = [_OBSTACLE.validate_python(o) for o in world.get("obstacles", [])]
        except ValidationError as exc:
            raise ValueError(f"{path}: bad world geometry in the header ({exc})") from exc
        return cls(
            agents=header["agents"],
            events=header["events"],
            meta=header["meta"],
            arena=arena,
            obstacles=obstacles,
            **arrays,
        )


@dataclass(frozen=True)
class AgentRow:
    """One robot's state at one recorded step, as handed to :meth:`RecordingBuilder.append`.

    ``position`` (2,) m and ``velocity`` (2,) m/s and ``command`` (2,) m/s are world frame;
    ``velocity``/``command`` default to NaN (unknown / not commanded). ``desired`` is the
    robot's d_i in m; it must be given at least once per robot over the run and never change.
    ``perceived_error`` (m) and ``perceived_bearing`` (rad, robot frame) are the robot's own
    perception, one entry per perceived neighbor in scan order, equal lengths. ``heading``
    (rad, world frame) is fixed for the episode: NaN (unknown) or the same value every time.
    """

    position: ArrayLike
    velocity: ArrayLike = (math.nan, math.nan)
    command: ArrayLike = (math.nan, math.nan)
    controlled: bool = True
    collision: bool = False
    desired: float | None = None
    perceived_error: ArrayLike = ()
    perceived_bearing: ArrayLike = ()
    heading: float = math.nan


@dataclass
class _Step:
    time: float
    columns: NDArray[np.intp]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    commands: NDArray[np.float64]
    controlled: NDArray[np.bool_]
    collisions: NDArray[np.bool_]
    perceived_error: list[NDArray[np.float64]]
    perceived_bearing: list[NDArray[np.float64]]


class RecordingBuilder:
    """Collect a run one step at a time and assemble a :class:`Recording`.

    Robots absent from a step's ``rows`` are recorded as absent (NaN). A robot id seen for the
    first time adds a column (order of first appearance). With ``max_neighbors=None`` the
    perception width ``K`` is the most neighbors any robot reported; with an int it is fixed
    and longer perception lists raise ``ValueError``.

    Args:
        meta: run description copied into :attr:`Recording.meta` (JSON-serializable); it can
            also be edited through :attr:`meta` before :meth:`build`.
        max_neighbors: fixed perception width ``K`` or ``None`` for "as wide as needed".
        arena: the world's arena walls (m), or None.
        obstacles: the world's static obstacles (world frame, m).
    """

    def __init__(
        self,
        meta: Mapping[str, Any] | None = None,
        *,
        max_neighbors: int | None = None,
        arena: Arena | None = None,
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        if max_neighbors is not None and max_neighbors < 0:
            raise ValueError("max_neighbors: must be >= 0")
        self.meta: dict[str, Any] = dict(meta or {})
        self.max_neighbors = max_neighbors
        self.arena, self.obstacles = _check_statics(arena, obstacles)
        self._headings: dict[str, float] = {}
        self._agents: list[str] = []
        self._column: dict[str, int] = {}
        self._desired: dict[str, float] = {}
        self._steps: list[_Step] = []
        self._events: list[dict[str, Any]] = []
        self._width = 0

    def __len__(self) -> int:
        return len(self._steps)

    @property
    def agents(self) -> list[str]:
        """Robot ids seen so far, in column order."""
        return list(self._agents)

    def set_desired(self, agent: str, desired: float) -> None:
        """Declare robot ``agent``'s desired distance d_i (m); a conflicting value raises."""
        d = float(desired)
        if not math.isfinite(d):
            raise ValueError(f"desired[{agent}]: must be finite, got {desired!r}")
        old = self._desired.get(agent)
        if old is not None and old != d:
            raise ValueError(f"desired[{agent}]: changed from {old} to {d} during the run")
        self._desired[agent] = d

    def add_event(self, time: float, type: str, agent: str | None, **extra: Any) -> None:
        """Record an event (``type`` e.g. ``"spawn"``) at simulated ``time`` (s)."""
        self._events.append({"time": float(time), "type": type, "agent": agent, **extra})

    def append(self, time: float, rows: Mapping[str, AgentRow]) -> None:
        """Record one step: ``rows`` maps each robot in the world to its :class:`AgentRow`."""
        t = float(time)
        if not math.isfinite(t):
            raise ValueError(f"time: must be finite, got {time!r}")
        if self._steps and t < self._steps[-1].time:
            raise ValueError(f"time: {t} is before the previous step {self._steps[-1].time}")
        m = len(rows)
        cols = np.empty(m, dtype=np.intp)
        pos = np.empty((m, 2))
        vel = np.empty((m, 2))
        cmd = np.empty((m, 2))
        ctrl = np.empty(m, dtype=bool)
        coll = np.empty(m, dtype=bool)
        perr: list[NDArray[np.float64]] = []
        pbear: list[NDArray[np.float64]] = []
        new: dict[str, int] = {}
        desired: dict[str, float] = {}
        headings: dict[str, float] = {}
        for k, (agent, row) in enumerate(rows.items()):
            where = f"rows[{agent}]"
            if not isinstance(agent, str):
                raise ValueError(f"{where}: agent ids must be str")
            p = _float_array(f"{where}.position", row.position)
            _check_shape(f"{where}.position", p, (2,))
            if not np.isfinite(p).all():
                raise ValueError(f"{where}.position: must be finite, got {p}")
            v = _float_array(f"{where}.velocity", row.velocity)
            _check_shape(f"{where}.velocity", v, (2,))
            u = _float_array(f"{where}.command", row.command)
            _check_shape(f"{where}.command", u, (2,))
            e = _float_array(f"{where}.perceived_error", row.perceived_error)
            b = _float_array(f"{where}.perceived_bearing", row.perceived_bearing)
            _check_shape(f"{where}.perceived_error", e, (None,))
            _check_shape(f"{where}.perceived_bearing", b, (e.shape[0],))
            if self.max_neighbors is not None and e.shape[0] > self.max_neighbors:
                raise ValueError(
                    f"{where}.perceived_error: {e.shape[0]} neighbors exceed "
                    f"max_neighbors={self.max_neighbors}"
                )
            if row.desired is not None:
                d = float(row.desired)
                old = self._desired.get(agent)
                if not math.isfinite(d) or (old is not None and old != d):
                    self.set_desired(agent, d)  # raises with the right message
                desired[agent] = d
            h = float(row.heading)
            if not math.isnan(h):
                old_h = self._headings.get(agent, h)
                if not math.isfinite(h) or old_h != h:
                    raise ValueError(f"{where}.heading: must be finite and fixed, got {h} (before: {old_h})")
                headings[agent] = h
            if agent in self._column:
                cols[k] = self._column[agent]
            else:
                cols[k] = new.setdefault(agent, len(self._agents) + len(new))
            pos[k], vel[k], cmd[k] = p, v, u
            ctrl[k], coll[k] = bool(row.controlled), bool(row.collision)
            perr.append(e)
            pbear.append(b)
        # Validated: commit (a failed append leaves the builder unchanged).
        self._desired.update(desired)
        self._headings.update(headings)
        self._column.update(new)
        self._agents.extend(new)
        self._width = max([self._width, *(e.shape[0] for e in perr)])
        self._steps.append(_Step(t, cols, pos, vel, cmd, ctrl, coll, perr, pbear))

    def append_arrays(
        self,
        time: float,
        names: Sequence[str],
        positions: ArrayLike,
        velocities: ArrayLike,
        commands: ArrayLike,
        controlled: ArrayLike,
        collisions: ArrayLike,
        desired: ArrayLike,
        headings: ArrayLike,
        perceived_error: Sequence[ArrayLike] | None = None,
        perceived_bearing: Sequence[ArrayLike] | None = None,
    ) -> None:
        """Record one step from arrays over ``names`` (m robots), as :meth:`append` does from rows.

        ``positions`` (m, 2) m, ``velocities`` (m, 2) m/s and ``commands`` (m, 2) m/s (NaN: not
        commanded) are world frame; ``controlled``, ``collisions`` (m,) bool; ``desired`` (m,)
        m; ``headings`` (m,) rad (NaN: unknown); ``perceived_error``/``perceived_bearing``: one
        array per robot (m / rad, equal lengths) or None (nothing perceived). The same checks
        as :meth:`append`, on whole arrays; a failed call leaves the builder unchanged.
        """
        if not _bulk_ok(names, positions, velocities, commands, desired, headings):
            self.append(
                time,
                _rows_of(
                    names,
                    positions,
                    velocities,
                    commands,
                    controlled,
                    collisions,
                    desired,
                    headings,
                    perceived_error,
                    perceived_bearing,
                ),
            )
            return  # (append raised, naming the robot and the field)
        t = float(time)
        if not math.isfinite(t):
            raise ValueError(f"time: must be finite, got {time!r}")
        if self._steps and t < self._steps[-1].time:
            raise ValueError(f"time: {t} is before the previous step {self._steps[-1].time}")
        m = len(names)
        empty = np.zeros(0)
        perr = (
            [empty] * m
            if perceived_error is None
            else [np.asarray(e, dtype=np.float64) for e in perceived_error]
        )
        pbear = (
            [empty] * m
            if perceived_bearing is None
            else [np.asarray(b, dtype=np.float64) for b in perceived_bearing]
        )
        for name, e, b in zip(names, perr, pbear, strict=True):
            if e.ndim != 1 or b.shape != e.shape:
                raise ValueError(
                    f"rows[{name}].perceived_bearing: expected shape ({e.shape[0]},), got {b.shape}"
                )
            if self.max_neighbors is not None and e.shape[0] > self.max_neighbors:
                raise ValueError(
                    f"rows[{name}].perceived_error: {e.shape[0]} neighbors exceed max_neighbors={self.max_neighbors}"
                )
        d = np.asarray(desired, dtype=np.float64)
        h = np.asarray(headings, dtype=np.float64)
        for k, name in enumerate(names):
            old = self._desired.get(name)
            if old is not None and old != d[k]:
                self.set_desired(name, float(d[k]))  # raises with the right message
            old_h = self._headings.get(name)
            if not math.isnan(h[k]) and old_h is not None and old_h != h[k]:
                raise ValueError(
                    f"rows[{name}].heading: must be finite and fixed, got {h[k]} (before: {old_h})"
                )
        new: dict[str, int] = {}
        cols = np.empty(m, dtype=np.intp)
        for k, name in enumerate(names):
            col = self._column.get(name)
            cols[k] = col if col is not None else new.setdefault(name, len(self._agents) + len(new))
        for k, name in enumerate(names):
            self._desired[name] = float(d[k])
            if not math.isnan(h[k]):
                self._headings[name] = float(h[k])
        self._column.update(new)
        self._agents.extend(new)
        self._width = max([self._width, *(e.shape[0] for e in perr)])
        self._steps.append(
            _Step(
                t,
                cols,
                np.array(positions, dtype=np.float64),
                np.array(velocities, dtype=np.float64),
                np.array(commands, dtype=np.float64),
                np.array(controlled, dtype=bool),
                np.array(collisions, dtype=bool),
                perr,
                pbear,
            )
        )

    def build(self) -> Recording:
        """Assemble the :class:`Recording` (the builder stays usable)."""
        missing = [a for a in self._agents if a not in self._desired]
        if missing:
            raise ValueError(f"desired: no desired distance given for {missing}")
        t, n = len(self._steps), len(self._agents)
        k = self.max_neighbors if self.max_neighbors is not None else self._width
        positions = np.full((t, n, 2), np.nan)
        velocities = np.full((t, n, 2), np.nan)
        commands = np.full((t, n, 2), np.nan)
        controlled = np.zeros((t, n), dtype=bool)
        collisions = np.zeros((t, n), dtype=bool)
        perceived_error = np.full((t, n, k), np.nan)
        perceived_bearing = np.full((t, n, k), np.nan)
        for row, step in enumerate(self._steps):
            c = step.columns
            positions[row, c] = step.positions
            velocities[row, c] = step.velocities
            commands[row, c] = step.commands
            controlled[row, c] = step.controlled
            collisions[row, c] = step.collisions
            for col, e, b in zip(c, step.perceived_error, step.perceived_bearing, strict=True):
                perceived_error[row, col, : e.shape[0]] = e
                perceived_bearing[row, col, : b.shape[0]] = b
        return Recording(
            times=np.array([s.time for s in self._steps], dtype=np.float64),
            agents=list(self._agents),
            positions=positions,
            velocities=velocities,
            commands=commands,
            controlled=controlled,
            collisions=collisions,
            desired=np.array([self._desired[a] for a in self._agents], dtype=np.float64),
            perceived_error=perceived_error,
            perceived_bearing=perceived_bearing,
            events=[dict(ev) for ev in self._events],
            meta=json.loads(json.dumps(self.meta, default=_json_default)),
            headings=np.array([self._headings.get(a, np.nan) for a in self._agents], dtype=np.float64),
            arena=self.arena,
            obstacles=list(self.obstacles),
        )
