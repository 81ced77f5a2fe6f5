"""The manifest of a trained model: ``formation_env.json`` inside the model's zip archive.

The manifest says everything needed to rebuild the network and feed it without unpickling
anything from the archive (:mod:`baselines.learned.model_io`)::

    {"format": 1,
     "algorithm": "ppo" | "sac",
     "observation": {"rays": int, "history": int, "last_action": bool,
                     "encoding": "scan" | "objects" | "objects_range", "objects": int, "no_return": float,
                     "size": int, "low": float, "high": float},
     "action": {"size": 2, "max_speed": float, "scale": float, "residual": "thesis", "dead_zone": float,
                "dead_zone_memory": int},
     "network": {"net_arch": [int, ...] | {"pi": [...], "vf" | "qf": [...]},
                 "activation": "tanh" | "relu"},
     "task": str, "learner": str, "normalizer": bool}

=================  =======================================================================
field              meaning
=================  =======================================================================
``format``         version of this layout (1)
``algorithm``      the stable-baselines3 algorithm: ``ppo`` (``ActorCriticPolicy``) or
                   ``sac`` (``SACPolicy``; only its actor is rebuilt for acting)
``observation``    the vector of :class:`formation_env.wrappers.ObservationHistory`:
                   ``history`` frames of scans of ``rays`` readings (oldest first), then the
                   last normalised action if ``last_action``; a frame is the scan
                   (``encoding`` ``scan``, the default, ``rays`` values in m) or its
                   ``objects`` nearest objects (``objects``: ``3 * objects`` values,
                   ``objects_range``: ``4 * objects``);
                   ``no_return`` is the scan's no-return reading (default 0);
                   ``size = history * frame + 2 * last_action``; ``low``/``high`` bound
                   the readings (m)
``action``         ``size`` 2: body-frame (vx, vy) in ``[-1, 1]``, times ``max_speed``
                   (m/s) gives the command; with ``scale`` (optional, m/s) times
                   ``scale`` instead, whatever the robot's top speed; with ``residual``
                   (optional, ``thesis``) that command is added to the thesis
                   controller's (a learned correction); with ``dead_zone`` (optional,
                   m/s) components below it are then sent as 0, after summing each with
                   the robot's last ``dead_zone_memory`` (optional, default 0) outputs
``network``        SB3's ``net_arch`` and the activation function of the hidden layers
``task``           name of the learner task the model was trained on
``learner``        agent id of the learner in that task
``normalizer``     the archive holds ``normalizer.npz`` (observation statistics of a
                   ``VecNormalize``)
=================  =======================================================================

Other keys (the trainer's notes: seed, timesteps, ...) are kept as they are and not read.
:func:`check_manifest` validates a manifest and raises :class:`ManifestError` naming the
first bad field in dotted form (``observation.rays``).
"""

from __future__ import annotations

import math
from typing import Any

from baselines.learned.algorithms import MANIFEST_FAMILIES

__all__ = [
    "ACTIVATIONS",
    "FORMAT",
    "MANIFEST_MEMBER",
    "NORMALIZER_MEMBER",
    "WEIGHTS_MEMBER",
    "ManifestError",
    "check_manifest",
    "observation_size",
]

#: Archive member holding the manifest (JSON).
MANIFEST_MEMBER = "formation_env.json"
#: Archive member holding the observation statistics (``.npz``, optional).
NORMALIZER_MEMBER = "normalizer.npz"
#: Archive member holding the acting network's state dict (``torch.save``).
WEIGHTS_MEMBER = "policy.pth"
#: A manifest is a few hundred bytes; anything above this is not one.
_MANIFEST_LIMIT = 1 << 20

#: Version of the manifest layout this module reads and writes.
FORMAT = 1
#: Activation functions a manifest may name (the torch classes are in ``model_io``).
ACTIVATIONS = ("tanh", "relu")


class ManifestError(ValueError):
    """A manifest field is missing or has a bad value.

    Attributes:
        field: dotted name of the field (``observation.rays``).
    """

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"field {field!r}: {problem}")


