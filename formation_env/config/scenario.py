"""The whole scenario: :class:`ScenarioConfig`, its derived quantities and its cross-checks.

:class:`ScenarioConfig` puts the sections of :mod:`formation_env.config.sections` together
and answers the questions the env asks of a scenario: which ids may appear
(:meth:`~ScenarioConfig.possible_agents`), each robot's desired distance, where the initial
robots stand. Field-level validation is pydantic's; the checks across fields (overlaps, robots
in obstacles, the event timeline) are :mod:`formation_env.config.validation`.
"""

from __future__ import annotations

import math

import numpy as np
import yaml
from pydantic import Field, model_validator

from formation_env.config.errors import ConfigProblems
from formation_env.config.sections import (
    AgentsField,
    Event,
    FormationConfig,
    LatticeAgents,
    PolicyConfig,
    RandomEvents,
    ResolvedAgent,
    ScriptedEvent,
    SpawnEvent,
    TaskConfig,
    WorldConfig,
)
from formation_env.config.validation import (
    check_agents,
    check_events,
    check_formation,
    check_spawns_at_start,
    obstacles_in_sensing_range,
    scripted_events,
)
from formation_env.sim.ids import agent_index
from formation_env.sim.lattice import triangular_lattice
from formation_env.sim.specs import Int, LidarSpec, RobotSpec, StrictModel

__all__ = ["DEFAULT_NAME", "ScenarioConfig"]

#: ``name`` of a scenario given as a dict (or keywords) without one; a file's is its stem.
DEFAULT_NAME = "custom"


