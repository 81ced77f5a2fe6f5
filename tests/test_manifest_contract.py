"""The model manifest's checked copy beyond the basic layout: the exact sections it holds, the
optional ``action`` fields (``scale``, ``dead_zone``, ``dead_zone_memory``, ``residual``) with
their bounds, and the ``network.extractor`` section of an ``object_set`` network.

Truth: the layout and the bounds stated in ``baselines.learned.manifest``'s docstring (``scale``
> 0 m/s, ``dead_zone`` >= 0 m/s, ``dead_zone_memory`` a whole number >= 0, ``residual`` one of
``thesis``; an extractor is for ppo and reads one frame of its objects), and hand-built
manifests."""

from __future__ import annotations

import copy

import pytest

from baselines.learned.manifest import ManifestError, check_manifest

SECTIONS = {"format", "algorithm", "observation", "action", "network", "task", "learner", "normalizer"}


def scan_manifest() -> dict:
    return {
        "format": 1,
        "algorithm": "ppo",
        "observation": {"rays": 4, "history": 1, "last_action": True, "size": 6, "low": 0, "high": 8},
        "action": {"size": 2, "max_speed": 1},
        "network": {"net_arch": [8], "activation": "relu"},
        "task": "join_near",
        "learner": "nexus_1",
        "normalizer": False,
    }


def set_manifest() -> dict:
    """One frame of four ``objects_range`` objects (4 numbers each) read by an object_set net."""
    return {
        "format": 1,
        "algorithm": "ppo",
        "observation": {
            "rays": 90,
            "history": 1,
            "last_action": False,
            "encoding": "objects_range",
            "objects": 4,
            "size": 16,
            "low": -12.0,
            "high": 12.0,
        },
        "action": {"size": 2, "max_speed": 0.6},
        "network": {
            "net_arch": [16],
            "activation": "tanh",
            "extractor": {
                "kind": "object_set",
                "objects": 4,
                "width": 4,
                "hidden": [8, 8],
                "activation": "relu",
            },
        },
        "task": "formation",
        "learner": "shared",
        "normalizer": False,
    }


def test_the_checked_copy_has_the_documented_sections_and_the_other_keys_only() -> None:
    manifest = scan_manifest()
    manifest["notes"] = {"seed": 4}
    out = check_manifest(manifest)
    assert set(out) == SECTIONS | {"notes"}
    assert out["notes"] == {"seed": 4}


def test_speeds_come_back_as_floats_and_the_input_is_left_alone() -> None:
    manifest = scan_manifest()
    manifest["action"].update(scale=2, dead_zone=0, dead_zone_memory=3, residual="thesis")
    before = copy.deepcopy(manifest)
    out = check_manifest(manifest)
    assert out["action"] == {
        "size": 2,
        "max_speed": 1.0,
        "scale": 2.0,
        "dead_zone": 0.0,
        "dead_zone_memory": 3,
        "residual": "thesis",
    }
    for key in ("max_speed", "scale", "dead_zone"):
        assert type(out["action"][key]) is float, key
    assert manifest == before
    assert type(manifest["action"]["scale"]) is int  # the caller's dict is not rewritten


@pytest.mark.parametrize("memory", [0, 1, 25])
def test_a_dead_zone_memory_of_zero_or_more_steps_is_accepted(memory) -> None:
    manifest = scan_manifest()
    manifest["action"].update(dead_zone=0.05, dead_zone_memory=memory)
    assert check_manifest(manifest)["action"]["dead_zone_memory"] == memory


def _action(**fields) -> dict:
    manifest = scan_manifest()
    manifest["action"].update(fields)
    return manifest


