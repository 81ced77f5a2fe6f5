"""``formation-env benchmark``: plans, cells, intervals, resume, parallel determinism, bad input.

Independent truths: a cell's row against the metrics of the same episode run directly through
the registry and :func:`compute_metrics`; Wilson intervals against hand-worked numbers; a
killed sweep against an uninterrupted one; ``--jobs 1`` against ``--jobs 2`` byte for byte.
"""

from __future__ import annotations

import csv
import gc
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pymunk
import pytest
import yaml

import formation_env
from formation_env import cli
from formation_env.analysis.metrics import compute_metrics
from formation_env.config import ScenarioConfig, load_config
from formation_env.env import FormationParallelEnv
from formation_env.experiments.benchmark import (
    METRICS,
    PlanError,
    PolicyEnvView,
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
    report,
    run_sweep,
)
from formation_env.experiments.benchmark.cells import build_policy, cell_row
from formation_env.experiments.benchmark.sweep import plan_cells, read_cell
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy, split_options, split_spec_list
from formation_env.sim.world import World

ROOT = Path(__file__).resolve().parent.parent


def _short(tmp_path: Path, name: str, base: str, **world) -> str:
    """A shipped scenario cut to a few seconds, as a file (events moved inside the window)."""
    data = yaml.safe_load((ROOT / "configs" / f"{base}.yaml").read_text())
    data["name"] = name
    data["world"] = {**data.get("world", {}), **world}
    for event in data.get("events", []):
        event["time"] = 1.5
    path = tmp_path / "scenarios" / f"{name}.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture
def scenarios(tmp_path) -> str:
    """Two 4-second scenarios: basic_4 with lab noise (seeds differ) and addition (a join)."""
    _short(tmp_path, "square", "thesis/basic_4_lab", max_time=4.0)
    _short(tmp_path, "join", "thesis/addition", max_time=4.0)
    return str(tmp_path / "scenarios")


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- parsing
def test_seeds_parse_ranges_lists_and_refuse_bad_items():
    assert parse_seeds("0-3") == (0, 1, 2, 3)
    assert parse_seeds("5, 0-1,1") == (0, 1, 5)
    for bad, needle in [("3-1", "empty"), ("a", "not a seed"), ("-2", "not a seed"), ("", "no seed")]:
        with pytest.raises(PlanError, match=needle) as info:
            parse_seeds(bad)
        assert str(info.value).startswith("--seeds:")


def test_policy_specs_with_options_split_on_the_right_commas():
    assert split_options("thesis:perception=robust,v_min=0") == (
        "thesis",
        {"perception": "robust", "v_min": 0},
    )
    assert split_options("learned:formation") == ("learned:formation", {})
    assert split_spec_list("thesis:perception=robust,v_min=0,zero,learned:join_near@learner+thesis") == [
        "thesis:perception=robust,v_min=0",
        "zero",
        "learned:join_near@learner+thesis",
    ]
    entries = parse_policies(["thesis:v_min=0,c=1.5", "random"])
    assert [(e.label, e.base, e.options) for e in entries] == [
        ("thesis:v_min=0,c=1.5", "thesis", {"v_min": 0, "c": 1.5}),
        ("random", "random", {}),
    ]
    with pytest.raises(PlanError, match="given more than once"):
        parse_policies("zero,zero")
    with pytest.raises(PlanError, match="KEY=VALUE"):
        parse_policies("thesis:=3")
    with pytest.raises(PlanError, match="given twice"):
        parse_policies("thesis:c=1,c=2")


def test_options_reach_the_controller():
    env = formation_env.parallel_env("thesis/basic_4")
    base, options = split_options("thesis:perception=robust,v_min=0")
    policy = make_policy(base, env, **options)
    assert policy.law.v_min == 0 and policy.perception.mode == "robust"


def test_scenarios_from_folders_names_and_files(scenarios):
    entries = parse_scenarios([scenarios, "thesis/extraction"])
    assert [e.name for e in entries] == ["join", "square", "extraction"]
    assert len(parse_scenarios("bench")) == len(list((ROOT / "configs" / "bench").glob("*.yaml")))
    with pytest.raises(PlanError, match="both named 'square'"):
        parse_scenarios([scenarios, str(Path(scenarios) / "square.yaml")])
    with pytest.raises(PlanError, match="thesis/nope"):
        parse_scenarios("thesis/nope")