#: Frame encodings a manifest may name (:mod:`formation_env.wrappers.observation`).
ENCODINGS = ("scan", "objects", "objects_range")
#: Features extractors a manifest may name (:mod:`baselines.learned.extractors`).
EXTRACTOR_KINDS = ("object_set",)
#: Controllers a residual policy may add its correction to.
RESIDUALS = ("thesis",)
#: Numbers per object of each object encoding.
_OBJECT_WIDTH = {"objects": 3, "objects_range": 4}


def observation_size(
    rays: int, history: int, last_action: bool, encoding: str = "scan", objects: int = 6
) -> int:
    """Length of the observation vector: ``history * frame + 2 * last_action`` with ``frame``
    ``rays`` (``scan``) or ``3 * objects`` (``objects``)."""
    frame = rays if encoding == "scan" else _OBJECT_WIDTH.get(encoding, 3) * objects
    return history * frame + (2 if last_action else 0)


def _get(section: dict[str, Any], name: str, prefix: str = "") -> Any:
    field = f"{prefix}{name}"
    if name not in section:
        raise ManifestError(field, "missing")
    return section[name]


def _int(section: dict[str, Any], name: str, prefix: str = "", minimum: int = 1) -> int:
    value = _get(section, name, prefix)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ManifestError(f"{prefix}{name}", f"expected an integer >= {minimum}, got {value!r}")
    return value


def _bool(section: dict[str, Any], name: str, prefix: str = "") -> bool:
    value = _get(section, name, prefix)
    if not isinstance(value, bool):
        raise ManifestError(f"{prefix}{name}", f"expected true or false, got {value!r}")
    return value


def _float(section: dict[str, Any], name: str, prefix: str = "") -> float:
    value = _get(section, name, prefix)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ManifestError(f"{prefix}{name}", f"expected a finite number, got {value!r}")
    return float(value)


def _str(section: dict[str, Any], name: str) -> str:
    value = _get(section, name)
    if not isinstance(value, str) or not value:
        raise ManifestError(name, f"expected a non-empty string, got {value!r}")
    return value


def _section(manifest: dict[str, Any], name: str) -> dict[str, Any]:
    value = _get(manifest, name)
    if not isinstance(value, dict):
        raise ManifestError(name, f"expected an object, got {value!r}")
    return value


def _layers(value: Any, field: str) -> list[int]:
    if not isinstance(value, list) or not all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in value
    ):
        raise ManifestError(field, f"expected a list of layer widths >= 1, got {value!r}")
    return list(value)


def _net_arch(value: Any, algorithm: str) -> list[int] | dict[str, list[int]]:
    field = "network.net_arch"
    if isinstance(value, dict):
        keys = ("pi", MANIFEST_FAMILIES[algorithm].critic)
        if sorted(value) != sorted(keys):
            raise ManifestError(
                field, f"a dict net_arch of {algorithm} has exactly the keys {keys}, got {value!r}"
            )
        return {k: _layers(value[k], f"{field}.{k}") for k in keys}
    return _layers(value, field)


def _extractor(value: Any, algorithm: str, observation: dict[str, Any]) -> dict[str, Any]:
    """The checked ``network.extractor`` (``object_set``: a per-object MLP, one frame)."""
    field = "network.extractor"
    if not isinstance(value, dict) or value.get("kind") not in EXTRACTOR_KINDS:
        raise ManifestError(
            field, f"expected a mapping with kind one of {', '.join(EXTRACTOR_KINDS)}, got {value!r}"
        )
    if algorithm != "ppo":
        raise ManifestError(field, f"only ppo models have one, this is {algorithm}")
    objects = _int(value, "objects", field + ".")
    width = _int(value, "width", field + ".")
    hidden = _layers(_get(value, "hidden", field + "."), field + ".hidden")
    activation = _get(value, "activation", field + ".")
    if activation not in ACTIVATIONS:
        raise ManifestError(
            f"{field}.activation", f"expected one of {', '.join(ACTIVATIONS)}, got {activation!r}"
        )
    frame = (
        observation["encoding"],
        observation["objects"],
        observation["history"],
        observation["last_action"],
    )
    if frame != ({3: "objects", 4: "objects_range"}.get(width), objects, 1, False):
        raise ManifestError(
            field,
            f"{objects} objects x {width} numbers do not match the observation (one frame of "
            f"{observation['objects']} objects, encoding {observation['encoding']})",
        )
    return {
        "kind": value["kind"],
        "objects": objects,
        "width": width,
        "hidden": hidden,
        "activation": activation,
    }


