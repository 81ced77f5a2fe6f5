"""Typed, validated specifications of the physical world: robots, sensor, arena, obstacles.

These pydantic models are shared by :mod:`formation_env.sim.world`, :mod:`formation_env.sensors.lidar` and
the scenario schema in :mod:`formation_env.config`, so every field is defined (with its unit
and default) exactly once. All lengths are metres, angles radians unless a name says ``_deg``,
times seconds, masses kilograms. Models are frozen and reject unknown keys, and their scalar
types are strict (:data:`Int`, :data:`Float`, :data:`Bool`): a boolean is never a number, a
fraction never a count, and ``1`` or ``"yes"`` never a flag.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationInfo,
    field_validator,
    model_validator,
)

__all__ = [
    "MAX_RAYS",
    "Arena",
    "CircleObstacle",
    "LidarSpec",
    "Obstacle",
    "PolygonObstacle",
    "RobotSpec",
    "SegmentObstacle",
]


def _numpy_scalar_as_python(value: Any) -> Any:
    """A NumPy scalar (``np.int64(3)``, ``np.float32``, ``np.bool_``) as the Python value it
    holds, so that the strict types below judge the value rather than its NumPy type."""
    return value.item() if isinstance(value, np.generic) else value


_FROM_NUMPY = BeforeValidator(_numpy_scalar_as_python)

#: A count or id-like integer: ``true``, ``1.5``, ``1.0`` and ``"3"`` are rejected.
Int = Annotated[int, Strict(), _FROM_NUMPY]
#: A real number: ints are accepted (``max_time: 60``), booleans and strings are not.
Float = Annotated[float, Strict(), _FROM_NUMPY]
#: A flag: only ``true``/``false``; ``1`` and ``"yes"`` are rejected.
Bool = Annotated[bool, Strict(), _FROM_NUMPY]
FiniteFloat = Annotated[Float, Field(allow_inf_nan=False)]
Point = tuple[FiniteFloat, FiniteFloat]

#: Upper bound of ``LidarSpec.rays`` (a 0.036 deg step), above the densest real 2-D scanners.
MAX_RAYS = 10_000


class StrictModel(BaseModel):
    """Base for every spec: frozen, unknown keys rejected, no NaN/inf accepted."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RobotSpec(StrictModel):
    """A Nexus robot: a colliding body circle and a LIDAR-visible mast circle, same centre.

    The body (``body_radius``) collides with other bodies, walls and obstacles but does not
    reflect rays unless ``body_visible``; the mast (``mast_radius``) reflects rays and never
    collides. Commanded velocities are tracked through a force bounded by ``max_force``
    (newtons); when it is ``None`` the bound is ``mass * max_accel``.
    """

    body_radius: Float = Field(0.2, gt=0, description="collision circle radius, m")
    mast_radius: Float = Field(0.05, gt=0, description="LIDAR mast radius, m")
    mass: Float = Field(6.0, gt=0, description="robot mass, kg")
    max_speed: Float = Field(0.6, gt=0, description="per-component command bound, m/s")
    max_accel: Float = Field(2.0, gt=0, description="acceleration bound used when max_force is None, m/s^2")
    max_force: Float | None = Field(None, gt=0, description="tracking force bound, N")
    body_visible: Bool = Field(False, description="bodies reflect rays too (scan at body height)")
    friction: Float = Field(0.5, ge=0, description="body surface friction coefficient")

    @field_validator("mast_radius")
    @classmethod
    def _mast_inside_body(cls, mast_radius: float, info: ValidationInfo) -> float:
        body_radius = info.data.get("body_radius")  # absent when it failed its own checks
        if body_radius is not None and mast_radius > body_radius:
            raise ValueError(f"{mast_radius:g} m exceeds robot.body_radius ({body_radius:g} m)")
        return mast_radius

    @property
    def force_bound(self) -> float:
        """Maximum tracking force in newtons."""
        return self.max_force if self.max_force is not None else self.mass * self.max_accel