# statistics: tests/test_stats.py


# --------------------------------------------------------------------------- one cell
def _metrics(**changes) -> dict:
    base = {
        "settling_time": 1.0,
        "final_max_abs_error": 0.01,
        "steady_state": {"rms_error": 0.01, "max_abs_error": 0.03},
        "collisions": {"total": 0},
        "rigidity": {"rigid": True},
        "events": [
            {
                "executed": True,
                "resettling_time": 1.5,
                "formation_max_displacement": {"a": 0.1, "b": 0.3},
                "peak_abs_error_neighbor_edges": 0.2,
                "peak_abs_error_remote_edges": float("nan"),
            },
        ],
        "separation": {"min_gap": 0.2},
        "centroid": {"drift_speed": 0.0},
        "effort": {"total": 1.0},
    }
    base.update(changes)
    return base


def test_success_needs_every_condition():
    assert cell_row(_metrics())["success"] == 1
    assert cell_row(_metrics(collisions={"total": 1}))["success"] == 0
    assert cell_row(_metrics(rigidity={"rigid": False}))["success"] == 0
    assert cell_row(_metrics(steady_state={"rms_error": 0.04, "max_abs_error": 0.051}))["success"] == 0
    assert cell_row(_metrics(steady_state={"rms_error": None, "max_abs_error": None}))["success"] == 0
    missed = _metrics(events=[*_metrics()["events"], {"executed": False, "type": "spawn_failed"}])
    row = cell_row(missed)
    assert row["success"] == 0 and row["events_missed"] == 1 and row["events"] == 1
    row = cell_row(_metrics())
    assert row["peak_displacement"] == 0.3 and row["peak_edge_error"] == 0.2 and row["resettling_time"] == 1.5


def test_a_cell_row_is_the_metrics_of_the_same_episode(scenarios):
    plan = SweepPlan(parse_policies("thesis"), parse_scenarios(scenarios), (3,))
    cell = next(c for c in plan_cells(plan) if c.scenario == "square")
    from formation_env.experiments.benchmark.cells import run_cell

    row = run_cell(cell)
    env = formation_env.parallel_env(cell.config)
    metrics = compute_metrics(run_episode(env, make_policy("thesis", env), 3))
    assert row["steady_rms_error"] == metrics["steady_state"]["rms_error"]
    assert row["settling_time"] == metrics["settling_time"]
    assert row["collisions"] == metrics["collisions"]["total"]


# --------------------------------------------------------------------------- observations only
def _reachable(root, limit: int = 200_000) -> list:
    seen, stack, found = set(), [root], []
    while stack and len(seen) < limit:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, type):
            continue
        seen.add(id(obj))
        found.append(obj)
        stack.extend(gc.get_referents(obj))
    return found


FORBIDDEN = (FormationParallelEnv, World, pymunk.Space, pymunk.Body, ScenarioConfig)


@pytest.mark.parametrize("spec", ["thesis", "thesis-estimator", "random", "learned:join_near@learner+thesis"])
def test_a_policy_cannot_reach_the_env_through_what_it_is_given(spec):
    if spec.startswith("learned"):
        pytest.importorskip("stable_baselines3")
    env = formation_env.parallel_env("thesis/addition")
    policy = build_policy(spec, {}, env)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    for _ in range(3):
        obs, *_ = env.step(policy.act(obs))
    leaks = [type(o).__name__ for o in _reachable(policy) if isinstance(o, FORBIDDEN)]
    assert leaks == []
    view = PolicyEnvView(env)
    assert not any(isinstance(o, FORBIDDEN) for o in _reachable(view))
    for name in ("world", "agents", "infos", "step", "reset", "state", "config.agents"):
        head, _, tail = name.partition(".")
        target = getattr(view, head, None)
        assert (getattr(target, tail, None) if tail else target) is None


