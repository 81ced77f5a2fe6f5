"""SlotParallelEnv: fixed slots as PettingZoo agents while robots join and leave underneath."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import formation_env
from formation_env.vector import FormationVectorEnv
from formation_env.wrappers import SlotParallelEnv

#: Random joins on lattice slots and leaves by scripted exit, every few seconds.
CHURN = {
    "world": {"max_time": 6.0},
    "events": [
        dict(type="random", join_rate=0.8, leave_rate=0.5, max_joins=4, max_leaves=3, start=0.5, stop=5.0)
    ],
}


def test_pettingzoos_parallel_api_test_passes_on_a_churn_scenario():
    parallel_api_test(SlotParallelEnv("random_churn", **CHURN), num_cycles=80)


def test_every_slot_is_an_agent_until_the_end_and_infos_are_numbers_only():
    env = SlotParallelEnv("random_churn", **CHURN)
    obs, infos = env.reset(seed=3)
    assert env.agents == [f"slot_{k}" for k in range(10)]
    assert [infos[a]["agent_id"] for a in env.agents] == [1, 2, 3, 4, 5, 6, 0, 0, 0, 0]
    joined = left = 0
    ids_before = {a: infos[a]["agent_id"] for a in env.agents}
    steps = 0
    while env.agents:
        assert len(env.agents) == 10
        obs, rewards, terms, truncs, infos = env.step({a: np.full(2, 0.05, np.float32) for a in env.agents})
        steps += 1
        for a, info in infos.items():
            assert set(info) == {"active", "agent_id", "left"}
            assert type(info["active"]) is bool and type(info["agent_id"]) is int
            if not info["active"]:
                assert not obs[a].any() and rewards[a] == 0.0
            if env.agents:
                assert not terms[a] and not truncs[a]  # slots never end before the episode
            if info["agent_id"] and info["agent_id"] != ids_before[a] and not info["left"]:
                joined += 1
            left += info["left"]
        ids_before = {a: infos[a]["agent_id"] for a in infos}
    assert steps == 60 and all(truncs.values())
    assert joined >= 1 and left >= 1


def test_slot_env_equals_the_parallel_env():
    env = SlotParallelEnv("basic_4_lab", world={"max_time": 2.0})
    ref = formation_env.parallel_env("basic_4_lab", world={"max_time": 2.0})
    obs, _ = env.reset(seed=4)
    ref_obs, _ = ref.reset(seed=4)
    for slot, agent in zip(env.agents, ref.agents, strict=False):
        assert np.array_equal(obs[slot], ref_obs[agent])
    rng = np.random.default_rng(0)
    while ref.agents:
        acts = {f"slot_{k}": rng.uniform(-0.3, 0.3, 2).astype(np.float32) for k in range(4)}
        obs, rewards, *_ = env.step(acts)
        ref_obs, ref_rewards, *_ = ref.step({f"nexus_{k + 1}": acts[f"slot_{k}"] for k in range(4)})
        for k in range(4):
            assert np.array_equal(obs[f"slot_{k}"], ref_obs[f"nexus_{k + 1}"])
            assert rewards[f"slot_{k}"] == ref_rewards[f"nexus_{k + 1}"]
    assert env.agents == []


def test_bad_actions_name_the_slot():
    env = SlotParallelEnv("basic_4")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"unknown agent 'nexus_1'"):
        env.step({"nexus_1": np.zeros(2)})
    with pytest.raises(ValueError, match=r"action for 'slot_2': expected shape \(2,\)"):
        env.step({"slot_2": np.zeros(3)})
    with pytest.raises(ValueError, match=r"world 0, slot 1 \(robot 'nexus_2'\) is not finite"):
        env.step({"slot_1": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match=r"num_worlds=1"):
        SlotParallelEnv(FormationVectorEnv("basic_4", num_worlds=2))


def test_supersuit_and_sb3_train_through_the_slots():
    """SuperSuit's vector wrapper asserts a fixed agent set; through the slots it runs, past an
    episode end, and SB3's PPO learns on it."""
    supersuit = pytest.importorskip("supersuit", reason="supersuit is not installed (the dev extra has it)")
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")
    from stable_baselines3 import PPO

    vec = supersuit.pettingzoo_env_to_vec_env_v1(SlotParallelEnv("random_churn", **CHURN))
    vec.reset(seed=0)
    for _ in range(70):  # past the end of the 60-step episode: the vector wrapper resets
        vec.step(np.zeros((vec.num_envs, 2), np.float32))
    env = supersuit.concat_vec_envs_v1(vec, 1, num_cpus=0, base_class="stable_baselines3")
    model = PPO(
        "MlpPolicy", env, n_steps=16, batch_size=40, n_epochs=1, device="cpu"
    )  # no seed=: SuperSuit 3.11's wrapper has no seed()
    model.learn(total_timesteps=16 * env.num_envs * 2)
    assert model.num_timesteps == 16 * 10 * 2


def test_torchrl_pettingzoo_wrapper_runs_rollouts_through_the_slots():
    """TorchRL reads every agent at reset; with fixed slots it rolls out across joins, leaves
    and an episode end (it resets by itself)."""
    pytest.importorskip("torchrl", reason="torchrl is not installed (the dev extra has it)")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    env = PettingZooWrapper(
        SlotParallelEnv("random_churn", **CHURN), use_mask=True, categorical_actions=False
    )
    rollout = env.rollout(70, break_when_any_done=False)
    ids = rollout["next", "slot", "info", "agent_id"]
    assert rollout["slot", "observation"].shape == (70, 10, 360)
    assert ids.shape == (70, 10) and bool((ids[:, 6:] > 0).any())  # joiners reached spare slots
    assert bool(rollout["next", "done"].any())  # the 60-step episode ended inside the rollout
