"""What :func:`formation_env.experiments.reproduce.reproduce` runs, reuses and writes, with
``run_experiment`` standing in for the episodes (it writes a real, keyed result, so that what
is up to date is decided by the same keys as in a real run): the jobs of a config folder and
of the estimator ablation, each with its own target and arguments; ``only`` and ``force``;
results that are up to date, out of date and selected or not; the lines on ``log``; the
index written from what is complete; the comparison sweep appended for the shipped folder;
and unknown names refused before anything is created.

The episodes themselves and the workers' processes are covered by ``tests/test_reproduce.py``.
"""

from __future__ import annotations

import json
import re
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import ClassVar

import pytest

from formation_env.config import CONFIG_DIR
from formation_env.experiments import reproduce as reproduce_module
from formation_env.experiments.keys import write_key
from formation_env.experiments.report import render_index
from formation_env.experiments.reproduce import (
    ABLATION,
    ABLATION_SCENARIO,
    COMPARISON_NAME,
    UnknownExperimentError,
    reproduce,
    thesis_experiments,
)
from formation_env.experiments.runner import experiment_key

SCENARIOS = ("basic_4", "estimator_mismatch")
ABLATION_LABELS = [f"ablation/{a.name}" for a in ABLATION]


class _Log(list):
    def __call__(self, line: str) -> None:
        self.append(line)


class _Episodes:
    """Stands in for ``run_experiment``: writes ``metrics.json`` and the input key where a
    real run would, and records each call."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Path, dict]] = []

    def __call__(self, config, out, *, policy=None, policy_options=None, **kw):
        self.calls.append((config.name, out, {"policy": policy, "policy_options": policy_options, **kw}))
        options = {k: v for k, v in (("policy", policy), ("policy_options", policy_options)) if v is not None}
        if policy is None:  # the scenario's own policy and options
            policy, policy_options = config.policy.name, dict(config.policy.options)
        metrics = {"policy": {"name": policy, "options": policy_options or {}}}
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics))
        write_key(out, experiment_key(config, **options))
        return metrics


@pytest.fixture
def folder(tmp_path):
    """A config folder with two of the thesis scenarios, one of them the ablation's."""
    configs = tmp_path / "configs"
    configs.mkdir()
    for name in SCENARIOS:
        shutil.copy(CONFIG_DIR / "thesis" / f"{name}.yaml", configs / f"{name}.yaml")
    return configs


@pytest.fixture
def episodes(monkeypatch):
    fake = _Episodes()
    monkeypatch.setattr(reproduce_module, "run_experiment", fake)
    return fake


def _labels(calls) -> list[str]:
    return [str(out).split("/out/", 1)[1] for _, out, _ in calls]


def _expected_index(folder: Path, experiments: list[str], ablation: list[str], stale=None) -> str:
    stale = stale or {}
    configs = {c.name: c for c in thesis_experiments(folder)}
    mismatch = configs[ABLATION_SCENARIO]
    rows = []
    for name in experiments:
        cfg = configs[name]
        metrics = {"policy": {"name": cfg.policy.name, "options": dict(cfg.policy.options)}}
        rows.append((cfg, metrics, stale.get(name)))
    ab_rows = []
    for ab in ABLATION:
        label = f"ablation/{ab.name}"
        if label in ablation:
            ab_rows.append(
                (ab.label, {"policy": {"name": ab.policy, "options": ab.options}}, stale.get(label))
            )
    assert mismatch is not None
    return render_index(rows, ab_rows, ABLATION_SCENARIO)


def test_every_experiment_and_ablation_row_runs_once_then_each_is_reused(tmp_path, folder, episodes):
    out = tmp_path / "out"
    log = _Log()
    index = reproduce(out, config_dir=folder, progress=False, log=log)
    assert index == out / "index.md"
    assert _labels(episodes.calls) == [*SCENARIOS, *ABLATION_LABELS]
    for name, target, kwargs in episodes.calls[: len(SCENARIOS)]:  # the scenario's own policy
        assert target == out / name
        assert kwargs == {"policy": None, "policy_options": None, "force": True, "progress": False}
    for ab, (name, target, kwargs) in zip(ABLATION, episodes.calls[len(SCENARIOS) :], strict=True):
        assert name == ABLATION_SCENARIO and target == out / "ablation" / ab.name
        assert kwargs == {
            "policy": ab.policy,
            "policy_options": ab.options,
            "animate": False,
            "force": True,
            "progress": False,
        }
    expected = _expected_index(folder, list(SCENARIOS), ABLATION_LABELS)
    assert index.read_text() == expected
    assert log == []  # nothing was out of date, and no progress lines were asked for

    episodes.calls.clear()
    assert reproduce(out, config_dir=folder, progress=False, log=log) == index
    assert episodes.calls == [] and log == []  # every result is up to date: nothing runs
    assert index.read_text() == expected


