"""Run a sweep: every cell of a plan, in parallel worker processes, resumable, then the outputs.

:func:`run_sweep` does, in order:

1. **Check** (nothing is written yet): every policy is built once on every scenario from a
   detached view (:func:`~formation_env.experiments.benchmark.cells.build_policy`), so an
   unknown name, a bad option or an unreadable model stops the sweep with a ``ValueError``
   naming it; a policy that fails on some scenarios only (a role the scenario lacks) does not
   apply there (:func:`check_plan`); every cell's input key is computed
   (:func:`formation_env.experiments.keys.result_key`: resolved config, policy spec and
   options, model file hashes, seed, the code of the env and of the policy's package).
2. **Resume**: a cell whose file ``cells/<policy>/<scenario>/<seed>.json`` holds a row with
   the same key is reused; one with another key (the code, the config or a model changed) runs
   again. ``force`` runs every cell. Temporary files a killed sweep was writing
   (``cells/<policy>/<scenario>/.<seed>.json.*.tmp``, never read as results) are removed,
   so one output folder takes one sweep at a time.
3. **Run** the missing cells: in this process for ``jobs == 1``, else in ``jobs`` worker
   processes (``spawn``). Each finished cell is written at once, atomically, by this process,
   so a killed sweep loses only the cells in flight. A cell depends only on its inputs, so
   the outputs are identical for any ``jobs`` and any finishing order.
4. **Write** ``sweep.json`` (the plan and the command), ``cells.csv``, ``summary.csv``,
   ``summary.md`` and ``figures/`` (:mod:`~formation_env.experiments.benchmark.report`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing
import os
import re
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_env.env import FormationParallelEnv
from formation_env.experiments.benchmark.cells import ROW_FIELDS, Cell, build_policy, run_cell
from formation_env.experiments.benchmark.plan import SweepPlan
from formation_env.experiments.benchmark.report import write_outputs
from formation_env.experiments.keys import ResultKey, result_key
from formation_env.experiments.progress import Milestones, bars_shown
from formation_env.util.atomic import make_directories, write_text_atomic

__all__ = [
    "CELLS_FOLDER",
    "SweepResult",
    "cell_path",
    "check_plan",
    "plan_cells",
    "read_cell",
    "remove_leftover_temporaries",
    "run_local",
    "run_sweep",
    "timed_cell",
]

#: Folder of the per-cell files inside a sweep's output.
CELLS_FOLDER = "cells"
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        out: the output folder.
        total: cells to run or reuse (the plan's, less those that do not apply); ran: cells computed now; reused: cells read back;
            stale: reused files that were out of date and ran again (counted in ``ran``).
        wall_time: s, the whole call; paths: ``{name: path}`` of the outputs.
    """

    out: Path
    total: int
    ran: int = 0
    reused: int = 0
    stale: int = 0
    wall_time: float = 0.0
    paths: dict[str, Path] = field(default_factory=dict)
    #: ``{(policy, scenario): reason}`` of the pairs that do not apply (no cells).
    skipped: dict[tuple[str, str], str] = field(default_factory=dict)


def _slug(text: str) -> str:
    """A file-name-safe, unique folder name for a policy label or scenario name."""
    readable = _SAFE.sub("_", text).strip("_")[:48] or "policy"
    if readable == text:
        return text
    return f"{readable}-{hashlib.sha256(text.encode('utf-8')).hexdigest()[:8]}"


def cell_path(out: Path, cell: Cell) -> Path:
    """``out/cells/<policy>/<scenario>/<seed>.json``."""
    return Path(out) / CELLS_FOLDER / _slug(cell.policy) / _slug(cell.scenario) / f"{cell.seed}.json"


def check_plan(plan: SweepPlan) -> dict[tuple[str, str], str]:
    """Build every policy on every scenario once (nothing runs); the pairs that do not apply.

    A policy that cannot be built on *any* scenario of the plan (an unknown name, bad options,
    a model that cannot be read) is an error. One that fails only on some scenarios (a role
    mapping on a scenario without ``policy.learner``, the estimator on robots with different
    headings) does not apply there: those cells are not run and the summary says why.

    Returns:
        ``{(policy label, scenario name): reason}`` of the pairs that do not apply.

    Raises:
        ValueError: one line naming the policy and the problem.
    """
    skipped: dict[tuple[str, str], str] = {}
    for entry in plan.policies:
        problems = {}
        for scenario in plan.scenarios:
            spec, options = entry.resolved(scenario.config)
            env = FormationParallelEnv(scenario.config, num_threads=1)
            try:
                build_policy(spec, options, env)
            except ValueError as exc:
                problems[scenario.name] = str(exc).replace("\n", "; ")
            finally:
                env.close()
        if len(problems) == len(plan.scenarios):
            name, text = next(iter(problems.items()))
            where = "" if len(plan.scenarios) > 1 or name in text else f" (scenario {name})"
            raise ValueError(f"--policies: {entry.label}: {text}{where}")
        skipped.update({(entry.label, name): text for name, text in problems.items()})
    return skipped


