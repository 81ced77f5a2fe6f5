"""SB3VecEnv (rows per (world, slot)) and MaskedPPO (idle rows never train)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from baselines.learned.masked import MaskedPPO, MaskedRolloutBuffer
from formation_env.integrations.sb3 import SB3VecEnv

CHURN = {
    "world": {"max_time": 4.0},
    "events": [
        dict(
            type="random",
            join_rate=1.2,
            leave_rate=0.8,
            max_joins=4,
            max_leaves=3,
            start=0.3,
            stop=3.5,
            leave_mode="despawn",
        )
    ],
}


def make_env(**kwargs) -> SB3VecEnv:
    return SB3VecEnv("random_churn", num_worlds=2, seed=1, **CHURN, **kwargs)


# --------------------------------------------------------------------------- the adapter
def test_rows_follow_robot_lives_on_a_churn_timeline():
    env = make_env()
    obs = env.reset()
    assert env.num_envs == 20 and obs.shape == (20, 360)
    lives, leaves, truncations = [], 0, 0
    held = env.active.copy()
    for _ in range(90):  # past the 40-step episode twice
        env.step_async(np.zeros((20, 2), np.float32))
        obs, rewards, dones, infos = env.step_wait()
        assert rewards.dtype == np.float32 and dones.dtype == bool
        for i in np.flatnonzero(dones).tolist():
            assert held[i], "only a row holding a robot can end an episode"
            info = infos[i]
            assert info["terminal_observation"].shape == (360,) and info["terminal_observation"].any()
            lives.append(info["episode"]["l"])
            if info["TimeLimit.truncated"]:
                truncations += 1
            else:
                leaves += 1
                assert not obs[i].any() and not info["active"]  # idle from here on
        idle = ~np.array([info["active"] for info in infos])
        assert not obs[idle].any() and not rewards[~held].any()
        held = env.active.copy()
    assert leaves >= 2 and truncations >= 12 and max(lives) == 40


def test_vecenv_contract_and_wrappers():
    env = make_env()
    assert env.seed(3) == [3] * 20
    first = env.reset()
    again = make_env()
    again.seed(3)
    assert np.array_equal(first, again.reset())
    assert env.get_attr("num_slots") == [10] * 20 and env.get_attr("num_slots", indices=[0, 5]) == [10, 10]
    assert env.env_method("slot_agents", 0, indices=[1]) == [env.vector.slot_agents(0)]
    assert env.env_is_wrapped(VecMonitor) == [False] * 20
    env.set_attr("info_positions", False)
    assert env.render() is None
    with pytest.raises(ValueError, match=r"expected shape \(20, 2\).*2 worlds x 10 slots"):
        env.step_async(np.zeros((10, 2)))
    wrapped = VecNormalize(VecMonitor(env))
    obs = wrapped.reset()
    obs, _, _, infos = wrapped.step(np.zeros((20, 2), np.float32))
    assert obs.shape == (20, 360) and len(infos) == 20
    env.close()


# --------------------------------------------------------------------------- masking
def _rollout(model: MaskedPPO) -> MaskedRolloutBuffer:
    _, callback = model._setup_learn(model.n_steps * model.n_envs, callback=None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    model.rollout_buffer.mask_source = None  # the env: not copyable, and no longer needed
    return model.rollout_buffer


def _loss_and_grads(model: MaskedPPO, buffer: MaskedRolloutBuffer):
    np.random.seed(7)  # noqa: NPY002 - the buffer shuffles with the global generator, as SB3 does
    (batch,) = list(buffer.get(None))
    values, log_prob, entropy = model.policy.evaluate_actions(batch.observations, batch.actions)
    advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
    ratio = th.exp(log_prob - batch.old_log_prob)
    policy_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 0.8, 1.2)).mean()
    loss = policy_loss + 0.5 * ((batch.returns - values.flatten()) ** 2).mean() - 0.01 * entropy.mean()
    model.policy.zero_grad()
    loss.backward()
    grads = [p.grad.clone() for p in model.policy.parameters() if p.grad is not None]
    return batch, loss.detach(), grads


def _tamper_idle(buffer: MaskedRolloutBuffer) -> MaskedRolloutBuffer:
    """A copy whose idle rows hold garbage everywhere they hold data."""
    other = copy.deepcopy(buffer)
    idle = ~other.active
    rng = np.random.default_rng(0)
    other.observations[idle] = rng.uniform(0, 12, other.observations[idle].shape)
    other.actions[idle] = rng.normal(0, 5, other.actions[idle].shape)
    other.rewards[idle] = rng.normal(0, 100, other.rewards[idle].shape)
    other.values[idle] = rng.normal(0, 100, other.values[idle].shape)
    other.log_probs[idle] = rng.normal(0, 100, other.log_probs[idle].shape)
    other.compute_returns_and_advantage(other.last_values, other.last_dones)
    return other


@pytest.fixture(scope="module")
def rollout():
    th.manual_seed(0)
    model = MaskedPPO("MlpPolicy", make_env(), n_steps=48, batch_size=64, seed=0, device="cpu")
    return model, _rollout(model)


def test_idle_rows_change_nothing_the_loss_or_gradients_see(rollout):
    model, buffer = rollout
    assert 0.2 < buffer.active.mean() < 0.9  # idle rows exist, and so do active ones
    tampered = _tamper_idle(buffer)
    assert np.array_equal(buffer.advantages[buffer.active], tampered.advantages[buffer.active])
    batch_a, loss_a, grads_a = _loss_and_grads(model, copy.deepcopy(buffer))
    batch_b, loss_b, grads_b = _loss_and_grads(model, copy.deepcopy(tampered))
    assert len(batch_a.observations) == buffer.active_count
    assert th.equal(batch_a.observations, batch_b.observations) and th.equal(loss_a, loss_b)
    assert all(th.equal(a, b) for a, b in zip(grads_a, grads_b, strict=True))


def test_without_the_mask_idle_rows_would_train(rollout):
    """The same tampering does reach an unmasked buffer's samples: the test above can fail."""
    _, buffer = rollout
    tampered = _tamper_idle(buffer)
    tampered.active[:] = True
    buffer = copy.deepcopy(buffer)
    buffer.active[:] = True
    np.random.seed(7)  # noqa: NPY002 - the buffer shuffles with the global generator, as SB3 does
    (a,) = list(buffer.get(None))
    np.random.seed(7)  # noqa: NPY002 - the buffer shuffles with the global generator, as SB3 does
    (b,) = list(tampered.get(None))
    assert not th.equal(a.observations, b.observations)


