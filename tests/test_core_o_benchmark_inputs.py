"""Edges of the benchmark's inputs: ``--seeds`` items and the confidence level.

Pins:

* :func:`parse_seeds` skips an empty item wherever it stands (``1,,3``, a trailing comma),
  not only at the end: the items after it still count;
* :func:`mean_interval` refuses a confidence level on either bound of (0, 1), naming it.
"""

from __future__ import annotations

import pytest

from formation_env.experiments.benchmark.plan import parse_seeds
from formation_env.experiments.benchmark.stats import mean_interval


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("1,,3", (1, 3)), (",2", (2,)), ("0-1, ,4,", (0, 1, 4)), ("7, , 5-6", (5, 6, 7))],
)
def test_seeds_skip_empty_items_wherever_they_stand(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("confidence", [0.0, 1.0, -0.5])
def test_mean_interval_refuses_a_confidence_on_or_outside_the_open_unit_interval(confidence):
    with pytest.raises(ValueError, match=rf"^confidence: must lie in \(0, 1\), got {confidence}$"):
        mean_interval([0.1, 0.2, 0.4], 0, confidence=confidence)
