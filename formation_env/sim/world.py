"""The pymunk world: holonomic Nexus robots, arena walls and static obstacles.

Frames and units
----------------
World frame: x right, y up, metres; angles counter-clockwise in radians. Every robot keeps its
heading for the whole episode (rotation is locked, as the thesis's robots never turn), so a
robot's frame is the world frame rotated by its ``heading``. Velocities are m/s, forces N,
time is simulated seconds (never wall time), counted in steps: ``World.time`` is
``steps * control_dt`` on the control grid (:mod:`formation_env.sim.clock`), never a drifting sum.

Robots
------
Each robot is one dynamic pymunk body carrying two circles with the same centre:

* the **body** (``RobotSpec.body_radius``, default 0.2 m) collides with other bodies, walls and
  obstacles, and is invisible to the LIDAR unless ``RobotSpec.body_visible``;
* the **mast** (``RobotSpec.mast_radius``, default 0.05 m) is what other robots' LIDARs see; it
  never collides.

A commanded world-frame velocity is tracked through a pivot joint to a kinematic control body
whose force is bounded by ``RobotSpec.force_bound`` (the usual pymunk top-down pattern): robots
accelerate at most ``force_bound / mass`` and push each other on contact instead of overlapping.

Shapes are filtered so that bodies collide with bodies and statics, masts with nothing, and
LIDAR queries see masts and statics (and bodies when visible), never their own robot.

Robots can be added and removed while the world runs (``add_robot`` / ``remove_robot``); the
space is never rebuilt. Anything non-finite is refused with a ``ValueError`` before it can
reach pymunk.

Scope: one module over ~500 lines on purpose. :class:`World` owns the pymunk space, and every
method here reads or writes it (bodies, batch state, contacts, placement queries); splitting
it would hand the space around between modules.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pymunk
import pymunk.batch

try:  # Chipmunk's C functions behind pymunk's wrappers (pymunk 7), for the per-step hot path
    from pymunk._chipmunk import lib as _chipmunk
except ImportError:  # pragma: no cover - another pymunk layout: the public API is used
    _chipmunk = None

from formation_env.sim.clock import grid_decimals, grid_time
from formation_env.sim.lattice import triangular_lattice
from formation_env.sim.specs import (
    Arena,
    CircleObstacle,
    Obstacle,
    PolygonObstacle,
    RobotSpec,
    SegmentObstacle,
)

__all__ = ["Robot", "World", "WorldGeometry", "lattice_world"]

# Collision categories (bit masks) for pymunk shape filters.
CAT_BODY = 0b0001
CAT_MAST = 0b0010
CAT_STATIC = 0b0100
CAT_QUERY = 0b1000

#: Arbiter fields read to find contacts: the two body ids, the contact count, the first depth.
_CONTACT_FIELDS = (
    pymunk.batch.ArbiterFields.BODY_A_ID
    | pymunk.batch.ArbiterFields.BODY_B_ID
    | pymunk.batch.ArbiterFields.CONTACT_COUNT
    | pymunk.batch.ArbiterFields.DISTANCE_1
)

#: From this many robots on, commands are written with one ``pymunk.batch`` call.
_BATCH_MIN = 32

#: Allowed overlap when placing a robot, m (guards against float round-off only).
PLACEMENT_TOLERANCE = 1e-9


def _finite_point(value: Sequence[float], what: str) -> tuple[float, float]:
    """Return ``value`` as a float pair, or raise ``ValueError`` naming ``what``."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,):
        raise ValueError(f"{what}: expected a pair (x, y), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: must be finite, got {arr.tolist()}")
    return float(arr[0]), float(arr[1])


@dataclass
class Robot:
    """One Nexus robot in the world.

    Attributes:
        name: agent id, e.g. ``"nexus_1"``.
        heading: fixed heading of the robot frame in the world, rad.
        group: pymunk shape-filter group (unique per robot, excludes its own shapes from its scan).
        body: the dynamic pymunk body (rotation locked).
        control: the kinematic body whose velocity is the current command.
        body_shape: collision circle.
        mast_shape: LIDAR-visible circle.
        joint: the force-bounded pivot joint from ``control`` to ``body``.
        command: last commanded world-frame velocity, m/s, shape (2,).
    """

    name: str
    heading: float
    group: int
    body: pymunk.Body
    control: pymunk.Body
    body_shape: pymunk.Circle
    mast_shape: pymunk.Circle
    joint: pymunk.PivotJoint
    command: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def position(self) -> np.ndarray:
        """World position of the centre, m, shape (2,)."""
        return np.array(self.body.position, dtype=np.float64)

    @property
    def velocity(self) -> np.ndarray:
        """World velocity, m/s, shape (2,)."""
        return np.array(self.body.velocity, dtype=np.float64)


