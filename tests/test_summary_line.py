"""The one line a finished training prints (``baselines/learned/pipeline.py``), by hand."""

import math
from pathlib import Path

from baselines.learned.pipeline import TrainResult
from baselines.learned.timing import TimeSplit


def _result(timesteps, wall, requested=None, imitation_steps=0):
    report = {
        "imitation_steps": imitation_steps,
        "summaries": {
            "learned": {"success_rate": 0.9, "steady_rms_mean": 0.01534, "episodes": 20, "note": "x"},
            "thesis": {"success_rate": 0.5},
        },
    }
    return TrainResult(Path("runs/x"), timesteps, TimeSplit(wall=wall), report, requested)


def test_the_line_gives_steps_wall_time_rate_and_the_learned_test_figures():
    line = _result(20480, 40.0).summary_line()
    # 20480 / 40 = 512 samples/s; only the learned policy's shown figures, to 3 digits
    assert (
        line
        == "trained 20480 steps in 40.0 s (512 samples/s); test: success_rate 0.9, steady_rms_mean 0.0153; wrote runs/x"
    )


def test_a_budget_other_than_the_steps_trained_says_why():
    assert "(20000 asked, rounded up to whole rollouts)" in _result(20480, 40.0, 20000).summary_line()
    dagger = _result(1600336, 10.0, 1600000, imitation_steps=1600336).summary_line()
    assert "(1600000 asked, DAgger's last round ends on a whole env step)" in dagger
    assert "asked" not in _result(20480, 40.0, 20480).summary_line()


def test_no_wall_time_gives_no_rate():
    line = _result(10, 0.0).summary_line()
    assert f"({math.nan:.0f} samples/s)" in line
