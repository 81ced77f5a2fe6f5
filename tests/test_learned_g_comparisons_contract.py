"""The comparison controllers a learner run is judged against
(``baselines.learned.evaluation.LearnerEvaluator``): ``thesis`` always, ``scripted-exit`` on a
leave task, and the privileged teacher a run was cloned from (its ``imitation`` section), with
the teacher, gain and speed the config gives, on a task of the kind it teaches.

Truth: ``formation_env.experiments.learner_eval.comparison_drivers``'s docstring and
``TEACHER_DRIVERS`` (``slot`` teaches join tasks as ``slot-teacher``, ``gap`` leave tasks as
``gap-teacher``); shipped tasks ``join_near`` and ``leave``.
"""

from __future__ import annotations

from types import SimpleNamespace

from baselines.learned.evaluation import LearnerEvaluator
from formation_env.experiments.learner_eval import TeacherDriver
from formation_env.wrappers.single_agent import load_task


def _comparisons(task: str, imitation: object | None) -> dict:
    return LearnerEvaluator(SimpleNamespace(imitation=imitation), load_task(task))._comparisons()


def test_a_run_without_imitation_is_compared_with_the_scripted_controllers_only() -> None:
    assert list(_comparisons("join_near", None)) == ["thesis"]
    assert list(_comparisons("leave", None)) == ["thesis", "scripted-exit"]


def test_a_run_cloned_from_the_slot_teacher_is_also_compared_with_that_teacher() -> None:
    drivers = _comparisons("join_near", SimpleNamespace(teacher="slot", gain=1.5, speed=0.3))
    assert list(drivers) == ["thesis", "slot-teacher"]
    teacher = drivers["slot-teacher"]
    assert isinstance(teacher, TeacherDriver)
    assert (teacher.teacher, teacher.gain, teacher.speed) == ("slot", 1.5, 0.3)


def test_the_gap_teacher_joins_the_comparisons_of_a_leave_task_only() -> None:
    gap = SimpleNamespace(teacher="gap", gain=None, speed=0.25)
    drivers = _comparisons("leave", gap)
    assert list(drivers) == ["thesis", "scripted-exit", "gap-teacher"]
    assert (drivers["gap-teacher"].teacher, drivers["gap-teacher"].speed) == ("gap", 0.25)
    assert list(_comparisons("join_near", gap)) == ["thesis"]  # it teaches no join task
