"""``rllib_start.start_state`` from a model file that has *no* observation normaliser (the
shipped ``formation_dagger_ppo_rllib`` model, itself exported from RLlib): the RLlib module
gets the file's actor as it is (nothing to fold in) and then acts as the model does, and its
log-std is left alone.

Truth: ``start_state``'s docstring (the model file's actor and critic in place, its normaliser
folded in when it has one, the log-std left as it is) and ``LoadedModel.predict`` of the same
file on the same observations.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib")

import torch

from baselines.learned.manifest import NORMALIZER_MEMBER
from baselines.learned.model_io import load_model
from baselines.learned.rllib_start import start_state

MODEL = Path(__file__).resolve().parents[1] / "results" / "train" / "formation_dagger_ppo_rllib" / "model.zip"


def _module(obs_size: int, hidden: list[int]):
    import gymnasium as gym
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    return RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=gym.spaces.Box(-12.0, 12.0, (obs_size,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
        model_config={
            "fcnet_hiddens": hidden,
            "fcnet_activation": "tanh",
            "vf_share_layers": False,
            "free_log_std": True,
        },
    ).build()


def test_a_model_without_a_normaliser_starts_the_module_as_it_is() -> None:
    with zipfile.ZipFile(MODEL) as archive:
        assert NORMALIZER_MEMBER not in archive.namelist()
    model = load_model(MODEL)
    size = model.observation_size
    module = _module(size, [256, 256])
    before = module.state_dict()
    state = start_state(before, MODEL)
    np.testing.assert_array_equal(state["pi.log_std"], before["pi.log_std"])
    module.load_state_dict(state)
    rng = np.random.default_rng(2)
    observations = rng.uniform(0.0, 2.0, (32, size)).astype(np.float32)
    with torch.no_grad():
        out = module.forward_inference({"obs": torch.as_tensor(observations)})
    mean = out["action_dist_inputs"].numpy()[:, :2]
    np.testing.assert_allclose(np.clip(mean, -1, 1), model.predict(observations), atol=2e-5)
