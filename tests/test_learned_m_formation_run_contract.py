"""A whole tiny ``formation`` training run (``run_training`` with the SB3 backend, one rollout):
``eval.json`` records task ``formation`` (not a learner task's name), the steps trained and a
throughput of steps per wall second consistent with its own wall time; every checkpoint's
``state.json`` carries the run's time split and the seed; the result's line and folder match.

Truth: the pipeline module docstring (what a run writes: the checkpoints, the learning curve,
``eval.json`` last), ``eval.json``'s own fields read back (``samples_per_second`` is timesteps
per wall second of the run, ``task`` of a formation run is ``formation``), and
``baselines.learned.checkpoints``' layout (``checkpoints/step_<N>/state.json``)."""

from __future__ import annotations

import json

import pytest

from baselines.learned.config import FormationTrainConfig
from baselines.learned.pipeline import run_training
from baselines.learned.sb3_backend import SB3Backend

#: Three robots, 0.3 s episodes: over in three steps.
SHORT = {"name": "short", "world": {"max_time": 0.3}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    config = FormationTrainConfig.model_validate(
        {
            "name": "tiny_formation",
            "task": "formation",
            "scenario": SHORT,
            "num_worlds": 1,
            "seed": 4,
            "observation": {"encoding": "objects_range", "objects": 4},
            "normalize": {"observations": False, "rewards": False},
            "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
            "network": {"net_arch": [8]},
            "total_timesteps": 40,
            "evaluation": {
                "every": 10**6, "churn": SHORT, "scenarios": [], "validation_seeds": [1, 2],
                "test_seeds": [3, 4],
            },
            "checkpoint": {"every": 10**6, "keep": 2},
        }
    )  # fmt: skip
    out = tmp_path_factory.mktemp("formation") / "run"
    lines: list[str] = []
    result = run_training(config, out, SB3Backend(), command="train.py tiny", echo=lines.append)
    return out, result, lines


def test_eval_json_names_the_formation_task_and_the_steps_trained(run) -> None:
    out, result, _ = run
    report = json.loads((out / "eval.json").read_text(encoding="utf-8"))
    assert report["task"] == "formation" and report["name"] == "tiny_formation"
    assert report["backend"] == "sb3" and report["command"] == "train.py tiny"
    assert report["timesteps"] == report["total_timesteps"] == result.timesteps == 48  # one whole rollout
    assert report["requested_timesteps"] == 40
    assert report["seed"] == 4 and report["test_seeds"] == [3, 4]


def test_the_throughput_is_steps_per_wall_second(run) -> None:
    out, _, _ = run
    report = json.loads((out / "eval.json").read_text(encoding="utf-8"))
    assert report["wall_seconds"] > 0
    assert report["samples_per_second"] == pytest.approx(report["timesteps"] / report["wall_seconds"])
    assert report["time_split"]["wall"] == pytest.approx(report["wall_seconds"])


def test_each_checkpoint_state_has_the_time_split_and_the_seed(run) -> None:
    out, _, _ = run
    states = sorted((out / "checkpoints").glob("step_*/state.json"))
    assert states
    for path in states:
        state = json.loads(path.read_text(encoding="utf-8"))
        assert state["seed"] == 4 and state["backend"] == "sb3"
        assert isinstance(state["time_split"], dict) and state["time_split"]["wall"] >= 0
        assert state["timesteps"] == int(path.parent.name.removeprefix("step_"))


def test_the_result_points_at_the_run(run) -> None:
    out, result, _ = run
    assert result.out == out
    assert result.summary_line().startswith("trained 48 steps (40 asked, rounded up to whole rollouts)")
    assert result.summary_line().endswith(f"wrote {out}")
