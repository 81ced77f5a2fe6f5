"""Benchmark sweeps: controllers side by side on the same scenarios and seeds, with intervals.

``formation-env benchmark --policies SPEC[,SPEC...] --scenarios PATH|DIR[,...] --seeds 0-19
--out runs/bench [--jobs N] [--force]`` runs every (policy, scenario, seed) **cell** and writes
``cells.csv``, ``summary.csv``, ``summary.md`` and ``figures/`` into ``--out``.

==================================  ==============================================================
module                              contents
==================================  ==============================================================
``benchmark.plan``                  :class:`SweepPlan`: parsing ``--policies``, ``--scenarios``,
                                    ``--seeds``
``benchmark.sandbox``               :class:`PolicyEnvView`: what a policy may read of the env
``benchmark.cells``                 :func:`run_cell`: one episode and its row of metrics
``benchmark.stats``                 bootstrap and Wilson intervals, deterministic
``benchmark.report``                the CSVs, ``summary.md`` and the figures
``benchmark.sweep``                 :func:`run_sweep`: check, resume, run in parallel, write
==================================  ==============================================================

Policies see observations only: a factory gets a detached :class:`PolicyEnvView` (the sensor
spec, control period, action bound, each robot's desired distance; no env, world or layout),
and ``act`` gets fresh copies of the scans, nothing else.
"""

from formation_env.experiments.benchmark.cells import METRICS, ROW_FIELDS, Cell, run_cell
from formation_env.experiments.benchmark.plan import (
    SCENARIO_POLICY,
    PlanError,
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
)
from formation_env.experiments.benchmark.sandbox import PolicyEnvView
from formation_env.experiments.benchmark.sweep import SweepResult, run_sweep

__all__ = [
    "METRICS",
    "ROW_FIELDS",
    "SCENARIO_POLICY",
    "Cell",
    "PlanError",
    "PolicyEnvView",
    "SweepPlan",
    "SweepResult",
    "parse_policies",
    "parse_scenarios",
    "parse_seeds",
    "run_cell",
    "run_sweep",
]
