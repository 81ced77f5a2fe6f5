"""Every input of a result is in its key, and nothing cosmetic is.

A property over the whole schema instead of a hand-picked field per section: starting from
configs that use every section, every event type and every obstacle type (and one with a
generated lattice), each leaf of the resolved config is changed in turn to another valid value
and the key must change. The walk is checked against the pydantic models themselves, so a
field added to any section later is visited too (or the test names it). The ``policy``
section only names the default policy (``formation_env.experiments.keys``), so each of its
leaves must leave the key alone. Benchmark cells are checked against the key of their own
inputs: seed, policy spec and options included.
"""

from __future__ import annotations

import copy
import json
import typing
from typing import Any

import pydantic
import pytest

from formation_env.config import ConfigError, ScenarioConfig, load_config
from formation_env.experiments.benchmark import SweepPlan, parse_policies, parse_scenarios
from formation_env.experiments.benchmark.sweep import plan_cells
from formation_env.experiments.keys import result_key

RICH = {
    "name": "rich",
    "description": "every section",
    "reproduces": "none",
    "seed": 3,
    "world": {
        "control_dt": 0.1,
        "physics_substeps": 5,
        "max_time": 20.0,
        "heading": 0.0,
        "arena": {"width": 14.0, "height": 14.0, "center": [0.0, 0.0]},
        "obstacles": [
            {"type": "circle", "center": [5.0, 5.0], "radius": 0.3},
            {"type": "segment", "a": [-5.0, -5.0], "b": [-5.0, -3.0]},
            {"type": "polygon", "vertices": [[4.0, -5.0], [5.0, -5.0], [5.0, -4.0], [4.0, -4.0]]},
        ],
    },
    "robot": {"max_force": 12.0, "body_visible": True},
    "lidar": {
        "noise_std": 0.01,
        "noise_rel": 0.01,
        "dropout": 0.02,
        "resolution": 0.001,
        "bearing_std": 0.001,
    },
    "formation": {"distance": 0.8, "neighbor_range": 1.2},
    "agents": [
        {"name": "nexus_1", "position": [-0.46, -0.17], "heading": 0.1, "distance": 0.8},
        {"name": "nexus_2", "position": [-0.15, 0.65]},
        {"name": "nexus_3", "position": [0.47, 0.16]},
        {"name": "nexus_4", "position": [0.12, -0.67]},
    ],
    "events": [
        {
            "type": "spawn",
            "time": 2.0,
            "name": "nexus_5",
            "position": [0.4, 3.5],
            "heading": 0.2,
            "distance": 0.9,
            "max_wait": 3.0,
            "approach": {"speed": 0.3, "toward": [0.0, 1.0]},
        },
        {"type": "spawn", "time": 3.0, "name": "nexus_6", "position": [-3.0, 3.0]},
        {"type": "despawn", "time": 4.0, "name": "nexus_6"},
        {"type": "exit", "time": 5.0, "name": "nexus_1", "speed": 0.4, "timeout": 30.0},
        {
            "type": "random",
            "join_rate": 0.1,
            "leave_rate": 0.1,
            "max_joins": 2,
            "max_leaves": 1,
            "start": 6.0,
            "stop": 15.0,
            "join_mode": "approach",
            "leave_mode": "despawn",
        },
    ],
    "task": {"isolation_weight": 0.1},
    "policy": {"name": "thesis", "options": {"c": 0.5}, "learner": "nexus_5"},
}
LATTICE = {
    "name": "lattice",
    "agents": {"lattice": {"n": 7, "rotation_deg": 15.0, "jitter": 0.03}},
    "events": [
        {"type": "random", "join_rate": 0.1, "max_joins": 1, "join_mode": "lattice", "leave_mode": "exit"}
    ],
}
#: Sections of the config that are not inputs of a result (module docstring of keys.py).
NOT_IN_KEY = ("policy",)
#: Leaves with no other valid value on their own (skipped by the walk): the ``type``
#: discriminator of an event or obstacle (another type is another item, whose fields are
#: walked in its own entry) and ``task.name`` (one task is registered).


