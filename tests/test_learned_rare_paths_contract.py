"""A training path only a worker process takes, run here in-process.

* ``EnvFactory(..., in_worker=True)`` (what each ``SubprocVecEnv`` worker calls): the worker
  leaves SIGINT and SIGTERM to the trainer (ignored), runs torch on one thread and caps the
  package's ``threads=None`` at one unless ``FORMATION_ENV_THREADS`` chooses.

Truth: ``baselines.learned.envs``' docstring; the process state is read back with ``signal.getsignal``, ``torch.get_num_threads`` and
``formation_env.sim.compiled.thread_limit`` and restored after each test.
"""

from __future__ import annotations

import signal

import pytest
import torch

from baselines.learned.envs import EnvFactory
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
