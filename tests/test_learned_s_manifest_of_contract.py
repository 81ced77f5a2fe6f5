"""The whole manifest a training run writes into ``model.zip`` (``pipeline.manifest_of``).

Pins every field, for both task kinds, on small hand-chosen configs: the common part
(``format`` 1, the algorithm's network family, ``net_arch`` and activation, ``normalizer``
from ``normalize.observations``, the trainer's notes ``timesteps`` and ``seed``), a formation
run's observation layout (one frame of the scenario's LIDAR: ``rays``, no history, no last
action, the config's encoding and object count, ``no_return``, ``low`` = min(0, no_return),
``high`` = max(range_max, no_return), ``size`` the frame), its action (the robot's top speed,
and ``scale`` / ``residual`` / ``dead_zone`` / ``dead_zone_memory`` only when the config sets
them), ``task`` ``formation``, ``learner`` ``all`` and the slot count; a learner task's layout
(the task's observation: 360 rays, last action, objects encoding) and action
(``scale`` / ``residual`` only when set), its task name and learner id. Every manifest is plain
JSON and passes ``check_manifest``.

Truth: the manifest module docstring (layout, field meanings, optional fields), the algorithm
table (``masked_ppo`` and ``ppo`` record ``ppo``, ``sac`` records ``sac``), the scenarios and
tasks used (90 rays to 6 m, no return -1; join_near: 360 rays to 12 m, top speed 0.6 m/s,
learner ``nexus_1``) and hand-worked sizes (90 rays; 3 x 2 objects + 2 = 8; 3 x 6 + 2 = 20).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.learned.config import load_train_config, resolve
from baselines.learned.manifest import check_manifest
from baselines.learned.pipeline import manifest_of


def _scenario(no_return: float = -1.0) -> dict:
    return {
        "name": "short_lidar",
        "world": {"max_time": 0.3},
        "agents": {"lattice": {"n": 3, "jitter": 0.1}},
        "lidar": {"rays": 90, "range_max": 6.0, "no_return": no_return},
    }


def _formation(no_return: float = -1.0, **fields) -> dict:
    base = {
        "task": "formation",
        "scenario": _scenario(no_return),
        "num_worlds": 1,
        "observation": {"encoding": "scan"},
        "normalize": {"observations": False, "rewards": False},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": {"pi": [8], "vf": [4]}, "activation": "relu"},
        "total_timesteps": 100,
        "seed": 7,
    }
    base.update(fields)
    return base


def _manifest(config: dict | str, timesteps=99) -> dict:
    resolved, target = resolve(load_train_config(config))
    return manifest_of(resolved, target, timesteps)


def _plain_and_valid(manifest: dict) -> None:
    assert json.loads(json.dumps(manifest)) == manifest
    assert check_manifest(manifest) is not None


def test_a_formation_manifest_with_every_action_option_is_exactly_the_layout() -> None:
    action = {"scale": 0.25, "residual": "thesis", "dead_zone": 0.05, "dead_zone_memory": 2}
    manifest = _manifest(_formation(action=action))
    assert manifest == {
        "format": 1,
        "algorithm": "ppo",
        "network": {"net_arch": {"pi": [8], "vf": [4]}, "activation": "relu"},
        "normalizer": False,
        "timesteps": 99,
        "seed": 7,
        "observation": {
            "rays": 90,
            "history": 1,
            "last_action": False,
            "encoding": "scan",
            "objects": 6,
            "no_return": -1.0,
            "size": 90,
            "low": -1.0,
            "high": 6.0,
        },
        "action": {
            "size": 2,
            "max_speed": 0.6,
            "scale": 0.25,
            "residual": "thesis",
            "dead_zone": 0.05,
            "dead_zone_memory": 2,
        },
        "task": "formation",
        "learner": "all",
        "slots": 3,
    }
    for key in ("no_return", "low", "high"):
        assert type(manifest["observation"][key]) is float
    assert type(manifest["action"]["max_speed"]) is float
    assert type(manifest["action"]["dead_zone_memory"]) is int
    _plain_and_valid(manifest)


def test_a_formation_manifest_without_action_options_has_only_size_and_speed() -> None:
    manifest = _manifest(_formation(network={"net_arch": [8, 8], "activation": "tanh"}))
    assert manifest["action"] == {"size": 2, "max_speed": 0.6}
    assert manifest["network"] == {"net_arch": [8, 8], "activation": "tanh"}
    _plain_and_valid(manifest)


def test_a_formation_manifest_with_an_integer_scale_records_a_float() -> None:
    manifest = _manifest(_formation(action={"scale": 1, "dead_zone": 1}))
    assert manifest["action"] == {"size": 2, "max_speed": 0.6, "scale": 1.0, "dead_zone": 1.0}
    assert type(manifest["action"]["scale"]) is float
    assert type(manifest["action"]["dead_zone"]) is float


def test_a_formation_manifest_bounds_a_no_return_beyond_the_range() -> None:
    # no return read as 9 m: the readings lie in [0, 9]
    layout = _manifest(_formation(no_return=9.0))["observation"]
    assert (layout["no_return"], layout["low"], layout["high"]) == (9.0, 0.0, 9.0)
    assert type(layout["low"]) is float and type(layout["high"]) is float


def test_a_formation_manifest_bounds_a_zero_no_return_by_zero_and_the_range() -> None:
    layout = _manifest(_formation(no_return=0.0))["observation"]
    assert (layout["no_return"], layout["low"], layout["high"]) == (0.0, 0.0, 6.0)


def test_a_formation_manifest_records_the_objects_encoding_and_its_frame() -> None:
    manifest = _manifest(_formation(observation={"encoding": "objects_range", "objects": 2}))
    layout = manifest["observation"]
    assert (layout["encoding"], layout["objects"], layout["size"]) == ("objects_range", 2, 8)
    _plain_and_valid(manifest)


def test_a_formation_manifest_records_the_observation_normaliser() -> None:
    manifest = _manifest(_formation(normalize={"observations": True, "rewards": False}))
    assert manifest["normalizer"] is True
    manifest = _manifest(_formation(normalize={"observations": False, "rewards": True}))
    assert manifest["normalizer"] is False


def test_the_manifest_records_timesteps_as_a_plain_int() -> None:
    manifest = _manifest(_formation(), timesteps=np.int64(4096))
    assert manifest["timesteps"] == 4096 and type(manifest["timesteps"]) is int


def _learner(**fields) -> dict:
    base = {
        "task": "join_near",
        "task_overrides": ["observation.encoding=objects", "observation.objects=2"],
        "algorithm": "sac",
        "hyperparameters": {"batch_size": 16},
        "network": {"net_arch": [8], "activation": "relu"},
        "normalize": {"observations": False},
        "total_timesteps": 100,
        "seed": 3,
    }
    base.update(fields)
    return base


def test_a_learner_manifest_with_scale_and_residual_is_exactly_the_layout() -> None:
    manifest = _manifest(_learner(action={"scale": 0.3, "residual": "thesis"}), timesteps=5)
    assert manifest == {
        "format": 1,
        "algorithm": "sac",
        "network": {"net_arch": [8], "activation": "relu"},
        "normalizer": False,
        "timesteps": 5,
        "seed": 3,
        "observation": {
            "rays": 360,
            "history": 1,
            "last_action": True,
            "encoding": "objects",
            "objects": 2,
            "no_return": 0.0,
            "size": 8,
            "low": 0.0,
            "high": 12.0,
        },
        "action": {"size": 2, "max_speed": 0.6, "scale": 0.3, "residual": "thesis"},
        "task": "join_near",
        "learner": "nexus_1",
    }
    assert type(manifest["action"]["max_speed"]) is float
    assert type(manifest["action"]["scale"]) is float
    _plain_and_valid(manifest)


def test_a_learner_manifest_with_an_integer_scale_records_a_float() -> None:
    action = _manifest(_learner(action={"scale": 1}))["action"]
    assert action == {"size": 2, "max_speed": 0.6, "scale": 1.0}
    assert type(action["scale"]) is float


def test_the_shipped_join_near_config_gives_the_documented_manifest() -> None:
    manifest = _manifest("join_near", timesteps=0)
    assert manifest == {
        "format": 1,
        "algorithm": "ppo",
        "network": {"net_arch": [128, 128], "activation": "tanh"},
        "normalizer": True,
        "timesteps": 0,
        "seed": 0,
        "observation": {
            "rays": 360,
            "history": 1,
            "last_action": True,
            "encoding": "objects",
            "objects": 6,
            "no_return": 0.0,
            "size": 20,
            "low": 0.0,
            "high": 12.0,
        },
        "action": {"size": 2, "max_speed": 0.6},
        "task": "join_near",
        "learner": "nexus_1",
    }
    _plain_and_valid(manifest)


@pytest.mark.parametrize(("algorithm", "family"), [("ppo", "ppo"), ("masked_ppo", "ppo")])
def test_a_learner_manifest_names_the_network_family(algorithm: str, family: str) -> None:
    config = _learner(algorithm=algorithm, hyperparameters={"n_steps": 16, "batch_size": 16})
    assert _manifest(config)["algorithm"] == family
