"""Policy specs: model paths and ``MODEL@ROLE+REST`` role mappings, through the registry, the
command line and the result keys."""

from __future__ import annotations

import hashlib
import json
import pathlib
import shutil

import numpy as np
import pytest

import formation_env
from formation_env import cli
from formation_env.config import load_config
from formation_env.experiments.keys import key_status_of, result_key
from formation_env.policies import (
    ModelFileError,
    PolicyPart,
    RoleMappedPolicy,
    RoleSpec,
    make_policy,
    parse_role_spec,
    policy_parts,
)

pytest.importorskip("stable_baselines3")
from baselines.learned import SB3Policy


@pytest.fixture
def model_path(learned_models):
    return str(learned_models["ppo"][1])


# --------------------------------------------------------------------------- parsing


def test_role_specs_parse():
    assert parse_role_spec("thesis") is None
    assert parse_role_spec("runs/x/model.zip@learner+thesis") == RoleSpec(
        "runs/x/model.zip", "learner", "thesis"
    )
    assert parse_role_spec("a@b/m.zip@nexus_2+zero") == RoleSpec("a@b/m.zip", "nexus_2", "zero")  # the last @
    assert parse_role_spec("m.zip@learner+a+b") == RoleSpec("m.zip", "learner", "a+b")


@pytest.mark.parametrize(
    ("spec", "missing"),
    [
        ("x.zip@", "ROLE"),
        ("@learner", "MODEL"),
        ("@", "MODEL"),
        ("x.zip@learner", "+POLICY"),
        ("x.zip@learner+", "+POLICY"),
    ],
)
def test_malformed_role_specs_name_the_missing_part(spec, missing):
    with pytest.raises(ValueError) as info:
        make_policy(spec, formation_env.parallel_env("thesis/addition"))
    assert str(info.value) == (
        f"policy {spec!r}: a role mapping is MODEL@ROLE+POLICY, e.g. model.zip@learner+thesis; {missing} is missing"
    )


def test_policy_parts(model_path):
    assert policy_parts("thesis") == [PolicyPart("thesis")]
    assert policy_parts(model_path) == [PolicyPart("learned", pathlib.Path(model_path))]
    assert policy_parts("missing.zip")[0].entry == "learned"
    assert [p.entry for p in policy_parts(f"{model_path}@learner+thesis")] == ["learned", "thesis"]
    assert policy_parts("learned", {"path": "m.zip"})[0].model.name == "m.zip"
    with pytest.raises(ValueError, match="unknown policy 'thesys'"):
        policy_parts("thesys")


# --------------------------------------------------------------------------- the registry


def test_a_model_path_builds_the_learned_policy(model_path):
    env = formation_env.parallel_env("thesis/addition")
    policy = make_policy(model_path, env)
    assert isinstance(policy, SB3Policy) and str(policy.model.path) == model_path
    with pytest.raises(TypeError, match="takes no options"):
        make_policy(model_path, env, c2=1.0)


def test_role_mapping_gives_the_learner_to_the_model_and_the_rest_to_thesis(model_path):
    """thesis/addition names nexus_2 (which joins at 30 s) as its learner: from then on the
    mapped policy's action for nexus_2 is the model's, every other one the thesis controller's,
    each equal to that policy run alone on its own agents."""
    env = formation_env.parallel_env("thesis/addition")
    mapped = make_policy(f"{model_path}@learner+thesis", env)
    assert isinstance(mapped, RoleMappedPolicy) and mapped.agent == "nexus_2"
    assert isinstance(mapped.role_policy, SB3Policy)
    alone_model, alone_thesis = make_policy(model_path, env), make_policy("thesis", env)
    observations, _ = env.reset(seed=0)
    for policy in (mapped, alone_model, alone_thesis):
        policy.reset(seed=0)
    steps_with_learner = 0
    while env.agents and steps_with_learner < 10:
        actions = mapped.act(observations)
        assert list(actions) == list(observations)
        learner = {a: o for a, o in observations.items() if a == "nexus_2"}
        others = {a: o for a, o in observations.items() if a != "nexus_2"}
        expected = {**alone_thesis.act(others), **alone_model.act(learner)}
        for agent, action in actions.items():
            np.testing.assert_array_equal(action, expected[agent])
        if learner:
            steps_with_learner += 1
            assert set(mapped.role_policy.states) == {"nexus_2"}
            assert set(mapped.rest.states) == {"nexus_1", "nexus_3", "nexus_4"}
        observations, *_ = env.step(actions)
    assert steps_with_learner == 10
    mapped.reset(seed=1)
    assert dict(mapped.role_policy.states) == {} and dict(mapped.rest.states) == {}


