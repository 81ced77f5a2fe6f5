"""Shared test setup: headless rendering, hypothesis profile, tiny trained models."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.register_profile("thorough", parent=settings.get_profile("default"), max_examples=1500)
# `make mutate`: few examples, the same ones every run, so that each mutant's verdict is repeatable.
settings.register_profile(
    "mutate", parent=settings.get_profile("default"), max_examples=10, derandomize=True, database=None
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


# --------------------------------------------------------------------------- slot timeline
@pytest.fixture
def slot_timeline() -> dict:
    """Three robots; nexus_2 despawns at 0.5 s, nexus_4 and nexus_5 spawn at 1.0 s, 2 s long
    (the scripted timeline of the vector env's and the SB3 adapter's slot-trace tests)."""
    return {
        "name": "slot_timeline",
        "world": {"max_time": 2.0},
        "agents": {"lattice": {"n": 3}},
        "events": [
            {"type": "despawn", "time": 0.5, "name": "nexus_2"},
            {"type": "spawn", "time": 1.0, "name": "nexus_4", "position": [0.0, -3.0]},
            {"type": "spawn", "time": 1.0, "name": "nexus_5", "position": [3.0, 3.0]},
        ],
    }


# --------------------------------------------------------------------------- tiny trained models
# Shared by tests/test_learned_policy.py and tests/test_policy_specs.py. stable-baselines3 and
# torch (the 'train' extra) are imported inside the fixtures, so other tests never load them.

#: The observation layout of the join_near task: one 360-ray scan and the last action.
LEARNED_MANIFEST = {
    "observation": {"rays": 360, "history": 1, "last_action": True},
    "action": {"max_speed": 0.6},
    "task": "join_near",
    "learner": "nexus_1",
}


@pytest.fixture(scope="session")
def learned_models(tmp_path_factory):
    """``{"ppo": (model, path), "ppo_norm": (model, path, vec_normalize), "sac": (model, path)}``:
    tiny models trained for a few steps on ``join_near``, saved with ``save_model``."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from baselines.learned import save_model
    from formation_env.wrappers import SingleAgentEnv, make_learner_env

    folder = tmp_path_factory.mktemp("models")
    small = {"net_arch": [16, 16]}
    ppo_args = {"n_steps": 64, "batch_size": 32, "n_epochs": 1, "seed": 0, "device": "cpu"}
    models = {}
    ppo = PPO("MlpPolicy", SingleAgentEnv("join_near"), policy_kwargs=small, **ppo_args).learn(64)
    models["ppo"] = (ppo, save_model(ppo, folder / "ppo.zip", dict(LEARNED_MANIFEST, algorithm="ppo")))
    venv = VecNormalize(DummyVecEnv([make_learner_env("join_near")]))
    ppo_norm = PPO("MlpPolicy", venv, policy_kwargs=small, **ppo_args).learn(64)
    path = save_model(ppo_norm, folder / "ppo_norm.zip", LEARNED_MANIFEST, normalizer=venv)
    models["ppo_norm"] = (ppo_norm, path, venv)
    sac = SAC(
        "MlpPolicy",
        SingleAgentEnv("join_near"),
        learning_starts=0,
        buffer_size=64,
        batch_size=8,
        seed=0,
        device="cpu",
        policy_kwargs=small,
    ).learn(8)
    models["sac"] = (sac, save_model(sac, folder / "sac.zip", dict(LEARNED_MANIFEST, algorithm="sac")))
    objects = ["observation.encoding=objects", "observation.objects=4", "observation.history=2"]
    ppo_objects = PPO(
        "MlpPolicy",
        SingleAgentEnv("join_near", overrides=objects),
        policy_kwargs=dict(net_arch=[16, 16]),
        **ppo_args,
    ).learn(64)
    manifest = dict(LEARNED_MANIFEST, algorithm="ppo")
    manifest["observation"] = dict(
        manifest["observation"], history=2, encoding="objects", objects=4, low=0.0, high=12.0
    )
    models["ppo_objects"] = (ppo_objects, save_model(ppo_objects, folder / "ppo_objects.zip", manifest))
    return models


@pytest.fixture(scope="session")
def learner_observations():
    """float32 ``(24, 362)``: join_near observation vectors of a seeded random walk."""
    import numpy as np

    from formation_env.wrappers import SingleAgentEnv

    env = SingleAgentEnv("join_near")
    observation, _ = env.reset(seed=3)
    env.action_space.seed(3)
    rows = []
    for _ in range(24):
        rows.append(observation)
        observation, *_ = env.step(env.action_space.sample())
    return np.stack(rows).astype(np.float32)


# --------------------------------------------------------------------------- tiny rllib runs
#: 1 s (10 steps); nexus_2 leaves at 0.5 s, the other two are still there at the time-out.
TIME_OUT_SCENARIO = {
    "name": "time_out",
    "world": {"max_time": 1.0},
    "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    "events": [{"type": "despawn", "name": "nexus_2", "time": 0.5}],
}


#: How RLlib's episodes of :data:`TIME_OUT_SCENARIO` end: ``{"__all__" or robot:
#: (is_terminated, is_truncated)}`` of the ``MultiAgentEpisode`` and of each robot's episode.
TIME_OUT_ENDS = {
    "__all__": (False, True),
    "nexus_1": (False, True),
    "nexus_2": (True, False),
    "nexus_3": (False, True),
}


@pytest.fixture
def time_out() -> tuple[dict, dict]:
    """``(scenario, ends)``: fresh copies of :data:`TIME_OUT_SCENARIO` and :data:`TIME_OUT_ENDS`."""
    import copy

    return copy.deepcopy(TIME_OUT_SCENARIO), dict(TIME_OUT_ENDS)


@pytest.fixture
def rllib_run(tmp_path):
    """``make(backend, num_worlds=1, n_steps=8) -> (train config, scenario)``: a tiny task
    ``formation`` config on :data:`TIME_OUT_SCENARIO`, resolved for ``backend`` (an
    ``RLlibBackend``) by the training pipeline's ``prepare`` (nothing is built or written)."""
    import yaml

    from baselines.learned.pipeline import prepare

    def make(backend, num_worlds: int = 1, n_steps: int = 8):
        (tmp_path / "time_out.yaml").write_text(yaml.safe_dump(TIME_OUT_SCENARIO))
        train = {
            "name": "tiny_rllib", "task": "formation", "scenario": str(tmp_path / "time_out.yaml"),
            "num_worlds": num_worlds, "network": {"net_arch": [8]}, "total_timesteps": 100,
            "hyperparameters": {"n_steps": n_steps, "batch_size": n_steps * num_worlds, "n_epochs": 1},
            "normalize": {"observations": False, "rewards": False},
            "evaluation": {"every": 10**9, "churn": TIME_OUT_SCENARIO, "scenarios": [],
                           "validation_seeds": [1, 2], "test_seeds": [3, 4]},
        }  # fmt: skip
        (tmp_path / "train.yaml").write_text(yaml.safe_dump(train))
        config, scenario, _ = prepare(tmp_path / "train.yaml", tmp_path / "run", backend)
        return config, scenario

    return make


@pytest.fixture(scope="module")
def ray_instance():
    """A real local Ray instance for the requesting module (2 CPUs), shut down afterwards;
    the formation envs registered (``formation_env``, the rllib backend's recipe env)."""
    ray = pytest.importorskip("ray")

    from baselines.learned.rllib_env import register_recipe
    from formation_env.integrations.ray_session import start_ray, stop_ray

    start_ray(num_cpus=2)  # retries a start that times out on a busy machine
    register_recipe()
    yield ray
    stop_ray()
