"""``run_training`` and the end of a run (``_Run.finish``) driven by a stand-in backend and
evaluator, so that every call, file and field can be checked exactly and in milliseconds.

Pinned: the order of work (``start`` before anything is written, ``--force`` deleting the old
run only then, ``attach`` on the run folder, the budget lines, the comparisons judged once, the
untrained row 0, learning in chunks), the end (a final curve row and checkpoint unless just
taken, ``model.zip`` exported with the manifest of the steps trained, the test results,
``config.yaml``, ``learning_curve.csv`` and ``.png``, ``eval.json`` last with every field),
a resumed session (its seed, the kept comparison figures, the sessions and time split added
up), a run stopped by a signal (``TrainingInterrupted`` with its checkpoint, no ``eval.json``),
and the clean-up (backend and evaluator closed on every way out).

Truth: the pipeline module docstring (order of work, the end, SIGINT/SIGTERM, ``resume``,
seeds), ``run_training``'s docstring (``out`` as a string, ``command`` default ``sys.argv``,
``echo`` None for nowhere), :class:`~baselines.learned.timing.TimeSplit`'s docstring (``wall``
is the total of the sessions, the backend's parts are its own), the checkpoint layout of
:mod:`baselines.learned.checkpoints`, and the fields of ``eval.json`` that
``benchmarks/training_results.py`` and ``docs/training.md`` read.
"""

from __future__ import annotations

import json
import shlex
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from test_train_budget import ROLLOUT, tiny

from baselines.learned import pipeline
from baselines.learned.checkpoints import list_checkpoints
from baselines.learned.config import load_train_config
from baselines.learned.curve import read_curve
from baselines.learned.pipeline import TrainingInterrupted, TrainResult, run_training

#: Seconds the stand-in backend says its own parts took (one session).
BACKEND_SPLIT = {"env": 2.0, "policy": 1.0, "update": 0.5}
TEST_RESULTS = {"summaries": {"learned": {"success_rate": 0.25}}, "episodes": {"learned": []}}


def _config(**changes) -> dict:
    """``test_train_budget``'s tiny train config, evaluated every rollout, 130 steps asked."""
    evaluation = {"every": ROLLOUT, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]}
    config = tiny(name="stubbed", seed=7, total_timesteps=130, evaluation=evaluation)
    config.update(changes)
    return config


