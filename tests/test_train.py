"""The trainer (``train.py``, :mod:`baselines.learned`): a run writes every promised file,
resumes where it stopped, stops cleanly on SIGINT, and refuses bad requests in one line
without touching ``--out``.

Runs are tiny (2048 PPO steps, 5 s episodes, a [32, 32] network, 2 seeds per evaluation) so
that they show the plumbing, not learning.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC

from baselines.learned.algorithms import hyperparameter_problems
from baselines.learned.checkpoints import list_checkpoints
from baselines.learned.cli import main, split_sets
from baselines.learned.config import load_train_config, resolve, training_seed
from baselines.learned.curve import COLUMNS, read_curve
from baselines.learned.pipeline import run_training
from baselines.learned.rundir import RunDirError, check_out
from baselines.learned.sb3_backend import SB3Backend
from formation_env.config import ConfigError

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("join_near", "join_far", "leave", "leave_interior")


def smoke_config(task: str = "join_near", **changes) -> dict:
    """A train config that runs in seconds: evaluation and checkpoints every 1024 steps."""
    config = {
        "name": f"smoke_{task}",
        "task": task,
        "task_overrides": ["max_time=5.0"],
        "algorithm": "ppo",
        "hyperparameters": {"n_steps": 256, "batch_size": 64, "n_epochs": 2},
        "network": {"net_arch": [32, 32], "activation": "tanh"},
        "total_timesteps": 2048,
        "evaluation": {"every": 1024, "validation_seeds": [10000, 10002], "test_seeds": [20000, 20002]},
        "checkpoint": {"every": 1024, "keep": 2},
    }
    config.update(changes)
    return config


def run(config: dict, out: Path, **kwargs):
    return run_training(config, out, SB3Backend(), echo=None, **kwargs)


def resolve_task(config):
    return resolve(config)[1]


# --------------------------------------------------------------------------- whole runs


@pytest.mark.parametrize("task", TASKS)
def test_a_smoke_run_writes_every_file(task: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = run(smoke_config(task), out, command="python train.py --smoke")
    assert result.timesteps == 2048

    # the inference archive: SB3 loads it, the manifest describes the observation
    with zipfile.ZipFile(out / "model.zip") as archive:
        manifest = json.loads(archive.read("formation_env.json"))
    assert manifest["algorithm"] == "ppo" and manifest["task"] == task and manifest["normalizer"] is True
    assert manifest["observation"]["size"] == 362 and manifest["observation"]["rays"] == 360
    assert manifest["action"] == {"size": 2, "max_speed": 0.6}
    assert PPO.load(out / "model.zip").num_timesteps == 2048
    assert (out / "vecnormalize.pkl").is_file()

    # config.yaml: the resolved config, task inline, trains the same run again
    again = load_train_config(out / "config.yaml")
    assert again.task_overrides == [] and isinstance(again.task, dict)
    assert resolve_task(again) == resolve_task(load_train_config(smoke_config(task)))

    # eval.json: learned vs the comparisons on the test seeds, with the time split
    report = json.loads((out / "eval.json").read_text())
    expected = {"learned", "thesis"} | ({"scripted-exit"} if task.startswith("leave") else set())
    assert set(report["summaries"]) == set(report["episodes"]) == expected
    assert all([row["seed"] for row in rows] == [20000, 20001] for rows in report["episodes"].values())
    assert report["total_timesteps"] == 2048 and report["command"] == "python train.py --smoke"
    split = report["time_split"]
    assert all(split[part] >= 0 for part in ("env", "policy", "update", "evaluation", "checkpoint"))
    assert split["env"] > 0 and split["update"] > 0 and split["other"] >= 0
    assert report["samples_per_second"] == pytest.approx(2048 / split["wall"])

    # the learning curve: rows at 0 and at each evaluation, the figure
    rows = read_curve(out / "learning_curve.csv")
    assert [r["timesteps"] for r in rows] == [0, 1024, 2048]
    assert (out / "learning_curve.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    assert (out / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # checkpoints: the newest two, complete; tensorboard events
    assert [c.step for c in list_checkpoints(out)] == [1024, 2048]
    newest = out / "checkpoints" / "step_2048"
    assert {p.name for p in newest.iterdir()} == {
        "model.zip",
        "vecnormalize.pkl",
        "learning_curve.csv",
        "state.json",
    }
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))


def test_resume_continues_the_step_count_and_the_curve(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run(smoke_config(total_timesteps=1024), out)
    assert [c.step for c in list_checkpoints(out)] == [1024]
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 1024]

    result = run(smoke_config(total_timesteps=2048), out, resume=True)
    assert result.timesteps == 2048
    assert [c.step for c in list_checkpoints(out)] == [1024, 2048]
    assert PPO.load(out / "checkpoints" / "step_2048" / "model.zip").num_timesteps == 2048
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 1024, 2048]
    report = json.loads((out / "eval.json").read_text())
    assert report["sessions"] == 2 and report["total_timesteps"] == 2048
    assert report["time_split"]["wall"] > list_checkpoints(out)[0].state["time_split"]["wall"]


def test_resume_drops_curve_rows_after_the_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "run"
    evaluation = {"every": 512, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]}
    run(smoke_config(total_timesteps=1024, evaluation=evaluation), out)
    # a checkpoint at 1024 holds the rows up to it; rows written after it (a crash) are dropped
    (out / "learning_curve.csv").write_text(
        (out / "learning_curve.csv").read_text() + "4096" + ",0" * 9 + "\n"
    )
    config = smoke_config(total_timesteps=1536, evaluation=evaluation)
    run(config, out, resume=True)
    assert [r["timesteps"] for r in read_curve(out / "learning_curve.csv")] == [0, 512, 1024, 1536]


def test_a_run_is_reproducible(tmp_path: Path) -> None:
    evaluation = {"every": 512, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]}
    config = smoke_config("leave", total_timesteps=512, evaluation=evaluation)
    for name in ("a", "b"):
        run(config, tmp_path / name)
    weights = [zipfile.ZipFile(tmp_path / name / "model.zip").read("policy.pth") for name in "ab"]
    assert weights[0] == weights[1]
    again = load_train_config(tmp_path / "a" / "config.yaml")  # the resolved config trains it again
    run(again, tmp_path / "c")
    assert zipfile.ZipFile(tmp_path / "c" / "model.zip").read("policy.pth") == weights[0]


def test_sac_is_selectable(tmp_path: Path) -> None:
    out = tmp_path / "run"
    config = smoke_config(
        "leave",
        algorithm="sac",
        hyperparameters={"learning_starts": 100, "buffer_size": 1000, "batch_size": 64},
        total_timesteps=500,
        evaluation={"every": 10_000, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
        checkpoint={"every": 250, "keep": 1},
    )
    result = run(config, out)
    assert result.timesteps == 500
    assert SAC.load(out / "model.zip").num_timesteps == 500
    assert (out / "checkpoints" / "step_500" / "replay_buffer.pkl").is_file()
    assert json.loads((out / "eval.json").read_text())["algorithm"] == "sac"


# --------------------------------------------------------------------------- bad requests


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("change", "argv", "expected"),
    [
        (None, ["--config", "MISSING/nowhere.yaml"], "nowhere.yaml: file not found"),
        ({"tasks": "join_near"}, [], "tasks: unknown key (did you mean 'task'?)"),
        ({"algorithm": "dqnx"}, [], "algorithm: unknown algorithm 'dqnx'; supported: ppo, sac, masked_ppo"),
        ({"n_envs": 0}, [], "n_envs: Input should be greater than or equal to 1"),
        ({"hyperparameters": {"n_step": 8}}, [], "hyperparameters.n_step: not a hyperparameter of PPO"),
        ({"hyperparameters": {"batch_size": 1}}, [], "hyperparameters: `batch_size` must be greater than 1"),
        (
            {},
            ["--set", "task.learner=robot_x"],
            "task override learner=robot_x: learner: String should match",
        ),
        ({}, ["--set", "evaluation.every=0"], "--set evaluation.every=0: evaluation.every: Input should be"),
    ],
    ids=[
        "missing-config",
        "unknown-key",
        "algorithm",
        "n_envs",
        "hyperparameter",
        "batch_size",
        "task",
        "set",
    ],
)
def test_a_bad_config_is_one_line_and_creates_nothing(change, argv, expected, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    args = ["--out", str(out), "--quiet", *argv]
    if change is not None:
        config = smoke_config()
        config.update(change)
        args = ["--config", str(_write(tmp_path / "train.yaml", config)), *args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: "), err
    assert expected in err
    assert not out.exists()


def test_resume_without_a_checkpoint_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "config.yaml").write_text("task: join_near\n")
    config = _write(tmp_path / "train.yaml", smoke_config())
    assert main(["--config", str(config), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err == f"train.py: error: --resume: no checkpoint in {out / 'checkpoints'} to resume from\n"
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml"]


def test_an_out_holding_another_run_is_left_alone(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "eval.json").write_text("{}")
    config = _write(tmp_path / "train.yaml", smoke_config())
    assert main(["--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {out} holds another run" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["eval.json"] and (out / "eval.json").read_text() == "{}"


def test_force_with_a_bad_config_keeps_the_old_run(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "config.yaml").write_text("old")
    config = _write(tmp_path / "train.yaml", smoke_config(n_envs=0))
    assert main(["--config", str(config), "--out", str(out), "--force"]) == 2
    assert "n_envs" in capsys.readouterr().err and (out / "config.yaml").read_text() == "old"


def test_out_rules() -> None:
    with pytest.raises(RunDirError, match="exclude each other"):
        check_out(ROOT / "nowhere", resume=True, force=True)
    with pytest.raises(RunDirError, match="not empty and holds no training run"):
        check_out(ROOT / "tests", resume=False, force=True)  # never deleted, even with --force
    assert check_out(ROOT / "nowhere", resume=False, force=False) is None


# --------------------------------------------------------------------------- pieces


def test_training_seeds_are_large_distinct_and_avoid_the_evaluation_seeds() -> None:
    seeds = {training_seed(0, rank, step) for rank in range(4) for step in (0, 1024)}
    assert len(seeds) == 8 and min(seeds) > 2**32
    first = training_seed(3, 1)
    assert training_seed(3, 1, avoid=[(first, first + 1)]) != first


def test_hyperparameters_are_checked_against_the_constructor() -> None:
    assert hyperparameter_problems("ppo", {"n_steps": 64, "learning_rate": 1, "target_kl": None}) == []
    assert hyperparameter_problems("sac", {"train_freq": [1, "step"], "ent_coef": "auto"}) == []
    problems = dict(hyperparameter_problems("ppo", {"gamma": True, "seed": 1, "n_steps": 1.5}))
    assert problems["gamma"] == "expected float, got True"
    assert problems["seed"].startswith("cannot be set here: use the train config's seed")
    assert problems["n_steps"] == "expected int, got 1.5"
    with pytest.raises(ConfigError, match=r"test_seeds: \[10005, 10020\) overlaps validation_seeds"):
        load_train_config(smoke_config(evaluation={"test_seeds": [10005, 10020]}))


def test_set_splits_task_and_train_overrides() -> None:
    assert split_sets(["task.max_time=3", "seed=2", "taskx=1"]) == (["seed=2", "taskx=1"], ["max_time=3"])


def test_the_shipped_train_configs_load() -> None:
    for task in TASKS:
        config = load_train_config(task)
        assert config.name == task and resolve_task(config).name == task
        assert config.algorithm == "ppo" and config.total_timesteps >= 100_000
        test, validation = config.evaluation.test_seeds, config.evaluation.validation_seeds
        assert test[1] - test[0] >= 20  # the README's table: at least 20 held-out episodes
        assert test[0] >= validation[1] or validation[0] >= test[1]
        assert resolve_task(config).observation.encoding == "objects"


# --------------------------------------------------------------------------- review defects (issue 21)


def _formation(**changes) -> dict:
    config = {
        "task": "formation",
        "num_worlds": 1,
        "hyperparameters": {"n_steps": 8, "batch_size": 32, "n_epochs": 1},
        "network": {"net_arch": [16, 16]},
        "evaluation": {"every": 10**9, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
    }
    config.update(changes)
    return config


def test_force_never_deletes_a_folder_that_holds_no_run_on_the_formation_path(tmp_path, capsys) -> None:
    out = tmp_path / "drafts"
    out.mkdir()
    (out / "draft.txt").write_text("my notes")
    config = _write(tmp_path / "formation.yaml", _formation())
    assert main(["--config", str(config), "--out", str(out), "--force", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not empty and holds no training run" in err
    assert (
        sorted(p.name for p in out.iterdir()) == ["draft.txt"]
        and (out / "draft.txt").read_text() == "my notes"
    )
    # and a config only SB3's constructor refuses leaves the old formation run alone, config.yaml
    # included (it was deleted and config.yaml rewritten before the constructor raised)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text("old")
    bad = _write(tmp_path / "bad.yaml", _formation(hyperparameters={"n_steps": 8, "batch_size": 1}))
    assert main(["--config", str(bad), "--out", str(run_dir), "--force", "--quiet"]) == 2
    assert "batch_size" in capsys.readouterr().err and (run_dir / "config.yaml").read_text() == "old"


def test_masked_ppo_on_a_learner_task_writes_a_loadable_ppo_model(tmp_path) -> None:
    from baselines.learned import load_model

    config = smoke_config(algorithm="masked_ppo", total_timesteps=256,
                          hyperparameters={"n_steps": 128, "batch_size": 64, "n_epochs": 1},
                          evaluation={"every": 10**6, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]})  # fmt: skip
    out = tmp_path / "run"
    assert run(config, out).timesteps == 256
    model = load_model(out / "model.zip")
    assert model.manifest["algorithm"] == "ppo" and model.manifest["task"] == "join_near"
    assert json.loads((out / "eval.json").read_text())["algorithm"] == "masked_ppo"


def test_masked_ppo_with_a_dict_net_arch_is_a_config_error_not_a_key_error() -> None:
    ok = load_train_config(smoke_config(algorithm="masked_ppo", network={"net_arch": {"pi": [8], "vf": [8]}}))
    assert ok.network.net_arch == {"pi": [8], "vf": [8]}
    with pytest.raises(
        ConfigError, match=r"network.net_arch: masked_ppo takes the keys pi and vf, got \['qf'\]"
    ):
        load_train_config(smoke_config(algorithm="masked_ppo", network={"net_arch": {"pi": [8], "qf": [8]}}))
    with pytest.raises(ConfigError, match=r"network\.net_arch: masked_ppo takes the keys pi and vf"):
        load_train_config(_formation(network={"net_arch": {"pi": [8], "qf": [8]}}))


@pytest.mark.parametrize("make", [smoke_config, _formation], ids=["learner", "formation"])
def test_every_kind_checks_its_seed_ranges(make) -> None:
    cases = {
        r"evaluation.test_seeds: \[10000, 10020\) overlaps validation_seeds": {"validation_seeds": [10000, 10010], "test_seeds": [10000, 10020]},
        r"evaluation.validation_seeds: \[start, stop\) must hold at least one seed, got \[5, 5\)": {"validation_seeds": [5, 5]},
        "evaluation.test_seeds: seeds must be >= 0": {"test_seeds": [-3, 2]},
    }  # fmt: skip
    for message, seeds in cases.items():
        with pytest.raises(ConfigError, match=message):
            load_train_config(make(evaluation={"every": 100, **seeds}))


def test_a_checkpoint_write_that_fails_keeps_the_old_checkpoint(tmp_path) -> None:
    from baselines.learned.checkpoints import write_checkpoint

    def save(folder: Path) -> None:
        (folder / "weights.bin").write_bytes(b"old")

    def broken(folder: Path) -> None:
        (folder / "weights.bin").write_bytes(b"half")
        raise OSError("disk full")

    write_checkpoint(tmp_path, 96, save, [], {}, keep=1)
    for step in (96, 192):  # the same step again (a stop right after it), and the next one
        with pytest.raises(OSError, match="disk full"):
            write_checkpoint(tmp_path, step, broken, [], {}, keep=1)
        assert [c.step for c in list_checkpoints(tmp_path)] == [96]
        assert (tmp_path / "checkpoints" / "step_96" / "weights.bin").read_bytes() == b"old"
        assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["step_96"]


# --------------------------------------------------------------------------- bad input before any work


def _no_env_may_be_built(monkeypatch) -> None:
    """Fail on the first world built: a reset of a learner env or a vector env's construction."""
    from formation_env.vector import FormationVectorEnv
    from formation_env.wrappers.single_agent import SingleAgentEnv

    def refuse(*args, **kwargs):
        raise AssertionError("an env was built before the config was checked")

    monkeypatch.setattr(SingleAgentEnv, "reset", refuse)
    monkeypatch.setattr(FormationVectorEnv, "__init__", refuse)


