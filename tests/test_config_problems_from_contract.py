"""``problems_from``: pydantic's validation errors as ``(field_path, message)`` pairs.

Pins (``formation_env.config.errors``'s docstrings): every kind of error pydantic raises is
one pair, in pydantic's order, with the path written as in YAML (``events[0].name``) and the
union discriminator tags dropped from it; an unknown key is ``unknown key`` with a
did-you-mean among the fields of the model at that path (none when nothing is close); a
missing field is ``missing required field``; an unknown or absent union tag is a problem of
the ``type`` field naming the tag and the expected ones; any other message loses pydantic's
``Value error, `` / ``Assertion failed, `` prefix and quotes the offending value when it is a
scalar (str, int, float, bool or None), never a list or a dict; the problems a cross-field
validator raises as :class:`ConfigProblems` keep their own paths, relative to the model that
raised them. Every expected pair is written by hand from the models below.
"""

from __future__ import annotations

from typing import Annotated, Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from formation_env.config import ConfigError, load_config
from formation_env.config.errors import ConfigProblems, problems_from


class _Spawn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["spawn"]
    name: str
    speed: float = 1.0


class _Despawn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["despawn"]
    name: str


class _Inner(BaseModel):
    model_config = ConfigDict(extra="forbid")
    width: float = 1.0
    height: float = 1.0
    label: str = "x"

    @field_validator("height")
    @classmethod
    def _positive(cls, v: float) -> float:
        if v <= 0:  # raised by hand: pytest rewrites a bare assert's message in this module
            raise AssertionError("height must be positive")
        return v

    @field_validator("label")
    @classmethod
    def _short(cls, v: str) -> str:
        if len(v) > 3:
            raise ValueError("label too long")
        return v

    @model_validator(mode="after")
    def _cross(self) -> _Inner:
        if self.width > 10:
            raise ConfigProblems([("width", "too wide"), ("", "the inner block as a whole")])
        return self


class _Root(BaseModel):
    model_config = ConfigDict(extra="forbid")
    inner: _Inner = _Inner()
    outer: _Inner = _Inner()
    events: list[Annotated[_Spawn | _Despawn, Field(discriminator="type")]] = []
    tags: list[str] = []
    size: float = 1.0

    @model_validator(mode="after")
    def _whole(self) -> _Root:
        if self.size == 99:
            raise ConfigProblems([("size", "not 99"), ("tags", "and no tags")])
        return self


def _problems(data: dict) -> list[tuple[str, str]]:
    with pytest.raises(ValidationError) as info:
        _Root.model_validate(data)
    return problems_from(info.value, _Root)


# ------------------------------------------------------------------ unknown keys


def test_an_unknown_key_suggests_the_closest_field_of_its_model():
    assert _problems({"inner": {"widht": 2}}) == [("inner.widht", "unknown key (did you mean 'width'?)")]
    assert _problems({"evnts": []}) == [("evnts", "unknown key (did you mean 'events'?)")]


def test_an_unknown_key_of_a_union_member_in_a_list_drops_the_tag_and_suggests_its_field():
    # pydantic's location is ("events", 0, "spawn", "sped"): the tag is not part of the path
    assert _problems({"events": [{"type": "spawn", "name": "a", "sped": 2}]}) == [
        ("events[0].sped", "unknown key (did you mean 'speed'?)")
    ]
    assert _problems({"events": [{"type": "despawn", "name": "a", "nmae": "b"}]}) == [
        ("events[0].nmae", "unknown key (did you mean 'name'?)")
    ]


def test_an_unknown_key_like_no_field_gets_no_suggestion():
    assert _problems({"inner": {"zzzzzz": 1}}) == [("inner.zzzzzz", "unknown key")]


# ------------------------------------------------------------------ missing fields and union tags


def test_a_missing_field_is_named_without_pydantics_wording():
    assert _problems({"events": [{"type": "spawn"}]}) == [("events[0].name", "missing required field")]


def test_an_unknown_union_tag_is_a_problem_of_the_type_field_with_the_expected_tags():
    assert _problems({"events": [{"type": "spwan", "name": "a"}]}) == [
        ("events[0].type", "unknown type 'spwan' (expected one of 'spawn', 'despawn')")
    ]


def test_a_missing_union_tag_is_a_missing_type():
    assert _problems({"events": [{"name": "a"}]}) == [("events[0].type", "missing 'type'")]