@dataclass(frozen=True)
class WorldGeometry:
    """Everything the LIDAR can hit, as flat float64 arrays (world frame, m).

    Attributes:
        origins: (N, 2) scan origins (robot centres), in ``World.names`` order.
        headings: (N,) robot headings, rad.
        circle_centers: (M, 2) centres of ray-reflecting circles.
        circle_radii: (M,) their radii.
        circle_owner: (M,) index of the robot each circle belongs to, -1 for static circles.
        segment_a: (S, 2) first end points of ray-reflecting segments (walls, polygon edges).
        segment_b: (S, 2) second end points.
        rotated: False when every heading is 0 (robot frames parallel to the world frame).
    """

    origins: np.ndarray
    headings: np.ndarray
    circle_centers: np.ndarray
    circle_radii: np.ndarray
    circle_owner: np.ndarray
    segment_a: np.ndarray
    segment_b: np.ndarray
    rotated: bool = True


@dataclass(frozen=True)
class _BatchRows:
    """Robot rows in pymunk's native body order (see :meth:`World._rows`)."""

    body: np.ndarray
    control: np.ndarray
    index: dict[str, int]
    body_ids: np.ndarray
    headings: np.ndarray
    rotated: bool
    names: list[str]  # robot names in World.names order
    body_handles: tuple  # Chipmunk handles of the robots' bodies, in names order
    control_handles: tuple  # ... and of their control bodies


