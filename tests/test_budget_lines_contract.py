"""What the trainer says about its budget (``baselines/learned/budget.py``), worked by hand:
whole rollouts counted from the session's start, whole-number step counts, the lines of a
fresh, a rounded, a resumed and a finished run, and no rounding without a fixed rollout.
"""

from __future__ import annotations

from baselines.learned.budget import budget_lines, planned_steps


def test_planned_steps_are_whole_numbers_of_whole_rollouts() -> None:
    planned = planned_steps(100, 1001, 300)  # 901 steps to go: 4 rollouts of 300
    assert planned == 1300 and type(planned) is int
    assert (
        planned_steps(0, 77, 1) == 77 and planned_steps(0, 77, 0) == 77 and planned_steps(0, 77, None) == 77
    )


def test_budget_lines_of_fresh_rounded_resumed_and_finished_runs() -> None:
    note = "n_steps 256 x 2 envs"
    assert budget_lines(0, 1024, (512, note)) == []  # met exactly: nothing to say
    assert budget_lines(0, 1000, (512, note)) == [
        f"training 1024 steps: 1000 rounded up to whole rollouts of 512 ({note})"
    ]
    assert budget_lines(100, 1000, (512, note), resumed=True) == [
        "resuming from step 100 (of 1124)",
        f"training to step 1124: 1000 rounded up to whole rollouts of 512 ({note})",
    ]
    assert budget_lines(1200, 1000, (512, note), resumed=True) == [
        "resuming from step 1200 (of 1200)",
        "total_timesteps 1000 is reached already: no training, finishing the run at step 1200",
    ]
    assert budget_lines(1200, 1000, (512, note)) == []


def test_without_a_fixed_rollout_the_budget_is_met_exactly() -> None:
    assert budget_lines(0, 1000, None) == []
    assert budget_lines(300, 1000, None, resumed=True) == ["resuming from step 300 (of 1000)"]
