"""One contract for every training backend, through the one pipeline (``formation-env train``).

The same test body runs each row of :data:`BACKENDS` (SB3 on a learner task, SB3's masked PPO
on task ``formation``, RLlib on task ``formation``): a short run stopped by SIGINT (exit 130)
and, after ``--resume``, by SIGTERM (exit 143, the checkpoint named on stderr under
``--quiet``), each leaving a complete checkpoint; ``--resume`` to an exact budget (at most one
rollout past it); the evaluation in ``eval.json``; the exported ``model.zip`` acting exactly
as the backend's live model; the model driving robots through ``--policy`` (or ``evaluate``).
A new backend or training mode is tested by adding one row.

Budgets are tiny (a few hundred steps, 1-second churn episodes): the plumbing, not learning.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from baselines.learned import load_model
from baselines.learned.checkpoints import list_checkpoints
from baselines.learned.cli import main as train_main
from baselines.learned.pipeline import manifest_of, prepare
from formation_env.cli import main as cli_main

ROOT = Path(__file__).resolve().parent.parent
SEEDS = {"validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]}
SHORT_CHURN = {
    "name": "short_churn",
    "world": {"max_time": 1.5},
    "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    "events": [{"type": "random", "join_rate": 2.0, "leave_rate": 1.0, "max_joins": 1, "max_leaves": 1, "start": 0.3, "stop": 1.2}],
}  # fmt: skip
FORMATION = {
    "task": "formation",
    "scenario_overrides": ["world.max_time=4.0"],
    "num_worlds": 1,
    "network": {"net_arch": [16, 16]},
    "evaluation": {"every": 10**9, "churn": SHORT_CHURN, "scenarios": [], **SEEDS},
}


@dataclass(frozen=True)
class Row:
    """One backend under the contract."""

    name: str
    config: dict
    rollout: int  #: steps of one rollout: the most a chunk may overshoot its target
    argv: tuple[str, ...] = ()
    group_signal: bool = True  #: signal the whole process group (as Ctrl-C does)
    backend_kwargs: dict = field(default_factory=dict)

    def backend(self):
        if self.name == "rllib":
            from baselines.learned.rllib_backend import RLlibBackend

            return RLlibBackend(num_cpus=2, **self.backend_kwargs)
        from baselines.learned.sb3_backend import SB3Backend

        return SB3Backend()


BACKENDS = [
    Row(
        "sb3",
        {
            "task": "join_near", "task_overrides": ["max_time=3.0"], "n_envs": 2,
            "hyperparameters": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
            "network": {"net_arch": [16, 16]}, "evaluation": {"every": 10**9, **SEEDS},
            "checkpoint": {"every": 64, "keep": 2},
        },
        rollout=64,
    ),
    Row(
        "sb3-masked",
        {**FORMATION, "hyperparameters": {"n_steps": 8, "batch_size": 32, "n_epochs": 1},
         "checkpoint": {"every": 96, "keep": 2}},  # 8 steps x 12 slots
        rollout=96,
    ),
    Row(
        "rllib",
        {**FORMATION, "hyperparameters": {"n_steps": 8, "batch_size": 8, "n_epochs": 1},
         "normalize": {"observations": False, "rewards": True}, "checkpoint": {"every": 96, "keep": 2}},
        rollout=96,
        argv=("--backend", "rllib", "--num-cpus", "2"),
        group_signal=False,  # Ray's own processes are not the trainer's to stop
    ),
]  # fmt: skip


def _start(config: Path, out: Path, *argv: str) -> subprocess.Popen:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg", "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--out", str(out), "--quiet", *argv],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, start_new_session=True,
    )  # fmt: skip


def _stop_after_checkpoint(proc: subprocess.Popen, out: Path, beyond: int, signum: int, group: bool) -> str:
    """Wait for a checkpoint past step ``beyond``, send ``signum``; the trainer's stderr."""
    try:
        deadline = time.monotonic() + 300  # a loaded machine starts Ray slowly
        while proc.poll() is None and time.monotonic() < deadline:
            if any(c.step > beyond for c in list_checkpoints(out)):
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        (os.killpg if group else os.kill)(proc.pid, signum)
        return proc.communicate(timeout=300)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("row", BACKENDS, ids=[r.name for r in BACKENDS])
def test_every_backend_keeps_the_training_contract(row: Row, tmp_path: Path) -> None:
    config = tmp_path / "train.yaml"
    config.write_text(
        yaml.safe_dump({**row.config, "name": f"contract_{row.name}", "total_timesteps": 10**8})
    )
    out = tmp_path / "run"

    # SIGINT: 130, a complete checkpoint, how to resume; no final files
    stderr = _stop_after_checkpoint(_start(config, out, *row.argv), out, 0, signal.SIGINT, row.group_signal)
    newest = list_checkpoints(out)[-1]
    assert "SIGINT" in stderr and f"checkpoint {newest.path}" in stderr and "--resume" in stderr, stderr[
        -3000:
    ]
    assert not (out / "eval.json").exists() and not list((out / "checkpoints").glob(".*"))

    # --resume, then SIGTERM: 143, and the checkpoint named under --quiet
    proc = _start(config, out, "--resume", *row.argv)
    stderr = _stop_after_checkpoint(proc, out, newest.step, signal.SIGTERM, row.group_signal)
    assert proc.returncode == 143, stderr[-3000:]
    newest = list_checkpoints(out)[-1]
    assert "SIGTERM" in stderr and f"checkpoint {newest.path}" in stderr
    assert newest.state["sessions"] == 2

    # --resume to an exact budget: at most one rollout past it
    target = newest.step + 1
    argv = ["--out", str(out), "--resume", "--total-timesteps", str(target), "--quiet", *row.argv]
    assert train_main(argv) == 0
    report = json.loads((out / "eval.json").read_text())
    assert target <= report["total_timesteps"] < target + row.rollout
    assert report["sessions"] == 3 and report["backend"] == row.name.split("-")[0]
    assert "learned" in report["summaries"] and len(report["summaries"]) >= 2
    curve = (out / "learning_curve.csv").read_text().splitlines()
    assert int(curve[1].split(",")[0]) == 0 and int(curve[-1].split(",")[0]) == report["total_timesteps"]

    # the model runs everywhere: --policy (formation) or evaluate (learner tasks)
    model = out / "model.zip"
    manifest = load_model(model).manifest
    if manifest["task"] == "formation":
        argv = ["run", "thesis/basic_4", "--policy", str(model), "--out", str(tmp_path / "ep"),
                "--set", "world.max_time=1.0", "--no-animation", "--quiet"]  # fmt: skip
    else:
        argv = ["evaluate", str(model), "--task", manifest["task"], "--seeds", "0-0"]
    assert cli_main(argv) == 0


@pytest.mark.parametrize("row", BACKENDS, ids=[r.name for r in BACKENDS])
def test_the_exported_model_acts_as_the_backends_live_model(row: Row, tmp_path: Path) -> None:
    backend = row.backend()
    config, target, _ = prepare({**row.config, "total_timesteps": 64}, tmp_path / "run", backend)
    backend.start(config, target, None, seed=3)
    try:
        backend.export(tmp_path / "model.zip", manifest_of(config, target, 0))
        model = load_model(tmp_path / "model.zip")
        observations = (
            np.random.default_rng(0).uniform(-1.0, 2.0, (9, model.observation_size)).astype(np.float32)
        )
        np.testing.assert_array_equal(model.predict(observations), backend.predict(observations))
    finally:
        backend.close()
