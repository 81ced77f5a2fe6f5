"""What ``save_model`` fills into the trainer's manifest, and what it refuses
(``baselines.learned.model_io``: the manifest completed from the model, then validated).

Pins, on tiny PPO / SAC models over a 4-reading scan: the written ``formation_env.json`` has
``format`` 1, the model's family (``ppo`` / ``sac``), its ``net_arch`` and activation,
``normalizer`` true only behind a ``VecNormalize`` that normalises observations,
``observation.size`` from the layout and ``low`` / ``high`` from the model's observation space,
``action.size`` 2, and the trainer's other keys as given; a given field that agrees with the
model is kept, one that disagrees is refused naming the field and both values; a manifest
field ``check_manifest`` refuses comes back as ``manifest: field ...``; an observation size
the model does not observe, an observation space that is not a 1-D Box, and actions that are
not ``Box(-1, 1, (2,))`` are refused with their messages; the caller's manifest is left as it
was.

Truth: ``save_model``'s docstring (which fields may be left out and are taken from the model,
a given value that disagrees is an error, named), the manifest module docstring (layout,
``observation.size = history * frame + 2 * last_action``), and the spaces built here.
"""

from __future__ import annotations

import copy
import json
import zipfile
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from baselines.learned.manifest import MANIFEST_MEMBER, NORMALIZER_MEMBER
from baselines.learned.model_io import save_model

MANIFEST = {
    "observation": {"rays": 4, "history": 1, "last_action": False},
    "action": {"max_speed": 0.5},
    "task": "tiny",
    "learner": "nexus_1",
}


def _env(observation_space, action_space=None):
    class _Env(gymnasium.Env):
        def reset(self, *, seed=None, options=None):  # pragma: no cover - never stepped
            return self.observation_space.sample(), {}

    env = _Env()
    env.observation_space = observation_space
    env.action_space = action_space if action_space is not None else spaces.Box(-1.0, 1.0, (2,), np.float32)
    return env


SCANS = spaces.Box(0.5, 5.0, (4,), np.float32)


def _ppo(observation_space=SCANS, action_space=None, **policy_kwargs) -> PPO:
    kwargs = {"net_arch": [8], **policy_kwargs}
    return PPO(
        "MlpPolicy",
        _env(observation_space, action_space),
        policy_kwargs=kwargs,
        n_steps=16,
        batch_size=16,
        device="cpu",
    )


@pytest.fixture(scope="module")
def ppo() -> PPO:
    return _ppo()


def _written(path: Path) -> dict:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read(MANIFEST_MEMBER))


def test_the_written_manifest_is_the_trainers_completed_from_the_model(ppo, tmp_path) -> None:
    given = copy.deepcopy(MANIFEST)
    given["seed"] = 11
    written = _written(save_model(ppo, tmp_path / "m.zip", given))
    assert written == {
        "format": 1,
        "algorithm": "ppo",
        "network": {"net_arch": [8], "activation": "tanh"},
        "normalizer": False,
        "observation": {
            "rays": 4,
            "history": 1,
            "last_action": False,
            "encoding": "scan",
            "objects": 6,
            "no_return": 0.0,
            "size": 4,
            "low": 0.5,
            "high": 5.0,
        },
        "action": {"size": 2, "max_speed": 0.5},
        "task": "tiny",
        "learner": "nexus_1",
        "seed": 11,
    }


def test_the_callers_manifest_is_left_as_it_was(ppo, tmp_path) -> None:
    given = copy.deepcopy(MANIFEST)
    save_model(ppo, tmp_path / "m.zip", given)
    assert given == MANIFEST


def test_a_sac_model_records_the_sac_family_and_its_relu_network(tmp_path) -> None:
    import torch

    model = SAC(
        "MlpPolicy",
        _env(SCANS),
        policy_kwargs={"net_arch": [6], "activation_fn": torch.nn.ReLU},
        buffer_size=10,
        device="cpu",
    )
    written = _written(save_model(model, tmp_path / "s.zip", MANIFEST))
    assert written["algorithm"] == "sac"
    assert written["network"] == {"net_arch": [6], "activation": "relu"}


def test_a_layout_with_last_action_sizes_the_observation_with_two_more(tmp_path) -> None:
    model = _ppo(spaces.Box(-1.0, 7.0, (14,), np.float32))
    manifest = copy.deepcopy(MANIFEST)
    manifest["observation"] = {"rays": 6, "history": 2, "last_action": True}
    layout = _written(save_model(model, tmp_path / "h.zip", manifest))["observation"]
    assert (layout["size"], layout["low"], layout["high"]) == (14, -1.0, 7.0)


def test_an_objects_layout_sizes_the_observation_by_its_objects(tmp_path) -> None:
    # objects_range: 4 numbers an object, 2 objects, no last action -> 8
    model = _ppo(spaces.Box(-1.0, 7.0, (8,), np.float32))
    manifest = copy.deepcopy(MANIFEST)
    manifest["observation"] = {
        "rays": 90,
        "history": 1,
        "last_action": False,
        "encoding": "objects_range",
        "objects": 2,
    }
    layout = _written(save_model(model, tmp_path / "o.zip", manifest))["observation"]
    assert (layout["encoding"], layout["objects"], layout["size"]) == ("objects_range", 2, 8)


