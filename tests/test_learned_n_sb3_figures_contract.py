"""The figures the ``sb3`` backend hands the pipeline between rollouts, on stand-in models:
``rollout()`` (SB3's means over its last training episodes: the episodes' return and the
fraction that succeeded, NaN before the first) and ``counters()`` (a run with ``imitation``
adds its DAgger rounds, the last round's loss and the imitation budget; else nothing).

Truth: the docstrings of ``SB3Backend.rollout`` and ``SB3Backend.counters`` and the curve
module's ``rollout_return_mean`` / ``rollout_success_rate`` columns (SB3's
``rollout/ep_rew_mean`` and ``rollout/success_rate``); hand-worked means.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

from baselines.learned.sb3_backend import SB3Backend


def test_the_rollout_figures_are_the_means_of_the_last_training_episodes() -> None:
    backend = SB3Backend()
    backend.model = SimpleNamespace(
        ep_info_buffer=[{"r": 1.0, "l": 10}, {"r": 4.0, "l": 12}, {"r": -2.0, "l": 3}],
        ep_success_buffer=[True, False, True, True],
    )
    assert backend.rollout() == {"return_mean": 1.0, "success_rate": 0.75}


def test_the_rollout_figures_are_nan_before_the_first_episode() -> None:
    backend = SB3Backend()
    backend.model = SimpleNamespace(ep_info_buffer=[], ep_success_buffer=[])
    figures = backend.rollout()
    assert set(figures) == {"return_mean", "success_rate"}
    assert all(math.isnan(v) for v in figures.values())


def test_episodes_without_a_success_flag_leave_the_success_rate_nan() -> None:
    backend = SB3Backend()
    backend.model = SimpleNamespace(ep_info_buffer=[{"r": 2.0}])  # an env that reports no is_success
    figures = backend.rollout()
    assert figures["return_mean"] == 2.0 and math.isnan(figures["success_rate"])


def test_a_run_with_imitation_counts_its_dagger_rounds() -> None:
    backend = SB3Backend()
    backend.dagger = SimpleNamespace(round=3, losses=[0.5, 0.25, 0.125])
    backend.imitation_steps = 96
    assert backend.counters() == {"imitation_rounds": 3, "imitation_mse": [0.125], "imitation_steps": 96}
    backend.dagger = SimpleNamespace(round=0, losses=[])
    assert backend.counters()["imitation_mse"] == []  # no round fitted yet


def test_a_run_without_imitation_adds_no_counters() -> None:
    backend = SB3Backend()
    assert backend.counters() == {}
    backend.dagger = None
    assert backend.counters() == {}
