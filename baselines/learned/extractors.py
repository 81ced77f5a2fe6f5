"""A permutation-invariant encoder of the nearest objects: the shape of the gradient law.

The thesis controller's command is a saturated sum over neighbours of one function of each
neighbour's offset (its distance error along its bearing). :class:`ObjectSetExtractor` gives a
network that shape: one small MLP ``phi`` applied to every object of a frame, the results
masked by the object's presence flag and summed, then SB3's usual ``net_arch`` layers (the
``rho`` of a Deep Sets network) and the action head on the sum::

    frame (B, objects * width)  ->  (B, objects, width)     rows [present, x, y(, range)]
    per object  [x, y, r, x / r, y / r]  with r = hypot(x, y)   (m; computed, not read)
    phi: Linear(5, h1), act, ..., Linear(., hk), act            shared by every object
    sum over objects of present * phi(...)  ->  (B, hk)         features

The sum makes the features independent of the order of the objects, and every object's
sample trains the same ``phi``. The inputs are raw metres (a ``VecNormalize`` would scale each
object slot differently and break the sharing), so a config with this extractor must not
normalise observations (checked by the train config). One frame only: ``history`` 1 and no
last action (the shared policy's layout).

:func:`extractor_kwargs` / :data:`EXTRACTORS` are what the manifest records
(``network.extractor``) so that :mod:`baselines.learned.model_io` rebuilds the network without
unpickling anything.
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["EXTRACTORS", "ObjectSetExtractor", "extractor_kwargs"]

_ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}
#: Smallest range used in the bearing ``(x / r, y / r)``, m.
MIN_RANGE = 1e-3


class ObjectSetExtractor(BaseFeaturesExtractor):
    """Deep Sets features of one frame of objects (module docstring).

    Args:
        observation_space: the Box of the frame, ``(objects * width,)``.
        objects: objects per frame.
        width: numbers per object (3: ``[present, x, y]``, 4: with the range).
        hidden: layer sizes of ``phi``; the last is the feature size.
        activation: ``tanh`` or ``relu``.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        objects: int = 6,
        width: int = 4,
        hidden: list[int] | tuple[int, ...] = (64, 64),
        activation: str = "tanh",
    ) -> None:
        if observation_space.shape != (objects * width,):
            raise ValueError(
                f"extractor object_set: expected observations of {objects} objects x {width} numbers, "
                f"got shape {observation_space.shape}"
            )
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"extractor object_set: hidden layers must be >= 1 unit, got {list(hidden)}")
        super().__init__(observation_space, features_dim=int(hidden[-1]))
        self.objects, self.width = int(objects), int(width)
        self.hidden, self.activation = [int(h) for h in hidden], str(activation)
        layers: list[nn.Module] = []
        size = 5
        for h in self.hidden:
            layers += [nn.Linear(size, h), _ACTIVATIONS[activation]()]
            size = h
        self.phi = nn.Sequential(*layers)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        rows = observations.reshape(-1, self.objects, self.width)
        present, x, y = rows[..., 0:1], rows[..., 1:2], rows[..., 2:3]
        r = torch.sqrt(x * x + y * y)
        safe = torch.clamp(r, min=MIN_RANGE)
        inputs = torch.cat([x, y, r, x / safe, y / safe], dim=-1)
        return (present * self.phi(inputs)).sum(dim=1)


#: Extractor kinds a manifest may name, with their classes.
EXTRACTORS: dict[str, type[BaseFeaturesExtractor]] = {"object_set": ObjectSetExtractor}


def extractor_kwargs(extractor: BaseFeaturesExtractor) -> dict[str, Any]:
    """The manifest's ``network.extractor`` of a built extractor."""
    if isinstance(extractor, ObjectSetExtractor):
        return {
            "kind": "object_set",
            "objects": extractor.objects,
            "width": extractor.width,
            "hidden": list(extractor.hidden),
            "activation": extractor.activation,
        }
    raise ValueError(f"model: features extractor {type(extractor).__name__} is not supported")