@pytest.mark.parametrize(
    ("make", "changes", "expected"),
    [
        (smoke_config, {"algorithm": "sac", "network": {"net_arch": {"pi": [8], "vf": [8]}},
                        "hyperparameters": {"n_step": 3, "gamma": "high"}, "n_envs": 0},
         ["hyperparameters.gamma: expected float", "hyperparameters.n_step: not a hyperparameter of SAC",
          "network.net_arch: sac takes the keys pi and qf", "n_envs: Input should be greater"]),
        (_formation, {"algorithm": "ppo", "num_worlds": 0, "hyperparameters": {"n_stepz": 3}},
         ["algorithm: ppo does not train task kind formation; use masked_ppo", "num_worlds: Input should be"]),
        (smoke_config, {"hyperparameters": {"batch_size": 1}}, ["hyperparameters: `batch_size` must be greater than 1"]),
        (_formation, {"hyperparameters": {"batch_size": 1}}, ["hyperparameters: `batch_size` must be greater than 1"]),
        (smoke_config, {"num_worlds": 4, "n_envs": 2}, ["num_worlds: 4 worlds run in one process (the learner vector env); set n_envs: 1 (got 2)"]),
    ],
    ids=["learner-schema", "formation-schema", "learner-sb3", "formation-sb3", "num_worlds"],
)  # fmt: skip
def test_every_problem_is_found_before_any_env_one_line_each(
    make, changes, expected, tmp_path, capsys, monkeypatch
) -> None:
    _no_env_may_be_built(monkeypatch)
    out = tmp_path / "out"
    config = _write(tmp_path / "train.yaml", make(**changes))
    assert main(["--config", str(config), "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.splitlines()
    problems = lines[1:] if len(lines) > 1 else lines
    assert len(problems) == len(expected), lines
    for line, text in zip(problems, expected, strict=True):
        assert text in line, lines
    assert not out.exists()


def test_a_checkpoint_that_does_not_load_leaves_the_run_as_it_was(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    run(smoke_config(total_timesteps=256, hyperparameters={"n_steps": 128, "batch_size": 64, "n_epochs": 1},
                     checkpoint={"every": 256, "keep": 1}), out)  # fmt: skip
    (out / "checkpoints" / "step_256" / "model.zip").write_bytes(b"not a zip")

    def snapshot() -> dict:
        return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}

    before = snapshot()
    assert main(["--out", str(out), "--resume", "--total-timesteps", "512", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not load as a ppo model" in err
    assert snapshot() == before


# --------------------------------------------------------------------------- schedules


def test_learning_rate_schedules_run_over_the_whole_budget(tmp_path) -> None:
    from stable_baselines3 import PPO

    with pytest.raises(
        ConfigError, match=r"hyperparameters.learning_rate: expected a number or a schedule lin_X"
    ):
        load_train_config(smoke_config(hyperparameters={"learning_rate": "lin_abc"}))
    config = smoke_config(total_timesteps=512, hyperparameters={"n_steps": 128, "batch_size": 64, "n_epochs": 1,
                          "learning_rate": "lin_1e-3"}, checkpoint={"every": 256, "keep": 2},
                          evaluation={"every": 128, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]})  # fmt: skip
    out = tmp_path / "run"
    run(config, out)
    halfway = PPO.load(out / "checkpoints" / "step_256" / "model.zip")
    assert halfway.lr_schedule(1.0) == pytest.approx(1e-3) and halfway.lr_schedule(0.25) == pytest.approx(
        2.5e-4
    )
    # evaluations every 128 steps cut learn() into chunks; the progress is the run's: 1 - 256/512
    assert halfway._current_progress_remaining == pytest.approx(0.5)
    assert halfway.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * (1 - 256 / 512))


def test_resume_with_another_backend_is_refused_naming_the_run_s_backend(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    (out / "checkpoints" / "step_96").mkdir(parents=True)
    _write(out / "config.yaml", _formation())
    (out / "checkpoints" / "step_96" / "state.json").write_text(
        json.dumps({"backend": "rllib", "sessions": 1})
    )
    assert main(["--out", str(out), "--resume", "--total-timesteps", "192", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was trained with --backend rllib; resume it with --backend rllib" in err
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_96"]
