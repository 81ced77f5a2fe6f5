"""benchmarks/training_results.py: the README's training table from eval.json files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.training_results import collect, main


def _report(name: str) -> dict:
    summary = {
        "episodes": 20,
        "success_rate": 0.9,
        "success_ci95": [0.699, 0.972],
        "time_to_success_median": 1.5,
        "peak_displacement_mean": 0.0412,
        "peak_displacement_median": 0.04,
        "peak_edge_error_mean": 0.03,
        "peak_edge_error_median": 0.03,
        "collision_rate": 0.05,
        "return_mean": 1.0,
    }
    thesis = dict(summary, success_rate=0.0, success_ci95=[0.0, 0.161], time_to_success_median=None)
    return {
        "name": name,
        "task": name,
        "algorithm": "ppo",
        "total_timesteps": 1200000,
        "wall_seconds": 1800.0,
        "samples_per_second": 666.7,
        "env_steps_per_second": 1000.0,
        "time_split": {
            "env": 1200.0,
            "policy": 300.0,
            "update": 200.0,
            "evaluation": 60.0,
            "checkpoint": 10.0,
            "other": 30.0,
            "wall": 1800.0,
        },
        "test_seeds": [20000, 20020],
        "command": "python train.py --config x.yaml",
        "summaries": {"learned": summary, "thesis": thesis},
    }


def test_collect_copies_the_files_and_writes_the_table(tmp_path: Path) -> None:
    run = tmp_path / "runs" / "join_near"
    run.mkdir(parents=True)
    (run / "eval.json").write_text(json.dumps(_report("join_near")))
    (run / "model.zip").write_bytes(b"zip")
    (run / "checkpoints").mkdir()
    out = tmp_path / "results"
    out.mkdir()
    text = collect([run], out)
    assert (out / "join_near" / "model.zip").read_bytes() == b"zip"
    assert not (out / "join_near" / "checkpoints").exists()
    assert (out / "summary.md").read_text() == text
    assert "| learned (PPO) | 90 % (70–97 %) | 1.5 s | 0.041 / 0.040 m | 0.030 m | 5 % |" in text
    assert "| thesis controller | 0 % (0–16 %) | – |" in text
    assert "test seeds 20000–20019" in text and "env 67 %, policy 17 %, update 11 %" in text
    assert "`python train.py --config x.yaml`" in text


def test_unfinished_run_is_refused(tmp_path: Path, capsys) -> None:
    (tmp_path / "run").mkdir()
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path / "run"), "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    assert "no eval.json" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
