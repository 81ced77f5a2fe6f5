"""Every refusal of ``load_model`` as a whole one-line message, and what a loaded model exposes
(``baselines.learned.model_io``).

Pins the full text of ``ModelLoadError`` (``PATH: PROBLEM``) for: a missing path, a folder, a
file that is not a zip, a zip that is no model, a stable-baselines3 archive without the
manifest, a manifest that is not JSON, one ``check_manifest`` refuses, an archive without its
weights, and a normaliser member the manifest does not announce (or announces but lacks); and
that a good tiny model loads with its path, manifest (a copy), observation size, top speed and
no normaliser. A model saved behind a ``VecNormalize`` loads its statistics and acts on
observations normalised as ``VecNormalize.normalize_obs`` does; statistics that do not fit or
are no ``.npz``, weights torch cannot read or refuses, and a zip without its directory are
refused with their whole messages.

Truth: the model module's docstrings (a one-line ``ModelLoadError`` naming the file and the
problem; the manifest member ``formation_env.json``, the weights ``policy.pth``, the
statistics ``normalizer.npz``) and the tiny model written here.
"""

from __future__ import annotations

import fractions
import io
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from baselines.learned.model_io import ModelLoadError, load_model, save_model

from tiny_models import MANIFEST, Scans, tiny_ppo, write_zip, zip_members


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    return save_model(tiny_ppo(), tmp_path_factory.mktemp("model") / "tiny.zip", MANIFEST)


def _rewritten(good: Path, out: Path, change) -> Path:
    contents = zip_members(good)
    change(contents)
    return write_zip(out, contents)


def _refusal(path: Path) -> str:
    with pytest.raises(ModelLoadError) as exc:
        load_model(path)
    assert "\n" not in str(exc.value)
    return str(exc.value)


def test_a_good_model_loads_with_its_manifest_size_and_speed(good) -> None:
    model = load_model(str(good))
    assert model.path == good
    assert model.observation_size == 4 and type(model.observation_size) is int
    assert model.max_speed == 0.5 and type(model.max_speed) is float
    assert model.normalizer is None
    manifest = model.manifest
    assert (manifest["task"], manifest["learner"], manifest["algorithm"]) == ("tiny", "nexus_1", "ppo")
    manifest["task"] = "changed"
    assert model.manifest["task"] == "tiny"  # a copy each time
    actions = model.predict(np.zeros((3, 4)))
    assert actions.shape == (3, 2) and actions.dtype == np.float32


def test_a_missing_path_is_named(tmp_path) -> None:
    assert _refusal(tmp_path / "none.zip") == f"{tmp_path / 'none.zip'}: no such model file"


def test_a_folder_is_not_a_model(tmp_path) -> None:
    assert _refusal(tmp_path) == f"{tmp_path}: not a file (a model is a .zip file)"


def test_a_file_that_is_not_a_zip_is_named(tmp_path) -> None:
    path = tmp_path / "notes.zip"
    path.write_text("hello, not an archive\n" * 10)
    assert _refusal(path) == f"{path}: not a zip archive (a model is the .zip written by the trainer)"


def test_a_zip_that_is_no_model_is_named(tmp_path) -> None:
    path = tmp_path / "other.zip"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hi")
    assert _refusal(path) == (
        f"{path}: no formation_env.json: a zip archive, but not a model written by formation_env's trainer"
    )


def test_an_sb3_archive_without_the_manifest_is_named_as_one(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "sb3.zip", lambda m: m.pop("formation_env.json"))
    assert _refusal(path) == (
        f"{path}: no formation_env.json: a stable-baselines3 archive not written by formation_env's "
        "trainer; if you trust it, load it with stable_baselines3 yourself"
    )


def test_a_manifest_that_is_not_json_is_named(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "j.zip", lambda m: m.update({"formation_env.json": b"{not json"}))
    message = _refusal(path)
    assert message.startswith(f"{path}: formation_env.json is not valid JSON (")
    assert message.endswith(")")


def test_a_manifest_check_manifest_refuses_names_its_field(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "f.zip", lambda m: m.update({"formation_env.json": b'{"format": 2}'}))
    assert _refusal(path) == f"{path}: formation_env.json: field 'format': expected 1, got 2"


def test_an_archive_without_its_weights_is_damaged(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "w.zip", lambda m: m.pop("policy.pth"))
    message = _refusal(path)
    assert message.startswith(
        f"{path}: damaged model file (cut short or corrupt): no policy.pth (the network's weights), "
        "which formation_env.json promises; "
    )


def test_statistics_the_manifest_does_not_announce_are_refused(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "n.zip", lambda m: m.update({"normalizer.npz": b"x"}))
    assert _refusal(path) == (
        f"{path}: the manifest says normalizer=False but the archive has an unannounced normalizer.npz"
    )


def test_announced_statistics_that_are_missing_are_refused(good, tmp_path) -> None:
    def announce(members: dict[str, bytes]) -> None:
        members["formation_env.json"] = members["formation_env.json"].replace(
            b'"normalizer": false', b'"normalizer": true'
        )

    path = _rewritten(good, tmp_path / "m.zip", announce)
    assert (
        _refusal(path) == f"{path}: the manifest says normalizer=True but the archive has no normalizer.npz"
    )


