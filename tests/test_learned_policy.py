"""Trained models: saved with a manifest, loaded without unpickling, acting as SB3 does.

The models are tiny PPO/SAC networks trained for a few steps (``tests/conftest.py``); what is
checked is the plumbing, not the skill: bit-for-bit equal actions to stable-baselines3's own
``predict``, archives crafted to run code on load that do not, one-line errors naming the file,
and :class:`SB3Policy` building the same observation vectors as ``SingleAgentEnv``.
"""

from __future__ import annotations

import base64
import io
import json
import pathlib
import pickle
import re
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import PPO

import formation_env
from baselines.learned import (
    LoadedModel,
    ModelLoadError,
    SB3Policy,
    load_model,
    save_model,
)
from baselines.learned.model_io import MANIFEST_MEMBER, NORMALIZER_MEMBER, WEIGHTS_MEMBER
from formation_env.wrappers import ObservationHistory, SingleAgentEnv


class TouchOnUnpickle:
    """Unpickling this creates ``marker``: a stand-in for code an attacker runs on load."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def members_of(path: pathlib.Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_archive(path: pathlib.Path, members: dict[str, bytes]) -> pathlib.Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def manifest_of(path: pathlib.Path) -> dict:
    return json.loads(members_of(path)[MANIFEST_MEMBER])


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("algorithm", ["ppo", "sac"])
def test_loaded_model_acts_bit_for_bit_as_sb3(learned_models, learner_observations, algorithm):
    model, path = learned_models[algorithm]
    loaded = load_model(path)
    expected, _ = model.predict(learner_observations, deterministic=True)
    actions = loaded.predict(learner_observations)
    assert actions.dtype == np.float32 and actions.shape == (len(learner_observations), 2)
    np.testing.assert_array_equal(actions, expected)
    # one vector alone: the same network, but another batch size may round differently
    np.testing.assert_allclose(loaded.predict(learner_observations[0]), expected[0], atol=1e-6)
    manifest = loaded.manifest
    assert manifest["format"] == 1 and manifest["algorithm"] == algorithm
    assert manifest["network"] == {
        "net_arch": [16, 16],
        "activation": "tanh" if algorithm == "ppo" else "relu",
    }
    assert manifest["observation"] == {
        "rays": 360,
        "history": 1,
        "last_action": True,
        "encoding": "scan",
        "objects": 6,
        "no_return": 0.0,
        "size": 362,
        "low": 0.0,
        "high": 12.0,
    }
    assert manifest["normalizer"] is False and loaded.normalizer is None
    assert NORMALIZER_MEMBER not in members_of(path)


def test_normalizer_statistics_round_trip(learned_models, learner_observations):
    model, path, venv = learned_models["ppo_norm"]
    loaded = load_model(path)
    assert loaded.manifest["normalizer"] is True
    np.testing.assert_array_equal(loaded.normalizer.mean, venv.obs_rms.mean)
    np.testing.assert_array_equal(loaded.normalizer.var, venv.obs_rms.var)
    expected, _ = model.predict(venv.normalize_obs(learner_observations), deterministic=True)
    np.testing.assert_array_equal(loaded.predict(learner_observations), expected)
    # the statistics matter: without them the actions differ
    assert not np.array_equal(model.predict(learner_observations, deterministic=True)[0], expected)
    with np.load(io.BytesIO(members_of(path)[NORMALIZER_MEMBER]), allow_pickle=False) as npz:
        assert sorted(npz.files) == ["clip_obs", "count", "epsilon", "mean", "var"]


def test_the_archive_is_still_an_sb3_archive(learned_models, learner_observations):
    model, path = learned_models["ppo"]
    assert set(members_of(path)) >= {"data", WEIGHTS_MEMBER, MANIFEST_MEMBER}
    again = PPO.load(path, device="cpu")  # a trusted file: SB3's own loader still reads it
    np.testing.assert_array_equal(
        again.predict(learner_observations, deterministic=True)[0],
        model.predict(learner_observations, deterministic=True)[0],
    )


def test_save_completes_and_checks_the_manifest(learned_models, tmp_path):
    model, _ = learned_models["ppo"]
    base = {
        "observation": {"rays": 360, "history": 1, "last_action": True},
        "action": {"max_speed": 0.6},
        "task": "join_near",
        "learner": "nexus_1",
    }
    path = save_model(model, tmp_path / "deep" / "m.zip", base)
    assert path == tmp_path / "deep" / "m.zip" and sorted(p.name for p in path.parent.iterdir()) == ["m.zip"]
    assert manifest_of(path)["algorithm"] == "ppo"
    with pytest.raises(ValueError, match=r"'algorithm' is 'sac' but the model says 'ppo'"):
        save_model(model, tmp_path / "x.zip", dict(base, algorithm="sac"))
    with pytest.raises(ValueError, match=r"'normalizer' is True but the model says False"):
        save_model(model, tmp_path / "x.zip", dict(base, normalizer=True))
    with pytest.raises(ValueError, match=r"field 'task': missing"):
        save_model(model, tmp_path / "x.zip", {k: v for k, v in base.items() if k != "task"})
    with pytest.raises(ValueError, match=r"observation.size 542 but the model observes \(362,\)"):
        save_model(
            model,
            tmp_path / "x.zip",
            dict(base, observation={"rays": 540, "history": 1, "last_action": True}),
        )
    assert not (tmp_path / "x.zip").exists()


# --------------------------------------------------------------------------- crafted archives


@pytest.mark.parametrize("container", ["raw pickle", "torch file"])
def test_pickled_code_in_the_weights_is_refused_not_run(learned_models, tmp_path, container):
    marker = tmp_path / "pwned"
    payload = TouchOnUnpickle(marker)
    if container == "raw pickle":
        weights = pickle.dumps(payload)
    else:
        buffer = io.BytesIO()
        torch.save({"mlp_extractor.policy_net.0.weight": payload}, buffer)
        weights = buffer.getvalue()
    members = members_of(learned_models["ppo"][1])
    members[WEIGHTS_MEMBER] = weights
    path = write_archive(tmp_path / "evil.zip", members)
    with pytest.raises(ModelLoadError) as info:
        load_model(path)
    message = str(info.value)
    assert message.startswith(f"{path}: policy.pth was refused by torch's weights-only loader")
    # what torch refused is named: the global the payload needs, or the opcode it stopped at
    assert re.search(r"loader: Unsupported (global: GLOBAL [\w.]+|operand \d+): it holds", message), message
    assert "pickled code or objects other than weights" in message and "not loaded" in message
    assert "\n" not in message
    assert not marker.exists()
    pickle.loads(pickle.dumps(payload))  # the payload is live: unpickling it does run it
    assert marker.exists()


def test_a_malicious_data_member_is_never_read(learned_models, learner_observations, tmp_path):
    marker = tmp_path / "pwned"
    serialized = base64.b64encode(pickle.dumps(TouchOnUnpickle(marker))).decode()
    members = members_of(learned_models["ppo"][1])
    data = json.loads(members["data"])
    data["observation_space"] = {":type:": "<class 'gymnasium.spaces.box.Box'>", ":serialized:": serialized}
    data["policy_class"] = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": serialized}
    members["data"] = json.dumps(data).encode()
    path = write_archive(tmp_path / "evil_data.zip", members)
    loaded = load_model(path)
    np.testing.assert_array_equal(
        loaded.predict(learner_observations),
        load_model(learned_models["ppo"][1]).predict(learner_observations),
    )
    assert not marker.exists()


# --------------------------------------------------------------------------- bad input


def test_load_errors_name_the_file_and_the_problem(learned_models, tmp_path):
    model, good = learned_models["ppo"]

    def problem(path) -> str:
        with pytest.raises(ModelLoadError) as info:
            load_model(path)
        message = str(info.value)
        assert message.startswith(f"{path}: ") and "\n" not in message
        assert isinstance(info.value, ValueError)
        return message[len(f"{path}: ") :]

    assert problem(tmp_path / "missing.zip") == "no such model file"
    assert problem(tmp_path).startswith("not a file")
    (tmp_path / "text.zip").write_text("not an archive")
    assert problem(tmp_path / "text.zip").startswith("not a zip archive")
    model.save(tmp_path / "plain.zip")  # SB3's archive without a manifest
    assert problem(tmp_path / "plain.zip") == (
        "no formation_env.json: a stable-baselines3 archive not written by formation_env's trainer; "
        "if you trust it, load it with stable_baselines3 yourself"
    )
    write_archive(tmp_path / "other.zip", {"notes.txt": b"hello"})
    assert problem(tmp_path / "other.zip") == (
        "no formation_env.json: a zip archive, but not a model written by formation_env's trainer"
    )

    def with_manifest(name: str, change) -> pathlib.Path:
        members = members_of(good)
        manifest = json.loads(members[MANIFEST_MEMBER])
        change(manifest)
        members[MANIFEST_MEMBER] = json.dumps(manifest).encode()
        return write_archive(tmp_path / name, members)

    bad_rays = with_manifest("rays.zip", lambda m: m["observation"].update(rays="many"))
    assert (
        problem(bad_rays)
        == "formation_env.json: field 'observation.rays': expected an integer >= 1, got 'many'"
    )
    no_task = with_manifest("task.zip", lambda m: m.pop("task"))
    assert problem(no_task) == "formation_env.json: field 'task': missing"
    bad_size = with_manifest("size.zip", lambda m: m["observation"].update(size=360))
    assert "field 'observation.size': 360 is not history * frame + 2 * last_action = 362" in problem(bad_size)
    bad_algorithm = with_manifest("algo.zip", lambda m: m.update(algorithm="dqn"))
    assert problem(bad_algorithm).startswith(
        "formation_env.json: field 'algorithm': expected one of ppo, sac"
    )
    narrow = with_manifest("narrow.zip", lambda m: m["network"].update(net_arch=[8]))
    message = problem(narrow)
    assert message.startswith("policy.pth does not fit the network of formation_env.json: unexpected ")
    assert "mlp_extractor.policy_net.2.weight" in message and "is (16, 362), expected (8, 362)" in message
    flagged = with_manifest("flag.zip", lambda m: m.update(normalizer=True))
    assert problem(flagged) == "the manifest says normalizer=True but the archive has no normalizer.npz"

    members = members_of(good)
    members[MANIFEST_MEMBER] = b"{not json"
    assert problem(write_archive(tmp_path / "json.zip", members)).startswith(
        "formation_env.json is not valid JSON"
    )
    del members[MANIFEST_MEMBER]
    members[WEIGHTS_MEMBER] = b"PK\x03\x04 truncated"
    members[MANIFEST_MEMBER] = members_of(good)[MANIFEST_MEMBER]
    assert problem(write_archive(tmp_path / "garbage.zip", members)).startswith(
        "policy.pth is not a readable torch file"
    )


@pytest.mark.parametrize("fraction", [0.02, 0.1, 0.5, 0.9, 0.999, 1.0])
def test_a_truncated_model_is_called_damaged_not_foreign(learned_models, tmp_path, fraction):
    """A download or copy cut short. The torch files inside a model are stored zip archives,
    so a cut file can still open as a zip (zipfile finds an inner archive's end record): it
    must be called damaged, with the file named and the advice to retrain or download again,
    never "not written by the trainer"."""
    data = learned_models["ppo_norm"][1].read_bytes()
    cut = tmp_path / "cut.zip"
    cut.write_bytes(data[: min(int(len(data) * fraction), len(data) - 1)])
    with pytest.raises(ModelLoadError) as info:
        load_model(cut)
    message = str(info.value)
    assert message.startswith(f"{cut}: damaged model file (cut short or corrupt): "), message
    assert message.endswith("retrain it or download it again") and "not written" not in message


def test_a_cut_at_an_inner_archive_s_end_is_damaged_too(learned_models, tmp_path):
    path = learned_models["ppo"][1]
    with zipfile.ZipFile(path) as archive:  # cut right after a stored torch file (its own zip)
        end = archive.getinfo(WEIGHTS_MEMBER).header_offset  # the member after pytorch_variables.pth
    cut = tmp_path / "cut.zip"
    cut.write_bytes(path.read_bytes()[:end])
    with zipfile.ZipFile(cut) as archive:
        assert "formation_env.json" not in archive.namelist()  # zipfile reads the inner archive
    with pytest.raises(ModelLoadError, match=r"damaged model file .*directory is not at the end"):
        load_model(cut)


def test_a_corrupt_member_is_called_damaged(learned_models, tmp_path):
    data = bytearray(learned_models["ppo"][1].read_bytes())
    with zipfile.ZipFile(learned_models["ppo"][1]) as archive:
        info = archive.getinfo(WEIGHTS_MEMBER)
    data[info.header_offset + 30 + len(info.filename) + len(info.extra) + 100] ^= 0xFF  # inside policy.pth
    flipped = tmp_path / "flipped.zip"
    flipped.write_bytes(bytes(data))
    with pytest.raises(ModelLoadError, match=r"damaged model file .*policy\.pth cannot be read \(Bad CRC-32"):
        load_model(flipped)
    members = members_of(learned_models["ppo"][1])
    del members[WEIGHTS_MEMBER]
    with pytest.raises(
        ModelLoadError, match=r"damaged model file .*no policy\.pth .*which formation_env\.json promises"
    ):
        load_model(write_archive(tmp_path / "no_weights.zip", members))


def test_bad_normalizer_statistics_are_named(learned_models, tmp_path):
    members = members_of(learned_models["ppo_norm"][1])
    buffer = io.BytesIO()
    np.savez(buffer, mean=np.zeros(10), var=np.ones(362), count=1.0, clip_obs=10.0, epsilon=1e-8)
    members[NORMALIZER_MEMBER] = buffer.getvalue()
    path = write_archive(tmp_path / "stats.zip", members)
    with pytest.raises(ModelLoadError, match=r"normalizer\.npz: mean: expected shape \(362,\), got \(10,\)"):
        load_model(path)
    buffer = io.BytesIO()
    np.savez(
        buffer, mean=np.array([object()] * 362), var=np.ones(362), count=1.0, clip_obs=10.0, epsilon=1e-8
    )
    members[NORMALIZER_MEMBER] = buffer.getvalue()
    with pytest.raises(ModelLoadError, match=r"normalizer\.npz: .*allow_pickle"):
        load_model(write_archive(tmp_path / "objects.zip", members))


def test_predict_checks_its_input(learned_models):
    loaded = load_model(learned_models["ppo"][1])
    with pytest.raises(ValueError, match=r"expected shape \(B, 362\) or \(362,\), got \(2, 360\)"):
        loaded.predict(np.zeros((2, 360), np.float32))
    with pytest.raises(ValueError, match="not finite"):
        loaded.predict(np.full((1, 362), np.nan, np.float32))


def test_rays_mismatch_names_the_file_and_both_ray_counts(learned_models):
    path = learned_models["ppo"][1]
    env = formation_env.parallel_env("thesis/basic_4", lidar={"rays": 180})
    with pytest.raises(ModelLoadError) as info:
        SB3Policy(path, env)
    assert str(info.value) == (
        f"{path}: the model observes scans of 360 rays but scenario basic_4 has 180 rays (lidar.rays)"
    )


# --------------------------------------------------------------------------- SB3Policy


def test_sb3_policy_sees_what_single_agent_env_shows_the_model(learned_models):
    """Same scans, same vectors, same actions: the policy on the learner's scan vs. the model
    on SingleAgentEnv's observations (a batch of one each, so bit for bit)."""
    model, path = learned_models["ppo"]
    env = SingleAgentEnv("join_near")
    observation, _ = env.reset(seed=5)
    policy = SB3Policy(path, env.parallel_env)
    policy.reset(seed=5)
    assert policy.max_speed == env.max_speed == 0.6
    for _ in range(12):
        action, _ = model.predict(observation, deterministic=True)
        command = policy.act({env.learner: env.learner_scan})[env.learner]
        np.testing.assert_array_equal(policy.states[env.learner].observation, observation)
        assert command.dtype == np.float32 and command.shape == (2,)
        np.testing.assert_array_equal(command, (action.astype(np.float64) * 0.6).astype(np.float32))
        observation, *_ = env.step(action)


def test_sb3_policy_with_the_objects_encoding_and_history(learned_models):
    """The objects encoding with two frames: the policy builds the vectors SingleAgentEnv builds."""
    model, path = learned_models["ppo_objects"]
    overrides = ["observation.encoding=objects", "observation.objects=4", "observation.history=2"]
    env = SingleAgentEnv("join_near", overrides=overrides)
    observation, _ = env.reset(seed=2)
    assert observation.shape == (2 * 3 * 4 + 2,)
    policy = SB3Policy(path, env.parallel_env)
    policy.reset(seed=2)
    for _ in range(8):
        action, _ = model.predict(observation, deterministic=True)
        command = policy.act({env.learner: env.learner_scan})[env.learner]
        np.testing.assert_array_equal(policy.states[env.learner].observation, observation)
        np.testing.assert_array_equal(command, (action.astype(np.float64) * 0.6).astype(np.float32))
        observation, *_ = env.step(action)


def test_sb3_policy_on_the_multi_agent_env(learned_models):
    """thesis/addition with every robot run by the model: one batch per step equal to
    model.predict on the same vectors; histories start at an agent's first scan (nexus_2 joins
    at 30 s) and are dropped when an agent is absent."""
    model, path = learned_models["ppo"]
    env = formation_env.parallel_env("thesis/addition")
    policy = SB3Policy(path, env)
    observations, _ = env.reset(seed=0)
    policy.reset(seed=0)
    reference: dict[str, tuple[ObservationHistory, np.ndarray]] = {}
    last: dict[str, np.ndarray] = {}
    while "nexus_2" not in observations:
        vectors = []
        for agent, scan in observations.items():
            if agent not in reference:
                history = ObservationHistory(360, 1, True)
                reference[agent] = (history, history.reset(scan))
            else:
                history, _ = reference[agent]
                reference[agent] = (history, history.push(scan, last[agent]))
            vectors.append(reference[agent][1])
        expected, _ = model.predict(np.stack(vectors), deterministic=True)
        actions = policy.act(observations)
        assert list(actions) == list(observations)
        for row, agent in enumerate(observations):
            np.testing.assert_array_equal(policy.states[agent].observation, vectors[row])
            np.testing.assert_array_equal(
                actions[agent], (expected[row].astype(np.float64) * 0.6).astype(np.float32)
            )
        last = dict(zip(observations, expected, strict=True))
        observations, *_ = env.step(actions)
    assert env.time == pytest.approx(30.0) and set(policy.states) == {"nexus_1", "nexus_3", "nexus_4"}
    joined = policy.act(observations)  # nexus_2's first scan fills its history
    np.testing.assert_array_equal(policy.states["nexus_2"].observation[:360], observations["nexus_2"])
    np.testing.assert_array_equal(policy.states["nexus_2"].observation[360:], [0.0, 0.0])
    np.testing.assert_array_equal(policy.states["nexus_1"].observation[360:], last["nexus_1"])
    assert set(joined) == set(observations)

    policy.act({"nexus_1": observations["nexus_1"]})
    assert set(policy.states) == {"nexus_1"}  # the others are dropped
    policy.act({"nexus_1": observations["nexus_1"], "nexus_3": observations["nexus_3"]})
    np.testing.assert_array_equal(policy.states["nexus_3"].observation[360:], [0.0, 0.0])  # a fresh start
    policy.reset()
    assert dict(policy.states) == {}


def test_sb3_policy_scales_by_the_env_speed_and_takes_no_options(learned_models, learner_observations):
    path = learned_models["ppo"][1]
    env = formation_env.parallel_env("thesis/basic_4", robot={"max_speed": 0.3})
    scan = learner_observations[0, :360]
    slow = SB3Policy(path, env).act({"nexus_1": scan})["nexus_1"]
    alone = SB3Policy(load_model(path)).act({"nexus_1": scan})["nexus_1"]  # no env: the manifest's 0.6
    np.testing.assert_allclose(slow * 2, alone, rtol=1e-6)
    assert isinstance(SB3Policy(path).model, LoadedModel)
    with pytest.raises(TypeError, match="takes no options"):
        SB3Policy.from_env(env, path, temperature=1.0)