BAD_ACTIONS = [
    ({"scale": 0}, "action.scale", "expected a speed > 0 m/s, got 0.0"),
    ({"scale": -0.5}, "action.scale", "expected a speed > 0 m/s, got -0.5"),
    ({"scale": "fast"}, "action.scale", "expected a finite number, got 'fast'"),
    ({"dead_zone": -0.01}, "action.dead_zone", "expected a speed >= 0 m/s, got -0.01"),
    ({"dead_zone_memory": -1}, "action.dead_zone_memory", "expected a whole number of steps >= 0, got -1"),
    ({"dead_zone_memory": 1.0}, "action.dead_zone_memory", "expected a whole number of steps >= 0, got 1.0"),
    (
        {"dead_zone_memory": True},
        "action.dead_zone_memory",
        "expected a whole number of steps >= 0, got True",
    ),
    ({"residual": "pid"}, "action.residual", "expected one of thesis, got 'pid'"),
    ({"residual": None}, "action.residual", "expected one of thesis, got None"),
]


@pytest.mark.parametrize(("fields", "field", "problem"), BAD_ACTIONS, ids=[str(b[0]) for b in BAD_ACTIONS])
def test_a_bad_optional_action_field_is_named(fields, field, problem) -> None:
    with pytest.raises(ManifestError) as exc:
        check_manifest(_action(**fields))
    assert (exc.value.field, exc.value.problem) == (field, problem)


@pytest.mark.parametrize(
    ("size", "problem"),
    [(None, "missing"), (0, "expected an integer >= 1, got 0"), ("6", "expected an integer >= 1, got '6'")],
)
def test_a_missing_or_bad_observation_size_is_named_in_dotted_form(size, problem) -> None:
    manifest = scan_manifest()
    if size is None:
        del manifest["observation"]["size"]
    else:
        manifest["observation"]["size"] = size
    with pytest.raises(ManifestError) as exc:
        check_manifest(manifest)
    assert (exc.value.field, exc.value.problem) == ("observation.size", problem)


def test_an_object_set_extractor_is_checked_and_kept_with_its_five_fields() -> None:
    manifest = set_manifest()
    manifest["network"]["extractor"]["comment"] = "dropped"
    out = check_manifest(manifest)
    assert out["network"] == {
        "net_arch": [16],
        "activation": "tanh",
        "extractor": {"kind": "object_set", "objects": 4, "width": 4, "hidden": [8, 8], "activation": "relu"},
    }
    assert "comment" in manifest["network"]["extractor"]  # the input keeps its own keys
    out["network"]["extractor"]["hidden"].append(4)
    assert manifest["network"]["extractor"]["hidden"] == [8, 8]  # the copy's layers are its own


def test_the_three_number_objects_encoding_matches_width_three() -> None:
    manifest = set_manifest()
    manifest["observation"].update(encoding="objects", size=12)
    manifest["network"]["extractor"]["width"] = 3
    assert check_manifest(manifest)["network"]["extractor"]["width"] == 3


def _extractor(change) -> dict:
    manifest = set_manifest()
    change(manifest)
    return manifest


MISMATCH = "4 objects x 4 numbers do not match the observation (one frame of 4 objects, encoding {})"

