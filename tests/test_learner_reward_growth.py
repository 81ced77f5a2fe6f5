"""The learner's disturbance terms pay for the growth of a peak, not for the peak itself.

``displacement`` and ``edge_peak`` are ``-w * growth`` of the episode's peak this step
(``scenario/tasks/learner.py``), so a step that leaves the peaks where they were costs
nothing and the episode's terms add up to ``-w * final peak``. The first step of
``test_learner_tasks.test_reward_terms_by_hand`` cannot tell growth from peak (both start
at 0); these steps can.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_learner_tasks import _join_plan

from formation_env.scenario.tasks import LearnerMeasures, learner_reward
from formation_env.wrappers import load_task


def test_a_step_that_keeps_the_peaks_pays_no_disturbance_and_the_terms_sum_to_the_peaks():
    task = load_task("join_near")
    w = task.reward
    plan, names, p = _join_plan(task)
    m = LearnerMeasures(plan, task)
    m.reset(names, p, {}, 0.0)
    pushed = p.copy()
    pushed[3] += [0.05, -0.04]  # an incumbent pushed: displacement and edge errors grow
    back = p.copy()
    totals = {"displacement": 0.0, "edge_peak": 0.0}
    for k, q in enumerate([pushed, pushed, back, back]):
        s = m.update(names, q, {}, 0.1 * (k + 1))
        _, terms = learner_reward(task, s, np.zeros(2, np.float32))
        assert terms["displacement"] == pytest.approx(-w.displacement * s.displacement_growth)
        assert terms["edge_peak"] == pytest.approx(-w.edge_peak * s.edge_peak_growth)
        if k > 0:  # the peaks were reached in the first step
            assert s.peak_displacement > 0 and s.peak_edge_error > 0
            assert terms["displacement"] == 0.0 and terms["edge_peak"] == 0.0
        for name in totals:
            totals[name] += terms[name]
    assert totals["displacement"] == pytest.approx(-w.displacement * s.peak_displacement)
    assert totals["edge_peak"] == pytest.approx(-w.edge_peak * s.peak_edge_error)
