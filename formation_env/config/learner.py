"""Learner tasks: one robot trained to join or to leave a formation the others keep.

A learner task (``configs/train/tasks/*.yaml``, :class:`LearnerTaskConfig`) describes a
family of episodes, not one scenario: every reset draws a formation size, a slot or start
point and a LIDAR noise level from the episode seed
(:mod:`formation_env.scenario.tasks.episodes` turns one draw into a
:class:`~formation_env.config.ScenarioConfig`). The learner is the robot the trained policy
drives; the incumbents (every other robot) are run by ``others`` (default ``thesis``)::

    name: join_near
    kind: join                      # join | leave
    learner: nexus_1                # id of the learner robot in every episode
    incumbents: [3, 7]              # number of other robots, drawn uniformly (inclusive)
    start: {mode: near, offset: [0.1, 0.4]}   # join: near | far; leave: boundary | interior
    noise_level: [0.0, 1.0]         # LIDAR noise, 0 = ideal, 1 = the lab level (LAB_LIDAR)
    max_time: 20.0                  # episode time limit, s
    success: {tolerance: 0.05, hold: 3.0, min_neighbors: 2, settle: 0.0}
    reward: {progress: 10.0, error: 5.0, ...}      # RewardWeights, term by term
    observation: {history: 1, last_action: true, encoding: scan}   # formation_env.wrappers.observation
    others: {name: thesis, options: {}}
    scenario: {lidar: {rays: 360}, robot: {...}, formation: {...}, world: {control_dt: 0.1}}

``scenario`` holds base sections of the generated scenarios (``world.max_time`` comes from
``max_time``, ``agents`` and ``events`` from the draw); they are validated at load time by
building one scenario. Units: m, s, m/s; ranges are ``[low, high]`` and inclusive.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from formation_env.config.sections import AgentName, PolicyConfig
from formation_env.sim.specs import Float, Int, StrictModel

__all__ = [
    "LAB_LIDAR",
    "LearnerTaskConfig",
    "ObservationConfig",
    "RewardWeights",
    "StartConfig",
    "SuccessConfig",
]

#: The lab LIDAR noise of the thesis's lab scenarios (``configs/thesis/*_lab.yaml``):
#: ``noise_level: 1`` applies these values, ``0.5`` half of each.
LAB_LIDAR: dict[str, float] = {"noise_rel": 0.01, "noise_std": 0.002, "dropout": 0.02, "bearing_std": 0.0035}

#: Sections of ``scenario`` a task may set (the rest is generated per episode).
SCENARIO_SECTIONS = ("world", "robot", "lidar", "formation")

FloatRange = tuple[Float, Float]
IntRange = tuple[Int, Int]


def _ordered(value: tuple[float, float], what: str) -> tuple[float, float]:
    if value[0] > value[1]:
        raise ValueError(f"{what}: low {value[0]} > high {value[1]}")
    return value


class StartConfig(StrictModel):
    """Where the learner starts (``start``).

    ``near`` (join): on a circle of radius ``offset`` (drawn in range) around a free lattice
    slot next to two incumbents, inside their sensing range. ``far`` (join): at centre
    distance ``distance`` (drawn) from the nearest incumbent, in a uniform direction from the
    formation's centroid, outside every robot's ``neighbor_range``. ``boundary`` / ``interior``
    (leave): on a lattice site of the formation with fewer than six / exactly six neighbours.
    """

    mode: Literal["near", "far", "boundary", "interior"] = Field(description="start kind")
    offset: FloatRange = Field((0.1, 0.4), description="near: distance from the free slot, m")
    distance: FloatRange = Field((2.0, 5.0), description="far: centre distance to the nearest incumbent, m")

    @field_validator("offset", "distance")
    @classmethod
    def _check_range(cls, value: tuple[float, float], info: Any) -> tuple[float, float]:
        if value[0] < 0:
            raise ValueError(f"{info.field_name}: must be >= 0 m")
        return _ordered(value, info.field_name)


class SuccessConfig(StrictModel):
    """When an episode is a success (``success``).

    join: the learner holds at least ``min_neighbors`` true neighbours with ``|e| <
    tolerance`` and every edge between incumbents has ``|e| < tolerance``, for ``hold``
    seconds without a break. leave: the learner is outside every robot's ``neighbor_range``
    and has touched nothing. After success the episode runs ``settle`` more seconds (the
    learner commanded to stand still) so that disturbance caused before success but showing
    after it is counted, then terminates.
    """

    tolerance: Float = Field(0.05, gt=0, description="edge error bound, m")
    hold: Float = Field(3.0, ge=0, description="join: how long the condition must hold, s")
    min_neighbors: Int = Field(2, ge=1, description="join: true neighbours the learner must hold")
    settle: Float = Field(0.0, ge=0, description="time simulated after success, s")


class RewardWeights(StrictModel):
    """Reward terms (``reward``), summed each step; see :mod:`formation_env.scenario.tasks.learner`.

    Every term is documented there with its unit; a weight of 0 switches it off.
    """

    progress: Float = Field(
        10.0, ge=0, description="per m of progress (join: toward the slot; leave: clearance)"
    )
    error: Float = Field(
        5.0, ge=0, description="per m^2 of the learner's summed squared edge error, per step"
    )
    displacement: Float = Field(
        20.0, ge=0, description="per m of growth of the incumbents' peak displacement"
    )
    edge_peak: Float = Field(10.0, ge=0, description="per m of growth of the incumbents' peak edge error")
    collision: Float = Field(1.0, ge=0, description="per step in which the learner touches anything")
    effort: Float = Field(0.01, ge=0, description="per step, times |a|^2 of the normalised action")
    time: Float = Field(0.01, ge=0, description="per step")
    hold: Float = Field(0.1, ge=0, description="per step in which the success condition holds")
    success: Float = Field(20.0, ge=0, description="once, when the episode succeeds")


class ObservationConfig(StrictModel):
    """What the learner observes (``observation``): its own scans only
    (:mod:`formation_env.wrappers.observation`)."""

    history: Int = Field(1, ge=1, le=16, description="number of most recent frames stacked")
    last_action: bool = Field(True, description="append the previous normalised action")
    encoding: Literal["scan", "objects", "objects_range"] = Field(
        "scan",
        description="frame of one scan: the readings, or the nearest objects' [present, x, y] (objects_range: [present, x, y, range])",
    )
    objects: Int = Field(6, ge=1, le=64, description="objects per frame (object encodings)")


class LearnerTaskConfig(StrictModel):
    """One learner task: a family of join or leave episodes (module docstring)."""

    name: str = Field("custom", min_length=1, description="task identifier (default: the file stem)")
    description: str = Field("", description="free text")
    kind: Literal["join", "leave"] = Field(description="what the learner must do")
    learner: AgentName = Field("nexus_1", description="id of the learner robot")
    incumbents: IntRange = Field((3, 7), description="number of other robots, drawn per episode")
    start: StartConfig = Field(description="where the learner starts")
    noise_level: FloatRange = Field((0.0, 1.0), description="LIDAR noise, 0 ideal .. 1 lab (LAB_LIDAR)")
    rotation_deg: FloatRange = Field((15.0, 15.0), description="lattice orientation drawn per episode, deg")
    max_time: Float = Field(20.0, gt=0, description="episode time limit, s")
    end_on_collision: bool = Field(False, description="a collision of the learner ends the episode")
    success: SuccessConfig = Field(default_factory=SuccessConfig, description="success rule")
    reward: RewardWeights = Field(default_factory=RewardWeights, description="reward weights")
    observation: ObservationConfig = Field(default_factory=ObservationConfig, description="observation")
    others: PolicyConfig = Field(default_factory=PolicyConfig, description="policy of the incumbents")
    scenario: dict[str, Any] = Field(
        default_factory=dict, description=f"base scenario sections ({', '.join(SCENARIO_SECTIONS)})"
    )

    @field_validator("incumbents")
    @classmethod
    def _check_incumbents(cls, value: tuple[int, int]) -> tuple[int, int]:
        if value[0] < 2:
            raise ValueError("incumbents: at least 2 robots (a formation the learner can join or leave)")
        if value[1] > 60:
            raise ValueError("incumbents: at most 60 robots")
        return _ordered(value, "incumbents")

    @field_validator("noise_level")
    @classmethod
    def _check_noise(cls, value: tuple[float, float]) -> tuple[float, float]:
        if value[0] < 0:
            raise ValueError("noise_level: must be >= 0")
        return _ordered(value, "noise_level")

    @field_validator("rotation_deg")
    @classmethod
    def _check_rotation(cls, value: tuple[float, float]) -> tuple[float, float]:
        return _ordered(value, "rotation_deg")

    @field_validator("scenario")
    @classmethod
    def _check_sections(cls, value: dict[str, Any]) -> dict[str, Any]:
        unknown = [k for k in value if k not in SCENARIO_SECTIONS]
        if unknown:
            raise ValueError(
                f"scenario: {', '.join(map(repr, unknown))} cannot be set here "
                f"(allowed: {', '.join(SCENARIO_SECTIONS)}; agents and events are drawn per episode)"
            )
        return value

    @model_validator(mode="after")
    def _check_start(self) -> LearnerTaskConfig:
        allowed = {"join": ("near", "far"), "leave": ("boundary", "interior")}[self.kind]
        if self.start.mode not in allowed:
            raise ValueError(
                f"start.mode: {self.start.mode!r} is not a {self.kind} start ({' | '.join(allowed)})"
            )
        if self.start.mode == "interior" and self.incumbents[0] < 6:
            raise ValueError("incumbents: an interior start needs at least 6 incumbents (six neighbours)")
        return self
