"""``python -m formation_env.experiments.warmup`` (run by ``make setup``) drives every warm-up
and says so, one line each."""

from __future__ import annotations

from formation_env.experiments import warmup


def test_every_warm_up_runs_and_is_reported():
    lines: list[str] = []
    total = warmup.warm_up(lines.append)
    assert [line.split(" (")[0] for line in lines] == [f"warm-up: {label}" for label, _ in warmup.WARMUPS]
    assert total >= 0.0
