"""``formation-env reproduce``: every thesis experiment, the estimator ablation, an index page.

Experiments are the scenarios in ``configs/thesis/`` (each run with the policy its config
names) and the ablation below, run on ``estimator_mismatch``. Each result directory is written
atomically with its input key (``key.json``, :mod:`formation_env.experiments.keys`). On the next
call an experiment whose result is complete and up to date is skipped (so an interrupted
reproduction resumes), and one whose config, policy, seed or code changed runs again, with one
line on stderr saying why::

    basic_4: config changed since the last run; running again

``force`` reruns the selected experiments whatever their state. A result that is out of date
but not selected by ``only`` stays in the index, marked out of date.

``index.md`` (:mod:`formation_env.experiments.report`) puts each experiment's metrics beside
what the thesis reports.

The **learned-vs-controller comparison** (:data:`COMPARISON`) is a small benchmark sweep
(:mod:`formation_env.experiments.benchmark`) of the shipped models against the thesis
controller on the addition and extraction scenarios, ideal and lab, written to
``learned_vs_controller/`` (its ``summary.md``, ``cells.csv``, figures) and summarized in
``index.md``; it resumes cell by cell like any sweep. Without the ``train`` extra (no torch)
it is skipped and the index says so.

The ablation separates the estimator from the anti-shake dead zone: with mismatched desired
distances, pure gradient control moves the disputed pair at a steady speed whatever the gain,
and the 0.02 m/s dead zone alone can mask that motion.
"""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_env.config import CONFIG_DIR, ScenarioConfig, load_config
from formation_env.experiments.benchmark import (
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
    run_sweep,
)
from formation_env.experiments.benchmark.report import comparison_section
from formation_env.experiments.progress import Milestones, bars_shown
from formation_env.experiments.report import render_index
from formation_env.experiments.runner import existing_result, experiment_key, run_experiment
from formation_env.util.atomic import make_directories, write_text_atomic

__all__ = ["ABLATION", "Ablation", "UnknownExperimentError", "reproduce", "thesis_experiments"]

#: The scenario the ablation runs on.
ABLATION_SCENARIO = "estimator_mismatch"
#: Name of the learned-vs-controller comparison (its folder and its ``--only`` name).
COMPARISON_NAME = "learned_vs_controller"
#: The comparison sweep: ``formation-env benchmark`` arguments.
COMPARISON = {
    "policies": "thesis,learned:join_near@learner+thesis,learned:formation",
    "scenarios": "thesis/addition,thesis/addition_lab,thesis/extraction,thesis/extraction_lab",
    "seeds": "0-2",
}


class UnknownExperimentError(ValueError):
    """``only`` names experiments that do not exist.

    Attributes:
        unknown: the names that are not experiments, sorted.
        known: every name ``only`` accepts, sorted (``"ablation"`` selects the whole ablation).
    """

    def __init__(self, unknown: list[str], known: list[str]) -> None:
        self.unknown = unknown
        self.known = known
        super().__init__(f"only: unknown experiment names {unknown}; known: {known}")


@dataclass(frozen=True)
class Ablation:
    """One row of the estimator ablation: a policy (and options) on ``estimator_mismatch``."""

    name: str
    label: str
    policy: str
    options: dict[str, Any] = field(default_factory=dict)


ABLATION: tuple[Ablation, ...] = (
    Ablation("none_deadzone", "no estimator, dead zone on", "thesis", {"v_min": 0.02}),
    Ablation("none_nodeadzone", "no estimator, dead zone off", "thesis", {"v_min": 0.0}),
    Ablation(
        "appendix_deadzone",
        "appendix estimator (c2 = 2.9), dead zone on",
        "thesis-estimator",
        {"estimator": "appendix", "c2": 2.9, "v_min": 0.02},
    ),
    Ablation(
        "appendix_nodeadzone",
        "appendix estimator (c2 = 2.9), dead zone off",
        "thesis-estimator",
        {"estimator": "appendix", "c2": 2.9, "v_min": 0.0},
    ),
    Ablation(
        "corrected_deadzone",
        "corrected estimator (c2 = c = 0.5), dead zone on",
        "thesis-estimator",
        {"estimator": "corrected", "c2": 0.5, "v_min": 0.02},
    ),
    Ablation(
        "corrected_nodeadzone",
        "corrected estimator (c2 = c = 0.5), dead zone off",
        "thesis-estimator",
        {"estimator": "corrected", "c2": 0.5, "v_min": 0.0},
    ),
    Ablation(
        "corrected_c2_2.9_nodeadzone",
        "corrected estimator (c2 = 2.9), dead zone off",
        "thesis-estimator",
        {"estimator": "corrected", "c2": 2.9, "v_min": 0.0},
    ),
)


