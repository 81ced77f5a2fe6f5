"""Model files (``baselines.learned.model_io``) on a tiny untrained PPO model: the manifest's
size limit at its boundary, weights that are not a state dict of tensors, weights that lack
entries of the manifest's network, a model whose space disagrees with its manifest, and a
``VecNormalize``-like normaliser that does not normalise observations.

Truth: the module docstring (every problem is a one-line ``ModelLoadError`` starting with the
path and naming the problem; a ``normalizer.npz`` only when the model was trained behind a
``VecNormalize`` that normalises observations) and ``manifest._MANIFEST_LIMIT`` (a manifest
member larger than it is refused, one of that size is read).
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from baselines.learned.manifest import _MANIFEST_LIMIT, MANIFEST_MEMBER, NORMALIZER_MEMBER, WEIGHTS_MEMBER
from baselines.learned.model_io import ModelLoadError, load_model, save_model

from tiny_models import MANIFEST, RAYS, tiny_ppo, write_zip, zip_members


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    return save_model(tiny_ppo(), tmp_path_factory.mktemp("model") / "tiny.zip", MANIFEST)


def _problem(path: Path) -> str:
    with pytest.raises(ModelLoadError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    return message[len(f"{path}: ") :]


def _padded_manifest(good: Path, size: int) -> bytes:
    text = zip_members(good)[MANIFEST_MEMBER].decode("utf-8").rstrip("\n")
    return (text + " " * (size - len(text))).encode("utf-8")


def test_a_manifest_of_exactly_the_limit_is_read_and_one_byte_more_is_refused(good, tmp_path) -> None:
    members = zip_members(good)
    members[MANIFEST_MEMBER] = _padded_manifest(good, _MANIFEST_LIMIT)
    assert len(members[MANIFEST_MEMBER]) == _MANIFEST_LIMIT
    at_limit = load_model(write_zip(tmp_path / "at_limit.zip", members))
    assert at_limit.observation_size == RAYS
    members[MANIFEST_MEMBER] = _padded_manifest(good, _MANIFEST_LIMIT + 1)
    assert _problem(write_zip(tmp_path / "over.zip", members)) == (
        f"{MANIFEST_MEMBER} is {_MANIFEST_LIMIT + 1} bytes, too large to be what it claims"
    )


def _torch_bytes(value) -> bytes:
    buffer = io.BytesIO()
    torch.save(value, buffer)
    return buffer.getvalue()


@pytest.mark.parametrize(
    "weights",
    [
        [torch.zeros(2)],  # a list, not a dict
        {"mlp_extractor.policy_net.0.weight": 1.0},  # a dict, but of a number
        {3: torch.zeros(2)},  # a dict, but not keyed by names
    ],
    ids=["list", "number", "int_key"],
)
def test_weights_that_are_not_a_state_dict_of_tensors_are_named(good, tmp_path, weights) -> None:
    members = zip_members(good)
    members[WEIGHTS_MEMBER] = _torch_bytes(weights)
    assert _problem(write_zip(tmp_path / "weights.zip", members)) == (
        f"{WEIGHTS_MEMBER} does not hold a state dict of tensors"
    )


def test_weights_missing_entries_of_the_manifests_network_name_them(good, tmp_path) -> None:
    members = zip_members(good)
    manifest = json.loads(members[MANIFEST_MEMBER])
    manifest["network"]["net_arch"] = [8, 8]  # one more layer than the weights hold
    members[MANIFEST_MEMBER] = json.dumps(manifest).encode()
    message = _problem(write_zip(tmp_path / "deeper.zip", members))
    head = f"{WEIGHTS_MEMBER} does not fit the network of {MANIFEST_MEMBER}: missing "
    assert message.startswith(head), message
    missing = message[len(head) :].split("; ")[0].split(", ")
    assert "mlp_extractor.policy_net.2.weight" in missing and "mlp_extractor.value_net.2.bias" in missing
    assert "unexpected" not in message  # the old weights all have a place in the deeper network


def test_a_model_observing_other_than_its_manifest_size_is_refused_with_both_sizes(tmp_path) -> None:
    # the manifest's layout makes 4 values; the model observes 6
    with pytest.raises(ValueError, match=r"^manifest: observation\.size 4 but the model observes \(6,\)$"):
        save_model(tiny_ppo(size=6), tmp_path / "wide.zip", MANIFEST)
    assert not (tmp_path / "wide.zip").exists()


def test_a_normaliser_that_leaves_observations_alone_stores_no_statistics(tmp_path) -> None:
    idle = SimpleNamespace(norm_obs=False, obs_rms=None, clip_obs=10.0, epsilon=1e-8)
    path = save_model(tiny_ppo(), tmp_path / "plain.zip", MANIFEST, idle)
    assert NORMALIZER_MEMBER not in zip_members(path)
    assert json.loads(zip_members(path)[MANIFEST_MEMBER])["normalizer"] is False
    loaded = load_model(path)
    assert loaded.normalizer is None and loaded.manifest["normalizer"] is False