# ------------------------------------------------------------------ other messages


@pytest.mark.parametrize(
    ("value", "quoted"),
    [("w", "'w'"), (None, "None"), ([1], None), ({"a": 1}, None)],
)
def test_a_type_error_quotes_a_scalar_value_only(value, quoted):
    (problem,) = _problems({"inner": {"width": value}})
    assert problem[0] == "inner.width"
    assert problem[1].startswith("Input should be a valid number")
    if quoted is None:
        assert "(got" not in problem[1]
    else:
        assert problem[1].endswith(f" (got {quoted})")


def test_a_list_given_a_string_quotes_the_string():
    assert _problems({"tags": "ab"}) == [("tags", "Input should be a valid list (got 'ab')")]


def test_an_assertion_in_a_validator_loses_pydantics_prefix_and_quotes_the_value():
    assert _problems({"inner": {"height": -1}}) == [("inner.height", "height must be positive (got -1)")]
    assert _problems({"inner": {"height": -0.5}}) == [("inner.height", "height must be positive (got -0.5)")]
    assert _problems({"inner": {"height": False}}) == [
        ("inner.height", "height must be positive (got False)")
    ]


def test_a_value_error_in_a_validator_loses_pydantics_prefix_and_quotes_the_value():
    assert _problems({"inner": {"label": "abcd"}}) == [("inner.label", "label too long (got 'abcd')")]


# ------------------------------------------------------------------ cross-field problems


def test_cross_field_problems_keep_their_paths_under_the_model_that_raised_them():
    # the problem with an empty path is the raising model's own
    assert _problems({"inner": {"width": 11}}) == [
        ("inner.width", "too wide"),
        ("inner", "the inner block as a whole"),
    ]


def test_cross_field_problems_of_the_root_keep_their_paths_as_given():
    assert _problems({"size": 99}) == [("size", "not 99"), ("tags", "and no tags")]


def test_cross_field_problems_after_other_errors_keep_those_errors():
    assert _problems({"inner": {"height": -1}, "outer": {"width": 11}}) == [
        ("inner.height", "height must be positive (got -1)"),
        ("outer.width", "too wide"),
        ("outer", "the inner block as a whole"),
    ]


def test_every_error_is_kept_in_pydantics_order():
    data = {"inner": {"width": 11}, "events": [{"type": "spawn"}], "tags": "ab", "siez": 1}
    assert _problems(data) == [
        ("inner.width", "too wide"),
        ("inner", "the inner block as a whole"),
        ("events[0].name", "missing required field"),
        ("tags", "Input should be a valid list (got 'ab')"),
        ("siez", "unknown key (did you mean 'size'?)"),
    ]


# ------------------------------------------------------------------ the scenario config


_AGENTS = [{"name": "nexus_1", "position": [0, 0]}, {"name": "nexus_2", "position": [0.85, 0]}]


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"lidar": {"rayz": 3}}, [("lidar.rayz", "unknown key (did you mean 'rays'?)")]),
        ({"lidar": {"rays": "abc"}}, [("lidar.rays", "Input should be a valid integer (got 'abc')")]),
        (
            {"events": [{"type": "spwan", "time": 1}]},
            [
                (
                    "events[0].type",
                    "unknown type 'spwan' (expected one of 'spawn', 'despawn', 'exit', 'random')",
                )
            ],
        ),
        ({"events": [{"time": 1}]}, [("events[0].type", "missing 'type'")]),
        (
            {"events": [{"type": "spawn", "time": 1}]},
            [("events[0].name", "missing required field"), ("events[0].position", "missing required field")],
        ),
        ({"world": {"max_time": [1]}}, [("world.max_time", "Input should be a valid number")]),
    ],
)
def test_scenario_config_problems_are_field_paths_and_plain_messages(data, expected):
    with pytest.raises(ConfigError) as info:
        load_config({"agents": _AGENTS, **data})
    assert info.value.problems == expected


def test_an_unknown_key_in_a_lattice_suggests_its_field():
    with pytest.raises(ConfigError) as info:
        load_config({"agents": {"lattice": {"n": 3, "spacingg": 0.4}}})
    assert info.value.problems == [("agents.lattice.spacingg", "unknown key (did you mean 'spacing'?)")]