class _Backend:
    """Learns by counting whole 64-step rollouts; writes what it is asked to save or export."""

    name = "stub"
    kinds = ("learner", "formation")

    def __init__(self, *, stop_at: int | None = None, env_seconds: float = 2.0, fail_start: bool = False):
        self.calls: list[tuple] = []
        self.step = 0
        self.split = {**BACKEND_SPLIT, "env": env_seconds}
        self._stop_at, self._fail_start = stop_at, fail_start

    def problems(self, config, target):
        return []

    def start(self, config, target, checkpoint, seed):
        self.calls.append(("start", checkpoint.step if checkpoint else None, seed))
        if self._fail_start:
            raise RuntimeError("cannot build")
        self.step = checkpoint.step if checkpoint is not None else 0

    def rollout_size(self):
        return ROLLOUT, "stub rollouts"

    def attach(self, out):
        self.calls.append(("attach", out))

    def learn(self, until, flag):
        self.calls.append(("learn", until))
        self.step = -(-until // ROLLOUT) * ROLLOUT
        if self._stop_at is not None and self.step >= self._stop_at:
            flag.set(signal.SIGTERM)

    def rollout(self):
        return {}

    def record(self, prefix, figures):
        self.calls.append(("record", prefix, figures["timesteps"]))

    def predict(self, observations):
        return np.zeros((len(observations), 2), dtype=np.float32)

    def save(self, folder):
        (Path(folder) / "weights.txt").write_text(str(self.step), encoding="utf-8")

    def counters(self):
        return {"updates": self.step // ROLLOUT}

    def export(self, path, manifest):
        self.calls.append(("export", Path(path).name, manifest["timesteps"]))
        Path(path).write_text(json.dumps(manifest), encoding="utf-8")

    def close(self):
        self.calls.append(("close",))


class _Evaluator:
    """Judges nothing: one row per validation, fixed test results, a figure file."""

    def __init__(self, *, plot_error: type[Exception] | None = None, test_error: bool = False):
        self.calls: list[tuple] = []
        self.baselines = {"thesis": {"success_rate": 1.0}}
        self._plot_error, self._test_error = plot_error, test_error

    def evaluate_baselines(self, kept=None):
        self.calls.append(("baselines", kept))
        return ["validation baseline: thesis"]

    def validate(self, predict, step, wall, rollout):
        self.calls.append(("validate", step))
        return {"timesteps": step, "wall_seconds": wall, "success_rate": 0.5}, f"step {step}"

    def test(self, predict):
        self.calls.append(("test",))
        if self._test_error:
            raise RuntimeError("test episodes failed")
        return json.loads(json.dumps(TEST_RESULTS))

    def plot(self, path, curve):
        self.calls.append(("plot", Path(path).name, [r["timesteps"] for r in curve]))
        if self._plot_error is not None:
            raise self._plot_error("no matplotlib")
        Path(path).write_bytes(b"png")

    def close(self):
        self.calls.append(("close",))


class _Built(list):
    """The stand-in evaluators built, in order; ``options`` go to the next ones."""

    def __init__(self) -> None:
        super().__init__()
        self.options: dict = {}


@pytest.fixture
def judge(monkeypatch) -> _Built:
    """Installs a stand-in evaluator; returns the list of the ones built."""
    built = _Built()

    def make(config, target):
        built.append(_Evaluator(**built.options))
        return built[-1]

    monkeypatch.setattr(pipeline, "evaluator", make)
    return built


def _train(out, backend=None, config=None, **kwargs):
    backend = backend or _Backend()
    lines: list[str] = []
    kwargs.setdefault("echo", lines.append)
    kwargs.setdefault("command", "train stub")
    result = run_training(config or _config(), out, backend, **kwargs)
    return result, backend, lines


def _report(out: Path) -> dict:
    return json.loads((out / "eval.json").read_text(encoding="utf-8"))


# ------------------------------------------------------------------------- a fresh run


def test_a_fresh_run_says_its_budget_judges_once_and_learns_in_chunks(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _, backend, lines = _train(str(out))
    assert lines == [
        "training 192 steps: 130 rounded up to whole rollouts of 64 (stub rollouts)",
        "validation baseline: thesis",
        "step 0",
        "step 64",
        "step 128",
        "step 192",
    ]
    assert backend.calls[:2] == [("start", None, 7), ("attach", out)]
    assert [c for c in backend.calls if c[0] == "learn"] == [("learn", 64), ("learn", 128), ("learn", 130)]
    assert [c for c in backend.calls if c[0] == "record"] == [
        ("record", "eval", s) for s in (0, 64, 128, 192)
    ]
    assert backend.calls[-2:] == [("export", "model.zip", 192), ("close",)]
    (evaluator,) = judge
    assert evaluator.calls == [
        ("baselines", None),
        *[("validate", s) for s in (0, 64, 128, 192)],
        ("test",),
        ("plot", "learning_curve.png", [0, 64, 128, 192]),
        ("close",),
    ]


def test_the_end_writes_the_final_row_checkpoint_model_and_figure(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _train(out)
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 64, 128, 192]
    assert [c.step for c in list_checkpoints(out)] == [128, 192]
    final = list_checkpoints(out)[-1]
    assert (final.path / "weights.txt").read_text(encoding="utf-8") == "192"
    assert [r["timesteps"] for r in read_curve(final.path / "learning_curve.csv")] == [0, 64, 128, 192]
    assert final.state["sessions"] == 1 and final.state["backend"] == "stub" and final.state["seed"] == 7
    assert final.state["validation_baselines"] == {"thesis": {"success_rate": 1.0}}
    assert final.state["updates"] == 3 and final.state["timesteps"] == 192
    manifest = json.loads((out / "model.zip").read_text(encoding="utf-8"))
    assert manifest["timesteps"] == 192 and manifest["seed"] == 7 and manifest["task"] == "join_near"
    assert (out / "learning_curve.png").read_bytes() == b"png"


def test_the_config_yaml_is_the_resolved_config_saying_how_to_train_it_again(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _train(out)
    text = (out / "config.yaml").read_text(encoding="utf-8")
    assert f"Resolved train config of the run in {out} (task inline, overrides applied)." in text
    assert f"Train it again: formation-env train --config {out / 'config.yaml'} --out DIR" in text
    again = load_train_config(out / "config.yaml")
    assert again.name == "stubbed" and again.total_timesteps == 130 and again.seed == 7


def test_eval_json_holds_every_field_of_the_run(tmp_path, judge) -> None:
    out = tmp_path / "run"
    result, _, _ = _train(out)
    text = (out / "eval.json").read_text(encoding="utf-8")
    report = json.loads(text)
    assert text == json.dumps(report, indent=2) + "\n"
    assert set(report) == {
        "name", "task", "algorithm", "backend", "total_timesteps", "timesteps",
        "requested_timesteps", "wall_seconds", "wall_s", "samples_per_second",
        "env_steps_per_second", "time_split", "sessions", "seed", "test_seeds",
        "validation_seeds", "command", "updates", "summaries", "episodes",
    }  # fmt: skip
    assert report["name"] == "stubbed" and report["task"] == "join_near"
    assert report["algorithm"] == "ppo" and report["backend"] == "stub"
    assert report["total_timesteps"] == report["timesteps"] == 192
    assert report["requested_timesteps"] == 130
    assert report["sessions"] == 1 and report["seed"] == 7 and report["command"] == "train stub"
    assert report["test_seeds"] == [20000, 20001] and report["validation_seeds"] == [10000, 10001]
    assert report["updates"] == 3
    assert report["summaries"] == TEST_RESULTS["summaries"] and report["episodes"] == {"learned": []}
    split = report["time_split"]
    assert set(split) == {"env", "policy", "update", "evaluation", "checkpoint", "wall", "other"}
    assert (split["env"], split["policy"], split["update"]) == (2.0, 1.0, 0.5)
    assert split["evaluation"] > 0 and split["checkpoint"] > 0
    assert split["wall"] >= 3.5 + split["evaluation"] + split["checkpoint"] - 1e-9
    wall = report["wall_seconds"]
    assert wall == split["wall"] and report["wall_s"] == round(wall, 1)
    assert report["samples_per_second"] == pytest.approx(192 / wall)
    assert report["env_steps_per_second"] == 96.0  # 192 steps in the backend's 2 env seconds
    assert isinstance(result, TrainResult)
    assert result.out == out and result.timesteps == 192 and result.requested == 130
    assert result.report == report and result.time_split.wall == wall


def test_without_env_time_the_env_rate_is_null(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _train(out, _Backend(env_seconds=0.0))
    assert _report(out)["env_steps_per_second"] is None


def test_a_formation_run_reports_the_formation_task(tmp_path, judge) -> None:
    short = {"name": "short", "world": {"max_time": 0.3}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}
    config = _config(task="formation", scenario=short, num_worlds=1, total_timesteps=64)
    config.pop("task_overrides")
    config["evaluation"] = {**config["evaluation"], "churn": short, "scenarios": []}
    out = tmp_path / "run"
    _train(out, config=config)
    report = _report(out)
    assert report["task"] == "formation" and report["timesteps"] == 64
    assert json.loads((out / "model.zip").read_text(encoding="utf-8"))["task"] == "formation"


def test_a_missing_plotting_library_only_skips_the_figure(tmp_path, judge) -> None:
    judge.options["plot_error"] = ImportError
    out = tmp_path / "run"
    _train(out)
    assert not (out / "learning_curve.png").exists()
    assert _report(out)["timesteps"] == 192


def test_another_plotting_error_is_not_swallowed(tmp_path, judge) -> None:
    judge.options["plot_error"] = ValueError
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="no matplotlib"):
        _train(out)
    assert not (out / "eval.json").exists()


def test_the_command_defaults_to_the_process_arguments(tmp_path, judge, monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", ["train.py", "--out", "a run"])
    out = tmp_path / "run"
    _train(out, command=None)
    assert _report(out)["command"] == shlex.join(["train.py", "--out", "a run"])


def test_echo_none_says_nothing_and_the_default_prints(tmp_path, judge, capsys) -> None:
    _train(tmp_path / "quiet", echo=None)
    assert capsys.readouterr().out == ""
    run_training(_config(), tmp_path / "loud", _Backend(), command="x")
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "training 192 steps: 130 rounded up to whole rollouts of 64 (stub rollouts)"
    assert printed[-1] == "step 192"


# ------------------------------------------------------------------------ the ways out


def test_a_backend_that_cannot_start_leaves_the_folder_unwritten(tmp_path, judge) -> None:
    out = tmp_path / "run"
    backend = _Backend(fail_start=True)
    with pytest.raises(RuntimeError, match="cannot build"):
        _train(out, backend)
    assert not out.exists()
    assert backend.calls == [("start", None, 7), ("close",)]
    assert judge == []


def test_a_failing_test_evaluation_still_closes_backend_and_evaluator(tmp_path, judge) -> None:
    judge.options["test_error"] = True
    out = tmp_path / "run"
    backend = _Backend()
    with pytest.raises(RuntimeError, match="test episodes failed"):
        _train(out, backend)
    assert backend.calls[-1] == ("close",)
    assert judge[0].calls[-1] == ("close",)
    assert not (out / "eval.json").exists()


def test_force_replaces_the_old_run_only_after_the_start(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _train(out)
    (out / "stale.txt").write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError):
        _train(out, _Backend(fail_start=True), force=True)
    assert (out / "stale.txt").is_file() and (out / "eval.json").is_file()
    _train(out, force=True)
    assert not (out / "stale.txt").exists() and (out / "eval.json").is_file()


def test_a_signal_stops_with_a_checkpoint_and_no_eval_json(tmp_path, judge) -> None:
    out = tmp_path / "run"
    backend = _Backend(stop_at=64)
    with pytest.raises(TrainingInterrupted) as caught:
        _train(out, backend)
    stop = caught.value
    assert stop.signal_name == "SIGTERM" and stop.exit_status == 143 and stop.out == out
    assert stop.checkpoint.step == 64 and [c.step for c in list_checkpoints(out)] == [64]
    assert str(stop) == (
        f"SIGTERM: stopped at step 64; checkpoint {stop.checkpoint.path}; "
        f"resume with: formation-env train --out {shlex.quote(str(out))} --resume"
    )
    assert not (out / "eval.json").exists() and not (out / "model.zip").exists()
    assert backend.calls[-1] == ("close",) and judge[0].calls[-1] == ("close",)
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0]


# ------------------------------------------------------------------------ a resumed run


def test_a_resumed_session_adds_up_and_keeps_the_judged_figures(tmp_path, judge) -> None:
    out = tmp_path / "run"
    with pytest.raises(TrainingInterrupted):
        _train(out, _Backend(stop_at=64))
    first = list_checkpoints(out)[-1].state
    result, backend, lines = _train(out, config=None, resume=True)
    start = backend.calls[0]
    assert start[:2] == ("start", 64) and start[2] != 7
    assert lines[:3] == [
        "resuming from step 64 (of 192)",
        "training to step 192: 130 rounded up to whole rollouts of 64 (stub rollouts)",
        "validation baseline: thesis",
    ]
    assert judge[1].calls[0] == ("baselines", {"thesis": {"success_rate": 1.0}})
    assert ("validate", 0) not in judge[1].calls  # row 0 belongs to the first session
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 128, 192]
    report = _report(out)
    assert report["sessions"] == 2 and list_checkpoints(out)[-1].state["sessions"] == 2
    assert report["time_split"]["env"] == 4.0  # 2 s in each session
    assert report["time_split"]["wall"] > first["time_split"]["wall"]
    assert result.timesteps == 192


def test_a_resumed_session_seed_depends_on_the_start_step_only(tmp_path, judge) -> None:
    seeds = []
    for name in ("a", "b"):
        out = tmp_path / name
        with pytest.raises(TrainingInterrupted):
            _train(out, _Backend(stop_at=64))
        _, backend, _ = _train(out, config=None, resume=True)
        seeds.append(backend.calls[0][2])
    assert seeds[0] == seeds[1] != 7


def test_a_run_stopped_while_finishing_is_finished_without_judging_again(tmp_path, judge) -> None:
    out = tmp_path / "run"
    _train(out)
    (out / "eval.json").unlink()
    with (out / "learning_curve.csv").open("a", encoding="utf-8") as curve:  # a row past the checkpoint
        curve.write("256,9.0,0.5\n")
    before = list_checkpoints(out)[-1]
    state_before = (before.path / "state.json").read_text(encoding="utf-8")
    result, backend, lines = _train(out, config=None, resume=True)
    assert lines[:2] == [
        "resuming from step 192 (of 192)",
        "total_timesteps 130 is reached already: no training, finishing the run at step 192",
    ]
    assert not [c for c in backend.calls if c[0] == "learn"]
    assert [c[0] for c in judge[1].calls] == ["baselines", "test", "plot", "close"]
    assert (before.path / "state.json").read_text(encoding="utf-8") == state_before  # no new checkpoint
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 64, 128, 192]
    assert _report(out)["sessions"] == 2 and result.timesteps == 192
