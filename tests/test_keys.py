"""Input keys of results: what they hash, and that they are stable."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import formation_env
from formation_env.config import CONFIG_DIR, load_config
from formation_env.experiments.keys import (
    KEY_FILE,
    ResultKey,
    key_status_of,
    read_key,
    result_key,
    source_digest,
)
from formation_env.experiments.runner import run_experiment

OPTIONS = {"v_min": 0.0, "c": 0.5, "perception": "robust"}
PRINT_KEY = (
    "from formation_env.config import load_config; "
    "from formation_env.experiments.keys import result_key; "
    f"print(result_key(load_config('basic_4'), 'thesis', {OPTIONS!r}, 3).digest)"
)


def test_source_digest_covers_python_sources_only_and_not_their_place(tmp_path):
    pkg = tmp_path / "a" / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("x = 1\n")
    (pkg / "sub" / "mod.py").write_text("y = 2\n")
    base = source_digest(pkg)
    moved = tmp_path / "b" / "elsewhere" / "pkg"
    shutil.copytree(pkg, moved)
    assert source_digest(moved) == base  # where the checkout is does not matter
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "mod.cpython-311.pyc").write_bytes(b"\0compiled")
    (pkg / "notes.txt").write_text("not source")
    (pkg / "linked").symlink_to(tmp_path / "b", target_is_directory=True)
    assert source_digest(pkg) == base  # caches, non-Python files and links are not sources
    (pkg / "sub" / "mod.py").write_text("y = 3\n")
    assert source_digest(pkg) != base  # one edited byte in a module
    (pkg / "sub" / "mod.py").write_text("y = 2\n")
    (pkg / "sub" / "mod.py").rename(pkg / "sub" / "other.py")
    assert source_digest(pkg) != base  # the same bytes under another name


def test_key_is_the_same_in_other_processes_whatever_the_hash_seed():
    here = result_key(load_config("basic_4"), "thesis", OPTIONS, 3).digest
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", PRINT_KEY], env=env, capture_output=True, text=True, check=True
        )
        assert out.stdout.strip() == here


def test_each_input_changes_the_key_and_is_named():
    config = load_config("basic_4")
    base = result_key(config, "thesis", {}, None)
    assert base.parts["seed"] == config.seed == 0  # None means the config's seed
    assert result_key(config, "thesis", {}, 0).digest == base.digest
    changed = {
        "config": result_key(load_config("basic_4", world={"max_time": 30.0}), "thesis", {}, None),
        "policy": result_key(config, "zero", {}, None),
        "policy options": result_key(config, "thesis", {"v_min": 0.0}, None),
        "seed": result_key(config, "thesis", {}, 1),
    }
    for words, key in changed.items():
        assert key.digest != base.digest
        assert key_status_of(base, key).reason == f"{words} changed since the last run"
    # The config's own policy section only picks the default policy: it is not an input.
    other_default = load_config("basic_4", policy={"name": "zero"})
    assert result_key(other_default, "thesis", {}, None).digest == base.digest
    code = json.loads(json.dumps(base.parts))
    code["code"]["baselines"]["source_sha256"] = "0" * 64
    status = key_status_of(ResultKey.of(code), base)
    assert not status.up_to_date and status.reason == "code (baselines) changed since the last run"
    assert key_status_of(None, base).reason == "no input key (made by an older version)"
    assert key_status_of(base, base).up_to_date


def test_unregistered_policy_cannot_be_keyed():
    with pytest.raises(ValueError, match=r"unknown policy 'nope'; known policies: .*thesis"):
        result_key(load_config("basic_4"), "nope", {}, None)


def test_key_does_not_depend_on_where_config_and_results_live(tmp_path):
    source = (CONFIG_DIR / "thesis" / "basic_4.yaml").read_text()
    keys = []
    for where in ("one", "two/deeper"):
        folder = tmp_path / where
        folder.mkdir(parents=True)
        (folder / "basic_4.yaml").write_text(source)
        config = load_config(folder / "basic_4.yaml", overrides=["world.max_time=0.5"])
        out = folder / "results" / "run"
        run_experiment(config, out, animate=False, progress=False)
        text = (out / KEY_FILE).read_text()
        assert str(tmp_path) not in text
        keys.append(text)
        assert read_key(out) is not None and read_key(out).digest == json.loads(text)["key"]
    assert keys[0] == keys[1]


def test_excluded_paths_leave_the_digest_alone_and_result_code_does_not(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "viz").mkdir(parents=True)
    (pkg / "env.py").write_text("a = 1\n")
    (pkg / "cli.py").write_text("b = 1\n")
    (pkg / "viz" / "plot.py").write_text("c = 1\n")
    exclude = ("cli.py", "viz/")
    base = source_digest(pkg, exclude)
    (pkg / "cli.py").write_text("b = 2\n")
    (pkg / "viz" / "plot.py").write_text("c = 2\n")
    (pkg / "viz" / "new.py").write_text("d = 1\n")
    assert source_digest(pkg, exclude) == base
    (pkg / "env.py").write_text("a = 2\n")
    assert source_digest(pkg, exclude) != base


def test_the_env_code_hash_leaves_out_only_orchestration_and_presentation():
    from formation_env.experiments.keys import NOT_RESULT_CODE

    root = Path(formation_env.__file__).parent
    for rel in NOT_RESULT_CODE:
        assert (root / rel).exists(), rel
    # what computes an episode or its metrics is hashed
    hashed = (
        "env.py",
        "vector.py",
        "sim/",
        "sensors/",
        "scenario/",
        "config/",
        "analysis/",
        "policies.py",
        "experiments/rollout.py",
        "experiments/benchmark/cells.py",
        "experiments/benchmark/sandbox.py",
        "wrappers/",
    )
    assert not any(
        h == e or h.startswith(e) for h in hashed for e in NOT_RESULT_CODE if e.endswith("/") or h == e
    )


def test_no_policy_imports_the_training_code_left_out_of_the_hash(tmp_path):
    """Build and run every registered policy (and a shipped model) in a fresh process: none
    of ``baselines.NOT_RESULT_CODE`` may be loaded, so leaving it out of keys is sound."""
    pytest.importorskip("stable_baselines3")
    script = (
        "import sys, baselines, formation_env\n"
        "from pathlib import Path\n"
        "from formation_env.policies import make_policy, policy_names\n"
        "env = formation_env.parallel_env('thesis/addition')\n"
        "obs, _ = env.reset(seed=0)\n"
        "for name in [n for n in policy_names() if n != 'learned'] + ['learned:formation', "
        "'learned:join_near@learner+thesis']:\n"
        "    policy = make_policy(name, env)\n"
        "    policy.reset(0)\n"
        "    policy.act(obs)\n"
        "root = Path(baselines.__file__).parent\n"
        "loaded = {Path(m.__file__).relative_to(root).as_posix() for m in list(sys.modules.values())\n"
        "          if getattr(m, '__file__', None) and Path(m.__file__).is_relative_to(root)}\n"
        "print(sorted(loaded & set(baselines.NOT_RESULT_CODE)))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
