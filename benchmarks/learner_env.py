"""The learner env: ``SingleAgentEnv`` beside ``LearnerVectorEnv``, and PPO on each (``make bench``).

Steps. Learner steps/s on ``join_near`` (thesis incumbents, episodes drawn as in training),
every case on the same episodes (seeds 1000-1015, 64 for M = 64; 200 steps, the task's 20 s;
the same random actions): 16 ``SingleAgentEnv`` one after another as a ``DummyVecEnv`` steps
them, both as today (:func:`todays_incumbents`: the per-agent numpy controller) and with the
batched thesis controller behind its dict ``act``, and
:class:`~formation_env.wrappers.learner_vector.LearnerVectorEnv` at M = 1, 16, 64, one core
(the cast on one thread). The cases advance tick by tick, interleaved (:func:`_workload`), so
load drift on a shared machine falls on all of them alike. The same with ``zero`` incumbents
shows what the envs cost without the incumbents' controller.

Training. PPO as ``configs/train/join_near.yaml`` sets it up (objects encoding, [128, 128]
tanh, VecNormalize, one torch thread) for a fixed number of samples on each of: a
``DummyVecEnv`` of one ``SingleAgentEnv`` (``n_steps`` 2048, today's config; with today's
incumbents and with the batched controller's) and one
``LearnerSB3VecEnv`` of 16 worlds (``n_steps`` 128: the same 2048 samples per rollout);
samples/s and the share of wall time spent in the envs (:class:`baselines.learned.envs.TimedVecEnv`),
the three trained one rollout (and update) at a time in turn. Time-boxed: ``--quick`` trains
4096 samples each, the full run 20480.
"""

from __future__ import annotations

import time

import numpy as np

TASK = "join_near"
WORLDS = (1, 16, 64)
#: Samples per PPO measurement (full run, --quick), in rollouts of ``ROLLOUT`` samples.
TRAIN_SAMPLES = (20480, 4096)
ROLLOUT = 2048
#: Steps of each workload episode (the task's 20 s at 0.1 s: a whole episode unless it
#: succeeds), and the first episode seed.
EPISODE_STEPS = 200
SEED0 = 1000
#: The train config's overrides of the task (configs/train/join_near.yaml).
TRAIN_OVERRIDES = ("observation.encoding=objects",)


def todays_incumbents(env):
    """The incumbents as today's ``SingleAgentEnv`` runs them (before the batched controller):
    the per-agent numpy controller (``ReferenceThesisController``), built per episode after
    the registry lookup ``make_policy`` costs (two entry-point scans)."""
    from baselines.thesis import ReferenceThesisController
    from formation_env.policies import make_policy

    make_policy("zero", env)
    return ReferenceThesisController.from_env(env)


def _single_envs(others: str, seeds: list[int]):
    """One ``SingleAgentEnv`` per episode of the workload, as a ``DummyVecEnv`` holds them."""
    from formation_env.wrappers import SingleAgentEnv

    if others == "today":
        envs = [SingleAgentEnv(TASK, others=todays_incumbents) for _ in seeds]
    else:
        envs = [SingleAgentEnv(TASK, overrides=[f"others.name={others}"]) for _ in seeds]

    def reset() -> None:
        for env, seed in zip(envs, seeds, strict=True):
            env.reset(seed=seed)

    def step(actions: np.ndarray) -> None:
        for env, action in zip(envs, actions, strict=True):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    return reset, step


def _vector_envs(worlds: int, others: str, seeds: list[int]):
    """``LearnerVectorEnv``s of ``worlds`` worlds covering the workload's episodes."""
    from formation_env.wrappers.learner_vector import LearnerVectorEnv

    chunks = [seeds[c : c + worlds] for c in range(0, len(seeds), worlds)]
    envs = [
        LearnerVectorEnv(TASK, num_worlds=worlds, num_threads=1, overrides=[f"others.name={others}"])
        for _ in chunks
    ]

    def reset() -> None:
        for env, chunk in zip(envs, chunks, strict=True):
            env.reset(seed=chunk)

    def step(actions: np.ndarray) -> None:
        for c, env in enumerate(envs):
            env.step(actions[c * worlds : (c + 1) * worlds])

    return reset, step


def _workload(others: str, ticks: int) -> dict[str, float]:
    """Learner steps/s of each case over the same episodes, interleaved step by step.

    Every case runs the episodes of seeds ``SEED0 ..`` (16; 64 for M = 64) side by side with the
    same random actions; in each tick every case advances each of its episodes by one step,
    timed case by case, so that a drifting machine load falls on all cases alike. Resets
    (the first, and each autoreset when an episode ends) are timed with the steps.
    """
    seeds16 = list(range(SEED0, SEED0 + 16))
    seeds64 = list(range(SEED0, SEED0 + 64))
    cases = {"single": (_single_envs(others, seeds16), 16)}
    if others == "thesis":
        cases["today"] = (_single_envs("today", seeds16), 16)
    for m in WORLDS:
        cases[f"vector_{m}"] = (
            _vector_envs(m, others, seeds64 if m == 64 else seeds16),
            64 if m == 64 else 16,
        )
    actions = np.random.default_rng(0).uniform(-1, 1, (ticks, 64, 2)).astype(np.float32)
    seconds = dict.fromkeys(cases, 0.0)
    for (reset, step), n in cases.values():  # warm-up (compilation, caches), untimed
        reset()
        step(actions[0, :n])
    for name, ((reset, _), _) in cases.items():
        start = time.perf_counter()
        reset()
        seconds[name] += time.perf_counter() - start
    for t in range(ticks):
        for name, ((_, step), n) in cases.items():
            start = time.perf_counter()
            step(actions[t, :n])
            seconds[name] += time.perf_counter() - start
    return {name: ticks * n / seconds[name] for name, (_, n) in cases.items()}


