"""Every check of the rllib backend's ``init_from`` (``rllib_start.init_problems``), one field at
a time, on hand-built manifests of a model file that is not read from disk.

tests/test_learned_m_rllib_start_contract.py checks four mismatches of the shipped DAgger
model; this file checks the others: the algorithm, the frame layout (history, last action,
rays, encoding; objects only for an object encoding), ``{pi, vf}`` network layouts, the action
scale (the file's ``max_speed`` when it has no ``scale``), the residual and an extractor, and
that a manifest matching the config has no problem. Truth: ``init_problems``' docstring and
its message form ``PATH: the model's FIELD is HAVE, but WHAT is WANT``.
"""

from __future__ import annotations

import copy
from types import SimpleNamespace

import pytest

import baselines.learned.rllib_start as rllib_start
from baselines.learned.config import load_train_config, resolve

PATH = "models/handmade.zip"


def _matching() -> dict:
    """A manifest that matches formation_dagger_ppo_rllib (objects_range, 6 objects, 256x256 tanh,
    scale 0.2, no residual, normalised observations) on its 360-ray scenario."""
    return {
        "algorithm": "ppo",
        "observation": {
            "history": 1,
            "last_action": False,
            "rays": 360,
            "encoding": "objects_range",
            "objects": 6,
        },
        "network": {"net_arch": [256, 256], "activation": "tanh"},
        "action": {"max_speed": 0.6, "scale": 0.2},
        "normalizer": True,
    }


def _problems(monkeypatch, manifest: dict, *overrides: str) -> list[str]:
    monkeypatch.setattr(rllib_start, "load_model", lambda path: SimpleNamespace(manifest=manifest))
    config, scenario = resolve(
        load_train_config("formation_dagger_ppo_rllib", [f"init_from={PATH}", *overrides])
    )
    problems = rllib_start.init_problems(config, scenario)
    assert all(field == "init_from" for field, _ in problems)
    return [text.removeprefix(f"{PATH}: the model's ") for _, text in problems]


def test_a_matching_manifest_has_no_problem(monkeypatch):
    assert _problems(monkeypatch, _matching()) == []
    split = _matching()
    split["network"]["net_arch"] = {"pi": [256, 256], "vf": [256, 256]}  # the same layers, as a dict
    assert _problems(monkeypatch, split) == []


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        (None, "algorithm", "sac", "algorithm is 'sac', but the rllib backend starts PPO is 'ppo'"),
        ("observation", "history", 3, "observation.history is 3, but the rows are one frame is 1"),
        (
            "observation",
            "last_action",
            True,
            "observation.last_action is True, but the rows carry no last action is False",
        ),
        ("observation", "rays", 180, "observation.rays is 180, but the scenario's lidar.rays is 360"),
        (
            "observation",
            "encoding",
            "objects",
            "observation.encoding is 'objects', but the config's observation.encoding is 'objects_range'",
        ),
        (
            "action",
            "scale",
            0.5,
            "action.scale is 0.5, but the config's action.scale (m/s; the robot's max_speed when unset) is 0.2",
        ),
        (
            "action",
            "residual",
            "thesis",
            "action.residual is 'thesis', but the config's action.residual is 'none'",
        ),
    ],
)
def test_each_mismatched_field_is_named_with_both_values(monkeypatch, section, key, value, message):
    manifest = copy.deepcopy(_matching())
    (manifest if section is None else manifest[section])[key] = value
    assert _problems(monkeypatch, manifest) == [message]


def test_a_file_without_an_action_scale_is_read_at_its_robots_top_speed(monkeypatch):
    manifest = _matching()
    del manifest["action"]["scale"]  # then max_speed, 0.6 m/s, is the scale
    assert _problems(monkeypatch, manifest) == [
        "action.scale is 0.6, but the config's action.scale (m/s; the robot's max_speed when unset) is 0.2"
    ]
    assert _problems(monkeypatch, manifest, "action.scale=0.6") == []


def test_an_extractor_network_is_refused_for_the_rllib_mlp(monkeypatch):
    manifest = _matching()
    manifest["network"]["extractor"] = {"kind": "object_set"}
    assert _problems(monkeypatch, manifest) == [
        "network.extractor is 'object_set', but the rllib backend's MLP is None"
    ]


def test_the_object_count_is_checked_only_for_an_object_encoding_and_in_its_place(monkeypatch):
    scan = _matching()
    scan["observation"].update(encoding="scan", objects=99, history=2)
    assert _problems(monkeypatch, scan, "observation.encoding=scan") == [
        "observation.history is 2, but the rows are one frame is 1"
    ]
    objects = _matching()
    objects["observation"].update(objects=5, encoding="objects")
    assert _problems(monkeypatch, objects) == [
        "observation.encoding is 'objects', but the config's observation.encoding is 'objects_range'",
        "observation.objects is 5, but the config's observation.objects is 6",
    ]
