"""What :func:`run_sweep` runs, reuses, writes and says (``experiments.benchmark.sweep``), with a
stand-in runner computing the rows (nothing is simulated) and the policy check on stand-in envs.

Pins (the module docstring and ``run_sweep``'s): the runner gets the missing cells in sweep
order, each finished cell is written to ``cells/<policy>/<scenario>/<seed>.json`` with its key,
its row and its wall time (ms); a rerun reuses every cell whose file holds the same key and says
so on one line, runs again the ones with another key and says how many on another line;
``force`` runs every cell; leftover temporary cell files are removed; ``sweep.json`` is
rewritten only when the plan or the command changed; without a runner the cells go to
:func:`run_local` with ``jobs`` workers (the core count by default); with ``log`` and
``progress`` and no bar, one ``benchmark: k of n cells`` line per tenth; the result's counts,
skipped pairs and output paths.
"""

from __future__ import annotations

import json
import os
import re

import pytest

from formation_env.config import load_config
from formation_env.experiments.benchmark import sweep
from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS
from formation_env.experiments.benchmark.plan import PolicyEntry, ScenarioEntry, SweepPlan

REASON = "policy.learner: the scenario names no learner"


class _Env:
    def __init__(self, config, num_threads=None):
        self.config = config

    def close(self):
        pass


def _build(spec, options, env):
    if spec == "thesis" and env.config.name == "addition":
        raise ValueError(REASON)
    return object()


@pytest.fixture(scope="module")
def plan() -> SweepPlan:
    square, join = load_config("thesis/basic_4"), load_config("thesis/addition")
    return SweepPlan(
        (PolicyEntry("zero", "zero", {}), PolicyEntry("thesis", "thesis", {})),
        (ScenarioEntry("square", "a.yaml", square), ScenarioEntry("addition", "b.yaml", join)),
        (0, 1),
    )


ALL = [
    ("zero", "square", 0),
    ("zero", "square", 1),
    ("zero", "addition", 0),
    ("zero", "addition", 1),
    ("thesis", "square", 0),
    ("thesis", "square", 1),
]


class _Runner:
    """Computes a row per cell (steady RMS = seed / 100 m) and records what it was given."""

    def __init__(self):
        self.calls: list[list[tuple[str, str, int]]] = []

    def __call__(self, cells, on_done):
        self.calls.append([(c.policy, c.scenario, c.seed) for c in cells])
        for cell in cells:
            row = dict({m: None for m in METRICS}, success=1, steady_rms_error=cell.seed / 100)
            row.update(policy=cell.policy, scenario=cell.scenario, seed=cell.seed, key=cell.key)
            on_done(cell, row, 0.12345)


@pytest.fixture
def env(monkeypatch):
    monkeypatch.setattr(sweep, "FormationParallelEnv", _Env)
    monkeypatch.setattr(sweep, "build_policy", _build)


def _run(plan, out, runner, log=None, **kw):
    return sweep.run_sweep(plan, out, runner=runner, figures=False, progress=False, log=log, **kw)


def test_a_first_sweep_runs_every_cell_in_order_and_writes_each_file(plan, tmp_path, env):
    runner, log = _Runner(), []
    result = _run(plan, tmp_path, runner, log=log.append, command="formation-env benchmark x")
    assert runner.calls == [ALL]
    assert (result.out, result.total, result.ran, result.reused, result.stale) == (tmp_path, 6, 6, 0, 0)
    assert result.skipped == {("thesis", "addition"): REASON}
    assert result.wall_time > 0
    assert log == [f"thesis does not apply to addition, not run: {REASON}"]
    assert result.paths == {name: tmp_path / name for name in ("cells.csv", "summary.csv", "summary.md")}
    record = json.loads((tmp_path / "cells" / "zero" / "addition" / "1.json").read_text())
    assert set(record) == {"key", "row", "wall_time"}
    assert record["wall_time"] == 0.123  # rounded to the millisecond
    assert record["row"]["steady_rms_error"] == 0.01 and record["row"]["policy"] == "zero"
    assert set(record["row"]) == set(ROW_FIELDS)
    assert not (tmp_path / "cells" / "thesis" / "addition").exists()
    cells_csv = (tmp_path / "cells.csv").read_text().splitlines()
    assert [tuple(line.split(",")[:3]) for line in cells_csv[1:]] == [(p, s, str(k)) for p, s, k in ALL]
    plan_json = json.loads((tmp_path / "sweep.json").read_text())
    assert plan_json["command"] == "formation-env benchmark x"
    assert plan_json["seeds"] == [0, 1]
    assert plan_json["not_applicable"] == [{"policy": "thesis", "scenario": "addition", "reason": REASON}]
    assert "Regenerate: `formation-env benchmark x`" in (tmp_path / "summary.md").read_text()