def test_role_mapping_by_agent_id(model_path):
    env = formation_env.parallel_env("thesis/basic_4")
    mapped = make_policy(f"{model_path}@nexus_3+zero", env)
    observations, _ = env.reset(seed=0)
    mapped.reset(seed=0)
    actions = mapped.act(observations)
    alone = SB3Policy(model_path, env).act({"nexus_3": observations["nexus_3"]})["nexus_3"]
    np.testing.assert_array_equal(actions["nexus_3"], alone)
    for agent in ("nexus_1", "nexus_2", "nexus_4"):
        np.testing.assert_array_equal(actions[agent], [0.0, 0.0])


def test_role_mapping_errors_name_the_problem(model_path, tmp_path):
    addition = formation_env.parallel_env("thesis/addition")
    spec = f"{model_path}@nexus_9+thesis"
    with pytest.raises(ValueError) as info:
        make_policy(spec, addition)
    assert str(info.value) == (
        f"policy {spec!r}: role 'nexus_9' is neither 'learner' nor a robot of scenario addition "
        "(possible agents: nexus_1, nexus_2, nexus_3, nexus_4)"
    )
    spec = f"{model_path}@learner+thesis"
    with pytest.raises(ValueError) as info:
        make_policy(spec, formation_env.parallel_env("thesis/basic_4"))
    assert str(info.value) == f"policy {spec!r}: scenario basic_4 names no learner (policy.learner)"
    spec = f"{model_path}@learner+thesys"
    with pytest.raises(
        ValueError, match=r"^policy '.*thesys': unknown policy 'thesys'; known policies: .*thesis"
    ):
        make_policy(spec, addition)
    missing = tmp_path / "missing.zip"
    with pytest.raises(ModelFileError) as info:  # said before torch is imported
        make_policy(f"{missing}@learner+thesis", addition)
    assert str(info.value) == f"{missing}: no such model file"


def test_missing_and_unloadable_model_paths(tmp_path):
    env = formation_env.parallel_env("thesis/addition")
    with pytest.raises(ValueError, match=r"missing\.zip: no such model file$"):
        make_policy(str(tmp_path / "missing.zip"), env)
    (tmp_path / "model.zip").write_bytes(b"PK")
    with pytest.raises(ValueError, match=r"model\.zip: not a zip archive"):
        make_policy(str(tmp_path / "model.zip"), env)
    with pytest.raises(ValueError, match="unknown policy 'no_such_policy'"):
        make_policy("no_such_policy", env)


def test_without_the_train_extra_the_message_says_what_to_install(monkeypatch, tmp_path):
    import formation_env.policies as registry

    class Unloadable:
        name = "learned"

        def load(self):
            raise ModuleNotFoundError("No module named 'stable_baselines3'", name="stable_baselines3")

    entries = registry._entries()
    monkeypatch.setattr(registry, "_entries", lambda: {**entries, "learned": Unloadable()})
    model = tmp_path / "model.zip"
    model.write_bytes(b"PK")
    with pytest.raises(ValueError, match=r"model\.zip'.*baselines\.learned: install formation-env\[train\]"):
        make_policy(str(model), formation_env.parallel_env("thesis/basic_4"))
    monkeypatch.setattr(registry, "_entries", lambda: {k: v for k, v in entries.items() if k != "learned"})
    with pytest.raises(ValueError, match=r"install formation-env\[train\] \(the 'train' extra\); registered"):
        make_policy(str(model), formation_env.parallel_env("thesis/basic_4"))


# --------------------------------------------------------------------------- command line