def test_predict_names_the_expected_shape(good) -> None:
    model = load_model(good)
    with pytest.raises(ValueError) as exc:
        model.predict(np.zeros((2, 5)))
    assert str(exc.value) == "observations: expected shape (B, 4) or (4,), got (2, 5)"
    with pytest.raises(ValueError, match=r"^observations: not finite$"):
        model.predict(np.array([0.0, np.nan, 0.0, 0.0]))
    assert model.predict(np.zeros(4)).shape == (2,)


# ------------------------------------------------------------- the normaliser and the weights

MEAN, VAR, COUNT, CLIP = [1.0, 2.0, 3.0, 4.0], [0.25, 1.0, 4.0, 9.0], 12.0, 3.0


@pytest.fixture(scope="module")
def normalised(tmp_path_factory):
    """A tiny model trained behind a ``VecNormalize`` of known statistics, and its file."""
    venv = VecNormalize(DummyVecEnv([Scans]), norm_obs=True, norm_reward=False, clip_obs=CLIP)
    venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = np.array(MEAN), np.array(VAR), COUNT
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, device="cpu")
    path = save_model(model, tmp_path_factory.mktemp("model") / "normalised.zip", MANIFEST, venv)
    return model, venv, path


def _npz(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def test_a_normalised_model_loads_its_statistics_and_acts_on_normalised_observations(normalised) -> None:
    model, venv, path = normalised
    loaded = load_model(path)
    assert loaded.manifest["normalizer"] is True
    stats = loaded.normalizer
    np.testing.assert_array_equal(stats.mean, MEAN)
    np.testing.assert_array_equal(stats.var, VAR)
    assert (stats.count, stats.clip_obs, stats.epsilon) == (COUNT, CLIP, venv.epsilon)
    obs = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0], [5.0, 5.0, 0.5, 4.5]], np.float32)
    want, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(loaded.predict(obs), np.clip(want, -1.0, 1.0))


@pytest.mark.parametrize(
    ("stats", "problem"),
    [
        (
            _npz(mean=np.zeros(3), var=np.ones(4), count=1.0, clip_obs=1.0, epsilon=0.0),
            "normalizer.npz: mean: expected shape (4,), got (3,)",
        ),
        (
            _npz(mean=np.zeros(4), var=-np.ones(4), count=1.0, clip_obs=1.0, epsilon=0.0),
            "normalizer.npz: var: negative variance",
        ),
        (_npz(mean=np.zeros(4), var=np.ones(4)), "normalizer.npz: missing array 'count'"),
    ],
)
def test_statistics_that_do_not_fit_the_observation_are_named(normalised, tmp_path, stats, problem) -> None:
    path = _rewritten(normalised[2], tmp_path / "stats.zip", lambda m: m.update({"normalizer.npz": stats}))
    assert _refusal(path) == f"{path}: {problem}"


def test_statistics_that_are_no_npz_file_are_named(normalised, tmp_path) -> None:
    path = _rewritten(
        normalised[2],
        tmp_path / "stats.zip",
        lambda m: m.update({"normalizer.npz": b"PK\x03\x04" + bytes(40)}),
    )
    message = _refusal(path)
    assert message.startswith(f"{path}: normalizer.npz: not a readable .npz file (") and message.endswith(")")


def test_weights_torch_cannot_read_are_named_with_torchs_reason(good, tmp_path) -> None:
    garbage = b"PK\x03\x04 truncated"
    with pytest.raises(Exception) as torch_says:
        torch.load(io.BytesIO(garbage), weights_only=True, map_location="cpu")
    path = _rewritten(good, tmp_path / "w.zip", lambda m: m.update({"policy.pth": garbage}))
    assert _refusal(path) == (
        f"{path}: policy.pth is not a readable torch file ({type(torch_says.value).__name__}: {torch_says.value})"
    )


def test_weights_holding_other_objects_are_refused_naming_the_global(good, tmp_path) -> None:
    buffer = io.BytesIO()
    torch.save({"action_net.weight": fractions.Fraction(1, 2)}, buffer)
    path = _rewritten(good, tmp_path / "w.zip", lambda m: m.update({"policy.pth": buffer.getvalue()}))
    assert _refusal(path) == (
        f"{path}: policy.pth was refused by torch's weights-only loader: Unsupported global: GLOBAL "
        "fractions.Fraction: it holds pickled code or objects other than weights (or is corrupt), "
        "which were not loaded"
    )


def test_a_zip_whose_directory_is_gone_is_damaged(tmp_path) -> None:
    path = tmp_path / "headless.zip"
    path.write_bytes(b"PK\x03\x04" + bytes(200))
    assert _refusal(path) == (
        f"{path}: damaged model file (cut short or corrupt): a zip archive whose directory is missing "
        "or unreadable; retrain it or download it again"
    )


def test_an_archive_without_its_weights_says_what_to_do(good, tmp_path) -> None:
    path = _rewritten(good, tmp_path / "w.zip", lambda m: m.pop("policy.pth"))
    assert _refusal(path) == (
        f"{path}: damaged model file (cut short or corrupt): no policy.pth (the network's weights), "
        "which formation_env.json promises; retrain it or download it again"
    )
