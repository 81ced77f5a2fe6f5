"""``formation-env reproduce``: every thesis experiment, the estimator ablation, an index page.

Experiments are the scenarios in ``configs/thesis/`` (each run with the policy its config
names) and the ablation below, run on ``estimator_mismatch``. Each result directory is written
atomically; a directory with a ``metrics.json`` is complete and is skipped on the next call
(so an interrupted reproduction resumes) unless ``force``. ``index.md`` puts each experiment's
figures and metrics beside what the thesis reports.

The ablation separates the estimator from the anti-shake dead zone: with mismatched desired
distances, pure gradient control moves the disputed pair at a steady speed whatever the gain,
and the 0.02 m/s dead zone alone can mask that motion.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_env.config import CONFIG_DIR, ScenarioConfig, load_config
from formation_env.experiments.runner import run_experiment
from formation_env.util.atomic import make_directories, write_text_atomic

__all__ = ["ABLATION", "Ablation", "UnknownExperimentError", "reproduce", "thesis_experiments"]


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


def thesis_experiments() -> list[ScenarioConfig]:
    """The scenarios of ``configs/thesis/``, sorted by file name."""
    return [load_config(path) for path in sorted((CONFIG_DIR / "thesis").glob("*.yaml"))]


def _complete(directory: Path) -> dict[str, Any] | None:
    path = directory / "metrics.json"
    if path.is_file():
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            return None
    return None


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float):
        if abs(value) < 1e-12:
            return f"0{unit}"
        return f"{value:.{digits}g}{unit}"
    return f"{value}{unit}"


def _event_summary(metrics: dict[str, Any]) -> str:
    parts = []
    for event in metrics.get("events", []):
        if event["type"] not in ("spawn", "exit", "exit_done", "despawn", "approach", "join"):
            continue
        moved = ", ".join(f"{k} {_fmt(v, ' m', 2)}" for k, v in event.get("displacement", {}).items())
        parts.append(
            f"{event['type']} {event['agent']} at {event['time']:.0f} s: peak |e| on the neighbours' edges "
            f"{_fmt(event.get('peak_error_neighbors'), ' m')}, elsewhere {_fmt(event.get('peak_error_others'), ' m')}, "
            f"re-settled in {_fmt(event.get('resettling_time'), ' s')}; farthest moved: {moved}"
        )
    return "; ".join(parts) or "none"


def _initial_settling(metrics: dict[str, Any]) -> float | None:
    """Settling time before the first event (the whole run when there is none), s."""
    value = metrics.get("initial_settling_time")
    return metrics.get("settling_time") if value is None else value


def _resettling(metrics: dict[str, Any]) -> str:
    parts = [
        f"{e['type']} {e['agent'].replace('nexus_', '')}: {_fmt(e.get('resettling_time'), ' s')}"
        for e in metrics.get("events", [])
        if e["type"] in ("spawn", "exit_done", "despawn", "join")
    ]
    return ", ".join(parts) or "-"


def _index(experiments: list[tuple[ScenarioConfig, dict]], ablation: list[tuple[Ablation, dict]]) -> str:
    lines = [
        "# Thesis reproduction",
        "",
        "Generated by `formation-env reproduce`. Times are simulated seconds; errors are edge",
        "errors e_ij = |p_i - p_j| - mast_radius - d_i over the true sensing graph (m).",
        "",
        "| experiment | thesis reports | initial settling (0.05 m) | re-settling after events | steady RMS / max abs e | drift speed | min gap | collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for cfg, m in experiments:
        steady = m.get("steady_state", {})
        lines.append(
            f"| [{cfg.name}](#{cfg.name}) | {cfg.reproduces} | {_fmt(_initial_settling(m), ' s')} | "
            f"{_resettling(m)} | "
            f"{_fmt(steady.get('rms_error'), ' m')} / {_fmt(steady.get('max_abs_error'), ' m')} | "
            f"{_fmt(m.get('centroid', {}).get('drift_speed'), ' m/s')} | "
            f"{_fmt(m.get('separation', {}).get('min_gap'), ' m')} | {m.get('collisions', {}).get('total')} |"
        )
    lines += [
        "",
        "## Estimator ablation (estimator_mismatch)",
        "",
        "| variant | steady drift speed of the centroid | final max abs e | min gap |",
        "|---|---|---|---|",
    ]
    for ab, m in ablation:
        lines.append(
            f"| {ab.label} | {_fmt(m.get('centroid', {}).get('drift_speed'), ' m/s')} | "
            f"{_fmt(m.get('final_max_abs_error'), ' m')} | {_fmt(m.get('separation', {}).get('min_gap'), ' m')} |"
        )
    for cfg, m in experiments:
        lines += [
            "",
            f"## {cfg.name}",
            "",
            f"{cfg.description} Reproduces {cfg.reproduces}. Policy: `{m['policy']['name']}` "
            f"{json.dumps(m['policy']['options'])}. Events: {_event_summary(m)}.",
            "",
            f"![perceived errors]({cfg.name}/perceived_errors.png)",
            f"![velocities]({cfg.name}/velocities.png)",
            f"![trajectories]({cfg.name}/trajectories.png)",
            f"![animation]({cfg.name}/animation.gif)",
        ]
    return "\n".join(lines) + "\n"


def reproduce(
    out: Path, *, only: list[str] | None = None, force: bool = False, progress: bool = True
) -> Path:
    """Run what is missing under ``out`` and (re)write ``out/index.md``; returns its path.

    Args:
        out: result directory (created if missing).
        only: run just these experiments: scenario names of ``configs/thesis/``,
            ``ablation/<row>`` or ``ablation`` (every row); None = all. The index lists the
            complete results under ``out`` whether they ran now or before.
        force: re-run the selected experiments even where a complete result exists.
        progress: show progress bars on stderr.

    Raises:
        UnknownExperimentError: ``only`` names an experiment that does not exist (nothing is
            created or run).
        WriteError: ``out`` cannot be written.
    """
    configs = thesis_experiments()
    names = {c.name for c in configs} | {f"ablation/{a.name}" for a in ABLATION} | {"ablation"}
    unknown = sorted(set(only or ()) - names)
    if unknown:
        raise UnknownExperimentError(unknown, sorted(names))
    make_directories(out)
    experiments = []

    def wanted(name: str) -> bool:
        return not only or name in only or (name.startswith("ablation/") and "ablation" in only)

    for cfg in configs:
        target = out / cfg.name
        metrics = None if force and wanted(cfg.name) else _complete(target)
        if metrics is None and wanted(cfg.name):
            metrics = run_experiment(cfg, target, force=True, progress=progress)
        if metrics is not None:
            experiments.append((cfg, metrics))
    ablation = []
    mismatch = load_config("thesis/estimator_mismatch")
    for ab in ABLATION:
        target = out / "ablation" / ab.name
        metrics = None if force and wanted(f"ablation/{ab.name}") else _complete(target)
        if metrics is None and wanted(f"ablation/{ab.name}"):
            metrics = run_experiment(
                mismatch,
                target,
                policy=ab.policy,
                policy_options=ab.options,
                force=True,
                animate=False,
                progress=progress,
            )
        if metrics is not None:
            ablation.append((ab, metrics))
    index = out / "index.md"
    write_text_atomic(index, _index(experiments, ablation))
    return index
