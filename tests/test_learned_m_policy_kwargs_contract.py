"""``policy_kwargs`` of a network section with ``extractor: object_set``: SB3's features
extractor arguments (objects per frame, three numbers per object for ``objects``, four for
``objects_range``, the object layers and the activation by name), and the refusal of a scan
observation or of no observation, whose message names the field to set.

Truth: ``baselines.learned.algorithms.policy_kwargs``' docstring ("for extractor: object_set, the
shared policy's observation section: objects per frame and the encoding") and the manifest
module's table (``objects`` is 3 numbers per object, ``objects_range`` 4)."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from baselines.learned.algorithms import policy_kwargs
from baselines.learned.config import NetworkConfig, ObservationConfig
from baselines.learned.extractors import ObjectSetExtractor


def _set(**fields) -> NetworkConfig:
    return NetworkConfig(net_arch=[8], extractor="object_set", object_layers=[4, 2], **fields)


@pytest.mark.parametrize(("encoding", "width"), [("objects", 3), ("objects_range", 4)])
def test_an_object_set_takes_the_frames_objects_and_their_width(encoding, width) -> None:
    import torch

    kwargs = policy_kwargs(_set(activation="relu"), ObservationConfig(encoding=encoding, objects=5))
    assert kwargs == {
        "net_arch": [8],
        "activation_fn": torch.nn.ReLU,
        "features_extractor_class": ObjectSetExtractor,
        "features_extractor_kwargs": {"objects": 5, "width": width, "hidden": [4, 2], "activation": "relu"},
    }


@pytest.mark.parametrize("observation", [None, ObservationConfig(encoding="scan")])
def test_an_object_set_without_an_object_encoding_is_refused_naming_the_field(observation) -> None:
    with pytest.raises(
        ValueError,
        match=r"^network\.extractor object_set needs an object encoding \(observation\.encoding\)$",
    ):
        policy_kwargs(_set(), observation)