def measure_steps(quick: bool = False) -> list[dict]:
    """One row per (incumbents, env): learner steps/s and the ratios to ``SingleAgentEnv``
    (and, with thesis incumbents, to today's ``SingleAgentEnv``); see :func:`_workload`."""
    ticks = 40 if quick else EPISODE_STEPS
    rows = []
    for others in ("thesis", "zero"):
        rate = _workload(others, ticks)
        single, today = rate["single"], rate.get("today")
        named = [("SingleAgentEnv", 1, single)] + [
            ("LearnerVectorEnv", m, rate[f"vector_{m}"]) for m in WORLDS
        ]
        if today is not None:
            named.insert(0, ("SingleAgentEnv, today's per-agent controller", 1, today))
        for env, worlds, value in named:
            out = {
                "incumbents": others,
                "env": env,
                "worlds": worlds,
                "steps_per_s": value,
                "vs_single": value / single,
            }
            if today is not None:
                out["vs_today"] = value / today
            rows.append(out)
    return rows


def _model(venv, n_steps: int):
    """PPO as the join_near train config sets it up, on ``venv`` timed by a ``TimedVecEnv``."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.learned.algorithms import policy_kwargs
    from baselines.learned.config import NetworkConfig
    from baselines.learned.envs import TimedVecEnv

    timed = TimedVecEnv(venv)
    norm = VecNormalize(timed, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)
    model = PPO(
        "MlpPolicy",
        norm,
        n_steps=n_steps,
        batch_size=256,
        n_epochs=10,
        learning_rate=3e-4,
        policy_kwargs=policy_kwargs(NetworkConfig(net_arch=[128, 128], activation="tanh", log_std_init=-1.0)),
        seed=0,
        verbose=0,
    )
    return model, timed


def measure_training(quick: bool = False) -> list[dict]:
    """PPO samples/s and the envs' share of its wall time: today's ``SingleAgentEnv``, the
    ``SingleAgentEnv`` with the batched controller, and the vector env (M = 16), one rollout
    of 2048 samples (and its update) each in turn, so that load drift falls on all alike."""
    import torch
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.learned.envs import FirstResetSeed
    from formation_env.integrations.sb3_learner import make_learner_vec_env
    from formation_env.wrappers import SingleAgentEnv

    torch.set_num_threads(1)
    rollouts = TRAIN_SAMPLES[1 if quick else 0] // ROLLOUT

    def single(others: object) -> DummyVecEnv:
        env = SingleAgentEnv(TASK, others=others, overrides=TRAIN_OVERRIDES)
        return DummyVecEnv([lambda: Monitor(FirstResetSeed(env, 0), info_keywords=("is_success",))])

    vector = make_learner_vec_env(TASK, 16, list(range(16)), overrides=TRAIN_OVERRIDES, num_threads=1)
    cases = {
        "DummyVecEnv(SingleAgentEnv) today": (1, _model(single(todays_incumbents), ROLLOUT)),
        "DummyVecEnv(SingleAgentEnv)": (1, _model(single(None), ROLLOUT)),
        "LearnerSB3VecEnv": (16, _model(vector, ROLLOUT // 16)),
    }
    wall = dict.fromkeys(cases, 0.0)
    for k in range(rollouts):
        for name, (_, (model, _)) in cases.items():
            start = time.perf_counter()
            model.learn(total_timesteps=ROLLOUT, reset_num_timesteps=k == 0)
            wall[name] += time.perf_counter() - start
    rows = []
    for name, (worlds, (model, timed)) in cases.items():
        done = int(model.num_timesteps)
        rows.append(
            {
                "env": name,
                "worlds": worlds,
                "samples": done,
                "wall_s": wall[name],
                "samples_per_s": done / wall[name],
                "env_share": timed.seconds / wall[name],
            }
        )
        model.get_env().close()
    for r in rows:
        r["vs_today"] = r["samples_per_s"] / rows[0]["samples_per_s"]
    return rows


def run(quick: bool = False, training: bool = True) -> dict:
    """Both measurements (training skipped with ``training=False``)."""
    out: dict = {"steps": measure_steps(quick)}
    if training:
        out["training"] = measure_training(quick)
    return out


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-training", action="store_true")
    args = parser.parse_args()
    print(json.dumps(run(quick=args.quick, training=not args.no_training), indent=2))
