"""Config loading and validation contracts: error texts, override parsing, name lookup, the
resolved robots and the cross-field checks at hand-worked boundaries.

Pins what ``formation_env.config`` documents: a did-you-mean for an unknown key inside a
lattice, ``missing 'type'`` for an event without one, an override that creates a mapping owns
the problems inside it, override values may contain ``=``, a ``.yml`` path that does not exist
is "file not found" naming the file, the unknown-name list falls back to relative names when
stems collide, inclusive learner ranges, a spawn's own desired distance, the resolved initial
robots, ``RandomEvents.effective_stop``, and the lattice/list/spawn/timeline checks with the
numbers of small worked examples (body radius 0.2 m, so two bodies touch at 0.4 m).
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.config import ConfigError, load_config, reference
from formation_env.config import loader as config_loader
from formation_env.config.learner import LearnerTaskConfig
from formation_env.config.loader import list_configs, load_yaml_model
from formation_env.config.sections import RandomEvents
from formation_env.config.validation import (
    TimelineEntry,
    check_identities_raw,
    check_timeline,
)

_TWO = [
    {"name": "nexus_1", "position": [0.0, 0.0]},
    {"name": "nexus_2", "position": [0.85, 0.0]},
]


def _problems(**sections: object) -> list[tuple[str, str]]:
    with pytest.raises(ConfigError) as info:
        load_config({"agents": _TWO, **sections})
    return info.value.problems


# ------------------------------------------------------------------ error texts of the field validation


def test_unknown_key_inside_a_lattice_gets_a_did_you_mean() -> None:
    with pytest.raises(ConfigError) as info:
        load_config({"agents": {"lattice": {"n": 3, "spasing": 1.0}}})
    assert info.value.problems == [("agents.lattice.spasing", "unknown key (did you mean 'spacing'?)")]


def test_an_event_without_type_is_reported_at_its_type_field() -> None:
    with pytest.raises(ConfigError) as info:
        load_config({"agents": _TWO, "events": [{"time": 1.0, "name": "nexus_9", "position": [3.0, 3.0]}]})
    assert ("events[0].type", "missing 'type'") in info.value.problems


# ------------------------------------------------------------------ overrides


def test_an_override_that_creates_a_mapping_owns_the_problems_inside_it() -> None:
    """``world.arena`` is null in basic_4: ``world.arena.width=5`` creates the arena mapping, so
    its missing ``height`` is the override's fault, not the file's."""
    with pytest.raises(ConfigError) as info:
        load_config("thesis/basic_4", overrides=["world.arena.width=5"])
    err = info.value
    assert err.problems == [("world.arena.height", "missing required field")]
    assert err.origins == [(("override", "world.arena.width=5"),)]
    assert str(err).endswith(
        "basic_4.yaml with overrides): override world.arena.width=5: world.arena.height: missing required field"
    )


def test_an_override_value_may_contain_an_equals_sign() -> None:
    # only the first "=" separates the key from the (YAML) value
    cfg = load_config("thesis/basic_4", overrides=["policy.name=a=b"])
    assert cfg.policy.name == "a=b"


def test_an_override_without_equals_sign_shows_the_expected_form() -> None:
    with pytest.raises(ConfigError) as info:
        load_config("thesis/basic_4", overrides=["world.max_time"])
    assert info.value.problems == [("", "expected key=value, e.g. world.max_time=30")]
    assert info.value.origins == [(("override", "world.max_time"),)]


# ------------------------------------------------------------------ files and names


@pytest.mark.parametrize("suffix", [".yml", ".yaml"])
def test_a_missing_yaml_path_is_file_not_found_naming_the_file(tmp_path, suffix) -> None:
    missing = str(tmp_path / f"nothing{suffix}")
    with pytest.raises(ConfigError) as info:
        load_config(missing)
    assert info.value.problems == [("", "file not found")]
    assert info.value.source == missing
    assert str(info.value) == f"invalid scenario config in {missing}: file not found"


def test_a_yml_file_given_by_name_string_loads(tmp_path) -> None:
    path = tmp_path / "two.yml"
    path.write_text("agents:\n  - {name: nexus_1, position: [0, 0]}\n", encoding="utf-8")
    cfg = load_config(str(path))
    assert cfg.name == "two"
    assert cfg.initial_names() == ["nexus_1"]


def test_unknown_name_lists_relative_names_when_stems_collide() -> None:
    """Under ``configs/train/`` (with subfolders) ``join_near`` is both a train config and a
    task: the list of available names then uses relative names, which stay unambiguous."""
    with pytest.raises(ConfigError) as info:
        load_yaml_model(LearnerTaskConfig, "no_such", folder="train", kind="task config", nested=True)
    text = str(info.value)
    assert text.startswith("invalid task config: unknown config 'no_such': not a file and not a shipped")
    available = text.split("available: ", 1)[1].rstrip(")").split(", ")
    assert "train/join_near" in available and "train/tasks/join_near" in available
    assert "join_near" not in available


def test_list_configs_of_an_unknown_folder_in_an_empty_config_dir_says_none(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(config_loader, "CONFIG_DIR", tmp_path)
    assert list_configs() == {}
    with pytest.raises(ConfigError) as info:
        list_configs("thesis")
    assert str(info.value) == "invalid scenario config: no config folder 'thesis' (folders: none)"


def test_a_task_config_that_fails_validation_names_its_kind() -> None:
    with pytest.raises(ConfigError) as info:
        load_yaml_model(
            LearnerTaskConfig, "join_near", folder="train/tasks", kind="task config", overrides=["max_time=0"]
        )
    assert str(info.value).startswith("invalid task config (")
    assert info.value.kind == "task config"
    assert info.value.problems == [("max_time", "Input should be greater than 0 (got 0)")]


def test_validating_a_missing_file_prints_the_error_on_stderr(tmp_path, capsys) -> None:
    missing = str(tmp_path / "gone.yaml")
    assert reference.main([missing]) == 1
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"invalid scenario config in {missing}: file not found\n"


# ------------------------------------------------------------------ learner task ranges


def test_learner_task_ranges_are_inclusive() -> None:
    task = LearnerTaskConfig.model_validate(
        {
            "kind": "join",
            "start": {"mode": "near", "offset": [0.2, 0.2]},
            "incumbents": [4, 4],
            "noise_level": [0.5, 0.5],
            "rotation_deg": [30.0, 30.0],
        }
    )
    assert task.incumbents == (4, 4)
    assert task.noise_level == (0.5, 0.5)
    assert task.rotation_deg == (30.0, 30.0)
    assert task.start.offset == (0.2, 0.2)


@pytest.mark.parametrize(
    ("field", "value", "text"),
    [
        ("incumbents", [5, 4], "incumbents: low 5 > high 4"),
        ("noise_level", [0.6, 0.5], "noise_level: low 0.6 > high 0.5"),
        ("rotation_deg", [30.0, 15.0], "rotation_deg: low 30.0 > high 15.0"),
    ],
)
def test_learner_task_ranges_reject_low_above_high(field, value, text) -> None:
    with pytest.raises(ValueError, match=text):
        LearnerTaskConfig.model_validate({"kind": "join", "start": {"mode": "near"}, field: value})


# ------------------------------------------------------------------ resolved robots


def test_a_spawn_with_its_own_distance_wants_that_distance() -> None:
    cfg = load_config(
        {
            "agents": _TWO,
            "formation": {"distance": 0.8},
            "events": [
                {"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [3.0, 0.0], "distance": 0.6},
                {"type": "spawn", "time": 2.0, "name": "nexus_4", "position": [-3.0, 0.0]},
            ],
        }
    )
    assert cfg.desired_distance("nexus_3") == 0.6
    assert cfg.desired_distance("nexus_4") == 0.8


def test_initial_agents_of_a_list_carry_name_heading_and_distance() -> None:
    cfg = load_config(
        {
            "world": {"heading": 0.5},
            "formation": {"distance": 0.8},
            "agents": [
                {"name": "nexus_1", "position": [0.0, 0.0], "heading": 1.25, "distance": 0.7},
                {"name": "nexus_3", "position": [0.85, 0.0]},
            ],
        }
    )
    robots = cfg.initial_agents()
    assert [r.name for r in robots] == ["nexus_1", "nexus_3"]
    assert [r.heading for r in robots] == [1.25, 0.5]
    assert [r.distance for r in robots] == [0.7, 0.8]
    np.testing.assert_array_equal(robots[1].position, [0.85, 0.0])


@pytest.mark.parametrize(("stop", "expected"), [(None, 30.0), (50.0, 30.0), (10.0, 10.0), (30.0, 30.0)])
def test_random_block_effective_stop_is_capped_at_max_time(stop, expected) -> None:
    assert RandomEvents(stop=stop).effective_stop(30.0) == expected


# ------------------------------------------------------------------ cross-field checks, worked examples


def test_lattice_jitter_warning_boundary() -> None:
    """Spacing 1 m, body 0.2 m: jitter j may make robots overlap when 1 - 2 * sqrt(2) * j < 0.4,
    i.e. j > 0.3 / sqrt(2) = 0.2121 m."""
    ok = load_config({"agents": {"lattice": {"n": 3, "spacing": 1.0, "jitter": 0.21}}})
    assert ok.agents.lattice.jitter == 0.21
    with pytest.raises(ConfigError) as info:
        load_config({"agents": {"lattice": {"n": 3, "spacing": 1.0, "jitter": 0.22}}})
    assert info.value.problems == [
        ("agents.lattice.jitter", "0.22 m can make robots overlap (spacing 1 m, 2 * body_radius 0.4 m)")
    ]


def test_a_lattice_robot_outside_the_arena_is_reported() -> None:
    """A 2-robot lattice at spacing 1 m, rotation 0: nexus_2 sits at (1, 0), outside a 1.6 m
    wide arena (|x| must stay <= 0.8 - 0.2 = 0.6)."""
    with pytest.raises(ConfigError) as info:
        load_config(
            {
                "world": {"arena": {"width": 1.6, "height": 4.0}},
                "agents": {"lattice": {"n": 2, "spacing": 1.0, "rotation_deg": 0.0}},
            }
        )
    assert info.value.problems == [
        ("agents.lattice", "nexus_2 at (1, 0) is not inside world.arena (with the robot's radius 0.2 m)")
    ]


def test_an_empty_agent_list_is_refused() -> None:
    with pytest.raises(ConfigError) as info:
        load_config({"agents": []})
    assert ("agents", "at least one initial robot is required") in info.value.problems


def test_overlapping_initial_robots_message_states_the_numbers() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(
            {"agents": [{"name": "nexus_1", "position": [0, 0]}, {"name": "nexus_2", "position": [0.3, 0]}]}
        )
    assert info.value.problems == [
        (
            "agents[1].position",
            "nexus_2 overlaps nexus_1 (agents[0]): centre distance 0.3 m < 2 * robot.body_radius = 0.4 m",
        )
    ]


def test_a_spawn_inside_an_obstacle_is_reported() -> None:
    problems = _problems(
        world={"obstacles": [{"type": "circle", "center": [3.0, 0.0], "radius": 0.5}]},
        events=[{"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [3.0, 0.0]}],
    )
    assert len(problems) == 1
    path, msg = problems[0]
    assert path == "events[0].position"
    assert msg.startswith("nexus_3 at (3, 0) overlaps world.obstacles[0]")


def test_a_spawn_outside_the_arena_is_reported() -> None:
    problems = _problems(
        world={"arena": {"width": 4.0, "height": 4.0}},
        events=[{"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [1.95, 0.0]}],
    )
    assert problems == [
        (
            "events[0].position",
            "nexus_3 at (1.95, 0) is not inside world.arena (with the robot's radius 0.2 m)",
        )
    ]


def test_two_spawns_at_start_overlapping_each_other_name_the_first_spawn() -> None:
    problems = _problems(
        events=[
            {"type": "spawn", "time": 0.0, "name": "nexus_5", "position": [3.0, 0.0]},
            {"type": "spawn", "time": 0.0, "name": "nexus_6", "position": [3.3, 0.0]},
        ]
    )
    assert problems == [
        (
            "events[1].position",
            "nexus_6 overlaps nexus_5 (events[0]) at t = 0: centre distance 0.3 m "
            "< 2 * robot.body_radius = 0.4 m (a spawn at t = 0 cannot wait for space)",
        )
    ]


def test_a_spawn_at_start_on_an_initial_robot_is_refused() -> None:
    problems = _problems(events=[{"type": "spawn", "time": 0.0, "name": "nexus_5", "position": [0.1, 0.0]}])
    assert problems == [
        (
            "events[0].position",
            "nexus_5 overlaps nexus_1 (agents[0]) at t = 0: centre distance 0.1 m "
            "< 2 * robot.body_radius = 0.4 m (a spawn at t = 0 cannot wait for space)",
        )
    ]


def test_leaving_before_the_spawn_names_the_spawn_time() -> None:
    problems = _problems(
        events=[
            {"type": "despawn", "time": 1.0, "name": "nexus_9"},
            {"type": "spawn", "time": 2.0, "name": "nexus_9", "position": [3.0, 0.0]},
        ]
    )
    assert problems == [
        ("events[0].name", "nexus_9 does not exist yet at t=1 s (spawned by events[1] at t=2 s)")
    ]


def test_check_timeline_of_a_leave_before_its_spawn() -> None:
    timeline = [TimelineEntry(1, "exit", "nexus_4", 0.5), TimelineEntry(0, "spawn", "nexus_4", 1.5)]
    assert check_timeline(["nexus_1"], timeline) == [
        ("events[1].name", "nexus_4 does not exist yet at t=0.5 s (spawned by events[0] at t=1.5 s)")
    ]


def test_raw_identity_checks_read_an_event_without_type_as_a_spawn() -> None:
    """``type`` defaults to ``spawn`` in the raw id checks: an untyped entry reusing an
    initial id is reported as a reuse."""
    data = {"agents": _TWO, "events": [{"time": 1.0, "name": "nexus_2", "position": [3.0, 0.0]}]}
    assert check_identities_raw(data) == [
        ("events[0].name", "nexus_2 already exists (agents[1]); ids are never reused within an episode")
    ]
