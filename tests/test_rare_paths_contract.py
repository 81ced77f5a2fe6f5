"""Paths the rest of the suite never takes, each pinned by what its docstring promises.

A missing distribution's version (``"unknown"``); simulated time on the grid without a given
precision; the SB3 adapters' ``get_images`` (no render modes: one ``None`` per env); the paired
table's dash entries; progress bars without tqdm; the lazy ``baselines.learned`` namespace's
unknown names; training seeds that must avoid ranges; the features-extractor description of an
unknown extractor; a learner's action scale without ``action.scale``.
"""

from __future__ import annotations

import importlib.metadata
import re
import sys

import numpy as np
import pytest

import baselines.learned
from baselines.learned.config import load_train_config, resolve, training_seed
from baselines.learned.extractors import extractor_kwargs
from formation_env.experiments.benchmark.report import _paired_text
from formation_env.experiments.keys import _version
from formation_env.experiments.progress import RunProgress
from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.integrations.sb3_learner import make_learner_vec_env
from formation_env.sim.clock import grid_time


def test_a_distribution_that_is_not_installed_has_version_unknown():
    assert _version("no-such-distribution-formation-env") == "unknown"
    assert _version("numpy") == importlib.metadata.version("numpy")


@pytest.mark.parametrize(
    ("steps", "dt", "seconds"), [(3, 0.1, 0.3), (7, 0.05, 0.35), (1, 0.001, 0.001), (10**6, 0.1, 100000.0)]
)
def test_grid_time_rounds_to_the_periods_own_precision_by_default(steps, dt, seconds):
    assert grid_time(steps, dt) == seconds  # 3 * 0.1 is 0.30000000000000004 unrounded
    assert grid_time(steps, dt) == grid_time(steps, dt, decimals=len(str(dt).split(".")[1]))


def test_grid_time_of_no_step_is_positive_zero():
    assert str(grid_time(0, 0.1)) == "0.0" and str(grid_time(-0, 0.25)) == "0.0"


def test_the_sb3_adapters_have_one_empty_image_per_env():
    plain = SB3VecEnv("basic_4", num_worlds=2, seed=0)
    assert plain.get_images() == [None] * plain.num_envs and plain.num_envs == 8
    learner = make_learner_vec_env("join_near", 3, [0, 1, 2])
    assert learner.get_images() == [None, None, None]


@pytest.mark.parametrize(
    "summary",
    [
        {"not_applicable": "names no learner", "reference": "thesis", "success_wins": 1},
        {"reference": None, "success_wins": 1, "success_losses": 0, "success_p": 1.0},
        {"reference": "thesis", "success_wins": None},
    ],
)
def test_a_paired_entry_with_nothing_paired_is_a_dash(summary):
    assert _paired_text(summary, "success") == "–"


def test_a_paired_success_entry_shows_wins_and_losses_with_the_exact_p_value():
    summary = {"reference": "thesis", "success_wins": 3, "success_losses": 1, "success_p": 0.625}
    assert _paired_text(summary, "success") == "+3 / −1 (p 0.62)"
    assert _paired_text({**summary, "success_p": 0.01}, "success") == "**+3 / −1** (p 0.010)"
    assert _paired_text({**summary, "success_p": float("nan")}, "success") == "+3 / −1 (one episode)"


def test_without_tqdm_the_run_progress_draws_nothing_and_still_counts(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm raises ImportError
    progress = RunProgress("basic_4", 3.0)
    assert progress._tqdm is None
    progress.simulated(1.0)
    progress.close()
    assert capsys.readouterr().err == ""


def test_the_learned_namespace_names_an_unknown_attribute():
    message = "module 'baselines.learned' has no attribute 'no_such_thing'"
    with pytest.raises(AttributeError, match=f"^{re.escape(message)}$"):
        _ = baselines.learned.no_such_thing
    assert baselines.learned.SB3Policy.__name__ == "SB3Policy"  # a lazy export resolves


def test_training_seeds_avoid_every_range_and_keep_drawing_past_the_first_four():
    taken: list[int] = []
    for _ in range(9):  # past 4, then 8 candidates: the draw must widen twice
        value = training_seed(3, 1, avoid=[(v, v + 1) for v in taken])
        assert value not in taken and 0 <= value < 2**64
        taken.append(value)
    assert taken[0] == training_seed(3, 1)
    assert training_seed(3, 1, avoid=[(0, taken[0] + 1)]) > taken[0]  # half-open [start, stop)


def test_an_unknown_features_extractor_cannot_be_described():
    class Handmade:
        pass

    with pytest.raises(ValueError, match=r"^model: features extractor Handmade is not supported$"):
        extractor_kwargs(Handmade())


def test_a_learners_action_scale_defaults_to_its_robots_top_speed():
    config, task = resolve(load_train_config("join_near"))
    assert config.action.scale is None
    assert config.action_scale(task) == 0.6  # robot.max_speed, 0.6 m/s by default (config/learner.py)
    scaled = config.model_copy(update={"action": config.action.model_copy(update={"scale": 0.07})})
    assert scaled.action_scale(task) == 0.07
    assert np.isclose(config.action_scale(task.model_copy()), 0.6)
