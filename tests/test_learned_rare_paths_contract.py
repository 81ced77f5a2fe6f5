"""Two training paths only a worker process or a bare ``--resume`` takes, run here in-process.

* ``EnvFactory(..., in_worker=True)`` (what each ``SubprocVecEnv`` worker calls): the worker
  leaves SIGINT and SIGTERM to the trainer (ignored), runs torch on one thread and caps the
  package's ``threads=None`` at one unless ``FORMATION_ENV_THREADS`` chooses.
* ``prepare(None, out, ...)``: only ``--resume`` may omit the train config, and then the run's
  own ``config.yaml`` is the one used.

Truth: ``baselines.learned.envs``' and ``baselines.learned.pipeline``'s docstrings; the
process state is read back with ``signal.getsignal``, ``torch.get_num_threads`` and
``formation_env.sim.compiled.thread_limit`` and restored after each test.
"""

from __future__ import annotations

import json
import signal

import pytest
import torch

from baselines.learned.config import config_yaml, load_train_config, resolve
from baselines.learned.envs import EnvFactory
from baselines.learned.pipeline import prepare
from baselines.learned.rundir import RunDirError
from formation_env.sim import compiled


@pytest.fixture
def process_state(monkeypatch):
    """Restore the signal handlers, torch's thread count and the package's thread cap."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    threads = torch.get_num_threads()
    monkeypatch.setattr(compiled, "_THREAD_LIMIT", None)
    yield
    for signum, handler in handlers.items():
        signal.signal(signum, handler)
    torch.set_num_threads(threads)


def test_a_worker_env_ignores_the_stop_signals_and_runs_on_one_thread(process_state, monkeypatch):
    monkeypatch.delenv("FORMATION_ENV_THREADS", raising=False)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    env = EnvFactory("join_near", 7, in_worker=True)()
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    assert torch.get_num_threads() == 1 and compiled.thread_limit() == 1
    obs, _ = env.reset()
    assert obs.shape == env.observation_space.shape


def test_a_worker_env_leaves_the_thread_cap_to_formation_env_threads(process_state, monkeypatch):
    monkeypatch.setenv("FORMATION_ENV_THREADS", "2")
    EnvFactory("join_near", 7, in_worker=True)()
    assert compiled._THREAD_LIMIT is None  # not capped: the variable decides
    assert torch.get_num_threads() == 1


def test_the_trainers_own_env_changes_no_process_state(process_state, monkeypatch):
    monkeypatch.delenv("FORMATION_ENV_THREADS", raising=False)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    torch.set_num_threads(2)
    EnvFactory("join_near", 7, in_worker=False)()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert torch.get_num_threads() == 2 and compiled._THREAD_LIMIT is None


class _LearnerBackend:
    name = "toy"
    kinds = ("learner",)

    def problems(self, config, target):
        return []


def _tiny() -> dict:
    return {
        "name": "tiny",
        "task": "join_near",
        "task_overrides": ["max_time=2.0"],
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "total_timesteps": 128,
        "evaluation": {"every": 128, "validation_seeds": [10000, 10001], "test_seeds": [20000, 20001]},
        "checkpoint": {"every": 128, "keep": 2},
    }


def test_without_a_config_only_a_resume_may_start(tmp_path):
    with pytest.raises(RunDirError) as error:
        prepare(None, tmp_path / "fresh", _LearnerBackend())
    assert str(error.value) == "a train config is needed (only --resume can take the run's own)"
    assert not (tmp_path / "fresh").exists()


def test_a_resume_without_a_config_takes_the_runs_own(tmp_path):
    out = tmp_path / "run"
    step = out / "checkpoints" / "step_128"
    step.mkdir(parents=True)
    own = resolve(load_train_config(_tiny()))[0]
    (out / "config.yaml").write_text(config_yaml(own, "run"), encoding="utf-8")
    (step / "state.json").write_text(json.dumps({"timesteps": 128, "backend": "toy"}), encoding="utf-8")
    resolved, task, checkpoint = prepare(None, out, _LearnerBackend(), resume=True)
    assert resolved == own and task.name == "join_near" and task.max_time == 2.0
    assert checkpoint is not None and checkpoint.step == 128
