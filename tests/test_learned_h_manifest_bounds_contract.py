"""The model manifest's bounds from the accepting side: the smallest values the layout allows pass
``check_manifest`` unchanged (one ray, one frame, layer widths of 1, one object, a zero dead zone),
and the values just outside are refused, named in dotted form.

Truth: ``baselines.learned.manifest``'s docstring (integers >= 1, "layer widths >= 1",
``size = history * frame + 2 * last_action``, ``dead_zone`` >= 0 m/s), sizes worked by hand."""

from __future__ import annotations

import pytest

from baselines.learned.manifest import ManifestError, check_manifest


def smallest() -> dict:
    """One ray, one frame, no last action: size 1; a net of one width-1 layer."""
    return {
        "format": 1,
        "algorithm": "ppo",
        "observation": {"rays": 1, "history": 1, "last_action": False, "size": 1, "low": -0.5, "high": 0.5},
        "action": {"size": 2, "max_speed": 0.1, "dead_zone": 0, "dead_zone_memory": 0},
        "network": {"net_arch": [1], "activation": "tanh"},
        "task": "t",
        "learner": "l",
        "normalizer": True,
    }


def test_the_smallest_manifest_is_accepted_as_it_is() -> None:
    out = check_manifest(smallest())
    assert out["observation"]["rays"] == 1 and out["observation"]["history"] == 1
    assert out["observation"]["size"] == 1
    assert out["network"] == {"net_arch": [1], "activation": "tanh"}
    assert out["action"]["dead_zone"] == 0.0 and out["action"]["dead_zone_memory"] == 0
    assert out["normalizer"] is True


@pytest.mark.parametrize(
    "net_arch", [[1, 1], {"pi": [1], "vf": [1]}, {"pi": [], "vf": [1]}], ids=["list", "dict", "empty pi"]
)
def test_layer_widths_of_one_are_accepted(net_arch) -> None:
    manifest = smallest()
    manifest["network"]["net_arch"] = net_arch
    assert check_manifest(manifest)["network"]["net_arch"] == net_arch


def test_one_object_of_the_objects_encoding_is_three_numbers() -> None:
    manifest = smallest()
    manifest["observation"].update(encoding="objects", objects=1, size=3)
    assert check_manifest(manifest)["observation"]["objects"] == 1


@pytest.mark.parametrize(
    ("field", "value", "problem"),
    [
        ("rays", 0, "expected an integer >= 1, got 0"),
        ("rays", -3, "expected an integer >= 1, got -3"),
        ("history", 0, "expected an integer >= 1, got 0"),
        ("size", -1, "expected an integer >= 1, got -1"),
    ],
)
def test_integers_below_one_are_refused(field, value, problem) -> None:
    manifest = smallest()
    manifest["observation"][field] = value
    with pytest.raises(ManifestError) as exc:
        check_manifest(manifest)
    assert (exc.value.field, exc.value.problem) == (f"observation.{field}", problem)


def test_a_width_zero_layer_after_width_one_is_refused() -> None:
    manifest = smallest()
    manifest["network"]["net_arch"] = [1, 0]
    with pytest.raises(ManifestError) as exc:
        check_manifest(manifest)
    assert exc.value.field == "network.net_arch"
