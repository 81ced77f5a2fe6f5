"""The training pipeline before anything is built (``baselines.learned.pipeline``): a backend
refuses a config of a kind it does not train, naming the kinds it does; the manifest of a
formation run whose network reads objects through an ``object_set`` extractor gives the
extractor the width of the observation's encoding (3 numbers an object for ``objects``, 4 for
``objects_range``).

Truth: the pipeline and manifest module docstrings (``prepare`` raises ``ConfigError`` for
the config's problems, nothing written; the manifest's extractor reads one frame of its
objects, ``check_manifest`` accepts it) and ``manifest.observation_size``'s widths.
"""

from __future__ import annotations

import pytest

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.manifest import check_manifest
from baselines.learned.pipeline import manifest_of, prepare
from formation_env.config import ConfigError

SCENARIO = {
    "name": "short_lidar",
    "world": {"max_time": 0.3},
    "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    "lidar": {"rays": 90, "range_max": 6.0, "no_return": -1.0},
}


def _formation(encoding: str, **fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 1,
        "observation": {"encoding": encoding, "objects": 5},
        "normalize": {"observations": False, "rewards": False},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {
            "net_arch": [8],
            "activation": "relu",
            "extractor": "object_set",
            "object_layers": [6, 4],
        },
        "total_timesteps": 100,
        "seed": 1,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


@pytest.mark.parametrize(("encoding", "width"), [("objects", 3), ("objects_range", 4)])
def test_an_object_set_extractor_reads_the_width_of_the_encoding(encoding, width) -> None:
    resolved, scenario = resolve(_formation(encoding))
    manifest = manifest_of(resolved, scenario, 0)
    assert manifest["network"]["extractor"] == {
        "kind": "object_set",
        "objects": 5,
        "width": width,
        "hidden": [6, 4],
        "activation": "relu",
    }
    assert manifest["observation"]["size"] == 5 * width
    assert check_manifest(manifest)["network"]["extractor"]["width"] == width


class _LearnerOnly:
    """A backend that trains learner tasks only (``prepare`` asks nothing else of it first)."""

    name = "toy"
    kinds = ("learner",)

    def problems(self, config, target):  # pragma: no cover - not reached for a wrong kind
        raise AssertionError("a config of the wrong kind is refused before its problems are asked")


class _TwoKinds(_LearnerOnly):
    kinds = ("learner", "other")


@pytest.mark.parametrize(
    ("backend", "takes"), [(_LearnerOnly(), "learner"), (_TwoKinds(), "learner and other")]
)
def test_a_backend_refuses_a_kind_it_does_not_train_naming_the_kinds_it_does(
    backend, takes, tmp_path
) -> None:
    out = tmp_path / "run"
    with pytest.raises(ConfigError) as info:
        prepare(_formation("objects"), out, backend)
    assert info.value.problems == [("task", f"--backend toy trains {takes} tasks, not formation")]
    assert not out.exists()
