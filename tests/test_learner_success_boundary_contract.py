"""The join task's success condition at its boundary: errors must be strictly below
``success.tolerance`` (config/learner.py ``SuccessConfig``: ``|e| < tolerance``), for the
incumbents' edges and for the learner's own neighbours (scenario/tasks/learner.py)."""

from __future__ import annotations

import math

import numpy as np

from formation_env.scenario.tasks import LearnerMeasures, draw_episode
from formation_env.scenario.tasks.episodes import EpisodePlan, SlotRef
from formation_env.wrappers import load_task

SPACING = 0.85  # d + mast_radius with the defaults (0.8 + 0.05), m
NAMES = ["nexus_1", "nexus_2", "nexus_3", "nexus_4"]


def _setup(positions: np.ndarray, tolerance: float | None = None):
    overrides = ["success.hold=0.0"] + ([] if tolerance is None else [f"success.tolerance={tolerance!r}"])
    task = load_task("join_near", overrides)
    plan0 = draw_episode(task, np.random.default_rng(0))
    plan = EpisodePlan(
        plan0.config, "nexus_1", NAMES[1:], SlotRef("nexus_2", "nexus_3", 1.0, SPACING), 0.0, positions[0]
    )
    return LearnerMeasures(plan, task)


def _triangle(push: float, lift: float) -> np.ndarray:
    """Incumbents 2, 3, 4 a triangle of side SPACING with nexus_4 pushed ``push`` m down; the
    learner ``lift`` m above the slot over edge 2-3."""
    h = SPACING * math.sqrt(3) / 2
    return np.array([[0.425, h + lift], [0.0, 0.0], [SPACING, 0.0], [0.425, -h - push]])


def test_an_incumbent_edge_off_by_exactly_the_tolerance_breaks_the_condition() -> None:
    p = _triangle(push=0.02, lift=0.0)
    peak = _setup(p).reset(NAMES, p, {}, 0.0).peak_edge_error
    # edges 2-4 and 3-4 stretched by about 0.017 m; the learner sits on its slot (|e| ~ 0)
    assert abs(peak - (math.hypot(0.425, SPACING * math.sqrt(3) / 2 + 0.02) - SPACING)) < 1e-12
    at = _setup(p, peak).reset(NAMES, p, {}, 0.0)
    assert at.learner_within == 2 and not at.condition and not at.success
    above = _setup(p, float(np.nextafter(peak, 1.0))).reset(NAMES, p, {}, 0.0)
    assert above.learner_within == 2 and above.condition and above.success


def test_a_learner_neighbour_off_by_exactly_the_tolerance_is_not_within() -> None:
    p = _triangle(push=0.0, lift=0.03)
    first = _setup(p).reset(NAMES, p, {}, 0.0)
    # both slot neighbours are equally far (mirror images: dx = 0.425 m exactly), so the two
    # errors are one number: sqrt(0.425^2 + (h + 0.03)^2) - 0.85, about 0.026 m
    off = math.hypot(0.425, SPACING * math.sqrt(3) / 2 + 0.03) - SPACING
    assert first.learner_neighbors == 2 and first.learner_within == 2  # within the default 0.05 m
    exact = first.learner_abs_error / 2
    assert abs(exact - off) < 1e-12
    at = _setup(p, exact).reset(NAMES, p, {}, 0.0)
    assert at.learner_within == 0 and not at.condition
    above = _setup(p, float(np.nextafter(exact, 1.0))).reset(NAMES, p, {}, 0.0)
    assert above.learner_within == 2 and above.condition
