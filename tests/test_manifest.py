"""The model manifest's checks: each bad field named in dotted form with what was expected.

Truth: hand-built manifests (the layout in ``baselines.learned.manifest``'s docstring) and the
observation size worked out by hand."""

from __future__ import annotations

import copy

import pytest

from baselines.learned.manifest import ManifestError, check_manifest, observation_size


def good() -> dict:
    return {
        "format": 1,
        "algorithm": "ppo",
        "observation": {
            "rays": 8,
            "history": 2,
            "last_action": True,
            "size": 18,
            "low": 0.0,
            "high": 5,
        },
        "action": {"size": 2, "max_speed": 0.5},
        "network": {"net_arch": [16, 16], "activation": "tanh"},
        "task": "join_near",
        "learner": "nexus_8",
        "normalizer": False,
        "seed": 3,
    }


def test_observation_size_by_hand() -> None:
    assert observation_size(8, 2, True) == 18
    assert observation_size(8, 3, False) == 24
    assert observation_size(8, 2, False, "objects", 4) == 24
    assert observation_size(8, 1, True, "objects") == 20  # six objects by default


def test_a_good_manifest_gets_its_defaults_and_keeps_other_keys() -> None:
    out = check_manifest(good())
    assert out["observation"] == {
        "rays": 8,
        "history": 2,
        "last_action": True,
        "encoding": "scan",
        "objects": 6,
        "no_return": 0.0,
        "size": 18,
        "low": 0.0,
        "high": 5.0,
    }
    assert type(out["observation"]["high"]) is float
    assert out["action"] == {"size": 2, "max_speed": 0.5}
    assert out["network"] == {"net_arch": [16, 16], "activation": "tanh"}
    assert (out["task"], out["learner"], out["normalizer"], out["seed"]) == ("join_near", "nexus_8", False, 3)


def test_objects_encoding_and_dict_net_arch() -> None:
    manifest = good()
    manifest["algorithm"] = "sac"
    manifest["observation"].update(encoding="objects", objects=3, no_return=-1, size=20)
    manifest["network"] = {"net_arch": {"qf": [4], "pi": [8, 8]}, "activation": "relu"}
    out = check_manifest(manifest)
    assert out["observation"]["objects"] == 3 and out["observation"]["no_return"] == -1.0
    assert out["network"]["net_arch"] == {"pi": [8, 8], "qf": [4]}


def _with(path: str, value) -> dict:
    manifest = copy.deepcopy(good())
    *parents, last = path.split(".")
    section = manifest
    for p in parents:
        section = section[p]
    if value is KeyError:
        del section[last]
    else:
        section[last] = value
    return manifest


BAD = [
    ("format", 2, "format", "expected 1, got 2"),
    ("format", True, "format", "expected 1, got True"),
    ("format", KeyError, "format", "missing"),
    ("algorithm", "a2c", "algorithm", "expected one of ppo, sac, got 'a2c'"),
    ("observation", [1], "observation", "expected an object, got [1]"),
    ("observation.rays", 0, "observation.rays", "expected an integer >= 1, got 0"),
    ("observation.rays", True, "observation.rays", "expected an integer >= 1, got True"),
    ("observation.rays", 8.0, "observation.rays", "expected an integer >= 1, got 8.0"),
    ("observation.history", KeyError, "observation.history", "missing"),
    ("observation.last_action", 1, "observation.last_action", "expected true or false, got 1"),
    (
        "observation.encoding",
        "image",
        "observation.encoding",
        "expected one of scan, objects, objects_range, got 'image'",
    ),
    ("observation.objects", 0, "observation.objects", "expected an integer >= 1, got 0"),
    ("observation.no_return", float("nan"), "observation.no_return", "expected a finite number, got nan"),
    ("observation.no_return", False, "observation.no_return", "expected a finite number, got False"),
    ("observation.no_return", "0", "observation.no_return", "expected a finite number, got '0'"),
    ("observation.size", 16, "observation.size", "16 is not history * frame + 2 * last_action = 18"),
    ("observation.low", float("inf"), "observation.low", "expected a finite number, got inf"),
    ("observation.high", 0.0, "observation.high", "must exceed observation.low (0.0), got 0.0"),
    ("action.size", 3, "action.size", "expected 2 (vx, vy), got 3"),
    ("action.size", KeyError, "action.size", "missing"),
    ("action.max_speed", 0, "action.max_speed", "expected a speed > 0 m/s, got 0.0"),
    ("action.max_speed", KeyError, "action.max_speed", "missing"),
    ("network.net_arch", [16, 0], "network.net_arch", "expected a list of layer widths >= 1, got [16, 0]"),
    ("network.net_arch", [True], "network.net_arch", "expected a list of layer widths >= 1, got [True]"),
    ("network.net_arch", (16,), "network.net_arch", "expected a list of layer widths >= 1, got (16,)"),
    (
        "network.net_arch",
        {"pi": [4], "qf": [4]},
        "network.net_arch",
        "a dict net_arch of ppo has exactly the keys ('pi', 'vf'), got {'pi': [4], 'qf': [4]}",
    ),
    ("network.net_arch", {"pi": [4], "vf": [0]}, "network.net_arch.vf", None),
    ("network.net_arch", {"pi": "4", "vf": [4]}, "network.net_arch.pi", None),
    ("network.activation", "gelu", "network.activation", "expected one of tanh, relu, got 'gelu'"),
    ("network.activation", KeyError, "network.activation", "missing"),
    ("task", "", "task", "expected a non-empty string, got ''"),
    ("learner", 8, "learner", "expected a non-empty string, got 8"),
    ("normalizer", KeyError, "normalizer", "missing"),
]


@pytest.mark.parametrize(("path", "value", "field", "problem"), BAD, ids=[f"{b[0]}={b[1]!r}" for b in BAD])
def test_the_first_bad_field_is_named(path, value, field, problem) -> None:
    with pytest.raises(ManifestError) as exc:
        check_manifest(_with(path, value))
    assert exc.value.field == field
    if problem is not None:
        assert exc.value.problem == problem
        assert str(exc.value) == f"field {field!r}: {problem}"


def test_a_manifest_that_is_not_an_object() -> None:
    with pytest.raises(ManifestError, match=r"field '\(top level\)': expected an object, got list"):
        check_manifest([])


def test_the_checked_copy_leaves_the_input_alone() -> None:
    manifest = good()
    check_manifest(manifest)
    assert manifest == good()
