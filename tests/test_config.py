"""Scenario schema, loading, overrides, validation errors, and lattice geometry."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from formation_env.config import (
    CONFIG_DIR,
    ConfigError,
    LatticeAgents,
    RandomEvents,
    ScenarioConfig,
    SpawnEvent,
    list_configs,
    load_config,
    schema_reference,
)
from formation_env.sim.geometry import check_placement
from formation_env.sim.lattice import free_boundary_slots, triangular_lattice
from formation_env.sim.specs import LidarSpec

BASIC = {
    "name": "t",
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
        {"name": "nexus_3", "position": [0.425, 0.736]},
    ],
}


def _error(*args, **kwargs) -> str:
    with pytest.raises(ConfigError, match="invalid scenario config") as info:
        load_config(*args, **kwargs)
    assert isinstance(info.value, ValueError)
    return str(info.value)


def _with(**changes) -> dict:
    return {**BASIC, **changes}


# ------------------------------------------------------------------ shipped configs, names


# Training configs under configs/train/ belong to the training module and are tested there.
SCENARIO_FILES = sorted(
    p for p in CONFIG_DIR.rglob("*.y*ml") if "train" not in p.relative_to(CONFIG_DIR).parts
)


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: str(p.relative_to(CONFIG_DIR)))
def test_shipped_configs_load(path: Path) -> None:
    cfg = load_config(path)
    assert cfg.possible_agents()
    assert len(cfg.initial_agents(np.random.default_rng(0))) == len(cfg.initial_names())
    assert load_config(cfg.model_dump()) == cfg


def test_examples_cover_every_feature() -> None:
    configs = [load_config(p) for p in SCENARIO_FILES]
    assert any(isinstance(c.agents, LatticeAgents) and c.agents.lattice.jitter > 0 for c in configs)
    kinds = {type(e).__name__ for c in configs for e in c.events}
    assert {"SpawnEvent", "DespawnEvent", "ExitEvent", "RandomEvents"} <= kinds
    assert any(e.approach for c in configs for e in c.events if isinstance(e, SpawnEvent))
    assert any(c.world.arena and c.world.obstacles for c in configs)
    assert any(not c.lidar.is_ideal for c in configs)
    assert any(a.distance is not None for c in configs if isinstance(c.agents, list) for a in c.agents)


def test_basic_4_is_the_thesis_rhombus() -> None:
    cfg = load_config("basic_4")
    assert cfg.initial_names() == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    assert cfg.formation.distance == 0.8 and cfg.world.max_time == 60.0
    agents = {a.name: a for a in cfg.initial_agents(np.random.default_rng(0))}
    rng = cfg.formation.neighbor_range
    edges = set()
    for a, b in itertools.permutations(agents.values(), 2):
        v = b.position - a.position
        reading = math.hypot(*v) - cfg.robot.mast_radius
        assert reading > 2 * cfg.robot.body_radius - cfg.robot.mast_radius
        if reading <= rng:
            edges.add(frozenset((a.name, b.name)))
            # perturbed, not already settled, but near-lattice
            assert 0.01 < abs(reading - a.distance) < 0.2
            # nobody sits within +-10 deg of the reference point straight behind
            assert abs(abs(math.atan2(v[1], v[0])) - math.pi) > math.radians(10)
    pairs = [("nexus_1", "nexus_2"), ("nexus_2", "nexus_3"), ("nexus_1", "nexus_3")]
    pairs += [("nexus_1", "nexus_4"), ("nexus_3", "nexus_4")]
    assert edges == {frozenset(p) for p in pairs}  # two triangles sharing the 1-3 edge


def test_default_and_name_resolution() -> None:
    assert load_config().name == "basic_4"
    assert load_config("basic_4") == load_config("thesis/basic_4")
    assert load_config("basic_4") == load_config(CONFIG_DIR / "thesis" / "basic_4.yaml")
    assert load_config("configs/thesis/basic_4.yaml").name == "basic_4"
    assert load_config("basic_4.yaml").name == "basic_4"
    assert load_config("thesis/basic_4.yaml").name == "basic_4"
    names = list_configs()
    assert names["thesis/basic_4"] == CONFIG_DIR / "thesis" / "basic_4.yaml"
    assert {"examples/lattice_7", "examples/random_churn", "examples/spawn_approach"} <= set(names)
    assert all(path.is_file() for path in names.values())
    thesis = list_configs("thesis")
    assert "thesis/basic_4" in thesis and all(name.startswith("thesis/") for name in thesis)


def test_unknown_name_lists_available() -> None:
    msg = _error("no_such_scenario")
    assert "no_such_scenario" in msg and "thesis/basic_4" in msg


_ONE_ROBOT = "agents: [{name: nexus_1, position: [0, 0]}]\n"


@pytest.fixture
def config_dir(tmp_path, monkeypatch) -> Path:
    """A CONFIG_DIR with ``a/same``, ``b/same``, ``a/only`` and ``b/alpha``."""
    import formation_env.config.loader as loader

    for rel in ("a/same", "b/same", "a/only", "b/alpha"):
        path = tmp_path / f"{rel}.yaml"
        path.parent.mkdir(exist_ok=True)
        path.write_text(f"name: {rel.replace('/', '_')}\n" + _ONE_ROBOT)
    monkeypatch.setattr(loader, "CONFIG_DIR", tmp_path)
    return tmp_path


def test_relative_names_and_unique_stems_load(config_dir: Path) -> None:
    assert load_config("only").name == "a_only"
    assert load_config("only.yaml").name == "a_only"
    assert load_config("a/same").name == "a_same"
    assert load_config("b/same").name == "b_same"
    assert load_config("b/same.yaml").name == "b_same"


@pytest.mark.parametrize("name", ["same", "same.yaml"])
def test_shared_stem_is_ambiguous(config_dir: Path, name: str) -> None:
    msg = _error(name)
    assert "'same' is ambiguous" in msg and "a/same, b/same" in msg and "use one of" in msg


def test_list_configs_groups_by_folder(config_dir: Path) -> None:
    assert list(list_configs()) == ["a/only", "a/same", "b/alpha", "b/same"]
    assert list_configs()["b/alpha"] == config_dir / "b" / "alpha.yaml"
    assert list(list_configs("b")) == ["b/alpha", "b/same"]
    with pytest.raises(ConfigError, match=r"no config folder 'c' \(folders: a, b\)"):
        list_configs("c")


def test_dict_and_config_object_inputs() -> None:
    cfg = load_config(BASIC)
    assert isinstance(cfg, ScenarioConfig)
    assert load_config(cfg) is cfg
    assert load_config(cfg, seed=3).seed == 3
    assert load_config(cfg.model_dump()) == cfg


def test_yaml_round_trip(tmp_path) -> None:
    for name in ("basic_4", "random_churn", "spawn_approach"):
        cfg = load_config(name)
        path = tmp_path / f"{name}.yaml"
        path.write_text(cfg.to_yaml())
        assert load_config(path) == cfg


# ------------------------------------------------------------------ merge and overrides


def test_deep_merge_of_sections() -> None:
    base = load_config("basic_4")
    cfg = load_config("basic_4", lidar={"noise_std": 0.01}, world={"max_time": 30})
    assert cfg.lidar.noise_std == 0.01
    assert cfg.lidar.rays == base.lidar.rays and cfg.lidar.range_max == base.lidar.range_max
    assert cfg.world.max_time == 30 and cfg.world.control_dt == base.world.control_dt
    assert cfg.agents == base.agents
    # lists replace wholesale
    cfg = load_config("basic_4", agents=[{"name": "nexus_1", "position": [0, 0]}])
    assert cfg.initial_names() == ["nexus_1"]


def test_unknown_section_keyword() -> None:
    msg = _error("basic_4", lidr={"noise_std": 0.01})
    assert "lidr" in msg and "not a config section" in msg


def test_dotted_overrides() -> None:
    cfg = load_config(
        "basic_4",
        overrides=["world.max_time=30", "lidar.noise_std=0.01", "agents[0].distance=1.0"],
    )
    assert cfg.world.max_time == 30.0
    assert cfg.lidar.noise_std == 0.01
    assert cfg.desired_distance("nexus_1") == 1.0 and cfg.desired_distance("nexus_2") == 0.8
    cfg = load_config("lattice_7", overrides=["agents.lattice.n=12", "agents.lattice.jitter=0"])
    assert len(cfg.initial_names()) == 12
    # a key path through the explicit robot list turns it into a lattice
    cfg = load_config("basic_4", overrides=["agents.lattice.n=7"])
    assert cfg.agents.lattice.n == 7
    # YAML values, and overrides apply after keyword sections
    cfg = load_config("basic_4", world={"max_time": 20}, overrides=["world.max_time=25", "world.arena=null"])
    assert cfg.world.max_time == 25 and cfg.world.arena is None
    cfg = load_config("basic_4", overrides=["world.arena={width: 5, height: 4}"])
    assert cfg.world.arena.width == 5
    cfg = load_config("basic_4", overrides=["agents[-1].position=[0.2, -0.75]"])
    assert cfg.agents[-1].position == (0.2, -0.75)
    cfg = load_config("basic_4", overrides="seed=7")
    assert cfg.seed == 7


@pytest.mark.parametrize(
    "override",
    ["world.max_time", "=3", "world..max_time=3", "agents[x].distance=1", "a b=1", "lidar.rays=[1"],
)
def test_bad_override_syntax(override: str) -> None:
    msg = _error("basic_4", overrides=[override])
    assert f"override {override}: " in msg and "with overrides" in msg  # the file is not blamed


def test_override_index_errors() -> None:
    msg = _error("basic_4", overrides=["agents[9].distance=1.0"])
    assert "agents[9].distance=1.0" in msg and "out of range" in msg
    msg = _error("basic_4", overrides=["world[0]=1"])
    assert "not a list" in msg


def test_override_validation_error_names_field() -> None:
    msg = _error("basic_4", overrides=["world.max_time=-1"])
    assert "world.max_time:" in msg and "basic_4.yaml" in msg


# ------------------------------------------------------------------ validation errors


def test_unknown_key_names_path_and_suggests() -> None:
    msg = _error("basic_4", lidar={"nosie_std": 0.01})
    assert "lidar.nosie_std: unknown key" in msg and "noise_std" in msg
    msg = _error(_with(agents=[{"name": "nexus_1", "position": [0, 0], "hedaing": 1}]))
    assert "agents[0].hedaing: unknown key" in msg
    msg = _error(_with(events=[{"type": "despawn", "time": 1, "name": "nexus_1", "x": 1}]))
    assert "events[0].x: unknown key" in msg
    msg = _error(_with(extra_section={}))
    assert "extra_section: unknown key" in msg


def test_wrong_type_names_path() -> None:
    msg = _error("basic_4", world={"max_time": "long"})
    assert "world.max_time:" in msg and "number" in msg
    msg = _error("basic_4", overrides=["agents[2].position=[1, abc]"])
    assert "agents[2].position[1]:" in msg
    msg = _error(_with(agents=5))
    assert "agents:" in msg and "lattice" in msg
    msg = _error(_with(agents={"lattice": {"n": "seven"}}))
    assert "agents.lattice.n:" in msg
    msg = _error(_with(world={"obstacles": [{"type": "circle", "center": [5, 5], "radius": -1}]}))
    assert "world.obstacles[0].radius:" in msg
    msg = _error(_with(events=[{"type": "teleport", "time": 1}]))
    assert "events[0].type: unknown type 'teleport'" in msg
    msg = _error(_with(agents=[{"name": "robot_1", "position": [0, 0]}]))
    assert "agents[0].name:" in msg


_INT = "Input should be a valid integer"
_BOOL = "Input should be a valid boolean"
_NUMBER = "Input should be a valid number"


@pytest.mark.parametrize(
    ("sections", "problem"),
    [
        ({"lidar": {"rays": True}}, f"lidar.rays: {_INT} (got True)"),
        ({"lidar": {"rays": 1.5}}, f"lidar.rays: {_INT} (got 1.5)"),
        ({"lidar": {"rays": 360.0}}, f"lidar.rays: {_INT} (got 360.0)"),
        ({"world": {"physics_substeps": True}}, f"world.physics_substeps: {_INT} (got True)"),
        ({"agents": {"lattice": {"n": True}}}, f"agents.lattice.n: {_INT} (got True)"),
        ({"agents": {"lattice": {"n": 2.5}}}, f"agents.lattice.n: {_INT} (got 2.5)"),
        ({"events": [{"type": "random", "max_joins": True}]}, f"events[0].max_joins: {_INT} (got True)"),
        ({"events": [{"type": "random", "max_leaves": 1.5}]}, f"events[0].max_leaves: {_INT} (got 1.5)"),
        ({"seed": True}, f"seed: {_INT} (got True)"),
        ({"robot": {"body_visible": 1}}, f"robot.body_visible: {_BOOL} (got 1)"),
        ({"robot": {"body_visible": "yes"}}, f"robot.body_visible: {_BOOL} (got 'yes')"),
        ({"world": {"max_time": True}}, f"world.max_time: {_NUMBER} (got True)"),
        ({"formation": {"distance": True}}, f"formation.distance: {_NUMBER} (got True)"),
        ({"lidar": {"noise_std": False}}, f"lidar.noise_std: {_NUMBER} (got False)"),
        (
            {"agents": [{"name": "nexus_1", "position": [True, 0.0]}]},
            f"agents[0].position[0]: {_NUMBER} (got True)",
        ),
    ],
)
def test_strict_counts_flags_and_numbers(sections: dict, problem: str) -> None:
    assert problem in _error(_with(**sections))


def test_numbers_accept_ints_and_numpy_scalars() -> None:
    cfg = load_config(
        _with(world={"max_time": 60}, lidar={"rays": np.int64(720)}, robot={"body_visible": np.True_})
    )
    assert type(cfg.world.max_time) is float and cfg.world.max_time == 60.0
    assert type(cfg.lidar.rays) is int and cfg.lidar.rays == 720
    assert cfg.robot.body_visible is True


def test_lidar_rays_upper_bound() -> None:
    assert LidarSpec(rays=10_000).angle_increment == pytest.approx(math.radians(0.036))
    with pytest.raises(ValidationError, match="less than or equal to 10000"):
        LidarSpec(rays=10_001)
    msg = _error("basic_4", lidar={"rays": 10**7})
    assert "lidar.rays: Input should be less than or equal to 10000 (got 10000000)" in msg
    assert "densest real 2-D scanning LIDARs" in LidarSpec.model_fields["rays"].description


def test_all_errors_reported_one_per_line() -> None:
    msg = _error(
        "basic_4",
        lidar={"nosie_std": 0.01},
        world={"max_time": "long", "control_dt": 0},
    )
    lines = msg.splitlines()
    assert "basic_4.yaml" in lines[0] and "3 problems" in lines[0]
    assert any(line.strip().startswith("keyword lidar: lidar.nosie_std: unknown key") for line in lines)
    assert any(line.strip().startswith("keyword world: world.max_time:") for line in lines)
    assert any(line.strip().startswith("keyword world: world.control_dt:") for line in lines)
    with pytest.raises(ConfigError, match=r"keyword lidar: lidar\.nosie_std: unknown key") as info:
        load_config("basic_4", lidar={"nosie_std": 0.01})
    assert info.value.problems[0][0] == "lidar.nosie_std"
    assert info.value.source.endswith("basic_4.yaml")


def test_missing_required_field() -> None:
    msg = _error({"name": "t"})
    assert "agents: missing required field" in msg
    msg = _error(_with(agents=[{"name": "nexus_1"}]))
    assert "agents[0].position: missing required field" in msg


def test_missing_name_defaults_to_file_stem_or_custom(tmp_path) -> None:
    path = tmp_path / "my_scenario.yaml"
    path.write_text(_ONE_ROBOT)
    assert load_config(path).name == "my_scenario"
    assert load_config(path, name="renamed").name == "renamed"
    assert load_config({"agents": BASIC["agents"]}).name == "custom"
    assert ScenarioConfig(agents=BASIC["agents"]).name == "custom"
    assert "default: the file stem" in ScenarioConfig.model_fields["name"].description


def test_overlapping_robots() -> None:
    agents = [*BASIC["agents"], {"name": "nexus_4", "position": [0.1, 0.2]}]
    msg = _error(_with(agents=agents))
    assert "agents[3].position: nexus_4 overlaps nexus_1" in msg


def test_duplicate_names() -> None:
    agents = [*BASIC["agents"], {"name": "nexus_1", "position": [3.0, 0.0]}]
    msg = _error(_with(agents=agents))
    assert "agents[3].name: duplicate id nexus_1 (also agents[0])" in msg


def test_robot_in_obstacle_or_outside_arena() -> None:
    msg = _error(_with(world={"obstacles": [{"type": "circle", "center": [0.9, 0.1], "radius": 0.1}]}))
    assert "agents[1].position: nexus_2" in msg and "world.obstacles[0]" in msg
    seg = {"type": "segment", "a": [-1, 0.6], "b": [1, 0.6]}
    msg = _error(_with(world={"obstacles": [seg]}))
    assert "agents[2].position: nexus_3" in msg
    box = {"type": "polygon", "vertices": [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]}
    msg = _error(_with(world={"obstacles": [box]}))
    assert "agents[0].position: nexus_1" in msg
    msg = _error(_with(world={"arena": {"width": 1.0, "height": 4.0}}))
    assert "agents[1].position: nexus_2" in msg and "world.arena" in msg
    msg = _error(_with(agents={"lattice": {"n": 7}}, world={"arena": {"width": 1.5, "height": 9}}))
    assert "agents.lattice:" in msg and "world.arena" in msg


_PAIR = [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.4, 0.0]}]
_ARENA = {"arena": {"width": 4.0, "height": 6.0}}  # walls at x = +-2 m and y = +-3 m
_BOX = [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]]
_PENTAGRAM = [
    [3.0 + math.cos(math.pi / 2 + 4 * math.pi * k / 5), 3.0 + math.sin(math.pi / 2 + 4 * math.pi * k / 5)]
    for k in range(5)
]  # every turn is +144 deg, twice around: self-intersecting, not convex


def _robots(*positions) -> list[dict]:
    return [{"name": f"nexus_{k + 1}", "position": list(p)} for k, p in enumerate(positions)]


def _polygon(vertices) -> dict:
    return {"obstacles": [{"type": "polygon", "vertices": vertices}]}


@pytest.mark.parametrize(
    ("sections", "path"),
    [
        ({"lidar": {"range_max": 0.79}}, r"lidar\.range_max: 0\.79 m is shorter than formation\.distance"),
        (
            {"formation": {"neighbor_range": 0.8}},
            r"formation\.neighbor_range: 0\.8 m must exceed formation\.distance",
        ),
        (
            {"robot": {"mast_radius": 0.21}},
            r"robot\.mast_radius: 0\.21 m exceeds robot\.body_radius \(0\.2 m\)",
        ),
        (
            {"world": _polygon([[3, 3], [5, 3], [4, 3.5], [5, 5], [3, 5]])},
            r"world\.obstacles\[0\]\.vertices: .*convex",
        ),
        ({"world": _polygon(_PENTAGRAM)}, r"world\.obstacles\[0\]\.vertices: .*convex"),
        (
            {"world": _polygon([*_BOX, [3.0, 3.0]])},
            r"world\.obstacles\[0\]\.vertices: vertices 4 and 0 coincide",
        ),
        ({"agents": _robots((0, 0), (0.4 - 1e-6, 0))}, r"agents\[1\]\.position: nexus_2 overlaps nexus_1"),
        (
            {"agents": _robots((0, 0), (1.8 + 1e-6, 0)), "world": _ARENA},
            r"agents\[1\]\.position: .*world\.arena",
        ),
        (
            {"agents": _robots((0, 0), (0, -2.8 - 1e-6)), "world": _ARENA},
            r"agents\[1\]\.position: .*world\.arena",
        ),
    ],
    ids=[
        "range_max",
        "neighbor_range",
        "mast",
        "dent",
        "star",
        "repeated vertex",
        "overlap",
        "arena x",
        "arena y",
    ],
)
def test_cross_checks_name_the_field(sections: dict, path: str) -> None:
    with pytest.raises(ConfigError, match=path):
        load_config(_with(**sections))


@pytest.mark.parametrize(
    "sections",
    [
        {"lidar": {"range_max": 0.8}},  # sees a neighbour at exactly d
        {"formation": {"neighbor_range": 0.8 + 1e-9}},
        {"robot": {"mast_radius": 0.2}},  # mast as wide as the body
        {"world": _polygon(_BOX)},
        {"world": _polygon(_BOX[::-1])},  # clockwise
        {"world": _polygon([[3.0, 3.0], [3.5, 3.0], [4.0, 3.0], [4.0, 4.0]])},  # a collinear vertex
        {"agents": _PAIR},  # bodies exactly touching
        {"agents": _robots((0, 0), (1.8, 0), (0, -2.8), (-1.8, 2.8)), "world": _ARENA},  # touching walls
    ],
    ids=["range_max", "neighbor_range", "mast", "box", "clockwise", "collinear", "touching", "arena"],
)
def test_cross_check_boundaries_are_accepted(sections: dict) -> None:
    load_config(_with(**sections))  # no ConfigError


def test_lattice_spacing_and_jitter_overlap() -> None:
    msg = _error(_with(agents={"lattice": {"n": 3, "spacing": 0.3}}))
    assert "agents.lattice.spacing:" in msg
    msg = _error(_with(agents={"lattice": {"n": 3, "jitter": 0.2}}))
    assert "agents.lattice.jitter:" in msg


def _spawn(name: str, t: float, pos=(3.0, 0.0)) -> dict:
    return {"type": "spawn", "time": t, "name": name, "position": list(pos)}


def test_event_naming_unknown_id() -> None:
    msg = _error(_with(events=[{"type": "despawn", "time": 5, "name": "nexus_9"}]))
    assert "events[0].name: unknown robot nexus_9" in msg
    msg = _error(_with(events=[{"type": "exit", "time": 5, "name": "nexus_9"}]))
    assert "events[0].name: unknown robot nexus_9" in msg


def test_event_naming_existing_id() -> None:
    msg = _error(_with(events=[_spawn("nexus_2", 5)]))
    assert "events[0].name: nexus_2 already exists" in msg
    # ids are never reused, not even after the robot left
    events = [{"type": "despawn", "time": 1, "name": "nexus_3"}, _spawn("nexus_3", 5)]
    msg = _error(_with(events=events))
    assert "events[1].name: nexus_3 already exists" in msg
    msg = _error(_with(events=[_spawn("nexus_4", 5), _spawn("nexus_4", 6, (-3, 0))]))
    assert "events[1].name: nexus_4 already exists" in msg


def test_event_before_spawn_or_after_leaving() -> None:
    events = [{"type": "despawn", "time": 2, "name": "nexus_4"}, _spawn("nexus_4", 5)]
    msg = _error(_with(events=events))
    assert "events[0].name: nexus_4 does not exist yet at t=2 s (spawned by events[1]" in msg
    events = [
        {"type": "exit", "time": 10, "name": "nexus_2"},
        {"type": "despawn", "time": 3, "name": "nexus_2"},
    ]
    msg = _error(_with(events=events))  # sorted by time: the despawn comes first
    assert "events[0].name: nexus_2 already left (despawn events[1] at t=3 s)" in msg
    # spawned later and then removed: fine, in any list order
    cfg = load_config(_with(events=[{"type": "despawn", "time": 9, "name": "nexus_4"}, _spawn("nexus_4", 5)]))
    assert [e.type for e in cfg.scripted_events] == ["spawn", "despawn"]


def test_event_after_max_time() -> None:
    msg = _error(_with(events=[{"type": "despawn", "time": 61, "name": "nexus_1"}]))
    assert "events[0].time: 61 s is after world.max_time (60 s)" in msg
    msg = _error("basic_4", overrides=["world.max_time=5"], events=[{"type": "random", "start": 10}])
    assert "events[0].start:" in msg
    # A random block may run "until the end": a stop past max_time is clipped, not an error.
    cfg = load_config(_with(events=[{"type": "random", "start": 10, "stop": 70}]))
    assert cfg.random_events.stop == 70
    assert cfg.random_events.effective_stop(60.0) == 60.0  # clipped to world.max_time
    assert RandomEvents(stop=20.0).effective_stop(60.0) == 20.0
    assert RandomEvents().effective_stop(60.0) == 60.0  # no stop: until the end
    msg = _error(_with(events=[{"type": "random", "start": 10, "stop": 5}]))
    assert "events[0].stop: 5 s is before start" in msg
    msg = _error(_with(events=[{"type": "despawn", "time": -1, "name": "nexus_1"}]))
    assert "events[0].time:" in msg


def test_one_random_block() -> None:
    msg = _error(_with(events=[{"type": "random"}, {"type": "random"}]))
    assert "events[1]: at most one random event block" in msg


def test_spawn_inside_obstacle() -> None:
    world = {"obstacles": [{"type": "circle", "center": [3.0, 0.0], "radius": 0.5}]}
    msg = _error(_with(world=world, events=[_spawn("nexus_4", 5)]))
    assert "events[0].position: nexus_4" in msg


def test_spec_errors() -> None:
    msg = _error("basic_4", lidar={"range_min": 2.0, "range_max": 1.0})
    assert "lidar: range_min (2.0) must be < range_max (1.0)" in msg
    msg = _error("basic_4", lidar={"rays": 0})
    assert "lidar.rays:" in msg
    msg = _error("basic_4", robot={"body_radius": 0.0})
    assert "robot.body_radius:" in msg
    msg = _error("basic_4", robot={"mast_radius": -0.1})
    assert "robot.mast_radius:" in msg
    msg = _error("basic_4", formation={"distance": 0})
    assert "formation.distance:" in msg
    msg = _error("basic_4", formation={"neighbor_range": 0.5})
    assert "formation.neighbor_range:" in msg
    msg = _error("basic_4", overrides=["lidar.noise_std=.nan"])
    assert "lidar.noise_std:" in msg


def test_missing_file_and_bad_yaml(tmp_path) -> None:
    missing = tmp_path / "nope.yaml"
    msg = _error(missing)
    assert str(missing) in msg and "not found" in msg
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nagents: [\n  {name: nexus_1, position: [0, 0]\n")
    msg = _error(bad)
    assert str(bad) in msg and "YAML" in msg and "line" in msg
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("just a string\n")
    assert "mapping" in _error(scalar)
    invalid = tmp_path / "invalid.yaml"
    invalid.write_text("name: x\nagents: [{name: nexus_1, position: [0, 0], speed: 1}]\n")
    msg = _error(invalid)
    assert str(invalid) in msg and "agents[0].speed: unknown key" in msg


# ------------------------------------------------------------------ agents and events API


def test_possible_agents() -> None:
    events = [
        _spawn("nexus_7", 5),
        {"type": "despawn", "time": 10, "name": "nexus_2"},
        {"type": "random", "max_joins": 3, "join_rate": 0.1},
    ]
    cfg = load_config(_with(events=events))
    assert cfg.possible_agents() == [f"nexus_{k}" for k in (1, 2, 3, 7, 8, 9, 10)]
    assert cfg.random_join_names() == ["nexus_8", "nexus_9", "nexus_10"]
    assert isinstance(cfg.random_events, RandomEvents)
    assert load_config("basic_4").possible_agents() == [f"nexus_{k}" for k in range(1, 5)]
    cfg = load_config("random_churn")
    assert cfg.possible_agents() == [f"nexus_{k}" for k in range(1, 11)]


def test_desired_distance() -> None:
    events = [{**_spawn("nexus_4", 5), "distance": 1.1}, _spawn("nexus_5", 6, (-3, 0))]
    agents = [dict(BASIC["agents"][0], distance=1.0), *BASIC["agents"][1:]]
    cfg = load_config(_with(agents=agents, events=events))
    assert cfg.desired_distance("nexus_1") == 1.0
    assert cfg.desired_distance("nexus_2") == 0.8
    assert cfg.desired_distance("nexus_4") == 1.1
    assert cfg.desired_distance("nexus_5") == 0.8
    with pytest.raises(KeyError, match="'nexus_6' is not one of this scenario's agents"):
        cfg.desired_distance("nexus_6")
    resolved = {a.name: a for a in cfg.initial_agents(np.random.default_rng(0))}
    assert resolved["nexus_1"].distance == 1.0 and resolved["nexus_3"].distance == 0.8
    spawned = cfg.resolve_spawn(cfg.scripted_events[0])
    assert spawned.distance == 1.1 and spawned.heading == 0.0
    np.testing.assert_array_equal(spawned.position, [3.0, 0.0])


def test_headings() -> None:
    agents = [dict(BASIC["agents"][0], heading=0.5), *BASIC["agents"][1:]]
    cfg = load_config(_with(agents=agents, world={"heading": 0.25}))
    headings = [a.heading for a in cfg.initial_agents()]
    assert headings == [0.5, 0.25, 0.25]


def test_lattice_agents_and_jitter() -> None:
    cfg = load_config(_with(agents={"lattice": {"n": 7, "jitter": 0.05}}, seed=4))
    assert cfg.initial_names() == [f"nexus_{k}" for k in range(1, 8)]
    assert cfg.lattice_spacing == pytest.approx(0.85)
    a = cfg.initial_agents(np.random.default_rng(11))
    b = cfg.initial_agents(np.random.default_rng(11))
    c = cfg.initial_agents(np.random.default_rng(12))
    pa, pb, pc = (np.array([r.position for r in x]) for x in (a, b, c))
    np.testing.assert_array_equal(pa, pb)
    assert not np.allclose(pa, pc)
    nominal = triangular_lattice(7, 0.85, math.radians(15))
    assert np.all(np.abs(pa - nominal) <= 0.05)
    assert np.any(np.abs(pa - nominal) > 1e-3)
    # rng=None: the config's seed
    np.testing.assert_array_equal(
        np.array([r.position for r in cfg.initial_agents()]),
        np.array([r.position for r in cfg.initial_agents(np.random.default_rng(4))]),
    )
    # no jitter: nothing drawn, exact lattice
    cfg0 = load_config(_with(agents={"lattice": {"n": 3, "origin": [1, 2]}}))
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    pos = np.array([r.position for r in cfg0.initial_agents(rng)])
    assert rng.bit_generator.state == state
    np.testing.assert_allclose(pos[0], [1, 2])


def test_check_placement() -> None:
    world = load_config(_with(world={"obstacles": [{"type": "circle", "center": [5, 5], "radius": 1}]})).world
    assert check_placement((0, 0), 0.2, world.arena, world.obstacles) is None
    assert "world.obstacles[0]" in check_placement((5.9, 5), 0.2, world.arena, world.obstacles)


def test_schema_reference_documents_every_section() -> None:
    import formation_env.config as config_module

    text = schema_reference()
    for field in ScenarioConfig.model_fields:
        assert f"``{field}``" in text
    for needle in ("control_dt", "noise_std", "neighbor_range", "rotation_deg", "join_rate"):
        assert needle in text
    assert "Schema reference" in config_module.__doc__


# ------------------------------------------------------------------ lattice geometry


def test_hexagon_of_seven() -> None:
    spacing = 0.85
    p = triangular_lattice(7, spacing)
    assert p.shape == (7, 2)
    np.testing.assert_allclose(p[0], [0, 0], atol=1e-12)
    np.testing.assert_allclose(np.hypot(*p[1:].T), spacing)
    angles = np.sort(np.mod(np.degrees(np.arctan2(p[1:, 1], p[1:, 0])), 360))
    np.testing.assert_allclose(np.diff(angles), 60.0)


@pytest.mark.parametrize("n", [2, 3, 4, 7, 12, 19, 30])
def test_nearest_neighbor_distances(n: int) -> None:
    spacing = 0.85
    p = triangular_lattice(n, spacing, math.radians(15), origin=(1.0, -2.0))
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    np.testing.assert_allclose(d.min(axis=1), spacing)
    assert d.min() >= spacing - 1e-9
    # compact: the patch is the n points nearest the origin
    radii = np.hypot(*(p - [1.0, -2.0]).T)
    assert np.all(np.diff(radii) >= -1e-9)
    # each robot (n >= 3) has at least two neighbours: a rigid, connected patch
    if n >= 3:
        assert np.all((np.abs(d - spacing) < 1e-9).sum(axis=1) >= 2)


def test_lattice_is_deterministic_and_rotation_invariant_in_order() -> None:
    a = triangular_lattice(19, 1.0, 0.3)
    b = triangular_lattice(19, 1.0, 0.0)
    c, s = math.cos(0.3), math.sin(0.3)
    np.testing.assert_allclose(a, b @ np.array([[c, -s], [s, c]]).T, atol=1e-12)
    np.testing.assert_array_equal(a, triangular_lattice(19, 1.0, 0.3))


def _off_behind(p: np.ndarray, i: int, j: int) -> float:
    v = p[j] - p[i]
    return math.degrees(abs(abs(math.atan2(v[1], v[0])) - math.pi))


def test_default_rotation_keeps_neighbors_off_the_reference_point() -> None:
    rotation = math.radians(load_config(_with(agents={"lattice": {"n": 7}})).agents.lattice.rotation_deg)
    p = triangular_lattice(7, 1.0, rotation)
    # every pair of the hexagon, viewed from either end
    for i, j in itertools.permutations(range(7), 2):
        assert _off_behind(p, i, j) > 10.0, (i, j)
    # nearest and second neighbours of a larger patch
    p = triangular_lattice(37, 1.0, rotation)
    for i, j in itertools.permutations(range(37), 2):
        if np.hypot(*(p[j] - p[i])) < 1.8:
            assert _off_behind(p, i, j) >= 15.0 - 1e-9, (i, j)
    # without the rotation, a neighbour sits straight behind
    p = triangular_lattice(7, 1.0, 0.0)
    assert min(_off_behind(p, i, j) for i, j in itertools.permutations(range(7), 2)) < 1e-9


def test_free_boundary_slots_of_a_triangle() -> None:
    spacing = 0.85
    p = triangular_lattice(3, spacing, math.radians(15))
    slots = free_boundary_slots(p, spacing, tol=0.05)
    assert len(slots) == 3
    pairs = {pair for _, pair in slots}
    assert pairs == {(0, 1), (0, 2), (1, 2)}
    for xy, (i, j) in slots:
        assert xy.shape == (2,)
        np.testing.assert_allclose(np.hypot(*(p[[i, j]] - xy).T), spacing)
        k = ({0, 1, 2} - {i, j}).pop()
        np.testing.assert_allclose(np.hypot(*(p[k] - xy)), math.sqrt(3) * spacing)


def test_free_boundary_slots_of_larger_patches() -> None:
    spacing = 1.0
    hexagon = triangular_lattice(7, spacing)
    slots = free_boundary_slots(hexagon, spacing)
    assert len(slots) == 6  # one per outer edge; the ring's corners touch only one robot
    for xy, (i, j) in slots:
        d = np.hypot(*(hexagon - xy).T)
        assert d.min() >= spacing - 1e-9
        np.testing.assert_allclose(d[[i, j]], spacing)
    # a perturbed rhombus still finds its four slots
    rng = np.random.default_rng(0)
    rhombus = triangular_lattice(4, spacing) + rng.uniform(-0.03, 0.03, (4, 2))
    assert len(free_boundary_slots(rhombus, spacing)) == 4
    # a notch (the missing seventh point of a hexagon) touches three robots, reported once
    slots = free_boundary_slots(hexagon[:6], spacing)
    notch = [(xy, pair) for xy, pair in slots if np.allclose(xy, hexagon[6])]
    assert len(notch) == 1 and notch[0][1] == (0, 1)
    xy = np.array([s for s, _ in slots])
    gaps = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[np.triu_indices(len(xy), 1)]
    assert gaps.min() > 0.5
    assert free_boundary_slots(np.zeros((1, 2)), spacing) == []


def test_a_binary_file_is_refused_naming_the_file(tmp_path: Path) -> None:
    """A PNG given as a config: one ConfigError naming the file and the first bad byte, not a
    bare UnicodeDecodeError."""
    path = tmp_path / "figure.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(
        ConfigError, match=r"figure\.yaml.*not a YAML text file: byte 0x89 at offset 0"
    ) as info:
        load_config(path)
    assert isinstance(info.value, ValueError)


def test_every_problem_comes_in_one_round(tmp_path: Path) -> None:
    """Field errors (a negative distance, an unknown event type) no longer hide the id checks:
    a duplicate id, a reused spawn name and an unknown event target are reported with them."""
    path = tmp_path / "rounds.yaml"
    path.write_text(
        "name: rounds\n"
        "agents:\n"
        "  - {name: nexus_1, position: [0, 0]}\n"
        "  - {name: nexus_1, position: [1, 0]}\n"
        "  - {name: nexus_3, position: [0, 1], distance: -1}\n"
        "events:\n"
        "  - {type: spawn, time: 1.0, name: nexus_1, position: [2, 2]}\n"
        "  - {type: teleport, time: 2.0, name: nexus_3}\n"
        "  - {type: despawn, time: 3.0, name: nexus_7}\n"
    )
    with pytest.raises(ConfigError) as info:
        load_config(path)
    paths = [p for p, _ in info.value.problems]
    assert sorted(paths) == sorted(
        ["agents[2].distance", "events[1].type", "agents[1].name", "events[0].name", "events[2].name"]
    )
    messages = dict(info.value.problems)
    assert "duplicate id nexus_1" in messages["agents[1].name"]
    assert "already exists" in messages["events[0].name"]
    assert "unknown robot nexus_7" in messages["events[2].name"]
    # the same file without its field errors reports the id problems once each
    path.write_text(path.read_text().replace(", distance: -1", "").replace("teleport", "exit"))
    with pytest.raises(ConfigError) as again:
        load_config(path)
    assert sorted(p for p, _ in again.value.problems) == sorted(
        ["agents[1].name", "events[0].name", "events[2].name"]
    )