def _skipped_lines(skipped: dict[tuple[str, str], str]) -> list[str]:
    """One line per (policy, reason): ``P does not apply to 3 scenarios (a, b, c): reason``."""
    groups: dict[tuple[str, str], list[str]] = {}
    for (policy, scenario), reason in skipped.items():
        groups.setdefault((policy, reason.replace(scenario, "SCENARIO")), []).append(scenario)
    lines = []
    for (policy, reason), names in groups.items():
        where = names[0] if len(names) == 1 else f"{len(names)} scenarios ({', '.join(names)})"
        text = (
            reason.replace("SCENARIO", names[0])
            if len(names) == 1
            else reason.replace("scenario SCENARIO", "the scenario")
        )
        lines.append(f"{policy} does not apply to {where}, not run: {text}")
    return lines


def plan_cells(plan: SweepPlan, skipped: dict[tuple[str, str], str] | None = None) -> list[Cell]:
    """Every cell of ``plan`` with its input key, in sweep order (policy, scenario, seed),
    leaving out the ``skipped`` (policy, scenario) pairs."""
    cells = []
    for entry in plan.policies:
        for scenario in plan.scenarios:
            if skipped and (entry.label, scenario.name) in skipped:
                continue
            spec, options = entry.resolved(scenario.config)
            # the scenario, code and model files are hashed once per pair; only the seed varies
            pair = result_key(scenario.config, spec, options, None)
            for seed in plan.seeds:
                key = ResultKey.of({**pair.parts, "seed": int(seed)}).digest
                cells.append(Cell(entry.label, spec, options, scenario.name, scenario.config, seed, key))
    return cells


def read_cell(path: Path) -> dict[str, Any] | None:
    """The stored record ``{"key", "row", "wall_time"}`` of a cell file; None if unreadable."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    row = record.get("row") if isinstance(record, dict) else None
    if not isinstance(row, dict) or any(f not in row for f in ROW_FIELDS):
        return None
    return record


def remove_leftover_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary cell files interrupted writes left in ``folder``; returns them.

    :func:`~formation_env.util.atomic.atomic_path` writes ``<seed>.json`` through
    ``.<seed>.json.<random>.tmp`` beside it and removes that file on any error it sees; a
    SIGKILL or a power cut leaves it behind. Such a file is never read as a result (only
    ``<seed>.json`` is), so removing it is tidiness, not correctness.
    """
    removed = []
    for leftover in sorted(Path(folder).glob(".*.json.*.tmp")):
        with contextlib.suppress(FileNotFoundError):
            leftover.unlink()
            removed.append(leftover)
    return removed


def _write_cell(out: Path, cell: Cell, row: dict[str, Any], wall_time: float) -> None:
    record = {"key": cell.key, "row": row, "wall_time": round(wall_time, 3)}
    write_text_atomic(cell_path(out, cell), json.dumps(record, indent=1, allow_nan=False) + "\n")