def _models_in(annotation: Any) -> list[type[pydantic.BaseModel]]:
    """The pydantic model classes inside a field annotation (unions, lists, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]


def _schema_fields(model: type[pydantic.BaseModel], seen: set | None = None) -> set[tuple[str, str]]:
    """Every (model class name, field name) reachable from ``model``."""
    seen = set() if seen is None else seen
    if model in seen:
        return set()
    seen.add(model)
    out = set()
    for name, info in model.model_fields.items():
        out.add((model.__name__, name))
        for sub in _models_in(info.annotation):
            out |= _schema_fields(sub, seen)
    return out


def _validated(data: dict) -> ScenarioConfig | None:
    try:
        return load_config(copy.deepcopy(data))
    except (ConfigError, pydantic.ValidationError, ValueError):
        return None


def _enum_values(schema: Any) -> set:
    """Every ``enum``/``const`` value of a JSON schema (the Literal options of the config)."""
    out: set = set()
    if isinstance(schema, dict):
        for key, value in schema.items():
            if key == "enum":
                out |= {v for v in value if isinstance(v, str)}
            elif key == "const" and isinstance(value, str):
                out.add(value)
            else:
                out |= _enum_values(value)
    elif isinstance(schema, list):
        for item in schema:
            out |= _enum_values(item)
    return out


ENUMS = sorted(_enum_values(ScenarioConfig.model_json_schema()))


def _candidates(value: Any) -> list[Any]:
    """Other values to try in place of a leaf, smallest changes first."""
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1, value + 2]
    if isinstance(value, float):
        return [value * 1.01 + 1e-3, value * 0.99 - 1e-3, value + 0.1, value - 0.05, value * 2 + 0.5]
    if isinstance(value, str):
        return [v for v in ENUMS if v != value] + [value + "x", "nexus_12", "nexus_13", "nexus_2", "nexus_3"]
    if value is None:
        return [
            0.5,
            1.0,
            0.05,
            2,
            [0.5, 0.5],
            "nexus_2",
            5.0,
            {"speed": 0.3},
            {"width": 30.0, "height": 30.0},
        ]
    return []


def _leaves(data: Any, path: tuple = ()):
    """(path, value) of every leaf; lists of numbers are walked element by element, and an
    empty list or dict is a leaf of its own."""
    if isinstance(data, dict) and data:
        for key, value in data.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(data, list) and data:
        for k, value in enumerate(data):
            yield from _leaves(value, (*path, k))
    else:
        yield path, data


def _set(data: Any, path: tuple, value: Any) -> Any:
    out = copy.deepcopy(data)
    node = out
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return out


def _renamed(data: Any, old: str, new: str) -> Any:
    """``data`` with every string equal to ``old`` replaced by ``new`` (an id, everywhere it is used)."""
    if isinstance(data, dict):
        return {k: _renamed(v, old, new) for k, v in data.items()}
    if isinstance(data, list):
        return [_renamed(v, old, new) for v in data]
    return new if data == old else data


def _variants(dump: dict, path: tuple, value: Any):
    """Configs differing from ``dump`` at ``path``: the leaf alone, then (for a robot id) the
    id renamed wherever it is referenced."""
    for candidate in _candidates(value):
        yield _set(dump, path, candidate)
    if isinstance(value, str) and value.startswith("nexus_") and path[0] not in NOT_IN_KEY:
        for new in ("nexus_12", "nexus_13"):
            yield _renamed(dump, value, new)


def _field_of(config: dict, path: tuple) -> tuple[str, str] | None:
    """(model class name, field name) a dump path ends in, by walking the validated model."""
    node: Any = load_config(copy.deepcopy(config))
    owner = None
    for part in path:
        if isinstance(node, pydantic.BaseModel):
            owner = (type(node).__name__, part)
            node = getattr(node, part)
        elif isinstance(node, (list, tuple)):
            node = node[part]
        elif isinstance(node, dict):
            node = node[part]
        else:
            return owner
    return owner


@pytest.mark.parametrize("base", [RICH, LATTICE], ids=["rich", "lattice"])
def test_changing_any_leaf_of_any_section_changes_the_key_but_the_policy_section(base):
    config = load_config(copy.deepcopy(base))
    key = result_key(config, "thesis", {}, 1).digest
    dump = config.model_dump(mode="json")
    changed, unchanged, stuck, visited = [], [], [], set()
    for path, value in _leaves(dump):
        for variant in _variants(dump, path, value):
            other = _validated(variant)
            if other is None:
                continue
            if other.model_dump(mode="json") == dump:
                continue  # normalised back to the same config (nothing changed)
            field = _field_of(dump, path)
            if field is not None:
                visited.add(field)
            same = result_key(other, "thesis", {}, 1).digest == key
            (unchanged if same else changed).append(path)
            break
        else:
            if value not in ([], {}) and not (path[-1] == "type" or path == ("task", "name")):
                stuck.append((path, value))  # (an empty list, no obstacles, has nothing to change)
    in_key = [p for p in unchanged if p[0] not in NOT_IN_KEY]
    assert not in_key, f"changed inputs that leave the key alone: {in_key}"
    outside = [p for p in changed if p[0] in NOT_IN_KEY]
    assert not outside, f"changes to the policy section (not an input) that change the key: {outside}"
    assert not stuck, f"leaves the test could not change to another valid value: {stuck}"
    assert len(changed) > 40


def test_the_walk_reaches_every_field_of_every_section():
    """Each field of every model reachable from ScenarioConfig is a leaf (or holds leaves) of
    RICH or LATTICE, so the property above covers the whole schema."""
    visited = set()
    for base in (RICH, LATTICE):
        dump = load_config(copy.deepcopy(base)).model_dump(mode="json")
        for path, _ in _leaves(dump):
            for k in range(1, len(path) + 1):
                field = _field_of(dump, path[:k])
                if field is not None:
                    visited.add(field)
    missing = _schema_fields(ScenarioConfig) - visited
    assert not missing, f"schema fields neither config uses (add them to RICH or LATTICE): {sorted(missing)}"


def test_seed_policy_spec_and_each_option_change_the_key():
    config = load_config(copy.deepcopy(RICH))
    base = result_key(config, "thesis", {"c": 0.5, "v_min": 0.02}, 1).digest
    others = [
        result_key(config, "thesis", {"c": 0.5, "v_min": 0.02}, 2),
        result_key(config, "thesis", {"c": 0.5, "v_min": 0.02}, None),  # the config's seed, 3
        result_key(config, "thesis", {"c": 0.5, "v_min": 0.0}, 1),
        result_key(config, "thesis", {"c": 0.6, "v_min": 0.02}, 1),
        result_key(config, "thesis", {"c": 0.5}, 1),
        result_key(config, "thesis-estimator", {"c": 0.5, "v_min": 0.02}, 1),
        result_key(config, "zero@learner+thesis", {}, 1),
        result_key(config, "thesis@learner+zero", {}, 1),
    ]
    digests = [base] + [k.digest for k in others]
    assert len(set(digests)) == len(digests)
    # None means the config's seed: the same key as naming it.
    assert result_key(config, "thesis", {}, None).digest == result_key(config, "thesis", {}, 3).digest


def test_key_of_a_config_is_the_same_however_it_was_given(tmp_path):
    """Cosmetic: a file in any folder, a dict, keyword sections over a file, key order."""
    import yaml

    reference = result_key(load_config(copy.deepcopy(RICH)), "thesis", {}, 1).digest
    for folder in ("a", "b/c"):
        path = tmp_path / folder / "rich.yaml"
        path.parent.mkdir(parents=True)
        path.write_text(yaml.safe_dump(RICH, sort_keys=True))
        assert result_key(load_config(path), "thesis", {}, 1).digest == reference
    shuffled = json.loads(json.dumps(RICH))
    shuffled = dict(reversed(list(shuffled.items())))
    assert result_key(load_config(shuffled), "thesis", {}, 1).digest == reference
    lidar = RICH["lidar"]
    rest = {k: v for k, v in RICH.items() if k != "lidar"}
    assert result_key(load_config(copy.deepcopy(rest), lidar=lidar), "thesis", {}, 1).digest == reference


def test_every_benchmark_cell_key_is_the_key_of_its_own_inputs(tmp_path):
    """A cell's key is ``result_key`` of its config, spec, options and seed: never shared by
    two seeds, two scenarios or two policies (a key that ignored the seed would make every
    seed after the first look up to date)."""
    import yaml

    for name, world in (("short_a", {"max_time": 2.0}), ("short_b", {"max_time": 3.0})):
        (tmp_path / f"{name}.yaml").write_text(
            yaml.safe_dump(
                {
                    **load_config("basic_4").model_dump(mode="json"),
                    "name": name,
                    "world": {**load_config("basic_4").world.model_dump(mode="json"), **world},
                }
            )
        )
    plan = SweepPlan(parse_policies("thesis,thesis:v_min=0,zero"), parse_scenarios(str(tmp_path)), (0, 1, 7))
    cells = plan_cells(plan)
    assert len(cells) == 3 * 2 * 3
    for cell in cells:
        expected = result_key(cell.config, cell.spec, cell.options, cell.seed).digest
        assert cell.key == expected, (cell.policy, cell.scenario, cell.seed)
    assert len({c.key for c in cells}) == len(cells)
