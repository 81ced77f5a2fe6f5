"""The learner env: ``SingleAgentEnv`` beside ``LearnerVectorEnv``, and PPO on each (``make bench``).

Steps. Learner steps/s on ``join_near`` (thesis incumbents, episodes drawn as in training,
autoresets included): ``SingleAgentEnv`` (one step, ``reset()`` when an episode ends), both
as today (:func:`todays_incumbents`: the per-agent numpy controller) and with the batched
thesis controller behind its dict ``act``, against
:class:`~formation_env.wrappers.learner_vector.LearnerVectorEnv` at M = 1, 16, 64 (M learner
steps per call), in the same interleaved rounds, one core (the vector env's cast on one
thread). The same pair with ``zero`` incumbents shows what the envs cost without the
incumbents' controller.

Training. PPO as ``configs/train/join_near.yaml`` sets it up (objects encoding, [128, 128]
tanh, VecNormalize, one torch thread) for a fixed number of samples on each of: a
``DummyVecEnv`` of one ``SingleAgentEnv`` (``n_steps`` 2048, today's config; with today's
incumbents and with the batched controller's) and one
``LearnerSB3VecEnv`` of 16 worlds (``n_steps`` 128: the same 2048 samples per rollout);
samples/s and the share of wall time spent in the envs (:class:`baselines.learned.envs.TimedVecEnv`).
Time-boxed: ``--quick`` trains 4096 samples each, the full run 20480.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.timing import interleaved_medians

TASK = "join_near"
WORLDS = (1, 16, 64)
#: Samples per PPO measurement (full run, --quick).
TRAIN_SAMPLES = (20480, 4096)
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


def _single_case(others: str):
    from formation_env.wrappers import SingleAgentEnv

    if others == "today":
        env = SingleAgentEnv(TASK, others=todays_incumbents)
    else:
        env = SingleAgentEnv(TASK, overrides=[f"others.name={others}"])
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if terminated or truncated:
            env.reset()

    return step


def _vector_case(worlds: int, others: str):
    from formation_env.wrappers.learner_vector import LearnerVectorEnv

    env = LearnerVectorEnv(
        TASK, num_worlds=worlds, seed=0, num_threads=1, overrides=[f"others.name={others}"]
    )
    env.reset()
    rng = np.random.default_rng(0)
    return lambda: env.step(rng.uniform(-1, 1, (worlds, 2)).astype(np.float32))


def measure_steps(quick: bool = False) -> list[dict]:
    """One row per (incumbents, env): learner steps/s and the ratio to ``SingleAgentEnv``."""
    rows = []
    for others in ("thesis", "zero"):
        cases = {"single": _single_case(others)}
        if others == "thesis":
            cases["today"] = _single_case("today")
        for m in WORLDS:
            cases[f"vector_{m}"] = _vector_case(m, others)
        med = interleaved_medians(cases, rounds=3 if quick else 5, min_seconds=0.5 if quick else 2.0)
        single = 1.0 / med["single"]
        today = 1.0 / med["today"] if "today" in med else None
        named = [("SingleAgentEnv", 1, single)] + [
            ("LearnerVectorEnv", m, m / med[f"vector_{m}"]) for m in WORLDS
        ]
        if today is not None:
            named.insert(0, ("SingleAgentEnv, today's per-agent controller", 1, today))
        for env, worlds, rate in named:
            out = {
                "incumbents": others,
                "env": env,
                "worlds": worlds,
                "steps_per_s": rate,
                "vs_single": rate / single,
            }
            if today is not None:
                out["vs_today"] = rate / today
            rows.append(out)
    return rows


def _train(venv, n_steps: int, samples: int) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.learned.algorithms import policy_kwargs
    from baselines.learned.envs import TimedVecEnv

    torch.set_num_threads(1)
    timed = TimedVecEnv(venv)
    norm = VecNormalize(timed, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)
    model = PPO(
        "MlpPolicy",
        norm,
        n_steps=n_steps,
        batch_size=256,
        n_epochs=10,
        learning_rate=3e-4,
        policy_kwargs=policy_kwargs([128, 128], "tanh", -1.0),
        seed=0,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=samples)
    wall = time.perf_counter() - start
    done = int(model.num_timesteps)
    norm.close()
    return {"samples": done, "wall_s": wall, "samples_per_s": done / wall, "env_share": timed.seconds / wall}


def measure_training(quick: bool = False) -> list[dict]:
    """PPO samples/s and env share of wall time, SingleAgentEnv vs the vector env (M = 16)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.learned.envs import FirstResetSeed
    from formation_env.integrations.sb3_learner import make_learner_vec_env
    from formation_env.wrappers import SingleAgentEnv

    samples = TRAIN_SAMPLES[1 if quick else 0]

    def single(others: object) -> DummyVecEnv:
        env = SingleAgentEnv(TASK, others=others, overrides=TRAIN_OVERRIDES)
        return DummyVecEnv([lambda: Monitor(FirstResetSeed(env, 0), info_keywords=("is_success",))])

    rows = [
        {
            "env": "DummyVecEnv(SingleAgentEnv) today",
            "worlds": 1,
            **_train(single(todays_incumbents), 2048, samples),
        },
        {"env": "DummyVecEnv(SingleAgentEnv)", "worlds": 1, **_train(single(None), 2048, samples)},
    ]
    vector = make_learner_vec_env(TASK, 16, list(range(16)), overrides=TRAIN_OVERRIDES, num_threads=1)
    rows.append({"env": "LearnerSB3VecEnv", "worlds": 16, **_train(vector, 128, samples)})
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