class ScenarioConfig(StrictModel):
    """A complete scenario: world, robots, sensor, formation, initial robots, events, task."""

    name: str = Field(
        DEFAULT_NAME,
        min_length=1,
        description="scenario identifier, used in run directories and reports; "
        f"default: the file stem for a file, {DEFAULT_NAME!r} for a dict",
    )
    description: str = Field("", description="free text")
    reproduces: str = Field("", description="which thesis figure/experiment this reproduces")
    seed: Int = Field(0, description="default episode seed (reset(seed=None) uses it)")
    world: WorldConfig = Field(default_factory=WorldConfig, description="timing, walls, obstacles")
    robot: RobotSpec = Field(default_factory=RobotSpec, description="body/mast geometry, dynamics")
    lidar: LidarSpec = Field(default_factory=LidarSpec, description="scanner and sensor model")
    formation: FormationConfig = Field(
        default_factory=FormationConfig, description="desired distance, sensing graph"
    )
    agents: AgentsField = Field(description="initial robots: a list, or {lattice: {...}}")
    events: list[Event] = Field(default_factory=list, description="timeline of joins and leaves")
    task: TaskConfig = Field(default_factory=TaskConfig, description="reward definition")
    policy: PolicyConfig = Field(default_factory=PolicyConfig, description="default policy")

    # ---------------------------------------------------------------- derived quantities

    @property
    def lattice_spacing(self) -> float:
        """Centre distance of the lattice, m: ``agents.lattice.spacing`` or ``d + mast_radius``."""
        if isinstance(self.agents, LatticeAgents) and self.agents.lattice.spacing is not None:
            return self.agents.lattice.spacing
        return self.formation.distance + self.robot.mast_radius

    @property
    def scripted_events(self) -> list[ScriptedEvent]:
        """Spawn/despawn/exit events sorted by time (stable: equal times keep list order)."""
        return scripted_events(self.events)

    @property
    def random_events(self) -> RandomEvents | None:
        """The ``random`` event block, if any."""
        return next((e for e in self.events if isinstance(e, RandomEvents)), None)

    def initial_names(self) -> list[str]:
        """Ids of the robots present at reset, in config order."""
        if isinstance(self.agents, LatticeAgents):
            return [f"nexus_{k + 1}" for k in range(self.agents.lattice.n)]
        return [a.name for a in self.agents]

    def random_join_names(self) -> list[str]:
        """Ids a ``random`` block may spawn: ``nexus_{k+1} .. nexus_{k+max_joins}``."""
        block = self.random_events
        if block is None or block.max_joins == 0:
            return []
        explicit = self.initial_names() + [e.name for e in self.events if isinstance(e, SpawnEvent)]
        k = max(agent_index(n) for n in explicit)
        return [f"nexus_{k + i}" for i in range(1, block.max_joins + 1)]

    def possible_agents(self) -> list[str]:
        """Every id that may appear in an episode, sorted by number."""
        names = set(self.initial_names())
        names.update(e.name for e in self.events if isinstance(e, SpawnEvent))
        names.update(self.random_join_names())
        return sorted(names, key=agent_index)

    def desired_distance(self, name: str) -> float:
        """Desired reading ``d`` (m) of robot ``name``: its own ``distance`` or the formation's.

        Raises:
            KeyError: ``name`` is not in :meth:`possible_agents`.
        """
        if not isinstance(self.agents, LatticeAgents):
            for a in self.agents:
                if a.name == name:
                    return a.distance if a.distance is not None else self.formation.distance
        for e in self.events:
            if isinstance(e, SpawnEvent) and e.name == name:
                return e.distance if e.distance is not None else self.formation.distance
        if name in self.initial_names() or name in self.random_join_names():
            return self.formation.distance
        raise KeyError(f"{name!r} is not one of this scenario's agents {self.possible_agents()}")

    def headings(self) -> dict[str, float]:
        """Heading (rad, world frame) of every robot that may appear, by id in
        :meth:`possible_agents` order: its own ``heading`` (an initial robot or a spawn) or
        ``world.heading`` (lattices, random joins). Robots never turn, so this is each
        robot's heading for the whole episode; a config fact, not read from the world."""
        robots = [] if isinstance(self.agents, LatticeAgents) else list(self.agents)
        robots += [e for e in self.events if isinstance(e, SpawnEvent)]
        own = {r.name: float(r.heading) for r in robots if r.heading is not None}
        return {name: own.get(name, self.world.heading) for name in self.possible_agents()}

    def sensing_warnings(self) -> list[str]:
        """Things that are valid but probably not meant: initial robots with an obstacle within
        sensing range (:func:`~formation_env.config.validation.obstacles_in_sensing_range`).
        ``formation-env run`` prints them before the episode."""
        return obstacles_in_sensing_range(
            self.initial_names(),
            self._nominal_positions(),
            list(self.world.obstacles),
            self.formation.neighbor_range,
        )

    def _nominal_positions(self) -> np.ndarray:
        """Initial centres without jitter, shape (n, 2), m."""
        if isinstance(self.agents, LatticeAgents):
            lat = self.agents.lattice
            return triangular_lattice(lat.n, self.lattice_spacing, math.radians(lat.rotation_deg), lat.origin)
        return np.array([a.position for a in self.agents], dtype=float).reshape(-1, 2)

    def initial_agents(self, rng: np.random.Generator | None = None) -> list[ResolvedAgent]:
        """The robots present at reset, positions resolved.

        Args:
            rng: the episode RNG; lattice ``jitter`` draws ``rng.uniform(-jitter, jitter,
                (n, 2))`` from it (nothing is drawn when there is no jitter). ``None`` uses
                ``np.random.default_rng(self.seed)``.
        """
        positions = self._nominal_positions()
        heading, d = self.world.heading, self.formation.distance
        if isinstance(self.agents, LatticeAgents):
            jitter = self.agents.lattice.jitter
            if jitter > 0:
                rng = np.random.default_rng(self.seed) if rng is None else rng
                positions = positions + rng.uniform(-jitter, jitter, size=positions.shape)
            return [
                ResolvedAgent(name, positions[k].copy(), heading, d)
                for k, name in enumerate(self.initial_names())
            ]
        return [
            ResolvedAgent(
                a.name,
                positions[k].copy(),
                heading if a.heading is None else a.heading,
                d if a.distance is None else a.distance,
            )
            for k, a in enumerate(self.agents)
        ]

    def resolve_spawn(self, event: SpawnEvent) -> ResolvedAgent:
        """The robot a spawn event adds (defaults filled in from ``world`` and ``formation``)."""
        return ResolvedAgent(
            event.name,
            np.asarray(event.position, dtype=float),
            self.world.heading if event.heading is None else event.heading,
            self.formation.distance if event.distance is None else event.distance,
        )

    def to_yaml(self) -> str:
        """The config as YAML that :func:`load_config` reads back to an equal config."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)

    # ---------------------------------------------------------------- cross-field validation

    @model_validator(mode="after")
    def _cross_check(self) -> ScenarioConfig:
        problems = [
            *check_formation(self.formation, self.lidar),
            *check_agents(
                self.agents,
                self.initial_names(),
                self._nominal_positions(),
                self.lattice_spacing,
                self.robot,
                self.world,
            ),
            *check_events(
                self.events,
                self.initial_names(),
                self.world,
                self.robot,
                lattice=isinstance(self.agents, LatticeAgents),
            ),
            *check_spawns_at_start(
                self.events,
                self.initial_names(),
                self._nominal_positions(),
                self.robot,
                jitter=self.agents.lattice.jitter if isinstance(self.agents, LatticeAgents) else 0.0,
            ),
        ]
        learner = self.policy.learner
        if learner is not None and learner not in self.possible_agents():
            problems.append(
                (
                    "policy.learner",
                    f"{learner!r} is not a robot of this scenario "
                    f"(possible agents: {', '.join(self.possible_agents())})",
                )
            )
        if problems:
            raise ConfigProblems(problems)
        return self