def test_act_gets_fresh_copies_of_the_scans_only(monkeypatch):
    seen = []

    class Spy:
        def reset(self, seed=None):
            pass

        def act(self, observations, *rest, **extra):
            seen.append((observations, rest, extra))
            for scan in observations.values():
                scan[:] = -1.0  # scribbling on what it got must not reach the env
            return {a: np.zeros(2, np.float32) for a in observations}

    import formation_env.experiments.benchmark.cells as cells

    monkeypatch.setattr(cells, "make_policy", lambda spec, view, **o: (seen.append(view), Spy())[1])
    env = formation_env.parallel_env("thesis/basic_4")
    policy = build_policy("spy", {}, env)
    assert isinstance(seen.pop(0), PolicyEnvView)
    obs, _ = env.reset(seed=0)
    before = {a: o.copy() for a, o in obs.items()}
    policy.act(obs)
    ((given, rest, extra),) = seen
    assert rest == () and extra == {} and set(given) == set(env.agents)
    assert all(isinstance(v, np.ndarray) and not np.shares_memory(v, obs[a]) for a, v in given.items())
    assert all(np.array_equal(obs[a], before[a]) for a in obs)


# --------------------------------------------------------------------------- sweeps
def _bench(*args: str) -> int:
    return cli.main(["benchmark", "--quiet", *args])


def test_two_policies_two_scenarios_two_seeds_end_to_end(scenarios, tmp_path, capsys):
    out = tmp_path / "bench"
    argv = ["benchmark", "--policies", "thesis,zero", "--scenarios", scenarios, "--seeds", "0-1"]
    assert cli.main([*argv, "--out", str(out), "--jobs", "1"]) == 0  # not --quiet: progress lines
    captured = capsys.readouterr()
    assert "8 cells (8 run, 0 reused)" in captured.out
    # stderr is no terminal here (a log, CI): no bar, a line per tenth of the cells instead
    progress = [line for line in captured.err.splitlines() if line.startswith("formation-env: benchmark: ")]
    assert [line.split(" (")[0] for line in progress] == [
        f"formation-env: benchmark: {k} of 8 cells" for k in range(1, 9)
    ]
    rows = _csv(out / "cells.csv")
    assert [(r["policy"], r["scenario"], r["seed"]) for r in rows] == [
        (p, s, str(k)) for p in ("thesis", "zero") for s in ("join", "square") for k in (0, 1)
    ]
    summary = _csv(out / "summary.csv")
    assert [(r["policy"], r["scenario"], r["n"]) for r in summary] == [
        (p, s, "2") for p in ("thesis", "zero") for s in ("join", "square")
    ]
    by = {(r["policy"], r["scenario"]): r for r in summary}
    square = [
        float(r["steady_rms_error"]) for r in rows if r["policy"] == "thesis" and r["scenario"] == "square"
    ]
    assert float(by[("thesis", "square")]["steady_rms_error_mean"]) == pytest.approx(np.mean(square))
    assert square[0] != square[1]  # lab noise: the seeds differ
    # zero never moves: the joiner stays where it appeared and nothing collides
    assert all(r["collisions"] == "0" for r in rows if r["policy"] == "zero")
    text = (out / "summary.md").read_text()
    assert "| join |" in text and "`zero`" in text and "formation-env benchmark" in text
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(f"{m}.png" for m in METRICS)
    # a rerun reuses every cell and writes the same files
    before = (out / "cells.csv").read_bytes(), (out / "summary.csv").read_bytes()
    assert (
        _bench("--policies", "thesis,zero", "--scenarios", scenarios, "--seeds", "0-1", "--out", str(out))
        == 0
    )
    assert "(0 run, 8 reused)" in capsys.readouterr().out
    assert ((out / "cells.csv").read_bytes(), (out / "summary.csv").read_bytes()) == before


def test_jobs_1_and_jobs_2_give_identical_csvs(scenarios, tmp_path):
    pytest.importorskip("stable_baselines3")
    args = ["--policies", "thesis,learned:formation", "--scenarios", scenarios, "--seeds", "0-1"]
    assert _bench(*args, "--out", str(tmp_path / "one"), "--jobs", "1") == 0
    assert _bench(*args, "--out", str(tmp_path / "two"), "--jobs", "2") == 0
    for name in ("cells.csv", "summary.csv", "summary.md"):
        one = (tmp_path / "one" / name).read_text().replace(str(tmp_path / "one"), "OUT")
        two = (tmp_path / "two" / name).read_text().replace(str(tmp_path / "two"), "OUT")
        one, two = (t.replace("--jobs 1", "").replace("--jobs 2", "") for t in (one, two))
        assert one == two, name


