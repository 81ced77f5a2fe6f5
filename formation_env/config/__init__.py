"""Scenario configuration: a typed, validated schema, YAML loading and dotted overrides.

=====================  ====================================================================
module                 contents
=====================  ====================================================================
``config.sections``    one pydantic model per YAML section (world, formation, agents, ...)
``config.scenario``    :class:`ScenarioConfig`: the whole scenario and what it derives
``config.validation``  cross-field checks (overlaps, obstacles, the event timeline)
``config.errors``      :class:`ConfigError` and the translation of pydantic's errors
``config.loader``      :func:`load_config`, :func:`list_configs`, section merges, overrides
``config.reference``   the generated schema reference (``python -m formation_env.config``)
=====================  ====================================================================

A scenario is one YAML file (``configs/thesis/basic_4.yaml`` is the reference) with these
top-level sections; everything except ``agents`` has a default::

    name: basic_4                      # identifier, used in run directories and reports
                                       # (default: the file stem; "custom" for a dict)
    reproduces: "Fig. 10-12"           # which thesis figure it reproduces (free text)
    seed: 0                            # default episode seed
    world:     {control_dt: 0.1, physics_substeps: 5, max_time: 60.0, arena: null,
                obstacles: [], heading: 0.0}
    robot:     {body_radius: 0.2, mast_radius: 0.05, ...}      # formation_env.sim.specs.RobotSpec
    lidar:     {rays: 360, range_min: 0.15, range_max: 12.0, noise_std: 0.0, ...}  # LidarSpec
    formation: {distance: 0.8, neighbor_range: 1.2}
    agents:                            # a list of robots ...
      - {name: nexus_1, position: [0.0, 0.0]}
      - {name: nexus_2, position: [0.85, 0.0], distance: 1.0}   # per-robot desired distance
    # ... or a generated triangular-lattice patch:
    # agents: {lattice: {n: 7, spacing: null, rotation_deg: 15, origin: [0, 0], jitter: 0.05}}
    events:                            # timeline, any order (sorted by time, then list order)
      - {type: spawn, time: 20, name: nexus_5, position: [3, 0], approach: {speed: 0.3}}
      - {type: exit, time: 40, name: nexus_2, speed: 0.4}
      - {type: despawn, time: 50, name: nexus_5}
      - {type: random, join_rate: 0.05, leave_rate: 0.02, max_joins: 3, max_leaves: 2}
    task:   {name: formation, error_weight: 1.0, effort_weight: 0.01, collision_weight: 1.0}
    policy: {name: thesis, options: {perception: robust, v_min: 0.02}}

Units: metres, seconds, radians (``_deg`` fields are degrees), m/s, events per second.

Conventions the rest of the package relies on
---------------------------------------------
- Agents are ``nexus_1``, ``nexus_2``, ...; an id is never reused within an episode (a spawn of
  an id that existed before is an error). :meth:`ScenarioConfig.possible_agents` lists every id
  that may appear, sorted by number: the initial robots, scripted spawns and, for a ``random``
  block, ``nexus_{k+1} .. nexus_{k+max_joins}`` after the largest explicit index ``k``.
- ``formation.distance`` is the desired LIDAR reading ``d`` to a neighbour's mast surface: a
  perfect sensor reads ``centre distance - mast_radius``, so a settled formation has centre
  distances ``d + mast_radius``. A robot's own ``distance`` overrides it (the thesis's mismatch
  experiment). The ground-truth sensing graph joins pairs whose ideal reading is
  ``<= formation.neighbor_range``.
- ``agents: {lattice: ...}`` places ``n`` robots on the compact triangular-lattice patch of
  :func:`formation_env.sim.lattice.triangular_lattice` (names ``nexus_1..nexus_n`` in lattice order,
  spacing by default ``d + mast_radius``), rotated by ``rotation_deg`` (15 deg keeps every
  neighbour at least 15 deg away from the LIDAR reference point straight behind), each
  coordinate perturbed by ``uniform(-jitter, jitter)`` drawn from the episode RNG.
- Events: ``spawn`` adds a robot at ``position`` (with ``approach``: scripted, it is driven at
  ``approach.speed`` towards ``approach.toward``, or the centroid of the robots its scan sees,
  until its own scan sees two robots within ``neighbor_range``; then the policy takes over;
  onto a spot occupied by a robot it retries every step for up to ``max_wait`` s, then gives
  up, logged as ``spawn_failed``);
  ``despawn`` removes a robot at once; ``exit`` drives a robot (scripted) away from the
  formation's centre at ``speed`` until it is out of every robot's ``neighbor_range`` (or
  ``timeout`` s passed) and then removes it; ``random`` (at most one block) draws joins and
  leaves as Poisson processes from the episode RNG between ``start`` and ``stop``.
- Validation happens once, at load time: unknown keys, wrong types (types are strict: counts
  and ids are integers, flags booleans, and numbers take integers but not booleans or
  strings), overlapping robots (spawns at ``time: 0`` included), robots
  in obstacles or outside the arena, events naming unknown or reused ids or lying after
  ``world.max_time`` raise :class:`ConfigError` naming every offending field path.

Loading
-------
``load_config(config=None, /, *, overrides=(), **sections)``: ``config`` is a path to a
``.yaml``/``.yml`` file, the name of a shipped config, a dict, or a :class:`ScenarioConfig`;
``None`` means ``"thesis/basic_4"``. A shipped config's name is its path under ``configs/``
without suffix (``"thesis/basic_4"``; :func:`list_configs` lists them all, grouped by folder);
the bare stem (``"basic_4"``) works too while exactly one shipped file has it, otherwise the
error lists the candidates. Each keyword is a top-level section deep-merged over it
(``load_config("thesis/basic_4", lidar={"noise_std": 0.01})``); ``overrides`` are CLI-style dotted
assignments whose values are YAML (``"world.max_time=30"``, ``"agents[0].distance=1.0"``,
``"agents.lattice.n=7"``), applied after the sections. ``python -m formation_env.config FILE``
validates files; without arguments it prints the schema reference below (the source of
``configs/README.md``).

Version history
---------------
- 0.1.0: first schema.
"""

from formation_env.config.errors import ConfigError, format_loc
from formation_env.config.loader import CONFIG_DIR, DEFAULT_CONFIG, list_configs, load_config
from formation_env.config.reference import schema_reference
from formation_env.config.scenario import ScenarioConfig
from formation_env.config.sections import (
    AgentConfig,
    ApproachConfig,
    DespawnEvent,
    Event,
    ExitEvent,
    FormationConfig,
    LatticeAgents,
    LatticeConfig,
    PolicyConfig,
    RandomEvents,
    ResolvedAgent,
    ScriptedEvent,
    SpawnEvent,
    TaskConfig,
    WorldConfig,
)

__all__ = [
    "CONFIG_DIR",
    "DEFAULT_CONFIG",
    "AgentConfig",
    "ApproachConfig",
    "ConfigError",
    "DespawnEvent",
    "Event",
    "ExitEvent",
    "FormationConfig",
    "LatticeAgents",
    "LatticeConfig",
    "PolicyConfig",
    "RandomEvents",
    "ResolvedAgent",
    "ScenarioConfig",
    "ScriptedEvent",
    "SpawnEvent",
    "TaskConfig",
    "WorldConfig",
    "format_loc",
    "list_configs",
    "load_config",
    "schema_reference",
]

if __doc__ is not None:
    __doc__ += "\nSchema reference\n----------------\n\n" + schema_reference()