def check_manifest(manifest: Any) -> dict[str, Any]:
    """A validated copy of ``manifest`` (the module docstring gives the layout).

    Raises:
        ManifestError: the first missing or bad field, by its dotted name.
    """
    if not isinstance(manifest, dict):
        raise ManifestError("(top level)", f"expected an object, got {type(manifest).__name__}")
    out = dict(manifest)
    if _get(manifest, "format") != FORMAT or isinstance(manifest["format"], bool):
        raise ManifestError("format", f"expected {FORMAT}, got {manifest['format']!r}")
    algorithm = _get(manifest, "algorithm")
    if algorithm not in MANIFEST_FAMILIES:
        raise ManifestError("algorithm", f"expected one of {', '.join(MANIFEST_FAMILIES)}, got {algorithm!r}")

    obs = _section(manifest, "observation")
    rays = _int(obs, "rays", "observation.")
    history = _int(obs, "history", "observation.")
    last_action = _bool(obs, "last_action", "observation.")
    encoding = obs.get("encoding", "scan")
    if encoding not in ENCODINGS:
        raise ManifestError(
            "observation.encoding", f"expected one of {', '.join(ENCODINGS)}, got {encoding!r}"
        )
    objects = _int(obs, "objects", "observation.") if "objects" in obs else 6
    no_return = _float(obs, "no_return", "observation.") if "no_return" in obs else 0.0
    size = _int(obs, "size", "observation.")
    expected = observation_size(rays, history, last_action, encoding, objects)
    if size != expected:
        raise ManifestError(
            "observation.size", f"{size} is not history * frame + 2 * last_action = {expected}"
        )
    low, high = _float(obs, "low", "observation."), _float(obs, "high", "observation.")
    if not low < high:
        raise ManifestError("observation.high", f"must exceed observation.low ({low}), got {high}")
    out["observation"] = {
        **obs,
        "rays": rays,
        "history": history,
        "last_action": last_action,
        "encoding": encoding,
        "objects": objects,
        "no_return": no_return,
        "size": size,
        "low": low,
        "high": high,
    }

    action = _section(manifest, "action")
    if _get(action, "size", "action.") != 2 or isinstance(action["size"], bool):
        raise ManifestError("action.size", f"expected 2 (vx, vy), got {action['size']!r}")
    max_speed = _float(action, "max_speed", "action.")
    if not max_speed > 0:
        raise ManifestError("action.max_speed", f"expected a speed > 0 m/s, got {max_speed}")
    out["action"] = {**action, "size": 2, "max_speed": max_speed}
    if "scale" in action:
        scale = _float(action, "scale", "action.")
        if not scale > 0:
            raise ManifestError("action.scale", f"expected a speed > 0 m/s, got {scale}")
        out["action"]["scale"] = scale
    if "dead_zone" in action:
        dead_zone = _float(action, "dead_zone", "action.")
        if not dead_zone >= 0:
            raise ManifestError("action.dead_zone", f"expected a speed >= 0 m/s, got {dead_zone}")
        out["action"]["dead_zone"] = dead_zone
    if "dead_zone_memory" in action:
        memory = action["dead_zone_memory"]
        if isinstance(memory, bool) or not isinstance(memory, int) or memory < 0:
            raise ManifestError(
                "action.dead_zone_memory", f"expected a whole number of steps >= 0, got {memory!r}"
            )
    if "residual" in action and action["residual"] not in RESIDUALS:
        raise ManifestError(
            "action.residual", f"expected one of {', '.join(RESIDUALS)}, got {action['residual']!r}"
        )

    network = _section(manifest, "network")
    net_arch = _net_arch(_get(network, "net_arch", "network."), algorithm)
    activation = _get(network, "activation", "network.")
    if activation not in ACTIVATIONS:
        raise ManifestError(
            "network.activation", f"expected one of {', '.join(ACTIVATIONS)}, got {activation!r}"
        )
    out["network"] = {**network, "net_arch": net_arch, "activation": activation}
    if "extractor" in network:
        out["network"]["extractor"] = _extractor(network["extractor"], algorithm, out["observation"])

    out["task"] = _str(manifest, "task")
    out["learner"] = _str(manifest, "learner")
    out["normalizer"] = _bool(manifest, "normalizer")
    return out
