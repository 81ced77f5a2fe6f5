"""Exact text of small writers: config errors, the schema reference, scenario YAML, result
keys and JSON files, skipped-policy lines and robot titles."""

import json

import pytest
import yaml
from pydantic import BaseModel, ValidationError, field_validator

from formation_env.config import ScenarioConfig
from formation_env.config.errors import problems_from
from formation_env.config.reference import schema_reference
from formation_env.experiments.benchmark.sweep import _skipped_lines
from formation_env.experiments.keys import ResultKey
from formation_env.experiments.runner import _write_json
from formation_env.sim.ids import agent_title, robot_label

AGENTS = [
    {"name": "nexus_1", "position": [0.0, 0.0]},
    {"name": "nexus_2", "position": [0.85, 0.0]},
]


class _Checked(BaseModel):
    a: int = 0
    b: int = 0

    @field_validator("a")
    @classmethod
    def _asserts(cls, v):
        if v >= 3:  # what a bare ``assert`` in a validator raises
            raise AssertionError("a must be below 3")
        return v

    @field_validator("b")
    @classmethod
    def _raises(cls, v):
        if v > 3:
            raise ValueError("b must be at most 3")
        return v


def test_problems_drop_pydantic_prefixes_and_quote_the_value():
    with pytest.raises(ValidationError) as err:
        _Checked(a=5, b=4)
    assert problems_from(err.value, _Checked) == [
        ("a", "a must be below 3 (got 5)"),
        ("b", "b must be at most 3 (got 4)"),
    ]


def _reference_row(field: str, type_text: str) -> list[str]:
    return [
        line for line in schema_reference().splitlines() if line.startswith(f"| ``{field}`` | {type_text} |")
    ]


def test_reference_points_get_a_default_description_only_when_they_have_none():
    # Arena.center has no description; agents.lattice.origin has its own
    assert "| ``center`` | tuple[float, float] | (0.0, 0.0) | (x, y), world frame, m |" in (
        _reference_row("center", "tuple[float, float]")
    )
    assert _reference_row("origin", "tuple[float, float]") == [
        "| ``origin`` | tuple[float, float] | (0.0, 0.0) | position of nexus_1, the patch centre, m |"
    ]


def test_scenario_yaml_is_plain_and_loads_back():
    cfg = ScenarioConfig(name="t", agents=AGENTS)
    text = cfg.to_yaml()
    assert "!!python" not in text
    data = yaml.safe_load(text)
    assert data["agents"][1]["position"] == [0.85, 0.0]
    assert next(iter(data)) == "name"  # field order kept, not sorted
    assert ScenarioConfig.model_validate(data) == cfg


def test_result_key_json_is_sorted_and_indented():
    key = ResultKey("abc", {"seed": 1, "code": "x"})
    assert key.to_json() == ('{\n  "key": "abc",\n  "parts": {\n    "code": "x",\n    "seed": 1\n  }\n}\n')


def test_write_json_indents_by_two(tmp_path):
    path = tmp_path / "out.json"
    _write_json(path, {"a": [1]})
    assert path.read_text() == '{\n  "a": [\n    1\n  ]\n}\n'
    with pytest.raises(ValueError):
        _write_json(path, {"a": float("nan")})


def test_skipped_lines_group_scenarios_with_the_same_reason():
    skipped = {
        ("rl", "alpha"): "scenario alpha has 8 rays",
        ("rl", "beta"): "scenario beta has 8 rays",
        ("rl", "c"): "needs c",
    }
    assert _skipped_lines(skipped) == [
        "rl does not apply to 2 scenarios (alpha, beta), not run: the scenario has 8 rays",
        "rl does not apply to c, not run: needs c",
    ]


def test_agent_titles():
    assert agent_title("nexus_3") == "Nexus 3"
    assert robot_label("nexus_12") == "12"
    assert agent_title("visitor") == "visitor"
    assert robot_label("visitor") == "visitor"


def test_key_round_trip_through_json():
    key = ResultKey.of({"b": 2, "a": 1})
    loaded = json.loads(key.to_json())
    assert loaded == {"key": key.digest, "parts": {"a": 1, "b": 2}}