def timed_cell(cell: Cell) -> tuple[dict[str, Any], float]:
    """(row, wall time in s) of one cell (what a worker runs)."""
    start = time.perf_counter()
    row = run_cell(cell)
    return row, time.perf_counter() - start


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: leave as soon as the sweep's process ``parent`` is gone.

    A killed sweep (SIGTERM, SIGKILL) runs no clean-up, and its workers would wait forever on
    the task queue, whose pipe each of them holds open; a daemon thread checks once a second
    whether the worker was handed to another parent and ends it then.
    """

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-sweep", daemon=True).start()


def run_local(cells: list[Cell], jobs: int, on_done: Callable[[Cell, dict[str, Any], float], None]) -> None:
    """Run ``cells`` here (``jobs == 1``) or in ``jobs`` spawned worker processes, which end
    within about a second when this process dies; call ``on_done(cell, row, wall_time)`` in
    this process as each one finishes."""
    if jobs <= 1 or len(cells) <= 1:
        for cell in cells:
            on_done(cell, *timed_cell(cell))
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(cells)),
        mp_context=context,
        initializer=_exit_with_parent,
        initargs=(os.getpid(),),
    ) as pool:
        pending: dict[Future, Cell] = {pool.submit(timed_cell, cell): cell for cell in cells}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    cell = pending.pop(future)
                    on_done(cell, *future.result())
        except BaseException:
            for future in pending:
                future.cancel()
            raise


def _progress(total: int, enabled: bool) -> Any:
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc="benchmark", unit="cell", disable=None if enabled else True, leave=True)


Runner = Callable[[list[Cell], Callable[[Cell, dict[str, Any], float], None]], None]


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    jobs: int | None = None,
    force: bool = False,
    progress: bool = True,
    command: str | None = None,
    figures: bool = True,
    runner: Runner | None = None,
    log: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run ``plan`` into ``out`` (module docstring).

    Args:
        plan: the cells.
        out: output folder (created after the check).
        jobs: worker processes; None = the machine's core count.
        force: run every cell, even those with an up-to-date file.
        progress: a progress bar on stderr when it is a terminal, else (with ``log``) a line
            per tenth of the cells run (:class:`~formation_env.experiments.progress.Milestones`).
        command: the command line to print in ``summary.md``.
        figures: also write ``figures/`` (needs matplotlib).
        runner: runs the missing cells instead of :func:`run_local`
            (``runner(cells, on_done)``; the Ray backend).
        log: where to say how many cells are reused and stale (one line each).

    Raises:
        ValueError: a policy that cannot be built on a scenario (nothing is written).
        WriteError: ``out`` cannot be written.
    """
    start = time.perf_counter()
    skipped = check_plan(plan)
    cells = plan_cells(plan, skipped)
    out = Path(out)
    make_directories(out, out)
    result = SweepResult(out, len(cells), skipped=skipped)
    if log is not None:
        for line in _skipped_lines(skipped):
            log(line)
    rows: dict[tuple[str, str, int], dict[str, Any]] = {}
    missing = []
    for cell in cells:
        record = None if force else read_cell(cell_path(out, cell))
        if record is not None and record.get("key") == cell.key:
            rows[(cell.policy, cell.scenario, cell.seed)] = record["row"]
            result.reused += 1
        else:
            result.stale += record is not None
            missing.append(cell)
    for folder in sorted({cell_path(out, cell).parent for cell in cells}):
        remove_leftover_temporaries(folder)
    if log is not None and result.reused:
        log(f"{result.reused} of {len(cells)} cells up to date, reused")
    if log is not None and result.stale:
        log(f"{result.stale} cells out of date (config, policy, model, seed or code changed); running again")
    plan_text = _sweep_json(plan, command, skipped)
    if _read_text(out / "sweep.json") != plan_text:  # an unchanged plan is not rewritten
        write_text_atomic(out / "sweep.json", plan_text)
    bar = _progress(len(missing), progress)
    # no bar on a log or in CI: a line per tenth of the cells instead
    lines = (
        Milestones(len(missing), log, unit="cells", what="benchmark")
        if log and progress and not bars_shown()
        else None
    )

    def on_done(cell: Cell, row: dict[str, Any], wall_time: float) -> None:
        _write_cell(out, cell, row, wall_time)
        rows[(cell.policy, cell.scenario, cell.seed)] = row
        result.ran += 1
        if bar is not None:
            bar.update(1)
        if lines is not None:
            lines.done()

    try:
        if missing:
            if runner is not None:
                runner(missing, on_done)
            else:
                run_local(missing, jobs or os.cpu_count() or 1, on_done)
    finally:
        if bar is not None:
            bar.close()
    result.paths = write_outputs(
        out,
        list(rows.values()),
        [p.label for p in plan.policies],
        [s.name for s in plan.scenarios],
        plan.seeds,
        command=command,
        figures=figures,
        skipped=skipped,
    )
    result.wall_time = time.perf_counter() - start
    return result


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def _sweep_json(plan: SweepPlan, command: str | None, skipped: dict[tuple[str, str], str]) -> str:
    return (
        json.dumps(
            {
                "command": command,
                "policies": [{"label": p.label, "spec": p.base, "options": p.options} for p in plan.policies],
                "scenarios": [{"name": s.name, "source": s.source} for s in plan.scenarios],
                "seeds": list(plan.seeds),
                "not_applicable": [
                    {"policy": p, "scenario": s, "reason": r} for (p, s), r in skipped.items()
                ],
            },
            indent=2,
        )
        + "\n"
    )
