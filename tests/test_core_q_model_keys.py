"""A result key of the ``learned`` policy given its model through the ``path`` option.

``result_key`` hashes the model files a policy spec loads (``policy.models``: ``{path as given:
sha256 of the file}``) and, for a spec with a model, also keys the libraries the model's
actions come from (stable-baselines3 and torch). The model may be named by the ``path``
option of the ``learned`` policy as well as by the spec itself: the options must reach the
lookup of the spec's parts. Nothing is loaded, so any bytes serve as a model here.
"""

from __future__ import annotations

import hashlib

import pytest

from formation_env.config import load_config
from formation_env.experiments.keys import result_key


@pytest.fixture(scope="module")
def config():
    return load_config("basic_4")


def test_the_path_option_keys_the_models_bytes_and_the_model_libraries(config, tmp_path):
    model = tmp_path / "model.zip"
    model.write_bytes(b"not really a model")
    key = result_key(config, "learned", {"path": str(model)}, 0)
    assert key.parts["policy"] == {
        "name": "learned",
        "options": {"path": str(model)},
        "models": {str(model): hashlib.sha256(b"not really a model").hexdigest()},
    }
    assert {"stable-baselines3", "torch"} <= set(key.parts["code"])
    model.write_bytes(b"retrained")  # other weights, other key
    assert result_key(config, "learned", {"path": str(model)}, 0).digest != key.digest


def test_a_missing_model_named_by_the_path_option_cannot_be_keyed(config, tmp_path):
    missing = tmp_path / "gone.zip"
    with pytest.raises(ValueError, match=r"policy 'learned': model .*gone\.zip cannot be read"):
        result_key(config, "learned", {"path": str(missing)}, 0)


def test_a_policy_without_a_model_keys_no_models_and_no_model_libraries(config):
    key = result_key(config, "thesis", {"v_min": 0.0}, 0)
    assert "models" not in key.parts["policy"]
    assert not {"stable-baselines3", "torch"} & set(key.parts["code"])
