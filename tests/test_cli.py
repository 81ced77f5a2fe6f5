"""The ``formation-env`` command line: results, resumable atomic output, one-line errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from formation_env.analysis.recording import Recording
from formation_env.cli import main
from formation_env.config import load_config
from formation_env.experiments.runner import ResultExistsError, run_experiment

SHORT = ["--set", "world.max_time=3", "--quiet"]


def test_run_writes_metrics_recording_and_figures(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "basic_4", "--out", str(out), "--seed", "3", *SHORT]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"metrics.json", "recording.npz", "config.yaml", "animation.gif"} <= names
    assert {"perceived_errors.png", "velocities.png", "trajectories.png"} <= names
    metrics = json.loads((out / "metrics.json").read_text())
    rec = Recording.load(out / "recording.npz")
    assert metrics["policy"]["name"] == "thesis" and rec.meta["seed"] == 3
    assert rec.times[-1] == pytest.approx(3.0) and rec.agents == ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]
    # The thesis controller's own perceived errors are recorded (not NaN while it acts).
    assert np.isfinite(rec.perceived_error[0, 0]).sum() == 3
    assert not list(tmp_path.glob(".run.tmp-*"))


def test_existing_out_is_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "basic_4", "--out", str(out), "--no-animation", *SHORT]) == 0
    assert not list(out.glob("animation.*"))  # neither the GIF nor the MP4
    before = (out / "metrics.json").read_text()
    assert main(["run", "basic_4", "--out", str(out), "--policy", "zero", *SHORT]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0]
    assert (out / "metrics.json").read_text() == before
    assert (
        main(["run", "basic_4", "--out", str(out), "--policy", "zero", "--force", "--no-animation", *SHORT])
        == 0
    )
    assert json.loads((out / "metrics.json").read_text())["policy"]["name"] == "zero"


def test_no_animation_help_names_both_replays(capsys):
    with pytest.raises(SystemExit, match="0"):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "--no-animation write no replay (neither animation.gif nor animation.mp4)" in help_text


def test_run_experiment_words_its_error_for_python_callers(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    with pytest.raises(
        ResultExistsError,
        match=r"run exists and is out of date: no input key \(made by an older version\); pass force=True",
    ):
        run_experiment(load_config("basic_4"), out, progress=False)


def test_refusal_says_whether_the_existing_result_is_up_to_date(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "basic_4", "--out", str(out), "--no-animation", "--set", "world.max_time=0.5", "--quiet"]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 2
    assert capsys.readouterr().err.strip() == (
        f"formation-env: error: {out} exists and is up to date (same config, policy, seed and code); "
        "use --force to overwrite it"
    )
    assert main([*args, "--seed", "1"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"formation-env: error: {out} exists and is out of date: seed changed since the last run; "
        "use --force to overwrite it"
    )
    (out / "metrics.json").unlink()
    assert main(args) == 2
    assert capsys.readouterr().err.strip() == (
        f"formation-env: error: {out} exists but holds no complete result; use --force to overwrite it"
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "no_such_config"], "no_such_config"),
        (["run", "basic_4", "--policy", "nonsense"], "nonsense"),
        (["run", "basic_4", "--set", "lidar.nosie_std=1"], "lidar.nosie_std"),
        (["run", "basic_4", "--set", "world.max_time"], "world.max_time"),
        (["run", "basic_4", "--seed", "x"], "--seed"),
        (["run", "basic_4", "--seed", "-1"], "--seed: expected a non-negative integer, got -1"),
        (["reproduce", "--only", "nope"], "--only: unknown experiments nope; choose from "),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, args, needle):
    out = tmp_path / "never"
    assert main([*args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_missing_config_file_via_subprocess(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "formation_env",
            "run",
            str(tmp_path / "missing.yaml"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "missing.yaml" in result.stderr and "Traceback" not in result.stderr


#: The options configs/thesis/estimator_mismatch.yaml gives its policy (thesis-estimator).
MISMATCH_OPTIONS = {"estimator": "appendix", "c2": 2.9, "v_min": 0.02}


def _run_mismatch(tmp_path, name: str, *args: str) -> tuple[dict, Recording]:
    """20 s of estimator_mismatch through the command line; (metrics.json, recording)."""
    out = tmp_path / name
    argv = ["run", "thesis/estimator_mismatch", "--out", str(out), "--set", "world.max_time=20"]
    assert main([*argv, "--quiet", "--no-animation", *args]) == 0
    return json.loads((out / "metrics.json").read_text()), Recording.load(out / "recording.npz")


def test_scenario_policy_options_reach_the_controller(tmp_path):
    """Robot 4 wants 1.0 m, its neighbours 0.9 m. The thesis: without the mismatch estimator the
    formation drifts; with it (c2 = 2.9, dead zone on) it stops. Drift is measured over the last
    10 s: about 0.022 m/s with ``--policy thesis``, 0 with the config's own policy and options,
    and 0.005 m/s once ``--set policy.options.v_min=0`` turns the dead zone off (README's
    ablation: the dead zone is what stops it)."""
    own, own_rec = _run_mismatch(tmp_path, "config")
    assert own["policy"] == {"name": "thesis-estimator", "options": MISMATCH_OPTIONS}
    assert own["centroid"]["drift_speed"] < 1e-9
    # The last ten commands (the final row commands nothing): the dead zone holds every robot still.
    np.testing.assert_array_equal(own_rec.commands[-11:-1], 0.0)

    plain, _ = _run_mismatch(tmp_path, "thesis", "--policy", "thesis")
    assert plain["policy"] == {"name": "thesis", "options": {}}
    assert 0.018 < plain["centroid"]["drift_speed"] < 0.026

    off, off_rec = _run_mismatch(tmp_path, "no_dead_zone", "--set", "policy.options.v_min=0")
    assert off["policy"] == {"name": "thesis-estimator", "options": {**MISMATCH_OPTIONS, "v_min": 0}}
    assert 1e-3 < off["centroid"]["drift_speed"] < plain["centroid"]["drift_speed"]
    assert np.abs(off_rec.commands[-11:-1]).max() > 1e-4  # nothing zeroes the commands: still moving


def test_the_one_line_result_names_the_events_that_happened(tmp_path, capsys):
    """``thesis/addition`` cut to 31 s: the spawn at 30 s is in the line, and no robot is
    listed as colliding."""
    out = tmp_path / "add"
    assert (
        main(
            [
                "run",
                "thesis/addition",
                "--set",
                "world.max_time=31",
                "--out",
                str(out),
                "--quiet",
                "--no-animation",
            ]
        )
        == 0
    )
    line = capsys.readouterr().out.strip().splitlines()[-1]
    result = json.loads(line.split(": ", 1)[1])
    assert result["events"] == ["spawn nexus_2 at 30.0 s"]
    assert "collisions_per_robot" not in result  # nobody collided


def test_the_one_line_result_names_who_hit_what(tmp_path, capsys):
    """Desired distance 0.1 m: the thesis controller pulls nexus_1 and nexus_2 into each other,
    and drives nexus_3 into the post its LIDAR takes for a neighbour's mast."""
    config = tmp_path / "crash.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "name": "crash",
                "world": {
                    "max_time": 4.0,
                    "obstacles": [{"type": "circle", "center": [5.9, 0.0], "radius": 0.1}],
                },
                "formation": {"distance": 0.1, "neighbor_range": 1.2},
                "agents": [
                    {"name": "nexus_1", "position": [-0.45, 0.0]},
                    {"name": "nexus_2", "position": [0.45, 0.0]},
                    {"name": "nexus_3", "position": [5.0, 0.0]},
                ],
                "policy": {"name": "thesis"},
            }
        )
    )
    out = tmp_path / "crash"
    assert main(["run", str(config), "--out", str(out), "--quiet", "--no-animation"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    result = json.loads(line.split(": ", 1)[1])
    assert result["collisions"] == 3 and result["events"] == []
    pair, post = result["collided"]  # the pair once, not from both sides
    assert re.fullmatch(r"nexus_1 hit nexus_2 at \d+\.\d s", pair), pair
    assert re.fullmatch(r"nexus_3 hit world\.obstacles\[0\] \(a circle\) at \d+\.\d s", post), post
    partners = json.loads((out / "metrics.json").read_text())["collision_partners"]
    assert [(p["agent"], p["with"]) for p in partners] == [
        ("nexus_1", ["nexus_2"]), ("nexus_2", ["nexus_1"]), ("nexus_3", ["world.obstacles[0]"]),
    ]  # fmt: skip
    assert pair.endswith(f"at {partners[0]['time']:.1f} s") and post.endswith(
        f"at {partners[2]['time']:.1f} s"
    )


def test_an_obstacle_within_sensing_range_is_a_warning(tmp_path, capsys):
    """``bench/lookalike_posts`` puts posts inside the robots' sensing range on purpose: run
    says so before the episode, naming the robot and the obstacle, and runs it anyway."""
    out = tmp_path / "posts"
    args = [
        "run",
        "bench/lookalike_posts",
        "--set",
        "world.max_time=1",
        "--out",
        str(out),
        "--quiet",
        "--no-animation",
    ]
    assert main(args) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("formation-env: warning: ")]
    assert warnings and all("within formation.neighbor_range" in w for w in warnings)
    assert any("nexus_3 starts 0.81 m from world.obstacles[0]" in w for w in warnings)
    assert (out / "metrics.json").is_file()
    assert load_config("thesis/addition").sensing_warnings() == []  # no obstacle, no warning