class World:
    """A 2-D pymunk world of Nexus robots, optional arena walls and static obstacles.

    Args:
        robot: physical robot spec shared by every robot.
        control_dt: control period, s: one :meth:`step` advances this much simulated time.
        physics_substeps: pymunk steps per control period (``dt = control_dt / substeps``).
        arena: optional rectangular walls.
        obstacles: static circles, segments and convex polygons.
    """

    def __init__(
        self,
        robot: RobotSpec | None = None,
        *,
        control_dt: float = 0.1,
        physics_substeps: int = 5,
        arena: Arena | None = None,
        obstacles: Iterable[Obstacle] = (),
    ) -> None:
        if not (math.isfinite(control_dt) and control_dt > 0):
            raise ValueError(f"control_dt: must be a positive finite number of seconds, got {control_dt}")
        if int(physics_substeps) != physics_substeps or physics_substeps < 1:
            raise ValueError(f"physics_substeps: must be an integer >= 1, got {physics_substeps}")
        self.robot_spec = robot if robot is not None else RobotSpec()
        self.control_dt = float(control_dt)
        self.physics_substeps = int(physics_substeps)
        #: Simulated time, s: ``steps * control_dt`` on the control grid (:mod:`~formation_env.sim.clock`).
        self.time = 0.0
        self.steps = 0
        self._time_decimals = grid_decimals(self.control_dt)

        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 20
        # Chipmunk's defaults are tuned for pixels; in metres keep overlap to well under 1 mm.
        self.space.collision_slop = 2e-4
        self.space.collision_bias = pow(1.0 - 0.3, 60.0)

        self._robots: dict[str, Robot] = {}
        self._batch = pymunk.batch.Buffer()
        self._batch_rows: _BatchRows | None = None
        self._circle_layouts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._next_group = 1
        self._static_body = self.space.static_body
        self.arena = arena
        self.obstacles: list[Obstacle] = list(obstacles)
        self._static_circles: list[tuple[tuple[float, float], float]] = []
        self._static_segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
        if arena is not None:
            corners = arena.corners()
            for k in range(4):
                self._add_static_segment(corners[k], corners[(k + 1) % 4])
        for obstacle in self.obstacles:
            self._add_obstacle(obstacle)
        self._segment_a = np.array([a for a, _ in self._static_segments], dtype=np.float64).reshape(-1, 2)
        self._segment_b = np.array([b for _, b in self._static_segments], dtype=np.float64).reshape(-1, 2)
        self._static_centers = np.array([c for c, _ in self._static_circles], dtype=np.float64).reshape(-1, 2)
        self._static_radii = np.array([r for _, r in self._static_circles], dtype=np.float64)

    # ------------------------------------------------------------------ statics
    @staticmethod
    def _static_filter() -> pymunk.ShapeFilter:
        return pymunk.ShapeFilter(categories=CAT_STATIC, mask=CAT_BODY | CAT_QUERY)

    def _add_static_segment(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        shape = pymunk.Segment(self._static_body, a, b, 0.0)
        shape.filter = self._static_filter()
        shape.friction = self.robot_spec.friction
        self.space.add(shape)
        self._static_segments.append((tuple(map(float, a)), tuple(map(float, b))))

    def _add_obstacle(self, obstacle: Obstacle) -> None:
        if isinstance(obstacle, CircleObstacle):
            shape = pymunk.Circle(self._static_body, obstacle.radius, obstacle.center)
            shape.filter = self._static_filter()
            shape.friction = self.robot_spec.friction
            self.space.add(shape)
            self._static_circles.append((tuple(map(float, obstacle.center)), float(obstacle.radius)))
        elif isinstance(obstacle, SegmentObstacle):
            self._add_static_segment(obstacle.a, obstacle.b)
        elif isinstance(obstacle, PolygonObstacle):
            shape = pymunk.Poly(self._static_body, list(obstacle.vertices), radius=0.0)
            shape.filter = self._static_filter()
            shape.friction = self.robot_spec.friction
            self.space.add(shape)
            verts = [tuple(map(float, v)) for v in obstacle.vertices]
            for k in range(len(verts)):
                self._static_segments.append((verts[k], verts[(k + 1) % len(verts)]))
        else:  # pragma: no cover - the Obstacle union is closed
            raise TypeError(f"unknown obstacle {obstacle!r}")

    # ------------------------------------------------------------------ robots
    @property
    def names(self) -> list[str]:
        """Ids of the robots in the world, in insertion order (the row order of every array)."""
        return list(self._robots)

    def __contains__(self, name: object) -> bool:
        return name in self._robots

    def __len__(self) -> int:
        return len(self._robots)

    def robot(self, name: str) -> Robot:
        """The robot called ``name``; ``KeyError`` naming it if absent."""
        try:
            return self._robots[name]
        except KeyError:
            raise KeyError(f"no robot {name!r} in the world") from None

    def blocking(self, position: Sequence[float], *, ignore: str | None = None) -> list[str]:
        """What a robot body placed at ``position`` would overlap.

        Returns the ids of overlapping robots, and ``"obstacle"`` / ``"wall"`` entries for
        statics; empty when the space is free. ``ignore`` skips one robot (e.g. itself).
        """
        pos = _finite_point(position, "position")
        found: list[str] = []
        probe_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        probe_body.position = pos
        probe = pymunk.Circle(probe_body, self.robot_spec.body_radius)
        probe.filter = pymunk.ShapeFilter(categories=CAT_BODY, mask=CAT_BODY | CAT_STATIC)
        owners = {r.body_shape: n for n, r in self._robots.items()}
        for info in self.space.shape_query(probe):
            if info.contact_point_set.points and all(
                -p.distance <= PLACEMENT_TOLERANCE for p in info.contact_point_set.points
            ):
                continue
            name = owners.get(info.shape)
            if name is not None:
                if name != ignore:
                    found.append(name)
            else:
                found.append("wall" if isinstance(info.shape, pymunk.Segment) else "obstacle")
        return found

    def add_robot(self, name: str, position: Sequence[float], heading: float = 0.0) -> Robot:
        """Place a robot at rest at ``position`` (world, m) with a fixed ``heading`` (rad).

        Raises:
            ValueError: the name is taken, the pose is non-finite, or the body would overlap
                another robot, a wall or an obstacle (the message names what it overlaps).
        """
        if name in self._robots:
            raise ValueError(f"robot {name!r} is already in the world")
        pos = _finite_point(position, f"robot {name!r} position")
        if not math.isfinite(heading):
            raise ValueError(f"robot {name!r} heading: must be finite, got {heading}")
        blockers = self.blocking(pos)
        if blockers:
            raise ValueError(
                f"robot {name!r} at {pos} overlaps {', '.join(blockers)} "
                f"(body_radius {self.robot_spec.body_radius} m)"
            )
        spec = self.robot_spec
        group = self._next_group
        self._next_group += 1

        body = pymunk.Body(spec.mass, math.inf)
        body.position = pos
        body.angle = float(heading)
        body_shape = pymunk.Circle(body, spec.body_radius)
        body_shape.filter = pymunk.ShapeFilter(
            group=group, categories=CAT_BODY, mask=CAT_BODY | CAT_STATIC | CAT_QUERY
        )
        body_shape.friction = spec.friction
        body_shape.elasticity = 0.0
        mast_shape = pymunk.Circle(body, spec.mast_radius)
        mast_shape.filter = pymunk.ShapeFilter(group=group, categories=CAT_MAST, mask=CAT_QUERY)

        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = pos
        joint = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        joint.max_bias = 0.0  # track velocity only, never pull towards a position
        joint.max_force = spec.force_bound
        self.space.add(body, body_shape, mast_shape, control, joint)

        robot = Robot(name, float(heading), group, body, control, body_shape, mast_shape, joint)
        self._robots[name] = robot
        self._batch_rows = None
        return robot

    def remove_robot(self, name: str) -> None:
        """Take robot ``name`` out of the world at once (``KeyError`` if absent)."""
        robot = self.robot(name)
        self.space.remove(robot.joint, robot.body_shape, robot.mast_shape, robot.body, robot.control)
        del self._robots[name]
        self._batch_rows = None

    # ------------------------------------------------------------------ control
    def set_command(self, name: str, velocity: Sequence[float]) -> None:
        """Command robot ``name`` to track world-frame ``velocity`` (m/s) from the next step.

        Raises:
            ValueError: the velocity is not a finite pair (message names the robot).
            KeyError: no such robot.
        """
        robot = self.robot(name)
        vx, vy = _finite_point(velocity, f"robot {name!r} command")
        robot.command = np.array([vx, vy])
        robot.control.velocity = (vx, vy)

    def set_commands(self, names: Sequence[str], velocities: np.ndarray) -> None:
        """Command several robots at once: ``velocities`` (len(names), 2), world frame, m/s.

        One batched write into pymunk (``pymunk.batch``) instead of one call per robot.

        Raises:
            ValueError: a velocity is not finite (message names the robot).
            KeyError: a name is not in the world.
        """
        velocities = np.array(velocities, dtype=np.float64).reshape(len(names), 2)  # our own copy
        flat = velocities.ravel().tolist()
        # The sum is finite when every value is (a finite sum that overflows falls through to
        # the exact check below, which then finds nothing wrong).
        if not math.isfinite(sum(flat)) and not np.isfinite(velocities).all():
            finite = np.isfinite(velocities).all(axis=1)
            bad = names[int(np.flatnonzero(~finite)[0])]
            raise ValueError(f"robot {bad!r} command: must be finite, got {velocities[~finite][0].tolist()}")
        if not len(names):
            return
        if len(names) < _BATCH_MIN:  # a few robots: per-body calls are cheaper than a batch
            robots = self._robots
            if _chipmunk is not None:  # what ``Body.velocity = (vx, vy)`` calls, minus its checks
                set_velocity = _chipmunk.cpBodySetVelocity
                rows = self._rows()
                pairs = velocities.tolist()
                if names == rows.names:  # every robot, in order: the cached handles
                    for handle, pair in zip(rows.control_handles, pairs, strict=True):
                        set_velocity(handle, pair)
                else:
                    for name, pair in zip(names, pairs, strict=True):
                        set_velocity(robots[name].control._body, pair)
            else:  # pragma: no cover - another pymunk layout
                for name, pair in zip(names, velocities.tolist(), strict=True):
                    robots[name].control.velocity = tuple(pair)
            for name, vel in zip(names, velocities, strict=True):
                robots[name].command = vel
            return
        rows = self._rows()
        if list(names) == list(self._robots):
            k = np.arange(len(names))
        else:
            k = np.array([rows.index[n] for n in names])
        current = self._read(pymunk.batch.BodyFields.VELOCITY).copy()
        current[rows.control[k]] = velocities
        # A fresh Buffer wraps ``current`` (the read buffer must never alias numpy memory:
        # pymunk appends into whatever storage a Buffer holds).
        writer = pymunk.batch.Buffer()
        writer.set_float_buf(current.reshape(-1))
        pymunk.batch.set_space_bodies(self.space, pymunk.batch.BodyFields.VELOCITY, writer)
        robots = list(self._robots.values())
        for j, vel in zip(k.tolist(), velocities, strict=True):
            robots[j].command = vel

    def step(self) -> None:
        """Advance one control period (``physics_substeps`` pymunk steps)."""
        # The control bodies need no re-positioning: the joints have max_bias 0 and rotation
        # is locked, so only the relative velocity matters, never the anchor offset.
        dt = self.control_dt / self.physics_substeps
        space = self.space
        if (
            _chipmunk is not None
            and not space.threaded
            and not (
                space._bodies_to_check
                or space._add_later
                or space._remove_later
                or space._post_step_callbacks
            )
        ):
            # Nothing queued (this world registers no callbacks and never adds or removes during
            # a step): ``Space.step`` would only lock the space around ``cpSpaceStep``. Calling
            # it directly saves pymunk's per-call bookkeeping, about half of a 7-robot step.
            handle, step = space._space, _chipmunk.cpSpaceStep
            space._locked = True
            try:
                for _ in range(self.physics_substeps):
                    step(handle, dt)
            finally:
                space._locked = False
            space._removed_shapes.clear()
        else:
            for _ in range(self.physics_substeps):
                space.step(dt)
        self.steps += 1
        self.time = grid_time(self.steps, self.control_dt, self._time_decimals)

    # ------------------------------------------------------------------ state
    def _rows(self) -> _BatchRows:
        """Where each robot's body and control body sit in pymunk's native body order."""
        if self._batch_rows is None:
            self._batch.clear()
            pymunk.batch.get_space_bodies(self.space, pymunk.batch.BodyFields.BODY_ID, self._batch)
            ids = np.frombuffer(self._batch.int_buf(), dtype=np.int64).tolist()
            where = {body_id: k for k, body_id in enumerate(ids)}
            robots = list(self._robots.values())
            headings = np.array([r.heading for r in robots], dtype=np.float64)
            headings.flags.writeable = False
            self._batch_rows = _BatchRows(
                body=np.array([where[r.body.id] for r in robots], dtype=np.intp),
                control=np.array([where[r.control.id] for r in robots], dtype=np.intp),
                index={r.name: k for k, r in enumerate(robots)},
                body_ids=np.array([r.body.id for r in robots], dtype=np.int64),
                headings=headings,
                rotated=bool(np.any(headings)),
                names=[r.name for r in robots],
                body_handles=tuple(r.body._body for r in robots),
                control_handles=tuple(r.control._body for r in robots),
            )
        return self._batch_rows

    def _read(self, field: pymunk.batch.BodyFields) -> np.ndarray:
        """One vector field of every body in native order, (B, 2) float64 (a view)."""
        self._batch.clear()
        pymunk.batch.get_space_bodies(self.space, field, self._batch)
        return np.frombuffer(self._batch.float_buf(), dtype=np.float64).reshape(-1, 2)

    def _robot_vectors(self, field: pymunk.batch.BodyFields, getter: str) -> np.ndarray:
        """One vector of every robot's body, (N, 2) float64 in :attr:`names` order (fresh):
        per body through Chipmunk's ``getter`` when few, else one batched read."""
        if not self._robots:
            return np.zeros((0, 2))
        rows = self._rows()
        if _chipmunk is not None and len(rows.names) < _BATCH_MIN:  # per body: cheaper when few
            get = getattr(_chipmunk, getter)
            flat = []
            for handle in rows.body_handles:
                v = get(handle)
                flat.append(v.x)
                flat.append(v.y)
            return np.array(flat).reshape(-1, 2)
        return self._read(field)[rows.body]

    def positions(self) -> np.ndarray:
        """Robot centres, world frame m, shape (N, 2), in :attr:`names` order."""
        return self._robot_vectors(pymunk.batch.BodyFields.POSITION, "cpBodyGetPosition")

    def velocities(self) -> np.ndarray:
        """Robot velocities, world frame m/s, shape (N, 2), in :attr:`names` order."""
        return self._robot_vectors(pymunk.batch.BodyFields.VELOCITY, "cpBodyGetVelocity")

    @property
    def geometry_rotated(self) -> bool:
        """False when every robot's heading is 0 (robot frames parallel to the world frame)."""
        return self._rows().rotated if self._robots else False

    def headings(self) -> np.ndarray:
        """Robot headings, rad, shape (N,), in :attr:`names` order (read-only)."""
        return self._rows().headings

    def in_contact(self) -> dict[str, bool]:
        """Whether each robot's body touches another body, a wall or an obstacle right now.

        A contact counts when pymunk's arbiter for the pair has a contact point whose
        separation is below 1 mm (read for all arbiters at once with ``pymunk.batch``).
        """
        return dict(zip(self._robots, self.contact_flags().tolist(), strict=True))

    def contact_flags(self) -> np.ndarray:
        """:meth:`in_contact` as an (N,) bool array in :attr:`names` order."""
        touching = np.zeros(len(self._robots), dtype=bool)
        if self._robots:
            self._batch.clear()
            pymunk.batch.get_space_arbiters(self.space, _CONTACT_FIELDS, self._batch)
            ints = np.frombuffer(self._batch.int_buf(), dtype=np.int64).reshape(-1, 3)
            if len(ints):
                dist = np.frombuffer(self._batch.float_buf(), dtype=np.float64)
                real = (ints[:, 2] > 0) & (dist < 1e-3)
                ids = self._rows().body_ids
                order = np.argsort(ids)
                for column in (0, 1):
                    bodies = ints[real, column]
                    pos = np.clip(np.searchsorted(ids, bodies, sorter=order), 0, len(ids) - 1)
                    hit = ids[order[pos]] == bodies
                    touching[order[pos[hit]]] = True
        return touching

    def geometry(self, origins: np.ndarray | None = None) -> WorldGeometry:
        """The LIDAR's view of the world now (see :class:`WorldGeometry`).

        ``origins``: the robot centres (N, 2) m, when the caller has just read them (as
        :meth:`positions` gives them, e.g. from :class:`~formation_env.sim.batch.WorldBatch`).
        """
        if origins is None:
            origins = self.positions()
        radii, owner = self._circle_layout(len(origins))
        centers = [origins, origins] if self.robot_spec.body_visible else [origins]
        if len(self._static_radii):
            centers.append(self._static_centers)
        rows = self._rows()
        headings = rows.headings
        return WorldGeometry(
            origins=origins,
            headings=headings,
            circle_centers=np.concatenate(centers) if len(centers) > 1 else origins,
            circle_radii=radii,
            circle_owner=owner,
            segment_a=self._segment_a,
            segment_b=self._segment_b,
            rotated=rows.rotated,
        )

    def _circle_layout(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Radii and owners of the ray-reflecting circles for ``n`` robots (read-only).

        Cached per world and robot count (a class-wide ``lru_cache`` would be shared by every
        world, and many worlds side by side, as in the vector env, would evict each other).
        """
        cached = self._circle_layouts.get(n)
        if cached is not None:
            return cached
        spec = self.robot_spec
        radii = [np.full(n, spec.mast_radius)]
        owner = [np.arange(n)]
        if spec.body_visible:
            radii.append(np.full(n, spec.body_radius))
            owner.append(np.arange(n))
        radii.append(self._static_radii)
        owner.append(np.full(len(self._static_radii), -1))
        radii_arr, owner_arr = np.concatenate(radii), np.concatenate(owner)
        radii_arr.flags.writeable = False
        owner_arr.flags.writeable = False
        self._circle_layouts[n] = (radii_arr, owner_arr)
        return radii_arr, owner_arr

    def query_filter(self, name: str) -> pymunk.ShapeFilter:
        """The pymunk shape filter a LIDAR ray of robot ``name`` uses (excludes its own shapes)."""
        mask = CAT_MAST | CAT_STATIC | (CAT_BODY if self.robot_spec.body_visible else 0)
        return pymunk.ShapeFilter(group=self.robot(name).group, categories=CAT_QUERY, mask=mask)


def lattice_world(n: int, spacing: float = 0.85, rotation_deg: float = 15.0) -> World:
    """A default :class:`World` of ``n`` robots ``nexus_1..nexus_n`` on the compact
    triangular-lattice patch of :func:`~formation_env.sim.lattice.triangular_lattice`
    (centre distance ``spacing`` m, orientation ``rotation_deg`` deg, centred on the origin)."""
    world = World()
    for k, position in enumerate(triangular_lattice(n, spacing, rotation=math.radians(rotation_deg))):
        world.add_robot(f"nexus_{k + 1}", position)
    return world
