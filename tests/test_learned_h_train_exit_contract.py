"""``train.py``'s exit statuses and their one stderr line once a run has started: a second Ctrl-C
(a ``KeyboardInterrupt`` escaping the run) is 130 with the note that the checkpoints are kept, a
run stopped by a signal returns its own status with its message, and a finished run prints its
summary line on stdout and returns 0.

Truth: ``baselines.learned.cli``'s docstring (exit status 0 done, one summary line on stdout; 130
/ 143 stopped by SIGINT / SIGTERM, stderr says where; every line prefixed by the program name).
The training itself is replaced by a stand-in (this file pins the command line, not training)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import baselines.learned.cli as cli
from baselines.learned.pipeline import TrainingInterrupted


def _run(monkeypatch, tmp_path, outcome, prog="train.py") -> int:
    def fake_run_training(config, out, backend, **kwargs):
        if isinstance(outcome, BaseException):
            raise outcome
        return outcome

    monkeypatch.setattr(cli, "run_training", fake_run_training)
    return cli.main(["--config", "join_near", "--out", str(tmp_path / "run"), "--quiet"], prog=prog)


def test_a_second_interrupt_exits_130_saying_the_checkpoints_are_kept(monkeypatch, tmp_path, capsys) -> None:
    assert _run(monkeypatch, tmp_path, KeyboardInterrupt()) == 130
    out, err = capsys.readouterr()
    assert err == "train.py: interrupted again; the checkpoints written so far are kept\n"
    assert out == ""


def test_the_program_name_prefixes_the_interrupt_line(monkeypatch, tmp_path, capsys) -> None:
    assert _run(monkeypatch, tmp_path, KeyboardInterrupt(), prog="formation-env train") == 130
    assert capsys.readouterr().err.startswith("formation-env train: interrupted again")


def test_a_finished_run_prints_its_summary_line_and_exits_0(monkeypatch, tmp_path, capsys) -> None:
    class Result:
        def summary_line(self) -> str:
            return "done: 64 steps"

    assert _run(monkeypatch, tmp_path, Result()) == 0
    out, err = capsys.readouterr()
    assert out == "done: 64 steps\n" and err == ""


def test_a_run_stopped_by_a_signal_returns_its_status_and_says_how_to_resume(
    monkeypatch, tmp_path, capsys
) -> None:
    checkpoint = SimpleNamespace(step=64, path="run/checkpoints/step_64")
    exc = TrainingInterrupted("SIGTERM", 143, checkpoint, Path("run"))
    assert _run(monkeypatch, tmp_path, exc) == 143
    assert capsys.readouterr().err == (
        "train.py: SIGTERM: stopped at step 64; checkpoint run/checkpoints/step_64; "
        "resume with: formation-env train --out run --resume\n"
    )
