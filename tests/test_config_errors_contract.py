"""Config error texts and the schema reference, pinned to their documented wording.

What the command lines print for a refused request (``cli_error_lines``: one line per problem,
``--set`` for overrides, no quotes around a ``KeyError``'s message, ``PATH: reason`` for an
``OSError``), the boundary cases of the cross-field checks (each message names its field), and
rows of the generated schema reference (``configs/README.md``) read off the models by hand.
"""

from __future__ import annotations

import errno

import numpy as np
import pytest

from formation_env.config import ConfigError, load_config, schema_reference
from formation_env.config.errors import cli_error_lines
from formation_env.config.validation import (
    check_agents,
    check_identities_raw,
    check_spawns_at_start,
    obstacles_in_sensing_range,
)
from formation_env.sim.specs import CircleObstacle, RobotSpec
from formation_env.util.atomic import WriteError

# ------------------------------------------------------------------ cli_error_lines


def test_cli_lines_of_a_key_error_are_its_message_without_quotes() -> None:
    # str(KeyError("x")) is "'x'": the command line shows the message itself
    assert cli_error_lines(KeyError("'nexus_6' is not one of this scenario's agents")) == [
        "'nexus_6' is not one of this scenario's agents"
    ]
    assert cli_error_lines(KeyError("no policy named 'foo'")) == ["no policy named 'foo'"]


def test_cli_lines_of_an_os_error_name_the_file_and_reason() -> None:
    exc = FileNotFoundError(errno.ENOENT, "No such file or directory", "runs/missing.json")
    assert cli_error_lines(exc) == ["runs/missing.json: No such file or directory"]
    # without a file name: its text
    assert cli_error_lines(OSError("disk on fire")) == ["disk on fire"]


def test_cli_lines_of_a_write_error_name_the_out_option() -> None:
    exc = WriteError("out/run", "out is a file, not a directory")
    assert cli_error_lines(exc) == ["--out: cannot write out/run: out is a file, not a directory"]


def test_cli_lines_of_other_errors_are_one_line() -> None:
    assert cli_error_lines(ValueError("first\nsecond")) == ["first; second"]


def test_cli_lines_of_a_config_error_call_overrides_set() -> None:
    with pytest.raises(ConfigError) as info:
        load_config("basic_4", overrides=["lidar.rays=abc", "world.max_time=-1"])
    lines = cli_error_lines(info.value)
    assert len(lines) == 3
    assert lines[0].startswith("invalid scenario config (") and lines[0].endswith(
        "basic_4.yaml with overrides) (2 problems):"
    )
    problems = sorted(lines[1:])
    assert problems[0].startswith("  --set lidar.rays=abc: lidar.rays: Input should be a valid integer")
    assert problems[1] == "  --set world.max_time=-1: world.max_time: Input should be greater than 0 (got -1)"
    # str() of the same error says "override"
    assert "override lidar.rays=abc: lidar.rays:" in str(info.value)


# ------------------------------------------------------------------ cross-field checks at their boundaries

_ROBOT = RobotSpec()  # body_radius 0.2 m, mast_radius 0.05 m
_BASIC = {
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [0.85, 0.0]},
    ]
}


def test_lattice_spacing_of_exactly_two_body_radii_is_accepted() -> None:
    cfg = load_config({"agents": {"lattice": {"n": 3, "spacing": 0.4, "jitter": 0.0}}})
    assert cfg.lattice_spacing == pytest.approx(0.4)
    with pytest.raises(ConfigError, match=r"agents\.lattice\.spacing: 0\.39 m is less than 2 \* robot"):
        load_config({"agents": {"lattice": {"n": 3, "spacing": 0.39, "jitter": 0.0}}})


def test_lattice_spacing_check_direct() -> None:
    """``check_agents`` on a lattice: spacing 0.5 m with 0.2 m bodies is no overlap (0.4 m
    needed), and a jitter margin sqrt(2) * 0.03 m leaves 0.5 - 2 * 0.0424 = 0.415 m > 0.4 m."""
    from formation_env.config.sections import LatticeAgents, WorldConfig

    agents = LatticeAgents.model_validate({"lattice": {"n": 2, "spacing": 0.5, "jitter": 0.03}})
    positions = np.array([[0.0, 0.0], [0.5, 0.0]])
    assert check_agents(agents, ["nexus_1", "nexus_2"], positions, 0.5, _ROBOT, WorldConfig()) == []
    agents = LatticeAgents.model_validate({"lattice": {"n": 2, "spacing": 0.5, "jitter": 0.04}})
    problems = check_agents(agents, ["nexus_1", "nexus_2"], positions, 0.5, _ROBOT, WorldConfig())
    assert [p for p, _ in problems] == ["agents.lattice.jitter"]


def test_random_block_may_stop_at_its_start() -> None:
    cfg = load_config({**_BASIC, "events": [{"type": "random", "start": 10, "stop": 10}]})
    assert cfg.random_events.effective_stop(60.0) == 10.0
    with pytest.raises(ConfigError, match=r"events\[0\]\.stop: 9\.5 s is before start \(10 s\)"):
        load_config({**_BASIC, "events": [{"type": "random", "start": 10, "stop": 9.5}]})


def test_neighbor_range_problem_names_its_field() -> None:
    with pytest.raises(ConfigError) as info:
        load_config("basic_4", formation={"neighbor_range": 0.7})
    assert [p for p, _ in info.value.problems] == ["formation.neighbor_range"]
    assert info.value.problems[0][1] == "0.7 m must exceed formation.distance (0.8 m)"


