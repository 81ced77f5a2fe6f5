"""The rllib backend's ``init_from`` without Ray: ``init_problems`` lists several mismatches in
the manifest's order (algorithm, observation, network, action, normalizer), each naming the
file, the field and the config's value; ``start_state`` on a hand-built module state (numpy or
torch, each keeps its type and dtype) puts the file's weights in place, folds the normaliser
into the first layers only, leaves the log-std alone, and names the file and the weight that
has no place in the module.

Truth: ``baselines.learned.rllib_start``'s docstring (the name table, ``W' = W / sqrt(var +
epsilon)``, ``b' = b - W' @ mean``, log-std not loaded, ``_like``: ``old``'s type and dtype),
``init_problems``' docstring, and the shipped DAgger model file read with the project's own
loaders (its weights, its normaliser's statistics)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from baselines.learned.config import load_train_config, resolve
from baselines.learned.model_io import ModelLoadError, _read_weights
from baselines.learned.normalizer import ObservationNormalizer
from baselines.learned.rllib_start import init_problems, rllib_name, start_state

ROOT = Path(__file__).resolve().parents[1]
DAGGER = ROOT / "results" / "train" / "formation_dagger" / "model.zip"
FIRST = ("encoder.actor_encoder.net.mlp.0.", "encoder.critic_encoder.net.mlp.0.")


def _file_weights() -> dict[str, np.ndarray]:
    with zipfile.ZipFile(DAGGER) as archive:
        weights = _read_weights(DAGGER, archive.read("policy.pth"))
    return {name: tensor.numpy().copy() for name, tensor in weights.items()}


def _statistics() -> ObservationNormalizer:
    with zipfile.ZipFile(DAGGER) as archive:
        return ObservationNormalizer.from_bytes(archive.read("normalizer.npz"), 24)


def _module_state(kind: str) -> dict:
    """A module state of the file's shapes, all zeros, plus the module's own log-std."""
    state = {rllib_name(name): np.zeros(value.shape, np.float32) for name, value in _file_weights().items()}
    state["pi.log_std"] = np.full(2, -1.0, np.float32)
    if kind == "torch":
        import torch

        state = {name: torch.as_tensor(value) for name, value in state.items()}
    return state


@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_start_state_keeps_each_entrys_type_and_float32_dtype(kind) -> None:
    state = start_state(_module_state(kind), DAGGER)
    for name, value in state.items():
        if kind == "torch":
            import torch

            assert isinstance(value, torch.Tensor) and value.dtype == torch.float32, name
        else:
            assert isinstance(value, np.ndarray) and value.dtype == np.float32, name


def test_start_state_copies_the_weights_and_folds_the_normaliser_into_the_first_layers() -> None:
    file, stats = _file_weights(), _statistics()
    state = start_state(_module_state("numpy"), DAGGER)
    np.testing.assert_array_equal(state["pi.log_std"], [-1.0, -1.0])  # log_std_init's, not the file's
    for sb3, value in file.items():
        target = rllib_name(sb3)
        if sb3 == "log_std" or target.startswith(FIRST):
            continue
        np.testing.assert_array_equal(state[target], value)  # float32 -> float64 -> float32 exactly
    scale = 1.0 / np.sqrt(stats.var.astype(np.float64) + stats.epsilon)
    for sb3, first in (("mlp_extractor.policy_net.0.", FIRST[0]), ("mlp_extractor.value_net.0.", FIRST[1])):
        weight = file[sb3 + "weight"].astype(np.float64) * scale[None, :]
        bias = file[sb3 + "bias"].astype(np.float64) - weight @ stats.mean.astype(np.float64)
        np.testing.assert_allclose(state[first + "weight"], weight.astype(np.float32), rtol=1e-6)
        np.testing.assert_allclose(state[first + "bias"], bias.astype(np.float32), rtol=1e-5, atol=1e-6)


def test_a_file_weight_with_no_place_in_the_module_is_named_with_the_file() -> None:
    state = _module_state("numpy")
    del state["vf.net.mlp.0.weight"]
    with pytest.raises(ModelLoadError) as caught:
        start_state(state, DAGGER)
    assert caught.value.path == DAGGER
    assert str(caught.value) == (
        f"{DAGGER}: init_from: value_net.weight has no place in the RLlib module (vf.net.mlp.0.weight)"
    )


def test_several_mismatches_come_in_the_manifests_order() -> None:
    config, scenario = resolve(
        load_train_config(
            "formation_dagger_ppo_rllib",
            [
                f"init_from={DAGGER}",
                "normalize.observations=false",
                "network.activation=relu",
                "network.net_arch=[128, 128]",
                "observation.objects=4",
            ],
        )
    )
    problems = init_problems(config, scenario)
    assert [field for field, _ in problems] == ["init_from"] * 4
    prefix = f"{DAGGER}: the model's "
    assert [text.removeprefix(prefix) for _, text in problems] == [
        "observation.objects is 6, but the config's observation.objects is 4",
        "network.net_arch is ([256, 256], [256, 256]), but the config's network.net_arch (actor, critic) "
        "is ([128, 128], [128, 128])",
        "network.activation is 'tanh', but the config's network.activation is 'relu'",
        "normalizer is True, but the config's normalize.observations is False",
    ]