BAD_EXTRACTORS = [
    (
        "kind",
        lambda m: m["network"]["extractor"].update(kind="cnn"),
        "network.extractor",
        "expected a mapping with kind one of object_set, got "
        "{'kind': 'cnn', 'objects': 4, 'width': 4, 'hidden': [8, 8], 'activation': 'relu'}",
    ),
    (
        "sac",
        lambda m: m.update(algorithm="sac"),
        "network.extractor",
        "only ppo models have one, this is sac",
    ),
    (
        "no activation",
        lambda m: m["network"]["extractor"].pop("activation"),
        "network.extractor.activation",
        "missing",
    ),
    (
        "gelu",
        lambda m: m["network"]["extractor"].update(activation="gelu"),
        "network.extractor.activation",
        "expected one of tanh, relu, got 'gelu'",
    ),
    (
        "objects",
        lambda m: m["network"]["extractor"].update(objects=0),
        "network.extractor.objects",
        "expected an integer >= 1, got 0",
    ),
    (
        "hidden",
        lambda m: m["network"]["extractor"].update(hidden=[8, 0]),
        "network.extractor.hidden",
        "expected a list of layer widths >= 1, got [8, 0]",
    ),
    (
        "width 3 on objects_range",
        lambda m: m["network"]["extractor"].update(width=3),
        "network.extractor",
        "4 objects x 3 numbers do not match the observation (one frame of 4 objects, encoding objects_range)",
    ),
    (
        "two frames",
        lambda m: m["observation"].update(history=2, size=32),
        "network.extractor",
        MISMATCH.format("objects_range"),
    ),
    (
        "a scan",
        lambda m: m["observation"].update(encoding="scan", size=90),
        "network.extractor",
        MISMATCH.format("scan"),
    ),
    (
        "a name only",
        lambda m: m["network"].update(extractor="object_set"),
        "network.extractor",
        "expected a mapping with kind one of object_set, got 'object_set'",
    ),
    (
        "no kind",
        lambda m: m["network"]["extractor"].pop("kind"),
        "network.extractor",
        "expected a mapping with kind one of object_set, got "
        "{'objects': 4, 'width': 4, 'hidden': [8, 8], 'activation': 'relu'}",
    ),
    (
        "sac with a name only",
        lambda m: m.update(algorithm="sac") or m["network"].update(extractor="object_set"),
        "network.extractor",
        "expected a mapping with kind one of object_set, got 'object_set'",
    ),
    (
        "no objects",
        lambda m: m["network"]["extractor"].pop("objects"),
        "network.extractor.objects",
        "missing",
    ),
    ("no width", lambda m: m["network"]["extractor"].pop("width"), "network.extractor.width", "missing"),
    (
        "width true",
        lambda m: m["network"]["extractor"].update(width=True),
        "network.extractor.width",
        "expected an integer >= 1, got True",
    ),
    ("no hidden", lambda m: m["network"]["extractor"].pop("hidden"), "network.extractor.hidden", "missing"),
    (
        "hidden a number",
        lambda m: m["network"]["extractor"].update(hidden=8),
        "network.extractor.hidden",
        "expected a list of layer widths >= 1, got 8",
    ),
    (
        "objects before width",
        lambda m: m["network"]["extractor"].update(objects=0) or m["network"]["extractor"].pop("width"),
        "network.extractor.objects",
        "expected an integer >= 1, got 0",
    ),
    (
        "width before hidden and activation",
        lambda m: m["network"]["extractor"].update(width=0, hidden=[0], activation="gelu"),
        "network.extractor.width",
        "expected an integer >= 1, got 0",
    ),
    (
        "hidden before activation",
        lambda m: m["network"]["extractor"].update(hidden=[0], activation="gelu"),
        "network.extractor.hidden",
        "expected a list of layer widths >= 1, got [0]",
    ),
    (
        "five objects of four",
        lambda m: m["network"]["extractor"].update(objects=5),
        "network.extractor",
        "5 objects x 4 numbers do not match the observation (one frame of 4 objects, encoding objects_range)",
    ),
    (
        "width 5",
        lambda m: m["network"]["extractor"].update(width=5),
        "network.extractor",
        "4 objects x 5 numbers do not match the observation (one frame of 4 objects, encoding objects_range)",
    ),
    (
        "the last action too",
        lambda m: m["observation"].update(last_action=True, size=18),
        "network.extractor",
        MISMATCH.format("objects_range"),
    ),
]


@pytest.mark.parametrize(
    ("name", "change", "field", "problem"), BAD_EXTRACTORS, ids=[b[0] for b in BAD_EXTRACTORS]
)
def test_a_bad_extractor_is_named(name, change, field, problem) -> None:
    with pytest.raises(ManifestError) as exc:
        check_manifest(_extractor(change))
    assert (exc.value.field, exc.value.problem) == (field, problem)