def test_a_rerun_reuses_every_cell_and_says_so_on_one_line(plan, tmp_path, env):
    _run(plan, tmp_path, _Runner())
    stamp = (tmp_path / "sweep.json").stat().st_mtime_ns
    runner, log = _Runner(), []
    result = _run(plan, tmp_path, runner, log=log.append)
    assert runner.calls == []  # nothing is missing: the runner is not called
    assert (result.total, result.ran, result.reused, result.stale) == (6, 0, 6, 0)
    assert log == [
        f"thesis does not apply to addition, not run: {REASON}",
        "6 of 6 cells up to date, reused",
    ]
    assert (tmp_path / "sweep.json").stat().st_mtime_ns == stamp  # the same plan: not rewritten
    assert len((tmp_path / "cells.csv").read_text().splitlines()) == 7


def test_a_cell_with_another_key_runs_again_and_is_counted_stale(plan, tmp_path, env):
    _run(plan, tmp_path, _Runner())
    path = tmp_path / "cells" / "zero" / "addition" / "0.json"
    record = json.loads(path.read_text())
    path.write_text(json.dumps({**record, "key": "0" * 64}))
    (tmp_path / "cells" / "zero" / "square" / "1.json").unlink()  # missing: runs, not stale
    runner, log = _Runner(), []
    result = _run(plan, tmp_path, runner, log=log.append)
    assert runner.calls == [[("zero", "square", 1), ("zero", "addition", 0)]]
    assert (result.ran, result.reused, result.stale) == (2, 4, 1)
    assert log[1:] == [
        "4 of 6 cells up to date, reused",
        "1 cells out of date (config, policy, model, seed or code changed); running again",
    ]
    assert json.loads(path.read_text())["key"] == record["key"]


def test_force_runs_every_cell_and_reuses_none(plan, tmp_path, env):
    _run(plan, tmp_path, _Runner())
    runner, log = _Runner(), []
    result = _run(plan, tmp_path, runner, log=log.append, force=True)
    assert runner.calls == [ALL]
    assert (result.ran, result.reused, result.stale) == (6, 0, 0)
    assert log == [f"thesis does not apply to addition, not run: {REASON}"]


def test_leftover_temporary_cell_files_are_removed_and_results_kept(plan, tmp_path, env):
    _run(plan, tmp_path, _Runner())
    folder = tmp_path / "cells" / "thesis" / "square"
    leftover = folder / ".1.json.abc123.tmp"
    leftover.write_text("{")
    _run(plan, tmp_path, _Runner())
    assert not leftover.exists()
    assert sorted(p.name for p in folder.iterdir()) == ["0.json", "1.json"]


def test_a_changed_command_rewrites_sweep_json(plan, tmp_path, env):
    _run(plan, tmp_path, _Runner(), command="one")
    _run(plan, tmp_path, _Runner(), command="two")
    assert json.loads((tmp_path / "sweep.json").read_text())["command"] == "two"


@pytest.mark.parametrize(("jobs", "expected"), [(None, os.cpu_count() or 1), (3, 3), (1, 1)])
def test_without_a_runner_the_cells_run_locally_with_the_jobs_asked(
    plan, tmp_path, env, monkeypatch, jobs, expected
):
    calls = []
    runner = _Runner()

    def local(cells, n, on_done):
        calls.append(n)
        runner(cells, on_done)

    monkeypatch.setattr(sweep, "run_local", local)
    result = sweep.run_sweep(plan, tmp_path, jobs=jobs, figures=False, progress=False)
    assert calls == [expected] and runner.calls == [ALL] and result.ran == 6
    calls.clear()
    sweep.run_sweep(plan, tmp_path, jobs=jobs, figures=False, progress=False)
    assert calls == []  # nothing missing: nothing run


def test_progress_lines_without_a_bar_count_the_cells_run(plan, tmp_path, env):
    log = []
    sweep.run_sweep(plan, tmp_path, runner=_Runner(), figures=False, progress=True, log=log.append)
    assert log[0] == f"thesis does not apply to addition, not run: {REASON}"
    assert len(log) == 7  # six cells: each one is a tenth or more of the way
    for k, line in enumerate(log[1:], start=1):
        assert re.fullmatch(rf"benchmark: {k} of 6 cells \(\d+ s\)", line), line


def test_progress_is_on_by_default(plan, tmp_path, env):
    log = []
    sweep.run_sweep(plan, tmp_path, runner=_Runner(), figures=False, log=log.append)
    assert len(log) == 7 and log[-1].startswith("benchmark: 6 of 6 cells (")