def test_event_problems_come_sorted_by_event_index() -> None:
    events = [
        {"type": "despawn", "time": 1.0, "name": "nexus_9"},
        {"type": "despawn", "time": 70.0, "name": "nexus_1"},
        {"type": "random", "start": 5, "stop": 1},
    ]
    with pytest.raises(ConfigError) as info:
        load_config({**_BASIC, "events": events})
    assert [p for p, _ in info.value.problems] == ["events[0].name", "events[1].time", "events[2].stop"]


def test_identity_checks_walk_the_raw_events_in_time_order() -> None:
    """The raw id checks (run beside field errors) see a despawn listed before the spawn it
    follows as what it is: the spawn at t=1 s, then the despawn at t=2 s."""
    data = {
        "agents": [{"name": "nexus_1", "position": [0, 0]}, {"name": "nexus_1", "position": [1, 0]}],
        "events": [
            {"type": "despawn", "time": 2.0, "name": "nexus_3"},
            {"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [3, 0]},
            {"type": "exit", "time": 4.0, "name": "nexus_1"},
        ],
    }
    assert check_identities_raw(data) == [("agents[1].name", "duplicate id nexus_1 (also agents[0])")]
    data["events"].append({"type": "exit", "time": 5.0, "name": "nexus_1"})
    assert check_identities_raw(data) == [
        ("agents[1].name", "duplicate id nexus_1 (also agents[0])"),
        ("events[3].name", "nexus_1 already left (exit events[2] at t=4 s)"),
    ]


def test_identity_checks_name_the_initial_robot_a_spawn_reuses() -> None:
    data = {
        "agents": [{"name": "nexus_1", "position": [0, 0]}, {"name": "nexus_2", "position": [1, 0]}],
        "events": [{"type": "spawn", "time": 1.0, "name": "nexus_2", "position": [3, 0]}],
    }
    assert check_identities_raw(data) == [
        ("events[0].name", "nexus_2 already exists (agents[1]); ids are never reused within an episode")
    ]


def test_spawn_at_start_overlapping_a_lattice_robot_names_the_lattice() -> None:
    from formation_env.config.sections import SpawnEvent

    spawn = SpawnEvent(type="spawn", time=0.0, name="nexus_3", position=(0.3, 0.0))
    problems = check_spawns_at_start(
        [spawn], ["nexus_1", "nexus_2"], np.array([[0.0, 0.0], [2.0, 0.0]]), _ROBOT, jitter=0.01
    )
    assert [p for p, _ in problems] == ["events[0].position"]
    assert problems[0][1].startswith("nexus_3 overlaps nexus_1 (agents.lattice) at t = 0: ")
    problems = check_spawns_at_start(
        [spawn], ["nexus_1", "nexus_2"], np.array([[0.0, 0.0], [2.0, 0.0]]), _ROBOT
    )
    assert problems[0][1].startswith("nexus_3 overlaps nexus_1 (agents[0]) at t = 0: ")


def test_an_obstacle_exactly_at_neighbor_range_is_warned_about() -> None:
    """A circle of radius 0.25 m centred 1.25 m away: the reading from the robot's centre is
    1.25 - 0.25 = 1.0 m, exactly ``neighbor_range``: within it (``<=``), so it is warned about."""
    obstacle = CircleObstacle(type="circle", center=(1.25, 0.0), radius=0.25)
    warned = obstacles_in_sensing_range(["nexus_1"], np.zeros((1, 2)), [obstacle], 1.0)
    assert len(warned) == 1
    assert warned[0].startswith("nexus_1 starts 1.00 m from world.obstacles[0] (")
    assert "within formation.neighbor_range (1 m)" in warned[0]
    assert obstacles_in_sensing_range(["nexus_1"], np.zeros((1, 2)), [obstacle], 0.999) == []


# ------------------------------------------------------------------ schema reference rows


def test_schema_reference_rows_name_types_and_defaults() -> None:
    text = schema_reference()
    lines = text.splitlines()
    # a section header: its model's name and the first paragraph of its docstring
    assert (
        "``world`` -- WorldConfig: Simulation timing, walls and obstacles (YAML section ``world``)." in lines
    )
    # plain types by name, unions joined with | (escaped for the table), None as null,
    # generics with their arguments, literals quoted
    assert any(line.startswith("| ``rays`` | int | 360 | samples per revolution") for line in lines)
    assert any(line.startswith("| ``body_visible`` | bool | False | ") for line in lines)
    assert "| ``arena`` | Arena \\| null | null | rectangular walls; null = open plane |" in lines
    assert (
        "| ``agents`` | list[AgentConfig] \\| LatticeAgents | required | initial robots: a list, or {lattice: {...}} |"
        in lines
    )
    assert "| ``vertices`` | list[tuple[float, float]] | required |  |" in lines
    assert "| ``join_mode`` | 'lattice' \\| 'approach' | 'lattice' | how robots join |" in lines


def test_an_unknown_train_config_name_offers_the_train_configs_beside_the_tasks() -> None:
    """Train configs are the files directly in ``configs/train/`` (not ``tasks/`` or
    ``scenarios/`` below it): an unknown name suggests the nearest and lists them by stem."""
    from baselines.learned.config import load_train_config
    from formation_env.config import CONFIG_DIR

    stems = sorted(p.stem for p in (CONFIG_DIR / "train").glob("*.yaml"))
    assert "join_near" in stems and "churn_eval" not in stems
    with pytest.raises(ConfigError) as info:
        load_train_config("join_nera")
    assert str(info.value) == (
        "invalid train config: unknown config 'join_nera': not a file and not a shipped config name "
        f"(did you mean 'join_near'? available: {', '.join(stems)})"
    )