class LidarSpec(StrictModel):
    """A 2-D scanning LIDAR with ``rays`` samples per revolution (RPLidar A1 defaults).

    Ray ``i`` points at bearing ``-pi + i * 2 pi / rays`` in the robot frame (counter-clockwise;
    index 0 straight back, ``rays/2`` straight ahead). Readings outside
    ``[range_min, range_max]`` and rays that hit nothing report ``no_return``. The noise fields
    default to 0 (an ideal sensor): ``noise_std`` absolute Gaussian range noise (m),
    ``noise_rel`` proportional Gaussian noise (fraction of the reading), ``dropout`` probability
    that a valid return is lost, ``resolution`` quantisation step (m, 0 = none), ``bearing_std``
    Gaussian jitter of each ray's bearing (rad).
    """

    rays: Int = Field(
        360,
        ge=1,
        le=MAX_RAYS,
        description=f"samples per revolution, at most {MAX_RAYS} (a 0.036 deg step): the densest "
        "real 2-D scanning LIDARs step about 0.1 deg natively and about 0.04 deg interlaced "
        "(some 9000 samples per revolution), so more rays model no real sensor",
    )
    range_min: Float = Field(0.15, ge=0, description="shortest valid reading, m")
    range_max: Float = Field(12.0, gt=0, description="longest valid reading, m")
    no_return: Float = Field(0.0, description="value reported for no valid return, m")
    noise_std: Float = Field(0.0, ge=0, description="absolute Gaussian range noise sigma, m")
    noise_rel: Float = Field(0.0, ge=0, description="proportional Gaussian range noise sigma, fraction")
    dropout: Float = Field(0.0, ge=0, le=1, description="probability a valid return is lost")
    resolution: Float = Field(0.0, ge=0, description="range quantisation step, m (0 = none)")
    bearing_std: Float = Field(0.0, ge=0, description="Gaussian bearing jitter sigma, rad")

    @model_validator(mode="after")
    def _range_order(self) -> LidarSpec:
        if self.range_min >= self.range_max:
            raise ValueError(f"range_min ({self.range_min}) must be < range_max ({self.range_max})")
        return self

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive rays, rad."""
        return 2.0 * math.pi / self.rays

    @property
    def is_ideal(self) -> bool:
        """True when every noise field is zero."""
        return not (self.noise_std or self.noise_rel or self.dropout or self.resolution or self.bearing_std)


class Arena(StrictModel):
    """Rectangular walls centred on ``center``: four segments that collide and reflect rays."""

    width: Float = Field(gt=0, description="inner width along x, m")
    height: Float = Field(gt=0, description="inner height along y, m")
    center: Point = (0.0, 0.0)

    def corners(self) -> list[tuple[float, float]]:
        """The four corners counter-clockwise from bottom-left, world frame, m."""
        cx, cy = self.center
        hw, hh = self.width / 2, self.height / 2
        return [(cx - hw, cy - hh), (cx + hw, cy - hh), (cx + hw, cy + hh), (cx - hw, cy + hh)]


class CircleObstacle(StrictModel):
    """A static disc that collides and reflects rays."""

    type: Literal["circle"] = "circle"
    center: Point
    radius: Float = Field(gt=0, description="m")


class SegmentObstacle(StrictModel):
    """A static zero-thickness segment from ``a`` to ``b`` (a wall piece)."""

    type: Literal["segment"] = "segment"
    a: Point
    b: Point

    @model_validator(mode="after")
    def _non_degenerate(self) -> SegmentObstacle:
        if self.a == self.b:
            raise ValueError("segment end points a and b coincide")
        return self


class PolygonObstacle(StrictModel):
    """A static convex polygon (vertices in order, world frame, m)."""

    type: Literal["polygon"] = "polygon"
    vertices: list[Point] = Field(min_length=3)

    @field_validator("vertices")
    @classmethod
    def _convex(cls, vertices: list[Point]) -> list[Point]:
        n = len(vertices)
        signs = set()
        turning = 0.0  # rad, summed over the corners
        for k in range(n):
            (x0, y0), (x1, y1), (x2, y2) = vertices[k], vertices[(k + 1) % n], vertices[(k + 2) % n]
            if (x0, y0) == (x1, y1):
                raise ValueError(f"vertices {k} and {(k + 1) % n} coincide")
            cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
            if cross != 0:
                signs.add(cross > 0)
            turning += math.atan2(cross, (x1 - x0) * (x2 - x1) + (y1 - y0) * (y2 - y1))
        # Convex: every corner turns the same way and the boundary goes round once (a star
        # polygon turns the same way at every corner but goes round twice).
        if len(signs) != 1 or abs(abs(turning) - 2 * math.pi) > 1e-6:
            raise ValueError("polygon must be convex with non-zero area")
        return vertices


Obstacle = Annotated[CircleObstacle | SegmentObstacle | PolygonObstacle, Field(discriminator="type")]
