"""Every script in ``examples/`` runs, with its ``--quick`` budget, and does what it says.

Each runs in a subprocess from a temporary working directory with the repository first on
``PYTHONPATH`` (so the scripts import this checkout), as a user would run it. Timeouts are hang
guards for a loaded machine, not speed targets.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
TIMEOUT = 1200  # s: a hang guard only


def run_example(script: str, *args: str, cwd: Path, extra_path: Path | None = None) -> str:
    """Run ``examples/<script> --quick ARGS`` and return its stdout (stderr shown on failure)."""
    paths = [str(ROOT)] + ([str(extra_path)] if extra_path else [])
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(paths),
        "SDL_VIDEODRIVER": "dummy",
        "MPLBACKEND": "Agg",
    }
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--quick", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=cwd,
        env=env,
    )
    assert proc.returncode == 0, f"{script} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr[-4000:]}"
    return proc.stdout


def test_every_example_has_a_header_and_a_test() -> None:
    """Each script opens with a docstring saying what it shows, and this file runs it."""
    scripts = sorted(path.name for path in EXAMPLES.glob("*.py"))
    assert len(scripts) == 7, scripts
    source = Path(__file__).read_text(encoding="utf-8")
    for name in scripts:
        text = (EXAMPLES / name).read_text(encoding="utf-8")
        assert text.startswith('"""') and "Shows:" in text.split('"""')[1], name
        assert "--quick" in text, name
        assert f'"{name}"' in source, f"{name} is not run by {Path(__file__).name}"


def test_own_scenario(tmp_path: Path) -> None:
    out = run_example("own_scenario.py", cwd=tmp_path)
    # The timeline of examples/join_and_leave.yaml, as the env logs it.
    assert re.search(r"t =\s+8\.0 s\s+approach\s+nexus_6", out)
    assert re.search(r"join\s+nexus_6", out) and re.search(r"t =\s+22\.0 s\s+exit\s+nexus_3", out)
    assert re.search(r"exit_done\s+nexus_3", out)
    assert "episode over at t = 26.0 s" in out  # --quick: world.max_time=26
    rms = float(re.search(r"RMS edge error ([\d.]+) m", out).group(1))
    assert 0 < rms < 0.05


@pytest.fixture(scope="module")
def joiner(tmp_path_factory) -> tuple[Path, str]:
    """examples/train_joiner.py --quick: its run folder and its output."""
    pytest.importorskip("stable_baselines3", reason="needs the train extra")
    cwd = tmp_path_factory.mktemp("joiner")
    out = run_example("train_joiner.py", "--out", str(cwd / "run"), cwd=cwd)
    return cwd / "run", out


def test_train_joiner(joiner) -> None:
    run, out = joiner
    for name in ("model.zip", "config.yaml", "eval.json", "learning_curve.csv"):
        assert (run / name).is_file(), name
    assert re.search(r"trained \d+ steps", out)
    # thesis/addition: nexus_2 appears at 30 s next to nexus_1 and nexus_3 (configs/thesis/addition.yaml).
    assert "spawn nexus_2 at 30.0 s: neighbours ['nexus_1', 'nexus_3']" in out


def test_benchmark_my_policy(joiner, tmp_path: Path) -> None:
    run, _ = joiner
    spec = f"{run / 'model.zip'}@learner+thesis"
    out = run_example(
        "benchmark_my_policy.py",
        "--policy",
        spec,
        "--out",
        str(tmp_path / "bench"),
        "--jobs",
        "1",
        cwd=tmp_path,
    )
    assert "4 cells (4 run, 0 reused)" in out
    rows = {row["policy"]: row for row in csv.DictReader((tmp_path / "bench" / "summary.csv").open())}
    assert set(rows) == {"thesis", spec}
    # The committed sweep (results/bench) has the thesis controller succeed on every addition episode.
    committed = {
        (row["policy"], row["scenario"]): row
        for row in csv.DictReader((ROOT / "results/bench/summary.csv").open())
    }
    assert float(committed["thesis", "addition"]["success_rate"]) == 1.0
    assert float(rows["thesis"]["success_rate"]) == 1.0 and rows["thesis"]["n"] == "2"
    assert (tmp_path / "bench" / "summary.md").is_file()


def test_register_policy(tmp_path: Path) -> None:
    """pip installs examples/my_policy (offline, into a folder on the path); the script then
    finds the policy ``spring`` by name through the entry point."""
    target, source = tmp_path / "site", tmp_path / "my_policy"
    # pip builds in the source folder: a copy keeps build/ and *.egg-info out of the repository
    shutil.copytree(
        EXAMPLES / "my_policy", source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__")
    )
    pip = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
            str(target),
            str(source),
        ],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    if pip.returncode != 0 and "setuptools" in pip.stderr:
        pytest.skip("setuptools is not installed, so pip cannot build the example package offline")
    assert pip.returncode == 0, pip.stderr
    out = run_example("register_policy.py", cwd=tmp_path, extra_path=target)
    assert "spring" in out.splitlines()[0]  # the registered policies
    lines = {line.split()[0]: line for line in out.splitlines()[1:]}
    assert set(lines) == {"spring", "spring:gain=1.0,speed=0.1", "thesis"}
    # The reproduction's basic_4 row: the thesis controller settles in 1.5 s (docs/reproduction.md).
    assert "settling time 1.5 s" in lines["thesis"]
    assert all("collisions 0" in line for line in lines.values())


def test_register_policy_without_the_package_says_what_to_do(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "register_policy.py"), "--quick"],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=tmp_path,
        env=env,
    )
    if proc.returncode == 0:
        pytest.skip("the example package is installed in this environment")
    assert "pip install -e examples/my_policy" in proc.stderr


@pytest.mark.skipif(importlib.util.find_spec("torchrl") is None, reason="needs torchrl (the dev extra)")
def test_shared_policy_torchrl(tmp_path: Path) -> None:
    out = run_example("shared_policy_torchrl.py", cwd=tmp_path)
    match = re.search(r"update 1: (\d+) robot-steps, robots up to nexus_(\d+)", out)
    assert match, out
    assert int(match.group(1)) > 0 and int(match.group(2)) > 6  # a robot joined the six


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs the ray extra")
def test_shared_policy_rllib(tmp_path: Path) -> None:
    out = run_example("shared_policy_rllib.py", cwd=tmp_path)
    assert re.search(r"iteration 1: \d+ env steps", out), out
    match = re.search(r"drove a whole episode: (\d+) steps, (\d+) robots took part", out)
    assert match and int(match.group(1)) == 80 and int(match.group(2)) > 6, out  # 8 s; robots joined


def test_vector_env_loop(tmp_path: Path) -> None:
    out = run_example("vector_env_loop.py", cwd=tmp_path)
    updates = re.findall(r"update\s+(\d+): (\d+) robot-steps, mean reward (-?[\d.]+)", out)
    assert [u for u, _, _ in updates] == ["1", "2"], out
    # examples/random_churn: 6 robots and no event before 10 s, so 4 worlds x 20 steps x 6.
    assert all(int(n) == 4 * 20 * 6 for _, n, _ in updates)
    assert all(float(r) <= 0 for _, _, r in updates)  # the formation reward is a sum of penalties