def thesis_experiments(folder: Path | None = None) -> list[ScenarioConfig]:
    """The scenarios of ``folder`` (default ``configs/thesis/``), sorted by file name."""
    folder = CONFIG_DIR / "thesis" if folder is None else Path(folder)
    return [load_config(path) for path in sorted(folder.glob("*.yaml"))]


# ---------------------------------------------------------------------- running
def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class _Job:
    """One experiment of a reproduction: where it goes and how :func:`run_experiment` runs it."""

    label: str
    target: Path
    config: ScenarioConfig
    run: dict[str, Any]


def _decide(
    job: _Job, *, wanted: bool, force: bool, log: Callable[[str], None], stale: dict[str, str]
) -> tuple[bool, dict[str, Any] | None]:
    """``(run it, metrics to use if not)`` for ``job``: reused when up to date, run when
    selected and needed. An out-of-date result that is not selected is kept and noted in
    ``stale``; a job with no result that is not selected gives ``(False, None)``."""
    options = {k: job.run[k] for k in ("policy", "policy_options") if k in job.run}
    metrics, status = existing_result(job.target, experiment_key(job.config, **options))
    if wanted and (force or not status.up_to_date):
        if metrics is not None and not force:
            log(f"{job.label}: {status.reason}; running again")
        return True, None
    if metrics is not None and not status.up_to_date:
        log(f"{job.label}: {status.reason}; not selected, so index.md marks it out of date")
        stale[job.label] = status.reason
    return False, metrics


def _run_job(job: _Job, progress: bool) -> dict[str, Any]:
    """Run ``job`` (what a worker process calls); returns its metrics."""
    return run_experiment(job.config, job.target, force=True, progress=progress, **job.run)


def _run_jobs(jobs: list[_Job], workers: int, progress: bool, log: Callable[[str], None]) -> dict[str, Any]:
    """Metrics of each job by label: here one after the other (``workers <= 1``), else in
    ``workers`` spawned processes, each experiment whole in one of them (so results do not
    depend on ``workers``). Each finished experiment is one line on ``log``
    (``basic_4: done (1 of 8, 14 s)``) with workers, and here too when progress is on but no
    bar is drawn (stderr is not a terminal)."""
    lines = Milestones(len(jobs), log)
    if workers <= 1 or len(jobs) <= 1:
        results = {}
        for job in jobs:
            results[job.label] = _run_job(job, progress)
            if progress and not bars_shown():
                lines.done(job.label)
        return results
    results: dict[str, Any] = {}
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context) as pool:
        pending = {pool.submit(_run_job, job, False): job for job in jobs}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    job = pending.pop(future)
                    results[job.label] = future.result()
                    lines.done(job.label)
        except BaseException:
            for future in pending:
                future.cancel()
            raise
    return results


