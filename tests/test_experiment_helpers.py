"""The small pieces around the experiments, in-process and without episodes: input keys and
existing results (:mod:`formation_env.experiments.runner`, :func:`~formation_env.experiments.keys.key_status`),
what ``reproduce`` decides for each experiment and how it runs and reports the comparison sweep
(:mod:`formation_env.experiments.reproduce`), the comparison's ``index.md`` section
(:func:`~formation_env.experiments.benchmark.report.comparison_section`), the lattice scan
figure and the ``python -m formation_env.config`` entry.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from types import SimpleNamespace

import pytest

from formation_env.config import CONFIG_DIR, load_config
from formation_env.experiments import reproduce as reproduce_module
from formation_env.experiments.benchmark.report import _count, comparison_section
from formation_env.experiments.keys import KEY_FILE, KeyStatus, key_status, result_key, write_key
from formation_env.experiments.reproduce import COMPARISON, _comparison, _decide, _Job, _shown, _stderr
from formation_env.experiments.runner import ResultExistsError, existing_result, experiment_key

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mismatch():
    """``thesis/estimator_mismatch``: its own policy has options (appendix estimator, c2 = 2.9)."""
    return load_config("thesis/estimator_mismatch")


def _result(directory: Path, metrics: dict, key=None) -> Path:
    """A complete result: ``metrics.json`` and (``key``) ``key.json``."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "metrics.json").write_text(json.dumps(metrics))
    if key is not None:
        write_key(directory, key)
    return directory


# ---------------------------------------------------------------------- runner: keys and results
def test_experiment_key_defaults_to_the_scenarios_policy_options_and_seed(mismatch):
    key = experiment_key(mismatch)
    assert key.parts["policy"]["name"] == "thesis-estimator"
    assert key.parts["policy"]["options"] == {"estimator": "appendix", "c2": 2.9, "v_min": 0.02}
    assert key.parts["seed"] == 0
    assert key == result_key(
        mismatch, "thesis-estimator", {"estimator": "appendix", "c2": 2.9, "v_min": 0.02}, 0
    )


def test_experiment_key_of_another_policy_has_no_options_unless_given(mismatch):
    other = experiment_key(mismatch, policy="thesis")
    assert other.parts["policy"]["name"] == "thesis" and other.parts["policy"]["options"] == {}
    given = experiment_key(mismatch, policy="thesis", policy_options={"v_min": 0.0}, seed=7)
    assert given.parts["policy"] == {"name": "thesis", "options": {"v_min": 0.0}}
    assert given.parts["seed"] == 7
    assert given == result_key(mismatch, "thesis", {"v_min": 0.0}, 7)
    assert len({experiment_key(mismatch).digest, other.digest, given.digest}) == 3