def _run(capsys, *args: str) -> tuple[int, str, str]:
    status = cli.main(["run", *args, "--quiet", "--no-animation"])
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_runs_a_model_and_a_role_mapping(model_path, tmp_path, capsys):
    short = ("--set", "world.max_time=30.5")  # nexus_2, the learner, joins at 30 s
    status, _, err = _run(
        capsys, "thesis/addition", "--policy", model_path, "--out", str(tmp_path / "m"), *short
    )
    assert status == 0, err
    key = json.loads((tmp_path / "m" / "key.json").read_text())["parts"]
    assert list(key["policy"]["models"]) == [model_path] and "torch" in key["code"]
    spec = f"{model_path}@learner+thesis"
    status, _out, err = _run(
        capsys, "thesis/addition", "--policy", spec, "--out", str(tmp_path / "r"), *short
    )
    assert status == 0, err
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["policy"]["name"] == spec


@pytest.mark.parametrize(
    ("policy", "extra", "message"),
    [
        ("{tmp}/missing.zip", (), "{tmp}/missing.zip: no such model file"),
        (
            "{model}",
            ("--set", "lidar.rays=180"),
            "{model}: the model observes scans of 360 rays but scenario addition has 180 rays (lidar.rays)",
        ),
        ("{model}@nexus_7+thesis", (), "policy '{model}@nexus_7+thesis': role 'nexus_7' is neither"),
    ],
    ids=["missing", "rays", "role"],
)
def test_cli_reports_bad_models_in_one_line(model_path, tmp_path, capsys, policy, extra, message):
    fill = {"tmp": tmp_path, "model": model_path}
    status, out, err = _run(
        capsys, "thesis/addition", "--policy", policy.format(**fill), "--out", str(tmp_path / "o"), *extra
    )
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith(f"formation-env: error: {message.format(**fill)}")
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- result keys


def test_the_result_key_follows_the_model_bytes(model_path, tmp_path):
    config = load_config("thesis/addition")
    model = tmp_path / "model.zip"
    shutil.copyfile(model_path, model)
    before = result_key(config, str(model), {}, None)
    mapped_before = result_key(config, f"{model}@learner+thesis", {}, None)
    assert before.parts["policy"]["models"] == {str(model): hashlib.sha256(model.read_bytes()).hexdigest()}
    assert set(mapped_before.parts["code"]) >= {"baselines", "formation_env", "torch", "stable-baselines3"}
    assert result_key(config, str(model), {}, None) == before  # same bytes, same key
    model.write_bytes(model.read_bytes() + b"retrained")
    after = result_key(config, str(model), {}, None)
    assert after.digest != before.digest
    assert key_status_of(before, after).reason == "model changed since the last run"
    assert result_key(config, f"{model}@learner+thesis", {}, None).digest != mapped_before.digest
    thesis = result_key(config, "thesis", {}, None)  # registered policies: no model part, keys unchanged
    assert "models" not in thesis.parts["policy"] and "torch" not in thesis.parts["code"]
    with pytest.raises(ValueError, match=r"missing\.zip cannot be read"):
        result_key(config, str(tmp_path / "missing.zip"), {}, None)


# --------------------------------------------------------------------------- shipped models


def test_every_shipped_model_loads_by_name_and_ships_with_its_record():
    """``learned:NAME`` of every entry of ``baselines.pretrained.MODELS`` acts (every robot,
    or the joiner of ``addition_lab`` beside the thesis controller), and its folder holds what the README promises: the resolved config, the
    held-out ``eval.json`` and the learning curve, the model within 2 MB."""
    from baselines.pretrained import MODELS

    assert len(MODELS) >= 10
    for name, path in MODELS.items():
        folder = path.parent
        for part in ("config.yaml", "eval.json", "learning_curve.csv", "model.zip"):
            assert (folder / part).is_file(), f"{name}: {part} missing"
        assert path.stat().st_size <= 2 * 1024 * 1024, f"{name}: model.zip over 2 MB"
        report = json.loads((folder / "eval.json").read_text())
        assert report["command"] and report["test_seeds"], name
        # a shared policy drives every robot; a learner model the scenario's joiner
        spec = f"learned:{name}" if report["task"] == "formation" else f"learned:{name}@learner+thesis"
        env = formation_env.parallel_env("thesis/addition_lab")
        observations, _ = env.reset(seed=0)
        policy = make_policy(spec, env)
        policy.reset(0)
        actions = policy.act(observations)
        assert set(actions) == set(observations), name
        assert all(np.shape(u) == (2,) and np.all(np.isfinite(u)) for u in actions.values()), name
        env.close()