def reproduce(
    out: Path,
    *,
    only: list[str] | None = None,
    force: bool = False,
    progress: bool = True,
    config_dir: Path | None = None,
    log: Callable[[str], None] = _stderr,
    workers: int = 1,
) -> Path:
    """Run what is missing or out of date under ``out`` and (re)write ``out/index.md``.

    Args:
        out: result directory (created if missing).
        only: run just these experiments: scenario names of ``configs/thesis/``,
            ``ablation/<row>`` or ``ablation`` (every row); None = all. The index lists the
            complete results under ``out`` whether they ran now or before (out-of-date ones
            marked so).
        force: re-run the selected experiments even where an up-to-date result exists.
        progress: show progress bars on stderr, or, when it is not a terminal, one line per
            finished experiment and a line per tenth of the comparison's cells on ``log``.
        config_dir: folder of the experiment YAML files; default ``configs/thesis/``. The
            ablation runs when it holds ``estimator_mismatch``.
        log: where the one-line notes on out-of-date results go (default: stderr).
        workers: experiments run at once, each in its own spawned process (1: all here, one
            after the other); the results do not depend on it. The comparison sweep runs
            after them with as many worker processes.

    Returns:
        The path of ``index.md``.

    Raises:
        UnknownExperimentError: ``only`` names an experiment that does not exist (nothing is
            created or run).
        WriteError: ``out`` cannot be written.
    """
    configs = thesis_experiments(config_dir)
    mismatch = next((c for c in configs if c.name == ABLATION_SCENARIO), None)
    names = {c.name for c in configs}
    if mismatch is not None:
        names |= {f"ablation/{a.name}" for a in ABLATION} | {"ablation"}
    if config_dir is None:
        names.add(COMPARISON_NAME)
    unknown = sorted(set(only or ()) - names)
    if unknown:
        raise UnknownExperimentError(unknown, sorted(names))
    make_directories(out)

    def wanted(name: str) -> bool:
        return not only or name in only or (name.startswith("ablation/") and "ablation" in only)

    stale: dict[str, str] = {}
    jobs = [_Job(cfg.name, out / cfg.name, cfg, {}) for cfg in configs]
    for ab in ABLATION if mismatch is not None else ():
        run = {"policy": ab.policy, "policy_options": ab.options, "animate": False}
        jobs.append(_Job(f"ablation/{ab.name}", out / "ablation" / ab.name, mismatch, run))
    metrics_of: dict[str, Any] = {}
    to_run = []
    for job in jobs:
        needed, metrics = _decide(job, wanted=wanted(job.label), force=force, log=log, stale=stale)
        if needed:
            to_run.append(job)
        elif metrics is not None:
            metrics_of[job.label] = metrics
    if to_run and progress and not bars_shown():
        log(f"reproduce: {len(to_run)} experiments to run, {len(metrics_of)} up to date")
    metrics_of.update(_run_jobs(to_run, workers, progress, log))
    experiments = [(cfg, metrics_of[cfg.name]) for cfg in configs if cfg.name in metrics_of]
    ablation = [
        (ab, metrics_of[f"ablation/{ab.name}"])
        for ab in (ABLATION if mismatch is not None else ())
        if f"ablation/{ab.name}" in metrics_of
    ]
    index = out / "index.md"
    text = render_index(
        [(cfg, m, stale.get(cfg.name)) for cfg, m in experiments],
        [(ab.label, m, stale.get(f"ablation/{ab.name}")) for ab, m in ablation],
        ABLATION_SCENARIO,
    )
    if config_dir is None and wanted(COMPARISON_NAME):
        text += "\n" + _comparison(
            out / COMPARISON_NAME, force=force, progress=progress, log=log, jobs=workers
        )
    write_text_atomic(index, text)
    return index


def _shown(path: Path) -> str:
    """``path`` as a command typed in the current folder would name it: relative to it when
    inside it, else absolute."""
    absolute = path.resolve()
    try:
        return absolute.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(absolute)


def _comparison(out: Path, *, force: bool, progress: bool, log: Callable[[str], None], jobs: int) -> str:
    """Run (or resume) the comparison sweep; its section of ``index.md``."""
    command = "formation-env benchmark " + " ".join(f"--{k} {v}" for k, v in COMPARISON.items())
    plan = SweepPlan(
        parse_policies(COMPARISON["policies"]),
        parse_scenarios(COMPARISON["scenarios"]),
        parse_seeds(COMPARISON["seeds"]),
    )
    command += f" --out {_shown(out)}"  # runnable from where reproduce was run
    try:
        result = run_sweep(
            plan,
            out,
            jobs=jobs,
            force=force,
            progress=progress,
            command=command,
            log=log if progress else None,
        )
    except ValueError as exc:  # the shipped models need the 'train' extra (torch)
        log(f"{COMPARISON_NAME}: skipped: {exc}")
        return f"## Learned policies vs the thesis controller\n\nSkipped: {exc}\n"
    if progress and not bars_shown():
        log(
            f"{COMPARISON_NAME}: done ({result.total} cells, {result.ran} run, {result.reused} reused, "
            f"{result.wall_time:.0f} s)"
        )
    return comparison_section(result.out / "summary.csv", command)
