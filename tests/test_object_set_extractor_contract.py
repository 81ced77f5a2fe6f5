"""``ObjectSetExtractor`` (``baselines/learned/extractors.py``) on hand-built inputs: its
documented defaults (6 objects x 4 numbers, phi layers 64, 64), the refusals naming the
shape or the layers, phi as one ``Linear + activation`` per hidden size, and the Deep Sets
sum worked by hand (per object ``[x, y, r, x / r, y / r]``, ``r`` floored at 1 mm in the
bearing, masked by the presence flag).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn

from baselines.learned.extractors import MIN_RANGE, ObjectSetExtractor, extractor_kwargs


def _box(n: int) -> spaces.Box:
    return spaces.Box(-12.0, 12.0, (n,), np.float32)


def test_defaults_are_six_objects_of_four_numbers_and_two_layers_of_64() -> None:
    extractor = ObjectSetExtractor(_box(24))
    assert extractor_kwargs(extractor) == {
        "kind": "object_set", "objects": 6, "width": 4, "hidden": [64, 64], "activation": "tanh",
    }  # fmt: skip
    assert extractor.features_dim == 64


def test_phi_is_one_linear_and_activation_per_hidden_size() -> None:
    extractor = ObjectSetExtractor(_box(9), objects=3, width=3, hidden=[4, 7, 2], activation="relu")
    layers = list(extractor.phi)
    assert [type(m) for m in layers] == [nn.Linear, nn.ReLU] * 3
    assert [(m.in_features, m.out_features) for m in layers if isinstance(m, nn.Linear)] == [
        (5, 4),
        (4, 7),
        (7, 2),
    ]
    assert extractor.features_dim == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"objects": 5},
            r"^extractor object_set: expected observations of 5 objects x 4 numbers, got shape \(24,\)$",
        ),
        ({"hidden": []}, r"^extractor object_set: hidden layers must be >= 1 unit, got \[\]$"),
        ({"hidden": (8, 0)}, r"^extractor object_set: hidden layers must be >= 1 unit, got \[8, 0\]$"),
    ],
)
def test_bad_shapes_and_layers_are_refused(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        ObjectSetExtractor(_box(24), **kwargs)


def test_features_are_the_present_objects_summed_by_hand() -> None:
    extractor = ObjectSetExtractor(_box(9), objects=3, width=3, hidden=[5], activation="relu")
    with torch.no_grad():  # phi = relu(identity): the features are the summed inputs' positive parts
        extractor.phi[0].weight.copy_(torch.eye(5))
        extractor.phi[0].bias.zero_()
    frame = torch.tensor(
        [
            [1.0, 3.0, 4.0, 1.0, 0.0, 0.0, 0.0, 9.0, 9.0],  # (3, 4) present; (0, 0) present; (9, 9) absent
            [1.0, 0.0, 2.0, 0.0, 5.0, 5.0, 1.0, 0.0004, 0.0003],  # (0, 2); absent; a point at 0.5 mm
        ]
    )
    features = extractor(frame).detach().numpy()
    r = np.hypot(0.0004, 0.0003)
    want = np.array(
        [
            [3.0, 4.0, 5.0, 0.6, 0.8],  # the object at the origin adds relu([0, 0, 0, 0, 0])
            [0.0 + 0.0004, 2.0 + 0.0003, 2.0 + r, 0.0 + 0.0004 / MIN_RANGE, 1.0 + 0.0003 / MIN_RANGE],
        ]
    )
    np.testing.assert_allclose(features, want, rtol=1e-6, atol=1e-7)