def _start_sweep(scenarios: str, seeds: str, jobs: int, out: Path) -> subprocess.Popen:
    """``formation-env benchmark`` of thesis and random on ``scenarios`` in a child process."""
    args = ["--policies", "thesis,random", "--scenarios", scenarios, "--seeds", seeds, "--jobs", str(jobs)]
    return subprocess.Popen(
        [sys.executable, "-m", "formation_env", "benchmark", *args, "--quiet", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )


def test_a_killed_sweep_resumes_with_only_the_missing_cells(scenarios, tmp_path):
    out = tmp_path / "killed"
    proc = _start_sweep(scenarios, "0-2", 1, out)
    deadline = time.monotonic() + 120
    while len(list(out.glob("cells/*/*/*.json"))) < 3 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(out.glob("cells/*/*/*.json")))
    assert 3 <= done < 12 and not (out / "cells.csv").exists()
    # a SIGKILL can land mid-write: its temporary file may stay, but every cell file is whole
    assert all(read_cell(path) is not None for path in out.glob("cells/*/*/*.json"))
    plan = SweepPlan(parse_policies("thesis,random"), parse_scenarios(scenarios), (0, 1, 2))
    ran = []

    def counting_runner(cells, on_done):
        from formation_env.experiments.benchmark.sweep import run_local

        ran.extend(cells)
        run_local(cells, 1, on_done)

    result = run_sweep(plan, out, progress=False, runner=counting_runner, figures=False)
    assert (result.ran, result.reused) == (12 - done, done) and len(ran) == 12 - done
    assert not list(out.glob("cells/**/.*"))  # the resumed sweep tidied what the kill left
    fresh = tmp_path / "fresh"
    run_sweep(plan, fresh, jobs=1, progress=False, figures=False)
    assert (out / "cells.csv").read_bytes() == (fresh / "cells.csv").read_bytes()


