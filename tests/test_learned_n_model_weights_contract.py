"""Model files whose weights have every entry of the manifest's network at the right shape but
still cannot be copied into it (``baselines.learned.model_io.load_model``): here one layer's
weight stored as a *sparse* tensor, which torch refuses to copy into a dense parameter. The
file is refused with a one-line ``ModelLoadError`` that starts with the path and says the
weights do not fit the network, naming the parameter torch could not copy.

Truth: the model module's docstring (every problem is a one-line ``ModelLoadError`` ``PATH:
PROBLEM``; ``problem`` is the message without the path) and torch's own ``load_state_dict``,
which refuses a sparse source for a dense parameter.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
import torch

from baselines.learned.manifest import MANIFEST_MEMBER, WEIGHTS_MEMBER
from baselines.learned.model_io import ModelLoadError, load_model, save_model

from tiny_models import MANIFEST, tiny_ppo


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    return save_model(tiny_ppo(), tmp_path_factory.mktemp("model") / "tiny.zip", MANIFEST)


def _with_sparse(good: Path, out: Path, name: str) -> Path:
    with zipfile.ZipFile(good) as archive:
        members = {member: archive.read(member) for member in archive.namelist()}
    state = torch.load(io.BytesIO(members[WEIGHTS_MEMBER]), weights_only=True)
    assert name in state
    state[name] = state[name].to_sparse()  # the same shape, but not a dense tensor
    buffer = io.BytesIO()
    torch.save(state, buffer)
    members[WEIGHTS_MEMBER] = buffer.getvalue()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for member, data in members.items():
            archive.writestr(member, data)
    return out


def test_the_good_file_loads(good) -> None:
    assert load_model(good).observation_size == 4


@pytest.mark.parametrize("name", ["action_net.weight", "mlp_extractor.policy_net.0.weight"])
def test_weights_of_the_right_shape_that_cannot_be_copied_are_refused_naming_the_file(
    good, tmp_path, name
) -> None:
    path = _with_sparse(good, tmp_path / "sparse.zip", name)
    with pytest.raises(ModelLoadError) as info:
        load_model(path)
    error = info.value
    message = str(error)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert error.problem == message[len(f"{path}: ") :]
    assert error.problem.startswith(f"{WEIGHTS_MEMBER} does not fit the network of {MANIFEST_MEMBER}: ")
    assert name in error.problem
