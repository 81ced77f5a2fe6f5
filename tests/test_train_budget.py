"""What a run trains and says about it: ``total_timesteps`` rounded up to whole PPO rollouts
(and the line saying so), a stop rolled back to the last trained rollout, a resume that says
where it starts, never overshoots its budget by a rollout and never judges again what the run
has judged already; ``--eval-episodes`` and the options a config problem is blamed on.

Runs are tiny (64-step rollouts, 2-second episodes, one seed per evaluation): the plumbing.
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO

from baselines.learned import sb3_backend
from baselines.learned.budget import budget_lines, planned_steps
from baselines.learned.checkpoints import list_checkpoints
from baselines.learned.cli import build_parser, main
from baselines.learned.curve import read_curve
from baselines.learned.evaluation import LearnerEvaluator
from baselines.learned.pipeline import TrainingInterrupted, run_training
from baselines.learned.sb3_backend import SB3Backend

ROLLOUT = 64


def tiny(**changes) -> dict:
    """A train config of 64-step rollouts, evaluated and checkpointed every 128 steps."""
    config = {
        "name": "tiny",
        "task": "join_near",
        "task_overrides": ["max_time=2.0"],
        "hyperparameters": {"n_steps": ROLLOUT, "batch_size": 64, "n_epochs": 1},
        "network": {"net_arch": [16, 16]},
        "total_timesteps": 100,
        "evaluation": {"every": 128, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
        "checkpoint": {"every": 128, "keep": 5},
    }
    config.update(changes)
    return config


@pytest.fixture
def judged(monkeypatch) -> list[tuple[str, tuple[int, int]]]:
    """Every ``(driver, seeds)`` the learner evaluator runs, in order."""
    calls: list[tuple[str, tuple[int, int]]] = []
    original = LearnerEvaluator._run

    def run(self, drivers, seeds):
        calls.extend((name, tuple(seeds)) for name in drivers)
        return original(self, drivers, seeds)

    monkeypatch.setattr(LearnerEvaluator, "_run", run)
    return calls


def train(config: dict, out: Path, **kwargs) -> tuple[object, list[str]]:
    lines: list[str] = []
    result = run_training(config, out, SB3Backend(), echo=lines.append, **kwargs)
    return result, lines


def test_planned_steps_are_the_first_rollout_boundary_at_or_past_the_budget() -> None:
    assert [planned_steps(0, t, 64) for t in (1, 63, 64, 65, 128)] == [64, 64, 64, 128, 128]
    assert planned_steps(100, 300, 64) == 356  # counted from where the session starts
    assert planned_steps(300, 100, 64) == 300 and planned_steps(0, 77, None) == 77
    assert budget_lines(0, 128, (64, "n_steps 64 x 1 envs")) == []  # nothing to say


def test_a_budget_between_rollouts_is_rounded_up_and_said_so(tmp_path: Path, judged) -> None:
    out = tmp_path / "run"
    result, lines = train(tiny(total_timesteps=100, checkpoint={"every": 64, "keep": 2}), out)
    assert lines[0] == "training 128 steps: 100 rounded up to whole rollouts of 64 (n_steps 64 x 1 envs)"
    assert result.timesteps == 128 and PPO.load(out / "model.zip").num_timesteps == 128
    report = json.loads((out / "eval.json").read_text())
    assert report["total_timesteps"] == 128 and report["requested_timesteps"] == 100
    assert result.summary_line().startswith("trained 128 steps (100 asked, rounded up to whole rollouts) in ")
    # schedules run over the steps trained: halfway at 64 of 128 (not 1 - 64/100), so the
    # last rollout is not trained at a learning rate of 0
    halfway = PPO.load(list_checkpoints(out)[0].path / "model.zip")
    assert halfway.num_timesteps == 64 and halfway._current_progress_remaining == pytest.approx(0.5)


def test_a_resume_says_where_it_starts_and_stops_on_the_rounded_budget(tmp_path: Path, judged) -> None:
    out = tmp_path / "run"
    train(tiny(total_timesteps=128), out)
    first = list(judged)
    assert ("thesis", (10000, 10001)) in first  # the comparison, judged once per run
    judged.clear()

    result, lines = train(tiny(total_timesteps=200), out, resume=True)
    assert lines[:2] == [
        "resuming from step 128 (of 256)",
        "training to step 256: 200 rounded up to whole rollouts of 64 (n_steps 64 x 1 envs)",
    ]
    assert result.timesteps == 256 and [c.step for c in list_checkpoints(out)] == [128, 256]
    # the comparison's validation figures come from the checkpoint: only the learned policy
    # is judged on the validation seeds, and everyone on the test seeds
    assert judged == [("learned", (10000, 10001)), ("learned", (20000, 20001)), ("thesis", (20000, 20001))]
    report = json.loads((out / "eval.json").read_text())
    assert report["validation_baselines"]["thesis"]["episodes"] == 1 and report["sessions"] == 2


def test_a_run_whose_budget_is_reached_is_finished_without_training_or_judging_again(
    tmp_path: Path, judged
) -> None:
    out = tmp_path / "run"
    train(tiny(total_timesteps=128), out)
    curve = (out / "learning_curve.csv").read_text()
    # stopped while finishing: the last checkpoint is written, eval.json and model.zip are not
    (out / "eval.json").unlink()
    (out / "model.zip").unlink()
    judged.clear()
    result, lines = train(tiny(total_timesteps=100), out, resume=True)
    assert lines[:2] == [
        "resuming from step 128 (of 128)",
        "total_timesteps 100 is reached already: no training, finishing the run at step 128",
    ]
    assert result.timesteps == 128 and PPO.load(out / "model.zip").num_timesteps == 128
    assert judged == [("learned", (20000, 20001)), ("thesis", (20000, 20001))]  # the test only
    assert (out / "learning_curve.csv").read_text() == curve

    # a complete run is not finished twice
    with pytest.raises(ValueError, match=r"complete at step 128 \(eval.json\).*above 128 to train on"):
        train(tiny(total_timesteps=128), out, resume=True)


def test_a_stop_goes_back_to_the_last_trained_rollout_and_the_resume_meets_the_budget(
    tmp_path: Path, monkeypatch
) -> None:
    original = sb3_backend._StopOnFlag._on_step

    def stop_mid_rollout(self) -> bool:
        if self.model.num_timesteps == 150:  # 22 steps into the third rollout
            self.flag.set(signal.SIGINT)
        return original(self)

    monkeypatch.setattr(sb3_backend._StopOnFlag, "_on_step", stop_mid_rollout)
    out = tmp_path / "run"
    with pytest.raises(TrainingInterrupted) as info:
        train(tiny(total_timesteps=256), out)
    assert info.value.checkpoint.step == 128 and info.value.exit_status == 130
    assert PPO.load(info.value.checkpoint.path / "model.zip").num_timesteps == 128
    monkeypatch.setattr(sb3_backend._StopOnFlag, "_on_step", original)

    result, lines = train(tiny(total_timesteps=256), out, resume=True)
    assert lines[0] == "resuming from step 128 (of 256)"
    assert result.timesteps == 256  # not 150 + 2 rollouts = 278
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 128, 256]


# --------------------------------------------------------------------------- the command line


def _write(path: Path, config: dict) -> Path:
    path.write_text(json.dumps(config))
    return path


def test_eval_episodes_sets_the_test_seeds_and_help_says_how_to_shorten_a_run(tmp_path, capsys) -> None:
    config = _write(tmp_path / "train.yaml", tiny(total_timesteps=64))
    out = tmp_path / "run"
    assert main(["--config", str(config), "--out", str(out), "--eval-episodes", "3", "--quiet"]) == 0
    report = json.loads((out / "eval.json").read_text())
    assert report["test_seeds"] == [20000, 20003]
    assert [row["seed"] for row in report["episodes"]["learned"]] == [20000, 20001, 20002]
    summary = capsys.readouterr().out
    assert summary.startswith("trained 64 steps in")  # a whole rollout: nothing rounded
    # a resume may change the episodes of the final report (and only them and the budget)
    argv = ["--out", str(out), "--resume", "--total-timesteps", "128", "--eval-episodes", "1", "--quiet"]
    assert main(argv) == 0
    assert json.loads((out / "eval.json").read_text())["test_seeds"] == [20000, 20001]

    text = build_parser().format_help()
    assert "--eval-episodes N" in text and "evaluation.every" in text and "rounded up" in text


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--total-timesteps", "-5"], "--total-timesteps -5: total_timesteps: Input should be greater than"),
        (["--seed", "-1"], "--seed -1: seed: Input should be greater than or equal to 0"),
        (["--eval-episodes", "0"], "--eval-episodes: expected an integer >= 1, got 0"),
        (["--set", "seed=-1"], "--set seed=-1: seed: Input should be greater than or equal to 0"),
    ],
    ids=["total-timesteps", "seed", "eval-episodes", "set"],
)
def test_a_bad_shorthand_value_names_its_option(argv, expected, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["--config", "join_near", "--out", str(out), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert "--set" not in err or argv[0] == "--set"
    assert not out.exists()


def test_an_unknown_train_config_offers_train_configs_only(tmp_path, capsys) -> None:
    assert main(["--config", "join_nera", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown config 'join_nera'" in err and "did you mean 'join_near'?" in err
    listed = err.split("available: ")[1].rstrip(")\n").split(", ")
    shipped = sorted(p.stem for p in (Path(__file__).parent.parent / "configs" / "train").glob("*.yaml"))
    assert listed == shipped and "join_near" in listed
    assert not any("tasks" in name or "scenarios" in name or "churn" in name for name in listed)