def test_a_masked_ppo_smoke_run_learns_and_saves(tmp_path):
    env = VecNormalize(make_env())
    model = MaskedPPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=32 * 20 * 2)
    assert len(model.ep_info_buffer) >= 1 and all(ep["l"] <= 40 for ep in model.ep_info_buffer)
    model.save(tmp_path / "model.zip")
    loaded = MaskedPPO.load(tmp_path / "model.zip", device="cpu")
    assert isinstance(loaded.rollout_buffer_class, type) and issubclass(
        loaded.rollout_buffer_class, MaskedRolloutBuffer
    )
    assert isinstance(PPO, type)


def test_rows_on_a_scripted_timeline(slot_timeline):
    """Despawn of nexus_2 at 0.5 s (row 1), spawns of nexus_4/5 at 1.0 s into rows 1 and 3,
    truncation at 2.0 s with a same-step reset: every row's flags, terminal observation and
    robot-life length exactly."""
    env = SB3VecEnv(slot_timeline, num_worlds=1, seed=0)
    obs = env.reset()
    assert env.num_envs == 5 and env.active.tolist() == [True, True, True, False, False]
    before = obs[1].copy()
    for step in range(1, 21):
        obs, rewards, dones, infos = env.step(np.zeros((5, 2), np.float32))
        active = [info["active"] for info in infos]
        if step == 5:  # nexus_2 despawns: its row ends with its last scan, idle from now on
            assert dones.tolist() == [False, True, False, False, False]
            assert np.array_equal(infos[1]["terminal_observation"], before)
            assert not infos[1]["TimeLimit.truncated"] and infos[1]["episode"]["l"] == 5
            assert not obs[1].any() and active == [True, False, True, False, False]
        elif step == 10:  # the joiners take rows 1 and 3; their first reward follows their first action
            assert not dones.any() and active == [True, True, True, True, False]
            assert obs[1].any() and obs[3].any() and rewards[1] == 0.0 and rewards[3] == 0.0
        elif step == 20:  # time runs out: every robot's life ends truncated, the world restarts
            assert dones.tolist() == [True, True, True, True, False]
            assert all(infos[i]["TimeLimit.truncated"] for i in range(4))
            assert [infos[i]["episode"]["l"] for i in range(4)] == [20, 10, 20, 10]
            assert active == [True, True, True, False, False]  # the new episode's three robots
        else:
            assert not dones.any(), step
        before = obs[1].copy()
