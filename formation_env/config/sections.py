"""The sections of a scenario config: world, formation, robots, events, task, policy.

Each class is one YAML section (or one entry of a list section) as a frozen pydantic model
that rejects unknown keys; :class:`~formation_env.config.scenario.ScenarioConfig` puts them
together. Robot and sensor sections are the specs of :mod:`formation_env.sim.specs`. Units: m,
s, rad (``_deg`` fields in degrees), m/s, events per second.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import Discriminator, Field, Tag

from formation_env.sim.ids import AGENT_NAME_PATTERN
from formation_env.sim.specs import Arena, FiniteFloat, Float, Int, Obstacle, Point, StrictModel

__all__ = [
    "DEFAULT_MAX_WAIT",
    "AgentConfig",
    "AgentName",
    "AgentsField",
    "ApproachConfig",
    "DespawnEvent",
    "Event",
    "ExitEvent",
    "FormationConfig",
    "LatticeAgents",
    "LatticeConfig",
    "PolicyConfig",
    "RandomEvents",
    "ResolvedAgent",
    "ScriptedEvent",
    "SpawnEvent",
    "TaskConfig",
    "TaskName",
    "WorldConfig",
]

AgentName = Annotated[str, Field(pattern=AGENT_NAME_PATTERN)]

#: Default ``max_wait`` of spawns and random joins, s. A robot under the thesis controller
#: moves at most 0.2 m/s, so a blocker passing through clears a body diameter (0.4 m) in 2 s;
#: 5 s leaves it room, while a blocker settled in the formation (it never moves) is given up
#: on soon, so a churn episode's timeline stays close to its Poisson draw.
DEFAULT_MAX_WAIT = 5.0


class WorldConfig(StrictModel):
    """Simulation timing, walls and obstacles (YAML section ``world``)."""

    control_dt: Float = Field(
        0.1, gt=0, description="control period: one env step = one scan and one command, s"
    )
    physics_substeps: Int = Field(5, ge=1, description="pymunk steps per control period")
    max_time: Float = Field(60.0, gt=0, description="episode length (truncation), s")
    arena: Arena | None = Field(None, description="rectangular walls; null = open plane")
    obstacles: list[Obstacle] = Field(
        default_factory=list, description="static circles, segments, convex polygons"
    )
    heading: FiniteFloat = Field(0.0, description="common initial heading of all robots (world frame), rad")

    @property
    def max_steps(self) -> int:
        """Number of control steps in an episode: ``ceil(max_time / control_dt)``."""
        return max(1, math.ceil(self.max_time / self.control_dt - 1e-9))


class FormationConfig(StrictModel):
    """The desired formation (YAML section ``formation``)."""

    distance: Float = Field(
        0.8,
        gt=0,
        description="desired LIDAR reading d to a neighbour's mast surface "
        "(centre distance - mast_radius), m",
    )
    neighbor_range: Float = Field(
        1.2,
        gt=0,
        description="pairs whose ideal reading is <= this form the ground-truth sensing graph, m",
    )


class AgentConfig(StrictModel):
    """One initial robot (an entry of the ``agents`` list)."""

    name: AgentName = Field(description="agent id nexus_<k>")
    position: Point = Field(description="initial centre (x, y), world frame, m")
    heading: FiniteFloat | None = Field(None, description="initial heading, rad; null = world.heading")
    distance: Float | None = Field(
        None, gt=0, description="this robot's desired distance d, m; null = formation.distance"
    )


class LatticeConfig(StrictModel):
    """A generated compact triangular-lattice patch (``agents: {lattice: {...}}``).

    ``rotation_deg`` is in the world frame; robots see their neighbours at bearings
    ``rotation_deg - world.heading + k * 60`` deg in their own frame.
    """

    n: Int = Field(ge=1, description="number of robots, named nexus_1..nexus_n in lattice order")
    spacing: Float | None = Field(
        None, gt=0, description="centre distance, m; null = formation.distance + mast_radius"
    )
    rotation_deg: FiniteFloat = Field(
        15.0, description="lattice orientation, deg (15 keeps neighbours off straight-behind)"
    )
    origin: Point = Field((0.0, 0.0), description="position of nexus_1, the patch centre, m")
    jitter: Float = Field(
        0.0, ge=0, description="uniform per-axis start perturbation from the episode RNG, m"
    )


class LatticeAgents(StrictModel):
    """Wrapper so that ``agents`` reads ``{lattice: {...}}`` in YAML."""

    lattice: LatticeConfig = Field(description="the lattice generator")


class ApproachConfig(StrictModel):
    """Scripted approach of a spawned robot until its scan sees two robots in range."""

    speed: Float = Field(0.3, gt=0, description="approach speed, m/s")
    toward: Point | None = Field(
        None, description="target point, m; null = centroid of the robots its scan sees"
    )


class _EventBase(StrictModel):
    time: Float = Field(ge=0, allow_inf_nan=False, description="simulated time of the event, s")


class SpawnEvent(_EventBase):
    """A robot appears (``type: spawn``).

    A spot occupied by a robot's body when the spawn is due is retried every control step
    until it is clear or ``max_wait`` has passed; then the spawn gives up and the event log
    records ``spawn_failed`` (:mod:`formation_env.scenario.events`). At ``time: 0`` it cannot
    wait: overlapping a robot present then is a config error.
    """

    type: Literal["spawn"] = "spawn"
    name: AgentName = Field(description="new agent id (never used before in the episode)")
    position: Point = Field(description="where it appears, world frame, m")
    heading: FiniteFloat | None = Field(None, description="heading, rad; null = world.heading")
    distance: Float | None = Field(
        None, gt=0, description="its desired distance, m; null = formation.distance"
    )
    approach: ApproachConfig | None = Field(
        None, description="drive it in (scripted) until it sees two robots; null = policy at once"
    )
    max_wait: Float = Field(
        DEFAULT_MAX_WAIT,
        ge=0,
        allow_inf_nan=False,
        description="if its spot is occupied, retry every step for up to this long, then give up "
        "(logged as spawn_failed), s",
    )


class DespawnEvent(_EventBase):
    """A robot is removed at once (``type: despawn``)."""

    type: Literal["despawn"] = "despawn"
    name: AgentName = Field(description="agent id to remove")


class ExitEvent(_EventBase):
    """A robot is driven (scripted) away from the formation's centre, then removed."""

    type: Literal["exit"] = "exit"
    name: AgentName = Field(description="agent id that leaves")
    speed: Float = Field(0.4, gt=0, description="exit speed, m/s (faster than the controller's 0.2 m/s)")
    timeout: Float = Field(60.0, gt=0, description="removed at the latest this long after the event, s")