def test_only_runs_the_named_experiments_and_the_index_lists_what_is_complete(tmp_path, folder, episodes):
    out = tmp_path / "out"
    reproduce(out, only=["ablation/none_nodeadzone"], config_dir=folder, progress=False, log=_Log())
    assert _labels(episodes.calls) == ["ablation/none_nodeadzone"]
    assert (out / "index.md").read_text() == _expected_index(folder, [], ["ablation/none_nodeadzone"])
    episodes.calls.clear()
    reproduce(out, only=["ablation"], config_dir=folder, progress=False, log=_Log())  # every row
    assert _labels(episodes.calls) == [
        label for label in ABLATION_LABELS if label != "ablation/none_nodeadzone"
    ]
    episodes.calls.clear()
    reproduce(out, only=["basic_4"], config_dir=folder, progress=False, log=_Log())
    assert _labels(episodes.calls) == ["basic_4"]
    assert (out / "index.md").read_text() == _expected_index(folder, ["basic_4"], ABLATION_LABELS)


def test_force_reruns_only_the_selected_up_to_date_results(tmp_path, folder, episodes):
    out = tmp_path / "out"
    reproduce(out, config_dir=folder, progress=False, log=_Log())
    episodes.calls.clear()
    log = _Log()
    reproduce(
        out,
        only=["basic_4", "ablation/corrected_deadzone"],
        force=True,
        config_dir=folder,
        progress=False,
        log=log,
    )
    assert _labels(episodes.calls) == ["basic_4", "ablation/corrected_deadzone"]
    assert log == []  # forced: no reason to give


def test_out_of_date_results_rerun_when_selected_and_are_marked_when_not(tmp_path, folder, episodes):
    out = tmp_path / "out"
    reproduce(out, config_dir=folder, progress=False, log=_Log())
    configs = {c.name: c for c in thesis_experiments(folder)}
    for name in ("basic_4", "estimator_mismatch"):  # as if run with another seed
        write_key(out / name, experiment_key(configs[name], seed=99))
    episodes.calls.clear()
    log = _Log()
    reproduce(out, only=["basic_4"], config_dir=folder, progress=False, log=log)
    assert _labels(episodes.calls) == ["basic_4"]
    reason = "seed changed since the last run"
    assert log == [
        f"basic_4: {reason}; running again",
        f"estimator_mismatch: {reason}; not selected, so index.md marks it out of date",
    ]
    text = (out / "index.md").read_text()
    assert text == _expected_index(folder, list(SCENARIOS), ABLATION_LABELS, {"estimator_mismatch": reason})
    assert "(out of date)" in text and "`formation-env reproduce --only estimator_mismatch`" in text


def test_progress_without_a_terminal_is_a_line_for_the_plan_and_one_per_experiment(
    tmp_path, folder, episodes
):
    out = tmp_path / "out"
    reproduce(out, only=["basic_4", "ablation/none_deadzone"], config_dir=folder, progress=True, log=_Log())
    log = _Log()
    reproduce(out, config_dir=folder, progress=True, log=log)
    assert log[0] == f"reproduce: {len(SCENARIOS) + len(ABLATION) - 2} experiments to run, 2 up to date"
    assert len(log) == 1 + len(SCENARIOS) + len(ABLATION) - 2
    n = len(log) - 1
    for k, (line, label) in enumerate(
        zip(log[1:], ["estimator_mismatch", *ABLATION_LABELS[1:]], strict=True), start=1
    ):
        assert re.fullmatch(rf"{re.escape(label)}: done \({k} of {n}, \d+ s\)", line), line
    assert all(kw["progress"] is True for _, _, kw in episodes.calls)
    episodes.calls.clear()
    log.clear()
    reproduce(out, config_dir=folder, progress=True, log=log)
    assert log == [] and episodes.calls == []  # nothing to run: no plan line either


def test_a_folder_without_the_ablation_scenario_has_no_ablation(tmp_path, folder, episodes):
    (folder / f"{ABLATION_SCENARIO}.yaml").unlink()
    out = tmp_path / "out"
    reproduce(out, config_dir=folder, progress=False, log=_Log())
    assert _labels(episodes.calls) == ["basic_4"]
    with pytest.raises(UnknownExperimentError) as caught:
        reproduce(out, only=["ablation"], config_dir=folder, progress=False, log=_Log())
    assert caught.value.unknown == ["ablation"] and caught.value.known == ["basic_4"]


