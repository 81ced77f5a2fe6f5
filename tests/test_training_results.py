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


def _episodes(steady: list[float], resettled: list[int]) -> list[dict]:
    return [
        {"seed": 20000 + k, "steady_rms": s, "resettled": r}
        for k, (s, r) in enumerate(zip(steady, resettled, strict=True))
    ]


def test_formation_runs_are_paired_with_the_controller_episode_by_episode() -> None:
    from benchmarks.formation_results import paired_lines

    results = {
        "learned": {"churn": {"episodes": _episodes([0.02, 0.03, 0.04], [5, 6, 7])}},
        "thesis": {"churn": {"episodes": _episodes([0.01, 0.01, 0.01], [6, 6, 6])}},
    }
    (line, blank) = paired_lines(results)
    assert blank == ""
    assert "same 3 churn episodes, learned: steady RMS +0.0200 m per episode" in line
    assert "events re-settled +0.00 per episode" in line
    # other seeds are not the same episodes: no pairing
    results["thesis"]["churn"]["episodes"][0]["seed"] = 1
    assert paired_lines(results) == []


def test_the_learned_label_says_how_the_policy_was_made() -> None:
    from benchmarks.training_results import method_of

    assert method_of({"algorithm": "ppo", "total_timesteps": 10}) == "PPO"
    assert method_of({"algorithm": "ppo", "total_timesteps": 10, "imitation_steps": 10}) == "DAgger"
    assert method_of({"algorithm": "ppo", "total_timesteps": 20, "imitation_steps": 10}) == "DAgger + PPO"
    # the last round overshoots the budget by a few rows: still imitation only
    overshoot = {"algorithm": "ppo", "total_timesteps": 12, "requested_timesteps": 10, "imitation_steps": 10}
    assert method_of(overshoot) == "DAgger"
    # a run of the rllib backend trained RLlib's PPO, whatever its config's algorithm says
    assert method_of({"algorithm": "masked_ppo", "backend": "rllib", "total_timesteps": 10}) == "RLlib PPO"
    assert method_of({"algorithm": "masked_ppo", "backend": "sb3", "total_timesteps": 10}) == "MaskedPPO"


def test_learner_runs_are_paired_with_each_scripted_comparison() -> None:
    from benchmarks.training_results import paired_lines

    def episodes(displacement, success):
        return [
            {"seed": k, "peak_displacement": d, "success": s}
            for k, (d, s) in enumerate(zip(displacement, success, strict=True))
        ]

    report = {
        "episodes": {
            "learned": episodes([0.01, 0.02, 0.03, 0.04], [True, True, True, True]),
            "thesis": episodes([0.03, 0.04, 0.05, 0.06], [False, True, False, True]),
            "scripted-exit": episodes([0.01, 0.02, 0.03, 0.04], [True, True, True, False]),
        }
    }
    thesis, _, scripted, _ = paired_lines(report)
    assert "thesis controller on the same 4 episodes: peak incumbent displacement -0.0200 m" in thesis
    assert "success won 2, lost 0 (McNemar p = 0.5)" in thesis
    assert "scripted exit on the same 4 episodes: peak incumbent displacement +0.0000 m" in scripted
    assert "success won 1, lost 0 (McNemar p = 1)" in scripted