class RandomEvents(StrictModel):
    """Random joins and leaves, Poisson processes drawn from the episode RNG (``type: random``).

    Joins get ids ``nexus_{k+1}, nexus_{k+2}, ...`` after the largest explicit index ``k``.
    ``join_mode: lattice`` places a newcomer on a free lattice slot next to two adjacent
    boundary robots (:func:`formation_env.sim.lattice.free_boundary_slots`); ``approach`` makes it
    appear ``approach_distance`` outside the formation and drives it in like a spawn with
    ``approach``. ``leave_mode: exit`` drives a random robot out like an ``exit`` event;
    ``despawn`` removes it at once. A join that finds no free slot (or, with ``approach``,
    an occupied start) retries every step for up to ``max_wait``, then gives up
    (``spawn_failed`` in the event log).
    """

    type: Literal["random"] = "random"
    join_rate: Float = Field(0.0, ge=0, allow_inf_nan=False, description="joins per second, 1/s")
    leave_rate: Float = Field(0.0, ge=0, allow_inf_nan=False, description="leaves per second, 1/s")
    max_joins: Int = Field(0, ge=0, description="at most this many joins per episode")
    max_leaves: Int = Field(0, ge=0, description="at most this many leaves per episode")
    start: Float = Field(0.0, ge=0, allow_inf_nan=False, description="first possible event, s")
    stop: Float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description="last possible event, s; null or past max_time = max_time",
    )
    join_mode: Literal["lattice", "approach"] = Field("lattice", description="how robots join")
    leave_mode: Literal["exit", "despawn"] = Field("exit", description="how robots leave")
    approach_speed: Float = Field(0.3, gt=0, description="approach speed of joins, m/s")
    approach_distance: Float = Field(
        2.0, gt=0, description="approach joins appear this far from the nearest robot centre, m"
    )
    exit_speed: Float = Field(0.4, gt=0, description="exit speed of leaves, m/s")
    exit_timeout: Float = Field(60.0, gt=0, description="exit leaves are removed after this, s")
    max_wait: Float = Field(
        DEFAULT_MAX_WAIT,
        ge=0,
        allow_inf_nan=False,
        description="a join with no free slot (or spot) retries every step for up to this long, "
        "then gives up (logged as spawn_failed), s",
    )

    @property
    def time(self) -> float:
        """Alias of ``start`` so every event has a ``time``, s."""
        return self.start

    def effective_stop(self, max_time: float) -> float:
        """Last possible event time, s: ``stop`` capped at the episode's ``max_time`` (s)."""
        return max_time if self.stop is None else min(self.stop, max_time)


