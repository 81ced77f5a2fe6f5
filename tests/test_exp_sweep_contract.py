"""A sweep's plan check, its cell files and ``sweep.json`` (``experiments.benchmark.sweep``).

Pins, on stand-ins for the env and the policy builder (nothing is simulated):

* :func:`check_plan`: a policy that cannot be built on some scenarios does not apply there
  (the reason kept, its line breaks joined with ``"; "``); one that fails everywhere is a
  ``ValueError`` naming ``--policies`` and the policy, the scenario added only when the plan
  has one scenario and the reason does not name it already; every env made is closed;
* :func:`read_cell`: a cell file is read back only when it holds a row with every field of
  :data:`ROW_FIELDS`; anything else (no file, not JSON, not an object, a row short of a
  field) is None, so the cell runs again;
* ``sweep.json``: the plan as written, in the documented layout (indented by 2);
* :func:`parse_scenarios` on a folder takes its ``*.yaml`` / ``*.yml`` files only.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import pytest

from formation_env.experiments.benchmark import sweep
from formation_env.experiments.benchmark.cells import ROW_FIELDS
from formation_env.experiments.benchmark.plan import (
    PolicyEntry,
    ScenarioEntry,
    SweepPlan,
    parse_scenarios,
)

ROOT = Path(__file__).resolve().parent.parent


class _Env:
    """Stands in for the env check_plan builds per (policy, scenario)."""

    made: ClassVar[list[_Env]] = []

    def __init__(self, config, num_threads=None):
        self.config, self.num_threads, self.closed = config, num_threads, False
        _Env.made.append(self)

    def close(self):
        self.closed = True


def _plan(policies, scenarios) -> SweepPlan:
    return SweepPlan(
        tuple(PolicyEntry(p, p, {}) for p in policies),
        tuple(ScenarioEntry(s, f"{s}.yaml", SimpleNamespace(name=s)) for s in scenarios),
        (0,),
    )


@pytest.fixture
def failing(monkeypatch):
    """``build_policy`` raises the message given for (spec, scenario name), else builds."""
    problems: dict[tuple[str, str], str] = {}

    def build(spec, options, env):
        text = problems.get((spec, env.config.name))
        if text is not None:
            raise ValueError(text)
        return object()

    _Env.made = []
    monkeypatch.setattr(sweep, "FormationParallelEnv", _Env)
    monkeypatch.setattr(sweep, "build_policy", build)
    return problems


def test_a_policy_failing_on_some_scenarios_does_not_apply_there(failing):
    failing[("rl", "t")] = "needs a learner\nsee the scenario's policy section"
    skipped = sweep.check_plan(_plan(["thesis", "rl"], ["s", "t"]))
    assert skipped == {("rl", "t"): "needs a learner; see the scenario's policy section"}
    assert len(_Env.made) == 4 and all(env.closed for env in _Env.made)
    assert all(env.num_threads == 1 for env in _Env.made)


def test_a_plan_where_every_policy_builds_skips_nothing(failing):
    assert sweep.check_plan(_plan(["thesis"], ["s", "t"])) == {}


def test_a_policy_failing_everywhere_is_an_error_naming_it(failing):
    failing[("rl", "s")] = "bad option\nx=1"
    failing[("rl", "t")] = "bad option\nx=1"
    with pytest.raises(ValueError) as info:
        sweep.check_plan(_plan(["thesis", "rl"], ["s", "t"]))
    assert str(info.value) == "--policies: rl: bad option; x=1"
    assert all(env.closed for env in _Env.made)


def test_the_one_scenario_is_named_unless_the_reason_names_it(failing):
    failing[("rl", "only")] = "unknown option gain"
    with pytest.raises(ValueError, match=r"^--policies: rl: unknown option gain \(scenario only\)$"):
        sweep.check_plan(_plan(["rl"], ["only"]))
    failing[("rl", "only")] = "scenario only has no learner"
    with pytest.raises(ValueError, match=r"^--policies: rl: scenario only has no learner$"):
        sweep.check_plan(_plan(["rl"], ["only"]))


# --------------------------------------------------------------------------- cell files
def _record(row) -> dict:
    return {"key": "abc", "row": row, "wall_time": 1.5}


def test_a_cell_file_with_every_row_field_is_read_back(tmp_path):
    record = _record({f: None for f in ROW_FIELDS})
    path = tmp_path / "0.json"
    path.write_text(json.dumps(record))
    assert sweep.read_cell(path) == record


@pytest.mark.parametrize(
    "text",
    [
        json.dumps(_record({f: None for f in ROW_FIELDS[:-1]})),  # one field short
        json.dumps(_record({f: None for f in ROW_FIELDS[1:]})),
        json.dumps(_record([None] * len(ROW_FIELDS))),  # a row that is no object
        json.dumps({"key": "abc", "wall_time": 1.0}),  # no row
        json.dumps([{f: None for f in ROW_FIELDS}]),  # a record that is no object
        "{not json",
        "",
    ],
)
def test_any_other_cell_file_reads_as_none(tmp_path, text):
    path = tmp_path / "0.json"
    path.write_text(text)
    assert sweep.read_cell(path) is None


def test_a_missing_cell_file_reads_as_none(tmp_path):
    assert sweep.read_cell(tmp_path / "nowhere" / "0.json") is None


def test_a_written_cell_reads_back_with_its_key_and_rounded_wall_time(tmp_path):
    cell = SimpleNamespace(policy="thesis:gain=2", scenario="s", seed=3, key="k1")
    row = {f: 0 for f in ROW_FIELDS}
    sweep._write_cell(tmp_path, cell, row, 1.23456)
    path = sweep.cell_path(tmp_path, cell)
    assert path.parent.parent.parent == tmp_path / "cells" and path.name == "3.json"
    assert sweep.read_cell(path) == {"key": "k1", "row": row, "wall_time": 1.235}


# --------------------------------------------------------------------------- sweep.json
def test_sweep_json_is_the_plan_indented_by_two():
    plan = SweepPlan(
        (PolicyEntry("thesis:v_min=0.02", "thesis", {"v_min": 0.02}), PolicyEntry("rl", "rl", {})),
        (ScenarioEntry("s", "configs/s.yaml", None),),
        (0, 1),
    )
    text = sweep._sweep_json(plan, "formation-env benchmark", {("rl", "s"): "no learner"})
    assert text == (
        "{\n"
        '  "command": "formation-env benchmark",\n'
        '  "policies": [\n'
        "    {\n"
        '      "label": "thesis:v_min=0.02",\n'
        '      "spec": "thesis",\n'
        '      "options": {\n'
        '        "v_min": 0.02\n'
        "      }\n"
        "    },\n"
        "    {\n"
        '      "label": "rl",\n'
        '      "spec": "rl",\n'
        '      "options": {}\n'
        "    }\n"
        "  ],\n"
        '  "scenarios": [\n'
        "    {\n"
        '      "name": "s",\n'
        '      "source": "configs/s.yaml"\n'
        "    }\n"
        "  ],\n"
        '  "seeds": [\n'
        "    0,\n"
        "    1\n"
        "  ],\n"
        '  "not_applicable": [\n'
        "    {\n"
        '      "policy": "rl",\n'
        '      "scenario": "s",\n'
        '      "reason": "no learner"\n'
        "    }\n"
        "  ]\n"
        "}\n"
    )


# --------------------------------------------------------------------------- scenario folders
def test_a_scenario_folder_contributes_its_yaml_files_only(tmp_path):
    folder = tmp_path / "bench"
    folder.mkdir()
    shipped = (ROOT / "configs" / "thesis" / "basic_4.yaml").read_text()
    (folder / "b.yml").write_text(shipped.replace("name: basic_4", "name: bee"))
    (folder / "a.yaml").write_text(shipped.replace("name: basic_4", "name: ay"))
    (folder / "notes.txt").write_text("not a scenario")
    (folder / "README.md").write_text("# not a scenario either")
    (folder / "sub.yaml").mkdir()  # a folder named like a scenario is no scenario
    entries = parse_scenarios(str(folder))
    assert [(e.name, Path(e.source).name) for e in entries] == [("ay", "a.yaml"), ("bee", "b.yml")]
    assert [e.config.name for e in entries] == ["ay", "bee"]


# --------------------------------------------------------------------------- the cells
def test_plan_cells_in_sweep_order_with_resolved_specs_and_seeded_keys():
    from formation_env.config import load_config
    from formation_env.experiments.keys import result_key

    square = load_config("thesis/basic_4", policy={"name": "thesis", "options": {"v_min": 0.01}})
    join = load_config("thesis/addition")
    plan = SweepPlan(
        (
            PolicyEntry("zero", "zero", {}),
            PolicyEntry("scenario:c2=2.0", "scenario", {"c2": 2.0}),
        ),
        (ScenarioEntry("square", "a.yaml", square), ScenarioEntry("join", "b.yaml", join)),
        (5, 2),
    )
    cells = sweep.plan_cells(plan, {("zero", "join"): "left out"})
    assert [(c.policy, c.scenario, c.seed) for c in cells] == [
        ("zero", "square", 5),
        ("zero", "square", 2),
        ("scenario:c2=2.0", "square", 5),
        ("scenario:c2=2.0", "square", 2),
        ("scenario:c2=2.0", "join", 5),
        ("scenario:c2=2.0", "join", 2),
    ]
    by = {(c.policy, c.scenario, c.seed): c for c in cells}
    zero = by[("zero", "square", 5)]
    assert (zero.spec, zero.options, zero.config) == ("zero", {}, square)
    own = by[("scenario:c2=2.0", "square", 2)]
    assert (own.spec, own.options) == ("thesis", {"v_min": 0.01, "c2": 2.0})  # the scenario's, then ours
    assert by[("scenario:c2=2.0", "join", 5)].options == {"c2": 2.0}
    for cell in cells:
        assert cell.key == result_key(cell.config, cell.spec, cell.options, cell.seed).digest
    assert len({c.key for c in cells}) == len(cells)
