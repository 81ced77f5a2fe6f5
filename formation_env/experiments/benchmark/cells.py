"""One cell of a sweep: one policy on one scenario with one seed, and the row it yields.

:func:`run_cell` builds the env (one LIDAR thread: cells run side by side), builds the policy
from a :class:`~formation_env.experiments.benchmark.sandbox.PolicyEnvView`, runs the episode
handing the policy its scans only, computes the reproduction metrics
(:func:`formation_env.analysis.metrics.compute_metrics`) and reduces them to one flat
:data:`ROW_FIELDS` row. A cell depends on nothing but its inputs: the episode is seeded by the
cell's seed (``env.reset(seed)``, ``policy.reset(seed)``) and torch, when a model runs, uses one
thread, so a cell gives the same row in any process and in any order.

Row fields (``docs/metrics.md``, "Benchmark cells", defines each):

* ``policy``, ``scenario``, ``seed``, ``key`` (the cell's input hash,
  :func:`formation_env.experiments.keys.result_key`);
* ``success`` (1/0): every scheduled event happened, the final sensing graph is rigid, the
  last 10 s stay within 0.05 m on every counted edge, and no robot collided;
* ``settling_time`` (s), ``steady_rms_error``, ``steady_max_abs_error``,
  ``final_max_abs_error`` (m), ``drift_speed`` (m/s), ``effort`` (m^2/s),
  ``collisions`` (collision onsets), ``min_gap`` (m, closest body-to-body gap);
* ``events``, ``events_missed`` (scheduled but not executed), ``events_resettled``,
  ``resettling_time`` (s, mean over the re-settled events), and the disturbance an event
  causes: ``peak_displacement`` (m, the farthest any other robot under policy control at the
  event moved during the event's window) and ``peak_edge_error`` (m, the largest ``|e|`` on the other robots' edges then).

Undefined values are empty (None).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from formation_env.analysis.metrics import compute_metrics
from formation_env.config import ScenarioConfig
from formation_env.env import FormationParallelEnv
from formation_env.experiments.benchmark.sandbox import PolicyEnvView, observations_only
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy

__all__ = ["METRICS", "ROW_FIELDS", "Cell", "ObservationOnlyPolicy", "build_policy", "cell_row", "run_cell"]

#: The per-cell numbers (aggregated by the summary), in output order.
METRICS = (
    "success",
    "settling_time",
    "steady_rms_error",
    "steady_max_abs_error",
    "final_max_abs_error",
    "collisions",
    "min_gap",
    "drift_speed",
    "effort",
    "events",
    "events_missed",
    "events_resettled",
    "resettling_time",
    "peak_displacement",
    "peak_edge_error",
)
#: Columns of ``cells.csv``.
ROW_FIELDS = ("policy", "scenario", "seed", "key", *METRICS)
#: Tolerance of the success rule and of settling, m (the thesis's).
TOLERANCE = 0.05


@dataclass(frozen=True)
class Cell:
    """Inputs of one cell (picklable: it travels to worker processes).

    Attributes:
        policy: the policy's label (the spec as the user gave it).
        spec, options: the policy spec and options it runs with on this scenario.
        scenario: the scenario's name; ``config`` its resolved config.
        seed: the episode seed.
        key: SHA-256 hex of the cell's inputs.
    """

    policy: str
    spec: str
    options: dict[str, Any]
    scenario: str
    config: ScenarioConfig
    seed: int
    key: str


class ObservationOnlyPolicy:
    """Passes a policy fresh copies of the scans and nothing else (``act`` takes nothing more);
    exposes the wrapped policy's perception record (``last_perception``, ``last_errors``) to the
    recorder only."""

    def __init__(self, policy: Any) -> None:
        self._policy = policy

    def reset(self, seed: int | None = None) -> None:
        self._policy.reset(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return self._policy.act(observations_only(observations))

    @property
    def last_perception(self) -> Any:
        return getattr(self._policy, "last_perception", {})

    @property
    def last_errors(self) -> Any:
        return getattr(self._policy, "last_errors", {})


def build_policy(spec: str, options: dict[str, Any], env: FormationParallelEnv) -> ObservationOnlyPolicy:
    """The policy ``spec`` with ``options``, built from a detached view of ``env``.

    Raises:
        ValueError: as :func:`formation_env.policies.make_policy`; options the policy does not
            take are a ValueError too (naming the policy and the options).
    """
    try:
        policy = make_policy(spec, PolicyEnvView(env), **options)
    except TypeError as exc:
        raise ValueError(f"policy {spec!r}: bad options {options}: {exc}") from None
    return ObservationOnlyPolicy(policy)


def _single_thread_torch() -> None:
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != 1:
        torch.set_num_threads(1)


def _number(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _max(values: list[Any]) -> float | None:
    finite = [v for v in (_number(x) for x in values) if v is not None]
    return max(finite) if finite else None


def cell_row(metrics: dict[str, Any]) -> dict[str, Any]:
    """The :data:`METRICS` of one episode's ``compute_metrics`` dict (module docstring)."""
    steady = metrics.get("steady_state") or {}
    events = [e for e in metrics.get("events") or [] if isinstance(e, dict)]
    executed = [e for e in events if e.get("executed", True)]
    times = [_number(e.get("resettling_time")) for e in executed]
    resettled = [t for t in times if t is not None]
    displacement = [max((e.get("formation_max_displacement") or {}).values(), default=None) for e in executed]
    edge = [
        _max([e.get("peak_abs_error_neighbor_edges"), e.get("peak_abs_error_remote_edges")]) for e in executed
    ]
    collisions = int((metrics.get("collisions") or {}).get("total") or 0)
    steady_max = _number(steady.get("max_abs_error"))
    rigid = bool((metrics.get("rigidity") or {}).get("rigid"))
    missed = len(events) - len(executed)
    success = missed == 0 and rigid and collisions == 0 and steady_max is not None and steady_max <= TOLERANCE
    return {
        "success": int(success),
        "settling_time": _number(metrics.get("settling_time")),
        "steady_rms_error": _number(steady.get("rms_error")),
        "steady_max_abs_error": steady_max,
        "final_max_abs_error": _number(metrics.get("final_max_abs_error")),
        "collisions": collisions,
        "min_gap": _number((metrics.get("separation") or {}).get("min_gap")),
        "drift_speed": _number((metrics.get("centroid") or {}).get("drift_speed")),
        "effort": _number((metrics.get("effort") or {}).get("total")),
        "events": len(executed),
        "events_missed": missed,
        "events_resettled": len(resettled),
        "resettling_time": float(np.mean(resettled)) if resettled else None,
        "peak_displacement": _max(displacement),
        "peak_edge_error": _max(edge),
    }


def run_cell(cell: Cell) -> dict[str, Any]:
    """Run ``cell``; its :data:`ROW_FIELDS` row."""
    env = FormationParallelEnv(cell.config, num_threads=1)
    try:
        policy = build_policy(cell.spec, cell.options, env)
        _single_thread_torch()
        recording = run_episode(env, policy, cell.seed, perception=False)
    finally:
        env.close()
    row = {"policy": cell.policy, "scenario": cell.scenario, "seed": cell.seed, "key": cell.key}
    row.update(cell_row(compute_metrics(recording)))
    return row
