"""train.py on task formation: the shared policy end to end (tiny budgets), resume, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.learned.cli import main
from baselines.learned.config import load_train_config
from baselines.learned.policy import SB3Policy
from formation_env import parallel_env

#: A 3-second churn episode for the evaluations (the shipped ones last 60 s).
SHORT_CHURN = {
    "name": "short_churn",
    "world": {"max_time": 3.0},
    "agents": {"lattice": {"n": 4, "jitter": 0.1}},
    "events": [
        {
            "type": "random",
            "join_rate": 2.0,
            "leave_rate": 1.0,
            "max_joins": 2,
            "max_leaves": 1,
            "start": 0.5,
            "stop": 2.5,
        }
    ],
}
TINY = [
    "--set", "num_worlds=2",
    "--set", "hyperparameters.n_steps=16",
    "--set", "hyperparameters.batch_size=64",
    "--set", "hyperparameters.n_epochs=1",
    "--set", "scenario_overrides=[world.max_time=3.0]",
    "--set", f"evaluation.churn={json.dumps(SHORT_CHURN)}",
    "--set", "evaluation.validation_seeds=[10000,10001]",
    "--set", "evaluation.test_seeds=[20000,20002]",
    "--set", "evaluation.scenarios=[thesis/basic_4]",
    "--set", "evaluation.every=384",
    "--set", "checkpoint.every=384",
]  # fmt: skip


def test_train_resume_and_use_the_shared_policy(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["--config", "formation", "--out", str(out), "--total-timesteps", "384", "--quiet", *TINY]) == 0
    )
    for name in ("config.yaml", "model.zip", "eval.json", "learning_curve.csv"):
        assert (out / name).is_file(), name
    report = json.loads((out / "eval.json").read_text())
    assert set(report["results"]) == {"learned", "thesis"}
    assert report["results"]["thesis"]["churn"]["summary"]["episodes"] == 2
    assert report["results"]["thesis"]["thesis/basic_4"]["steady_rms"] > 0
    # --resume continues the step count and keeps the curve
    assert (
        main(
            [
                "--config",
                "formation",
                "--out",
                str(out),
                "--total-timesteps",
                "768",
                "--resume",
                "--quiet",
                *TINY,
            ]
        )
        == 0
    )
    report = json.loads((out / "eval.json").read_text())
    assert report["timesteps"] == 768 and report["sessions"] == 2
    rows = (out / "learning_curve.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and [int(r.split(",")[0]) for r in rows[1:]] == [0, 384, 768]
    # the model drives every robot of a scenario through the registry's SB3Policy
    env = parallel_env("thesis/basic_4")
    policy = SB3Policy(out / "model.zip", env)
    obs, _ = env.reset(seed=0)
    actions = policy.act(obs)
    assert set(actions) == set(env.agents) and all(np.all(np.abs(a) <= 0.6) for a in actions.values())
    # each robot runs the network on its own scan: more robots than training slots is fine
    big = parallel_env({"name": "big", "agents": {"lattice": {"n": 14}}})
    obs, _ = big.reset(seed=0)
    assert set(SB3Policy(out / "model.zip", big).act(obs)) == set(big.agents)
    assert main(["--config", "formation", "--out", str(out), "--quiet", *TINY]) == 2
    assert "holds another run" in capsys.readouterr().err


def test_bad_formation_configs_name_the_field(capsys):
    assert main(["--config", "formation", "--set", "num_worlds=0", "--out", "/nonexistent/x"]) == 2
    assert "num_worlds" in capsys.readouterr().err
    assert (
        main(["--config", "formation", "--set", "hyperparameters.n_stepz=3", "--out", "/nonexistent/x"]) == 2
    )
    assert "hyperparameters.n_stepz" in capsys.readouterr().err
    with pytest.raises(Exception, match="unknown key"):
        load_train_config("formation", ["observaton.encoding=scan"])


def test_a_dagger_only_run_says_no_rollout_was_rounded(tmp_path, capsys):
    """A budget that is all DAgger trains no PPO rollout: no rounding line before it, and the
    summary says the overshoot is the last round's whole env step."""
    out = tmp_path / "run"
    dagger = [
        "--set", "imitation={teacher: gradient, rounds: 1, samples_per_round: 95, epochs: 1, batch_size: 32}",
        "--set", "observation={encoding: objects_range, objects: 6}",
        "--set", "action={scale: 0.2, dead_zone: 0.02}",
    ]  # fmt: skip
    args = ["--config", "formation", "--out", str(out), "--total-timesteps", "95", *TINY, *dagger]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "rounded up to whole rollouts" not in text
    report = json.loads((out / "eval.json").read_text())
    assert report["imitation_steps"] == 95 and report["total_timesteps"] > 95
    assert "(95 asked, DAgger's last round ends on a whole env step)" in text
