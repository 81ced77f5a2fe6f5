"""Arguments the learned-policy helpers pass on: the labeller's teacher settings, DAgger's
raw observations, the residual controller's seed."""

from types import SimpleNamespace

import numpy as np

from baselines.base import PerAgentPolicy
from baselines.learned.dead_zone import OutputDeadZone
from baselines.learned.imitation import Dagger, EnvLabeller
from baselines.learned.policy import SB3Policy


class _Venv:
    num_envs = 2

    def __init__(self) -> None:
        self.calls = []

    def env_method(self, name, *args):
        self.calls.append((name, args))
        return [np.array([0.5, -0.25]), np.array([1.0, 0.0])]


def test_env_labeller_asks_each_env_with_teacher_gain_and_speed():
    venv = _Venv()
    labels, active = EnvLabeller(venv, "gap", 0.7, 0.3)()
    assert venv.calls == [("teacher_action", ("gap", 0.7, 0.3))]
    assert labels.dtype == np.float32 and labels.tolist() == [[0.5, -0.25], [1.0, 0.0]]
    assert active.tolist() == [True, True]


def test_dagger_raw_prefers_the_unnormalised_observation():
    dagger = object.__new__(Dagger)
    original = np.array([[3.0, 4.0]])
    dagger.venv = SimpleNamespace(get_original_obs=lambda: original)
    assert dagger._raw(np.zeros((1, 2))) is original
    dagger.venv = SimpleNamespace()  # not a VecNormalize: the returned rows are raw
    returned = np.ones((1, 2))
    assert dagger._raw(returned) is returned


class _Controller:
    def __init__(self) -> None:
        self.seeds = []

    def reset(self, seed=None):
        self.seeds.append(seed)


def test_sb3_policy_reset_seeds_its_residual_controller():
    policy = object.__new__(SB3Policy)
    PerAgentPolicy.__init__(policy)
    policy.dead_zone = OutputDeadZone(0.0, 0)
    policy.controller = _Controller()
    policy.reset(42)
    policy.reset()
    assert policy.controller.seeds == [42, None]
    assert policy.seed is None