def _workers_of(pid: int) -> list[int]:
    """The spawned worker processes among ``pid``'s children (Linux ``/proc``)."""
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    found = []
    for child in map(int, children):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:
            pass
    return found


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited (waiting for its new parent to reap it)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads worker processes from Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_workers_exit_with_a_killed_sweep_across_processes(scenarios, tmp_path, signum):
    proc = _start_sweep(scenarios, "0-9", 2, tmp_path / "out")
    deadline = time.monotonic() + 180  # a loaded machine starts spawned workers slowly
    while len(workers := _workers_of(proc.pid)) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.1)
    assert len(workers) == 2
    proc.send_signal(signum)
    proc.wait()
    deadline = time.monotonic() + 120  # each worker checks its parent once a second
    while any(_running(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [w for w in workers if _running(w)]
    for w in left:
        os.kill(w, signal.SIGKILL)
    assert not left, "a worker outlived the sweep"


def test_a_rerun_removes_the_temporary_files_a_killed_write_left_and_nothing_else(scenarios, tmp_path):
    out = tmp_path / "tidy"
    plan = SweepPlan(parse_policies("zero"), parse_scenarios(f"{scenarios}/square.yaml"), (0, 1))
    run_sweep(plan, out, jobs=1, progress=False, figures=False)
    folder = out / "cells" / "zero" / "square"
    cells = {path.name: path.read_bytes() for path in folder.glob("*.json")}
    leftovers = [folder / ".0.json.k1ll3d.tmp", folder / ".7.json.abc.tmp"]  # a kill mid-write
    kept = [folder / ".keep", folder / "notes.tmp"]  # not what a cell write leaves
    for path in leftovers + kept:
        path.write_text("{half")
    result = run_sweep(plan, out, jobs=1, progress=False, figures=False)
    assert (result.ran, result.reused) == (0, 2)
    assert not any(path.exists() for path in leftovers) and all(path.exists() for path in kept)
    assert {path.name: path.read_bytes() for path in folder.glob("*.json")} == cells


def test_a_changed_model_reruns_only_its_cells(scenarios, tmp_path):
    pytest.importorskip("stable_baselines3")
    from baselines.pretrained import MODELS

    model = tmp_path / "model.zip"
    model.write_bytes(MODELS["join_near"].read_bytes())
    plan = SweepPlan(
        parse_policies(f"thesis,{model}@learner+thesis"), parse_scenarios(f"{scenarios}/join.yaml"), (0, 1)
    )
    run_sweep(plan, tmp_path / "b", jobs=1, progress=False, figures=False)
    model.write_bytes(MODELS["join_far"].read_bytes())  # retrained
    lines = []
    result = run_sweep(plan, tmp_path / "b", jobs=1, progress=False, figures=False, log=lines.append)
    assert (result.ran, result.reused, result.stale) == (2, 2, 2)
    assert any("2 cells out of date" in line for line in lines)


def test_a_policy_that_fits_only_some_scenarios_is_not_applicable_elsewhere(scenarios, tmp_path):
    out = tmp_path / "na"
    plan = SweepPlan(parse_policies("zero@learner+thesis"), parse_scenarios([scenarios]), (0,))
    result = run_sweep(plan, out, jobs=1, progress=False, figures=False)
    assert result.total == 1 and list(result.skipped) == [("zero@learner+thesis", "square")]
    summary = {r["scenario"]: r for r in _csv(out / "summary.csv")}
    assert summary["square"]["n"] == "0" and "names no learner" in summary["square"]["not_applicable"]
    assert summary["join"]["not_applicable"] == ""


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--policies", "thesys"], "unknown policy 'thesys'"),
        (["--policies", "thesis:gain=2"], "bad options"),
        (["--policies", "learned:nothing"], "no shipped model 'nothing'"),
        (["--policies", "BAD_MODEL"], "not a zip archive"),
        (["--scenarios", "thesis/nope"], "unknown config 'thesis/nope'"),
        (["--seeds", "4-2"], "--seeds: range '4-2' is empty"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, needle):
    bad = tmp_path / "bad.zip"
    bad.write_text("not a model")
    given = {"--policies": "thesis", "--scenarios": "thesis/basic_4", "--seeds": "0"}
    given.update(dict(zip(args[::2], [a.replace("BAD_MODEL", str(bad)) for a in args[1::2]], strict=True)))
    out = tmp_path / "out"
    flat = [x for pair in given.items() for x in pair]
    assert _bench(*flat, "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_shipped_models_are_named_by_their_spec_in_keys():
    pytest.importorskip("stable_baselines3")
    from formation_env.experiments.keys import result_key

    key = result_key(load_config("thesis/addition"), "learned:join_near@learner+thesis", {}, 0)
    assert list(key.parts["policy"]["models"]) == ["learned:join_near"]


def test_scenario_policy_runs_each_scenarios_own_section(tmp_path):
    plan = SweepPlan(parse_policies("scenario"), parse_scenarios("bench/mismatch_estimator_on"), (0,))
    (cell,) = plan_cells(plan)
    assert cell.spec == "thesis-estimator" and cell.options["estimator"] == "appendix"


# --------------------------------------------------------------------------- paired summary
def _synthetic_rows() -> list[dict]:
    """Rows of two policies on one scenario, five seeds: ``b`` lower than ``a`` on every
    seed by 0.01 m (so the paired difference is exactly -0.01), successes 4 vs 1."""
    rows = []
    for seed in range(5):
        base = {m: None for m in METRICS}
        a = dict(base, policy="a", scenario="s", seed=seed, key="k", success=int(seed == 0))
        a["steady_rms_error"] = 0.02 + 0.003 * seed
        b = dict(base, policy="b", scenario="s", seed=seed, key="k", success=int(seed < 4))
        b["steady_rms_error"] = a["steady_rms_error"] - 0.01
        rows += [a, b]
    return rows


def test_summary_pairs_each_policy_with_the_first_on_the_same_seeds():
    summary = {r["policy"]: r for r in report.summarize(_synthetic_rows(), ["a", "b"], ["s"])}
    a, b = summary["a"], summary["b"]
    assert "reference" not in a and "steady_rms_error_diff" not in a  # the reference itself
    assert b["reference"] == "a"
    assert (b["success_wins"], b["success_losses"]) == (3, 0)
    assert b["success_p"] == pytest.approx(0.25)  # McNemar exact: 2 * 0.5^3
    assert b["steady_rms_error_diff"] == pytest.approx(-0.01)
    assert b["steady_rms_error_diff_low"] == pytest.approx(-0.01)  # every seed the same difference
    assert b["steady_rms_error_diff_p"] == pytest.approx(0.0625)  # Wilcoxon: 2 / 2^5
    assert "settling_time_diff" not in b  # undefined on every seed: nothing paired
    text = report.summary_markdown(list(summary.values()), ["a", "b"], ["s"], range(5))
    assert "## Paired with `a`" in text
    assert "| s | +3 / −0 (p 0.25) |" in text and "| s | -0.0100 p 0.06 |" in text
    fields = report.summary_fields()
    assert {"reference", "success_p", "steady_rms_error_diff_p"} <= set(fields)


def test_figures_are_replaced_as_a_whole(tmp_path, monkeypatch):
    """A sweep killed while drawing its figures leaves the previous sweep's figures and
    summary.md together: the new figures go to a fresh folder, renamed into place whole,
    and summary.md is written after it."""
    rows = _synthetic_rows()
    report.write_outputs(tmp_path, rows, ["a", "b"], ["s"], range(5))
    before = {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()}
    summary_before = (tmp_path / "summary.md").read_bytes()
    from formation_env.viz import figure_io

    real, drawn = figure_io.save_figure, []

    def dying(fig, path):
        if drawn:
            raise KeyboardInterrupt  # the second figure of the new sweep is never finished
        drawn.append(path)
        return real(fig, path)

    monkeypatch.setattr(figure_io, "save_figure", dying)
    changed = [dict(r, steady_rms_error=0.5) if r["steady_rms_error"] is not None else r for r in rows]
    with pytest.raises(KeyboardInterrupt):
        report.write_outputs(tmp_path, changed, ["a", "b"], ["s"], range(5))
    assert {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()} == before
    assert (tmp_path / "summary.md").read_bytes() == summary_before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_a_rerun_with_every_cell_up_to_date_starts_no_worker_and_writes_nothing(
    scenarios, tmp_path, monkeypatch
):
    """No worker process is started, nothing is computed or drawn, no output is rewritten; a
    changed command (or any input of the outputs) writes them again."""
    from formation_env.experiments.benchmark import sweep

    out = tmp_path / "bench"
    args = ["--policies", "thesis,zero", "--scenarios", scenarios, "--seeds", "0", "--out", str(out)]
    assert _bench(*args, "--jobs", "1") == 0
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}

    def refuse(*_a, **_k):
        raise AssertionError("nothing should run")

    monkeypatch.setattr(sweep, "run_local", refuse)
    monkeypatch.setattr(report, "summarize", refuse)
    monkeypatch.setattr(report, "write_figures", refuse)
    assert _bench(*args, "--jobs", "1") == 0
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    monkeypatch.undo()
    (out / "figures" / "collisions.png").unlink()  # an output gone: all are written again
    assert _bench(*args, "--jobs", "1") == 0
    assert (out / "figures" / "collisions.png").is_file()


def test_cells_that_repeat_one_episode_get_no_p_value():
    """A deterministic scenario gives each policy the same cell on every seed: the paired
    difference is reported, its p-value is not (one episode, not five)."""
    rows = []
    for seed in range(5):
        base = {m: None for m in METRICS}
        rows.append(
            dict(base, policy="a", scenario="s", seed=seed, key="k", success=1, steady_rms_error=0.02)
        )
        rows.append(
            dict(base, policy="b", scenario="s", seed=seed, key="k", success=0, steady_rms_error=0.05)
        )
    b = {r["policy"]: r for r in report.summarize(rows, ["a", "b"], ["s"])}["b"]
    assert b["steady_rms_error_diff"] == pytest.approx(0.03) and math.isnan(b["steady_rms_error_diff_p"])
    assert (b["success_wins"], b["success_losses"]) == (0, 5) and math.isnan(b["success_p"])
    text = report.summary_markdown(
        list({r["policy"]: r for r in report.summarize(rows, ["a", "b"], ["s"])}.values()),
        ["a", "b"],
        ["s"],
        range(5),
    )
    assert "| s | +0 / −5 (one episode) |" in text and "| s | +0.0300 (one episode) |" in text