def test_existing_result_missing_or_unreadable_is_incomplete(tmp_path, mismatch):
    key = experiment_key(mismatch)
    assert existing_result(tmp_path / "nothing", key) == (None, KeyStatus(False, "no complete result"))
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metrics.json").write_text("{not json")
    write_key(broken, key)
    assert existing_result(broken, key) == (None, KeyStatus(False, "no complete result"))


def test_existing_result_compares_the_stored_key(tmp_path, mismatch):
    key = experiment_key(mismatch)
    out = _result(tmp_path / "r", {"t_end": 90.0}, key)
    assert existing_result(out, key) == ({"t_end": 90.0}, KeyStatus(True))
    metrics, status = existing_result(out, experiment_key(mismatch, seed=3))
    assert metrics == {"t_end": 90.0}
    assert status == KeyStatus(False, "seed changed since the last run")
    (out / KEY_FILE).unlink()
    assert existing_result(out, key) == (
        {"t_end": 90.0},
        KeyStatus(False, "no input key (made by an older version)"),
    )


def test_key_status_reads_the_key_stored_in_the_directory(tmp_path, mismatch):
    key = experiment_key(mismatch)
    assert key_status(tmp_path, key) == KeyStatus(False, "no input key (made by an older version)")
    write_key(tmp_path, key)
    assert key_status(tmp_path, key) == KeyStatus(True, "")
    assert key_status(tmp_path, experiment_key(mismatch, policy_options={"c2": 1.0})) == KeyStatus(
        False, "policy options changed since the last run"
    )


def test_result_exists_error_says_whether_the_result_is_current(tmp_path):
    path = tmp_path / "out"
    plain = ResultExistsError(path)
    assert plain.path == path and plain.status is None
    assert str(plain) == f"{path} exists; pass force=True to overwrite it"
    current = ResultExistsError(path, KeyStatus(True))
    assert current.status == KeyStatus(True)
    assert str(current) == (
        f"{path} exists and is up to date (same config, policy, seed and code); pass force=True to overwrite it"
    )
    assert str(ResultExistsError(path, KeyStatus(False, "no complete result"))) == (
        f"{path} exists but holds no complete result; pass force=True to overwrite it"
    )
    assert str(ResultExistsError(path, KeyStatus(False, "seed changed since the last run"))) == (
        f"{path} exists and is out of date: seed changed since the last run; pass force=True to overwrite it"
    )
    assert isinstance(plain, FileExistsError)


# ---------------------------------------------------------------------- reproduce: what to run
class _Log(list):
    def __call__(self, line: str) -> None:
        self.append(line)


def _job(tmp_path: Path, config, run: dict | None = None) -> _Job:
    return _Job("ablation/row", tmp_path / "row", config, run or {})


def test_decide_without_a_result(tmp_path, mismatch):
    job, log, stale = _job(tmp_path, mismatch), _Log(), {}
    assert _decide(job, wanted=True, force=False, log=log, stale=stale) == (True, None)
    assert _decide(job, wanted=False, force=False, log=log, stale=stale) == (False, None)
    assert _decide(job, wanted=False, force=True, log=log, stale=stale) == (False, None)
    assert log == [] and stale == {}


def test_decide_reuses_an_up_to_date_result_unless_forced(tmp_path, mismatch):
    job, log, stale = _job(tmp_path, mismatch), _Log(), {}
    _result(job.target, {"t_end": 1.0}, experiment_key(mismatch))
    assert _decide(job, wanted=True, force=False, log=log, stale=stale) == (False, {"t_end": 1.0})
    assert _decide(job, wanted=False, force=False, log=log, stale=stale) == (False, {"t_end": 1.0})
    assert _decide(job, wanted=False, force=True, log=log, stale=stale) == (False, {"t_end": 1.0})
    assert _decide(job, wanted=True, force=True, log=log, stale=stale) == (True, None)
    assert log == [] and stale == {}  # forced reruns are not explained


def test_decide_reruns_an_out_of_date_result_and_says_why(tmp_path, mismatch):
    job, log, stale = _job(tmp_path, mismatch), _Log(), {}
    _result(job.target, {"t_end": 1.0}, experiment_key(mismatch, seed=5))
    assert _decide(job, wanted=True, force=False, log=log, stale=stale) == (True, None)
    assert log == ["ablation/row: seed changed since the last run; running again"]
    assert stale == {}
    log.clear()
    assert _decide(job, wanted=True, force=True, log=log, stale=stale) == (True, None)
    assert log == []


def test_decide_keeps_an_out_of_date_result_not_selected_and_marks_it(tmp_path, mismatch):
    job, log, stale = _job(tmp_path, mismatch), _Log(), {"other": "x"}
    _result(job.target, {"t_end": 1.0}, experiment_key(mismatch, seed=5))
    assert _decide(job, wanted=False, force=False, log=log, stale=stale) == (False, {"t_end": 1.0})
    assert log == [
        "ablation/row: seed changed since the last run; not selected, so index.md marks it out of date"
    ]
    assert stale == {"other": "x", "ablation/row": "seed changed since the last run"}


def test_decide_keys_a_job_by_its_own_policy_and_options(tmp_path, mismatch):
    """An ablation row's ``run`` names its policy and options; its key is theirs, not the
    scenario's (``animate`` is not part of the key)."""
    run = {"policy": "thesis", "policy_options": {"v_min": 0.0}, "animate": False}
    job, log, stale = _job(tmp_path, mismatch, run), _Log(), {}
    _result(
        job.target, {"t_end": 1.0}, experiment_key(mismatch, policy="thesis", policy_options={"v_min": 0.0})
    )
    assert _decide(job, wanted=True, force=False, log=log, stale=stale) == (False, {"t_end": 1.0})
    own = _job(tmp_path, mismatch)  # the same folder, keyed by the scenario's own policy
    assert _decide(own, wanted=True, force=False, log=log, stale=stale) == (True, None)
    assert log == ["ablation/row: policy and policy options changed since the last run; running again"]
    only_policy = _job(tmp_path, mismatch, {"policy": "thesis"})  # options: none
    log.clear()
    assert _decide(only_policy, wanted=True, force=False, log=log, stale=stale) == (True, None)
    assert log == ["ablation/row: policy options changed since the last run; running again"]


# ---------------------------------------------------------------------- reproduce: running jobs here
class _Runs:
    """Stands in for ``run_experiment``: records each call, returns the job's metrics."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def __call__(self, config, out, **kw):
        self.calls.append((config, out, kw))
        return {"ran": out.name}


def test_run_job_runs_its_experiment_forced_with_its_own_arguments(tmp_path, monkeypatch, mismatch):
    runs = _Runs()
    monkeypatch.setattr(reproduce_module, "run_experiment", runs)
    run = {"policy": "thesis", "policy_options": {"v_min": 0.0}, "animate": False}
    assert reproduce_module._run_job(_job(tmp_path, mismatch, run), True) == {"ran": "row"}
    assert runs.calls == [(mismatch, tmp_path / "row", {"force": True, "progress": True, **run})]


def test_jobs_run_here_one_after_the_other(tmp_path, monkeypatch, mismatch):
    runs = _Runs()
    monkeypatch.setattr(reproduce_module, "run_experiment", runs)
    jobs = [_Job("first", tmp_path / "a", mismatch, {}), _Job("second", tmp_path / "b", mismatch, {})]
    log = _Log()
    assert reproduce_module._run_jobs(jobs, 1, False, log) == {"first": {"ran": "a"}, "second": {"ran": "b"}}
    assert [out.name for _, out, _ in runs.calls] == ["a", "b"]
    assert all(kw == {"force": True, "progress": False} for _, _, kw in runs.calls)
    assert log == []  # no progress: no lines


def test_jobs_run_here_with_progress_but_no_terminal_log_a_line_each(tmp_path, monkeypatch, mismatch):
    """Under pytest stderr is not a terminal: no bars, so a line per finished experiment."""
    runs = _Runs()
    monkeypatch.setattr(reproduce_module, "run_experiment", runs)
    log = _Log()
    # one job runs here whatever the number of workers
    assert reproduce_module._run_jobs([_Job("only", tmp_path / "a", mismatch, {})], 4, True, log) == {
        "only": {"ran": "a"}
    }
    assert runs.calls[0][2] == {"force": True, "progress": True}
    assert log == ["only: done (1 of 1, 0 s)"]
    assert reproduce_module._run_jobs([], 1, True, log) == {}


# ---------------------------------------------------------------------- reproduce: small helpers
def test_stderr_is_one_line_on_stderr(capsys):
    _stderr("basic_4: config changed since the last run; running again")
    captured = capsys.readouterr()
    assert captured.err == "basic_4: config changed since the last run; running again\n"
    assert captured.out == ""


def test_stderr_line_is_flushed_at_once(monkeypatch):
    """A note on a rerun shows before the (long) run it announces, even on a buffered stream."""

    class Buffered:
        def __init__(self) -> None:
            self.written, self.flushed = "", ""

        def write(self, text: str) -> int:
            self.written += text
            return len(text)

        def flush(self) -> None:
            self.flushed = self.written

    stream = Buffered()
    monkeypatch.setattr("sys.stderr", stream)
    _stderr("basic_4: done")
    assert stream.flushed == "basic_4: done\n"


def test_shown_is_relative_inside_the_current_folder_else_absolute(tmp_path, monkeypatch):
    inside = tmp_path / "here"
    inside.mkdir()
    monkeypatch.chdir(inside)
    assert _shown(inside / "runs" / "learned_vs_controller") == "runs/learned_vs_controller"
    assert _shown(Path("runs")) == "runs"
    assert _shown(tmp_path / "elsewhere") == str((tmp_path / "elsewhere").resolve())
    assert os.path.isabs(_shown(tmp_path / "elsewhere"))


# ---------------------------------------------------------------------- the comparison sweep
SUMMARY_FIELDS = [
    "policy",
    "scenario",
    "n",
    "reference",
    "not_applicable",
    "success_rate",
    "success_low",
    "success_high",
    "steady_rms_error_mean",
    "steady_rms_error_low",
    "steady_rms_error_high",
    "settling_time_mean",
    "settling_time_low",
    "settling_time_high",
    "peak_displacement_mean",
    "peak_displacement_low",
    "peak_displacement_high",
]
SUMMARY_ROWS = [  # fields left out are empty (undefined); extraction comes first in the file
    {
        "policy": "thesis",
        "scenario": "extraction",
        "n": "3",
        **{"success_rate": "1", "success_low": "0.4385", "success_high": "1"},
        **{
            "steady_rms_error_mean": "0.002",
            "steady_rms_error_low": "0.002",
            "steady_rms_error_high": "0.002",
        },
    },
    {
        "policy": "thesis",
        "scenario": "addition",
        "n": "3",
        **{"success_rate": "0.6667", "success_low": "0.2077", "success_high": "0.9385"},
        **{"steady_rms_error_mean": "0.00123456", "steady_rms_error_low": "0.0011"},
        **{"steady_rms_error_high": "0.0014"},
        **{"settling_time_mean": "12.345", "settling_time_low": "12.345", "settling_time_high": "12.345"},
        **{"peak_displacement_mean": "0.0456", "peak_displacement_low": "0.04"},
        **{"peak_displacement_high": "0.05"},
    },
    {
        "policy": "learned:formation",
        "scenario": "addition",
        "n": "0",
        "reference": "thesis",
        "not_applicable": "no model for 5 robots",
    },
    {
        "policy": "learned:join_near",
        "scenario": "addition",
        "n": "3",
        "reference": "thesis",
        **{"success_rate": "0", "success_low": "0", "success_high": "0.5615"},
    },
]
SECTION_HEAD = [
    "## Learned policies vs the thesis controller",
    "",
    "The shipped models beside the thesis controller on the same episodes (`cmp/`:",
    "`summary.md`, `cells.csv`, `figures/`; regenerate: `formation-env benchmark --out cmp`).",
    "`learned:join_near@learner+thesis`: the trained joiner drives the scenario's learner",
    "(nexus_2) and the thesis controller the rest; `learned:formation`: every robot runs the",
    "shared policy. Means over the seeds (95 % interval where the seeds differ).",
    "",
    "| scenario | policy | success | steady RMS (m) | settling time (s) | others' peak displacement (m) |",
    "|---|---|---|---|---|---|",
]
SECTION_ROWS = [
    "| addition | `thesis` | 67% (21%–94%) | 0.0012 (0.0011–0.0014) | 12.3 | 0.046 (0.040–0.050) |",
    "| addition | `learned:join_near` | 0% (0%–56%) | n/a | n/a | n/a |",
    "| extraction | `thesis` | 100% (44%–100%) | 0.0020 | n/a | n/a |",
]


def _summary_csv(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "summary.csv"
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, SUMMARY_FIELDS, restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(SUMMARY_ROWS)
    return path


def test_comparison_section_rows_by_scenario_without_pairs_that_do_not_apply(tmp_path):
    text = comparison_section(_summary_csv(tmp_path / "cmp"), "formation-env benchmark --out cmp")
    assert text == "\n".join([*SECTION_HEAD, *SECTION_ROWS]) + "\n"


def test_comparison_section_of_an_empty_summary_is_the_table_head(tmp_path):
    path = tmp_path / "cmp" / "summary.csv"
    path.parent.mkdir()
    path.write_text(",".join(SUMMARY_FIELDS) + "\n")
    assert comparison_section(path, "formation-env benchmark --out cmp") == "\n".join(SECTION_HEAD) + "\n"


def test_count_in_words():
    assert _count(1, "seed") == "1 seed"
    assert _count(0, "seed") == "0 seeds"
    assert _count(3, "seed") == "3 seeds"
    assert _count(1, "policy", "policies") == "1 policy"
    assert _count(2, "policy", "policies") == "2 policies"


class _Sweep:
    """Stands in for ``run_sweep``: records its call, writes ``summary.csv`` (or raises)."""

    def __init__(self, error: Exception | None = None) -> None:
        self.error = error
        self.calls: list[tuple] = []

    def __call__(self, plan, out, **kw):
        self.calls.append((plan, out, kw))
        if self.error is not None:
            raise self.error
        _summary_csv(out)
        return SimpleNamespace(out=out, total=36, ran=12, reused=24, stale=0, wall_time=61.6)


EXPECTED_COMMAND = (
    "formation-env benchmark --policies thesis,learned:join_near@learner+thesis,learned:formation "
    "--scenarios thesis/addition,thesis/addition_lab,thesis/extraction,thesis/extraction_lab "
    "--seeds 0-2 --out runs/learned_vs_controller"
)


def test_comparison_runs_the_sweep_of_its_plan_and_quotes_its_command(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sweep = _Sweep()
    monkeypatch.setattr(reproduce_module, "run_sweep", sweep)
    log = _Log()
    out = Path("runs") / "learned_vs_controller"
    text = _comparison(out, force=True, progress=False, log=log, jobs=3)
    ((plan, where, kw),) = sweep.calls
    assert [p.label for p in plan.policies] == [
        "thesis",
        "learned:join_near@learner+thesis",
        "learned:formation",
    ]
    assert [s.source for s in plan.scenarios] == [
        "thesis/addition",
        "thesis/addition_lab",
        "thesis/extraction",
        "thesis/extraction_lab",
    ]
    assert plan.seeds == (0, 1, 2)
    assert where == out
    assert kw == {"jobs": 3, "force": True, "progress": False, "command": EXPECTED_COMMAND, "log": None}
    assert log == []  # no progress: silent
    assert text.splitlines()[3] == (
        f"`summary.md`, `cells.csv`, `figures/`; regenerate: `{EXPECTED_COMMAND}`)."
    )
    assert text.splitlines()[2].endswith("(`learned_vs_controller/`:")
    assert text.splitlines()[-3:] == SECTION_ROWS


def test_comparison_with_progress_logs_the_sweep_and_what_it_did(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sweep = _Sweep()
    monkeypatch.setattr(reproduce_module, "run_sweep", sweep)
    log = _Log()
    _comparison(Path("cmp"), force=False, progress=True, log=log, jobs=1)
    ((_, _, kw),) = sweep.calls
    assert kw["log"] is log and kw["progress"] is True and kw["force"] is False and kw["jobs"] == 1
    assert kw["command"].endswith(" --out cmp")
    assert log == ["learned_vs_controller: done (36 cells, 12 run, 24 reused, 62 s)"]


def test_comparison_without_the_models_is_skipped_and_said_so(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce_module, "run_sweep", _Sweep(ValueError("--policies: no torch")))
    log = _Log()
    text = _comparison(tmp_path / "cmp", force=False, progress=False, log=log, jobs=1)
    assert text == "## Learned policies vs the thesis controller\n\nSkipped: --policies: no torch\n"
    assert log == ["learned_vs_controller: skipped: --policies: no torch"]


def test_comparison_names_the_shipped_sweep():
    assert reproduce_module.COMPARISON_NAME == "learned_vs_controller"
    assert COMPARISON["seeds"] == "0-2"


# ---------------------------------------------------------------------- lattice scan
def test_lattice_scan_is_nexus_1s_ideal_scan_of_the_lattice(tmp_path, monkeypatch):
    from formation_env.experiments.scan import write_lattice_scan
    from formation_env.sensors.lidar import Lidar
    from formation_env.sim.world import lattice_world
    from formation_env.viz import scan_plot

    calls = []

    def fake(world, lidar, name, path, rng=None):
        calls.append((world, lidar, name, path, rng))
        return path

    monkeypatch.setattr(scan_plot, "plot_scan", fake)
    out = tmp_path / "scan.png"
    assert write_lattice_scan(5, out) == out
    ((world, lidar, name, path, rng),) = calls
    assert world.names == ["nexus_1", "nexus_2", "nexus_3", "nexus_4", "nexus_5"]
    expected = lattice_world(5)
    assert [tuple(world.robot(n).position) for n in world.names] == [
        tuple(expected.robot(n).position) for n in expected.names
    ]
    assert isinstance(lidar, Lidar) and name == "nexus_1" and path == out and rng is None


def test_lattice_scan_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    from formation_env.experiments.scan import write_lattice_scan

    out = write_lattice_scan(3, tmp_path / "scan.png")
    assert out == tmp_path / "scan.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------- python -m formation_env.config
def test_config_entry_prints_the_schema_reference_of_configs_readme(capsys):
    from formation_env.config.reference import main

    assert main([]) == 0
    captured = capsys.readouterr()
    assert captured.out == (ROOT / "configs" / "README.md").read_text()
    assert captured.err == ""


def test_config_entry_validates_each_file_and_fails_on_any_bad_one(tmp_path, capsys):
    from formation_env.config.reference import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nworld: {max_time: -1}\n")
    good = CONFIG_DIR / "thesis" / "basic_4.yaml"
    other = CONFIG_DIR / "thesis" / "extraction.yaml"
    assert main([str(good), str(bad), str(other)]) == 1
    captured = capsys.readouterr()
    assert captured.out == (
        f"{good}: ok (basic_4, 4 possible agents)\n{other}: ok (extraction, 4 possible agents)\n"
    )
    assert "max_time" in captured.err and captured.err.endswith("\n")
    assert main([str(good)]) == 0
    assert capsys.readouterr().out == f"{good}: ok (basic_4, 4 possible agents)\n"
