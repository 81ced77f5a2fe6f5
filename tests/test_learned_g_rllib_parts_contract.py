"""Parts of the RLlib backend that need no Ray instance (``baselines.learned.rllib_backend``): the
reward-scaler statistics of every env of every env runner come back to the same env (keyed
``RUNNER/ENV``, the local runner counted as 0), and the time ``learn`` books as ``update`` is
the time spent inside ``algo.train()``, never more than the call took.

Truth: the backend's docstrings (``_scaler_states``: ``{"RUNNER/ENV": statistics}`` of one env
runner's envs; a checkpoint restores the reward scalers) and ``baselines.learned.timing``
(``update``: the gradient steps between rollouts, s) on scripted stand-ins for RLlib's
runners and ``Algorithm``; the training env's ``env_config`` by hand (scale, dead zone, memory,
SB3's reward scaling: clip 10, epsilon 1e-8, the run's gamma).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

pytest.importorskip("ray")

from baselines.learned.rllib_backend import RLlibBackend, _load_scaler_states, _scaler_states
from baselines.learned.signals import StopFlag


class _Env:
    def __init__(self, state=None) -> None:
        self.state, self.loaded = state, "never"

    def scaler_state(self):
        return self.state

    def load_scaler_state(self, state) -> None:
        self.loaded = state


def _runner(index, envs):
    # RLlib wraps its envs: the backend reads each one's ``unwrapped``
    return SimpleNamespace(
        worker_index=index, env=SimpleNamespace(envs=[SimpleNamespace(unwrapped=e) for e in envs])
    )


@pytest.mark.parametrize("index", [0, None, 3])
def test_scaler_statistics_return_to_the_env_they_came_from(index) -> None:
    states = {"mean": 1.0}, {"mean": -2.0}
    saved = _scaler_states(_runner(index, [_Env(states[0]), _Env(states[1]), _Env(None)]))
    runner_key = index or 0
    assert saved == {f"{runner_key}/0": states[0], f"{runner_key}/1": states[1]}  # no state, no entry
    fresh = [_Env(), _Env(), _Env()]
    _load_scaler_states(saved, _runner(index, fresh))
    assert [env.loaded for env in fresh] == [states[0], states[1], None]


def test_a_runner_loads_only_its_own_statistics() -> None:
    saved = {"0/0": {"mean": 1.0}, "2/0": {"mean": 5.0}}
    local, remote = _Env(), _Env()
    _load_scaler_states(saved, _runner(0, [local]))
    _load_scaler_states(saved, _runner(2, [remote]))
    assert (local.loaded, remote.loaded) == ({"mean": 1.0}, {"mean": 5.0})


class _SlowAlgo:
    """``train()`` sleeps a little and reports 10 env steps."""

    def __init__(self) -> None:
        runner = SimpleNamespace(worker_index=0, env=SimpleNamespace(envs=[]))
        self.env_runner_group = SimpleNamespace(foreach_env_runner=lambda f: [f(runner)])
        self.learner_group = SimpleNamespace(foreach_learner=lambda func: [])

    def train(self):
        time.sleep(0.01)
        return {"env_runners": {"num_env_steps_sampled": 10}}


def test_the_update_time_is_the_time_inside_train_and_no_more() -> None:
    backend = RLlibBackend()
    backend.config, backend.k, backend.algo = SimpleNamespace(critic_warmup=0), 1, _SlowAlgo()
    start = time.perf_counter()
    backend.learn(20, StopFlag())  # two iterations of 10 rows
    took = time.perf_counter() - start
    assert backend.counters()["iterations"] == 2
    assert 0.0 < backend.split["update"] <= took
    assert backend.split["env"] == backend.split["policy"] == 0.0


def test_the_env_config_carries_the_scenario_encoding_action_and_reward_scaling() -> None:
    from baselines.learned.config import FormationTrainConfig, resolve
    from baselines.learned.rllib_backend import env_config

    scenario_fields = {
        "name": "short",
        "world": {"max_time": 0.3},
        "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    }
    config = FormationTrainConfig.model_validate(
        {
            "task": "formation",
            "scenario": scenario_fields,
            "observation": {"encoding": "objects_range", "objects": 4},
            "action": {"scale": 0.25, "dead_zone": 0.02, "dead_zone_memory": 2},
            "normalize": {"observations": False, "rewards": True},
            "hyperparameters": {"gamma": 0.95},
            "total_timesteps": 100,
        }
    )
    resolved, scenario = resolve(config)
    assert env_config(resolved, scenario) == {
        "config": scenario.model_dump(mode="json"),
        "observation": {"encoding": "objects_range", "objects": 4},
        "action": {"scale": 0.25, "dead_zone": 0.02, "dead_zone_memory": 2},
        "reward_scaling": {"gamma": 0.95, "clip": 10.0, "epsilon": 1e-8},
    }
    plain = resolved.model_copy(
        update={"normalize": resolved.normalize.model_copy(update={"rewards": False})}
    )
    assert "reward_scaling" not in env_config(plain, scenario)