Event = Annotated[SpawnEvent | DespawnEvent | ExitEvent | RandomEvents, Field(discriminator="type")]
ScriptedEvent = SpawnEvent | DespawnEvent | ExitEvent

#: Task names, one per reward function registered in formation_env.scenario.tasks.
TaskName = Literal["formation"]


class TaskConfig(StrictModel):
    """What the env rewards (YAML section ``task``): the task name and the weights of its terms.

    The terms themselves (formation error, control effort, collisions) are reward functions in
    :mod:`formation_env.scenario.tasks`. Adding a task takes two edits: its name in ``TaskName``
    (validated here) and its reward function registered under that name there (plus fields
    here, if it needs them); a test checks that the two sets of names agree.
    """

    name: TaskName = Field("formation", description="which reward/termination the env uses")
    error_weight: Float = Field(1.0, ge=0, description="weight of the formation error term")
    error_root_weight: Float = Field(
        0.0,
        ge=0,
        description="w_r, weight of sqrt(sum_j e_ij^2) (m): centimetre errors visible beside the discrete terms (0: off)",
    )
    effort_weight: Float = Field(0.01, ge=0, description="w_u, weight of the control effort")
    effort_root_weight: Float = Field(
        0.0,
        ge=0,
        description="w_s, weight of |a_i| (m/s): a small steady command, such as the whole formation drifting, is not free (0: off)",
    )
    collision_weight: Float = Field(1.0, ge=0, description="w_c, weight of a collision")
    isolation_weight: Float = Field(
        0.0, ge=0, description="w_n, weight per missing true neighbour below min_neighbors (0: off)"
    )
    min_neighbors: Int = Field(2, ge=0, description="true neighbours a robot should keep (isolation term)")


class PolicyConfig(StrictModel):
    """Default policy of the scenario (YAML section ``policy``), used by the CLI and demos."""

    name: str = Field("thesis", description="thesis | thesis-estimator | zero | random | path to a model")
    options: dict[str, Any] = Field(
        default_factory=dict, description="keyword arguments, e.g. {c2: 2.9, v_min: 0.02}"
    )
    learner: AgentName | None = Field(
        None,
        description="the robot a role mapping's @learner names (--policy MODEL@learner+thesis); "
        "null = the scenario has no learner role",
    )


def _agents_tag(value: Any) -> str | None:
    if isinstance(value, (Mapping, LatticeAgents)):
        return "lattice"
    if isinstance(value, (list, tuple)):
        return "list"
    return None


AgentsField = Annotated[
    Union[Annotated[list[AgentConfig], Tag("list")], Annotated[LatticeAgents, Tag("lattice")]],  # noqa: UP007
    Discriminator(
        _agents_tag,
        custom_error_type="agents_type",
        custom_error_message="expected a list of robots or {lattice: {...}}",
    ),
]


@dataclass(frozen=True)
class ResolvedAgent:
    """A robot ready to be placed: concrete position, heading and desired distance."""

    name: str
    position: np.ndarray  #: centre, shape (2,), world frame, m
    heading: float  #: rad
    distance: float  #: desired reading d, m