def test_given_bounds_and_size_are_kept(ppo, tmp_path) -> None:
    manifest = copy.deepcopy(MANIFEST)
    manifest["observation"].update(size=4, low=0.0, high=6.0)
    layout = _written(save_model(ppo, tmp_path / "b.zip", manifest))["observation"]
    assert (layout["size"], layout["low"], layout["high"]) == (4, 0.0, 6.0)


def test_given_fields_that_agree_with_the_model_are_accepted(ppo, tmp_path) -> None:
    manifest = {
        **copy.deepcopy(MANIFEST),
        "format": 1,
        "algorithm": "ppo",
        "network": {"net_arch": [8], "activation": "tanh"},
        "normalizer": False,
    }
    manifest["action"]["size"] = 2
    assert _written(save_model(ppo, tmp_path / "a.zip", manifest))["algorithm"] == "ppo"


@pytest.mark.parametrize(
    ("field", "given", "model_says"),
    [
        ("format", 2, 1),
        ("algorithm", "sac", "ppo"),
        ("network", {"net_arch": [16], "activation": "tanh"}, {"net_arch": [8], "activation": "tanh"}),
        ("normalizer", True, False),
    ],
)
def test_a_given_field_that_disagrees_with_the_model_is_refused_naming_both(
    ppo, tmp_path, field, given, model_says
) -> None:
    manifest = {**copy.deepcopy(MANIFEST), field: given}
    with pytest.raises(ValueError) as exc:
        save_model(ppo, tmp_path / "x.zip", manifest)
    assert str(exc.value) == f"manifest: field {field!r} is {given!r} but the model says {model_says!r}"
    assert not (tmp_path / "x.zip").exists()


def _without_rays(manifest: dict) -> None:
    del manifest["observation"]["rays"]


def _three_actions(manifest: dict) -> None:
    manifest["action"]["size"] = 3


def _five_rays(manifest: dict) -> None:
    manifest["observation"]["rays"] = 5


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_without_rays, "manifest: field 'observation.rays': missing"),  # check_manifest's, prefixed
        (_three_actions, "manifest: field 'action.size': expected 2 (vx, vy), got 3"),
        (_five_rays, "manifest: observation.size 5 but the model observes (4,)"),  # not the model's layout
    ],
    ids=["check_manifest_field", "action_size", "observed_layout"],
)
def test_a_manifest_the_model_cannot_carry_is_refused_whole(ppo, tmp_path, edit, message) -> None:
    manifest = copy.deepcopy(MANIFEST)
    edit(manifest)
    with pytest.raises(ValueError) as exc:
        save_model(ppo, tmp_path / "x.zip", manifest)
    assert str(exc.value) == message


def test_an_observation_space_that_is_not_a_flat_box_is_refused(tmp_path) -> None:
    space = spaces.Box(0.0, 1.0, (2, 2), np.float32)
    with pytest.raises(ValueError) as exc:
        save_model(_ppo(space), tmp_path / "x.zip", MANIFEST)
    assert str(exc.value) == f"model: expected a 1-D Box observation space, got {space}"


@pytest.mark.parametrize(
    "action_space",
    [
        spaces.Box(-2.0, 2.0, (2,), np.float32),
        spaces.Box(-1.0, 1.0, (3,), np.float32),
        spaces.Box(np.float32([-1.0, -0.5]), np.float32([1.0, 1.0])),
        spaces.Box(np.float32([-1.0, -1.0]), np.float32([1.0, 0.5])),
    ],
)
def test_actions_that_are_not_normalised_vx_vy_are_refused(tmp_path, action_space) -> None:
    with pytest.raises(ValueError) as exc:
        save_model(_ppo(SCANS, action_space), tmp_path / "x.zip", MANIFEST)
    assert str(exc.value) == f"model: expected normalised actions Box(-1, 1, (2,)), got {action_space}"


def _vec_normalize(norm_obs: bool) -> VecNormalize:
    return VecNormalize(DummyVecEnv([lambda: _env(SCANS)]), norm_obs=norm_obs, norm_reward=False)


def test_a_normaliser_of_observations_is_recorded_and_stored(ppo, tmp_path) -> None:
    path = save_model(ppo, tmp_path / "n.zip", MANIFEST, _vec_normalize(True))
    assert _written(path)["normalizer"] is True
    with zipfile.ZipFile(path) as archive:
        assert NORMALIZER_MEMBER in archive.namelist()


def test_a_normaliser_of_rewards_only_is_recorded_as_none(ppo, tmp_path) -> None:
    path = save_model(ppo, tmp_path / "r.zip", MANIFEST, _vec_normalize(False))
    assert _written(path)["normalizer"] is False
    with zipfile.ZipFile(path) as archive:
        assert NORMALIZER_MEMBER not in archive.namelist()


def test_a_vec_env_that_is_no_normaliser_is_recorded_as_none(ppo, tmp_path) -> None:
    # the env the model was trained in, without VecNormalize: nothing to store
    path = save_model(ppo, tmp_path / "v.zip", MANIFEST, DummyVecEnv([lambda: _env(SCANS)]))
    assert _written(path)["normalizer"] is False
    with zipfile.ZipFile(path) as archive:
        assert NORMALIZER_MEMBER not in archive.namelist()