def test_unknown_names_are_refused_before_anything_is_created(tmp_path, folder, episodes):
    out = tmp_path / "out"
    with pytest.raises(UnknownExperimentError) as caught:
        reproduce(out, only=["basic_4", "nope", "ablation/nope"], config_dir=folder, log=_Log())
    assert caught.value.unknown == ["ablation/nope", "nope"]
    assert caught.value.known == sorted(["ablation", *ABLATION_LABELS, *SCENARIOS])
    assert str(caught.value) == (
        f"only: unknown experiment names ['ablation/nope', 'nope']; known: {caught.value.known}"
    )
    assert not out.exists() and episodes.calls == []
    with pytest.raises(UnknownExperimentError) as shipped:  # the shipped folder knows the comparison
        reproduce(out, only=["nope"], log=_Log())
    assert COMPARISON_NAME in shipped.value.known
    assert {c.name for c in thesis_experiments()} <= set(shipped.value.known)
    assert not out.exists()


def test_the_shipped_folder_appends_the_comparison_section(tmp_path, episodes, monkeypatch):
    calls = []

    def comparison(target, *, force, progress, log, jobs):
        calls.append((target, force, progress, jobs))
        return "COMPARISON SECTION\n"

    monkeypatch.setattr(reproduce_module, "_comparison", comparison)
    out = tmp_path / "out"
    log = _Log()
    index = reproduce(out, only=[COMPARISON_NAME], force=True, progress=False, log=log, workers=3)
    assert episodes.calls == []  # no experiment was selected, and none had a result
    assert calls == [(out / COMPARISON_NAME, True, False, 3)]
    assert index.read_text() == render_index([], [], ABLATION_SCENARIO) + "\nCOMPARISON SECTION\n"
    calls.clear()
    reproduce(out, only=["basic_4"], progress=False, log=log)  # not selected: not run, not shown
    assert calls == [] and "COMPARISON SECTION" not in index.read_text()


class _InlinePool(ThreadPoolExecutor):
    """Stands in for the spawned process pool: one thread here (so the stand-in episodes are
    seen), recording how it was asked for."""

    made: ClassVar[list[tuple[int, str]]] = []

    def __init__(self, max_workers: int, mp_context) -> None:
        _InlinePool.made.append((max_workers, mp_context.get_start_method()))
        super().__init__(max_workers=1)


def test_two_or_more_jobs_with_workers_go_to_a_spawned_pool_with_a_line_each(
    tmp_path, folder, episodes, monkeypatch
):
    monkeypatch.setattr(reproduce_module, "ProcessPoolExecutor", _InlinePool)
    _InlinePool.made.clear()
    configs = thesis_experiments(folder)
    jobs = [reproduce_module._Job(c.name, tmp_path / c.name, c, {}) for c in configs]
    log = _Log()
    results = reproduce_module._run_jobs(jobs, 4, True, log)
    assert _InlinePool.made == [(2, "spawn")]  # no more workers than jobs
    assert set(results) == set(SCENARIOS)
    assert results["basic_4"]["policy"]["name"] == configs[0].policy.name
    assert all(kw["progress"] is False for _, _, kw in episodes.calls)  # workers draw no bars
    assert len(log) == 2
    for k, line in enumerate(log, start=1):
        assert re.fullmatch(rf"({'|'.join(SCENARIOS)}): done \({k} of 2, \d+ s\)", line), line
    reproduce_module._run_jobs(jobs, 2, False, log)
    assert _InlinePool.made[-1] == (2, "spawn") and len(log) == 4  # a line each, progress or not


def test_a_failing_job_in_the_pool_stops_the_reproduction_with_its_error(tmp_path, folder, monkeypatch):
    monkeypatch.setattr(reproduce_module, "ProcessPoolExecutor", _InlinePool)

    def broken(config, out, **kw):
        raise RuntimeError(f"{config.name} broke")

    monkeypatch.setattr(reproduce_module, "run_experiment", broken)
    jobs = [reproduce_module._Job(c.name, tmp_path / c.name, c, {}) for c in thesis_experiments(folder)]
    with pytest.raises(RuntimeError, match="broke"):
        reproduce_module._run_jobs(jobs, 2, False, _Log())


def test_progress_is_on_by_default(tmp_path, folder, episodes):
    log = _Log()
    reproduce(tmp_path / "out", only=["basic_4"], config_dir=folder, log=log)
    assert log[0] == "reproduce: 1 experiments to run, 0 up to date"
    assert episodes.calls[0][2]["progress"] is True
