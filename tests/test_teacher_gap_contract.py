"""The leave teacher's exit gap with the fewest robots it accepts: two others make one gap,
returned counter-clockwise as seen from the leaver (scenario/tasks/teacher.py
``choose_exit_gap``)."""

from __future__ import annotations

import numpy as np

from formation_env.scenario.tasks.teacher import choose_exit_gap


def test_two_other_robots_make_the_gap_in_counter_clockwise_order() -> None:
    # nexus_2 at bearing 0, nexus_3 at bearing pi/2: ring [nexus_2, nexus_3]; both gaps score 0
    # (nobody beyond), the tie goes to the first from bearing -pi: (nexus_2, nexus_3)
    names = ["nexus_1", "nexus_2", "nexus_3"]
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert choose_exit_gap("nexus_1", names, p) == ("nexus_2", "nexus_3")
    # the same robots listed the other way round, the leaver last: the same gap
    assert choose_exit_gap("nexus_1", names[::-1], p[::-1]) == ("nexus_2", "nexus_3")
    # nexus_3 now at bearing -pi/2: ring [nexus_3, nexus_2]
    q = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    assert choose_exit_gap("nexus_1", names, q) == ("nexus_3", "nexus_2")
