"""The report and the curve row of a formation run's evaluator, on two short churn episodes.

Pins :class:`~baselines.learned.evaluation.FormationEvaluator`: ``test()`` returns
``{"results": {driver: {"churn": {"summary", "episodes"}}}, "summaries": {driver: summary}}``
(the summary the run's last line reads is the churn summary), each summary aggregates its
episodes (means over the episodes that have the figure, sums of events, the median
re-settling time), the episodes are the test seeds; ``validate()``'s row takes the rollout's
mean return as ``life_return_mean`` (NaN without one).

Truth: the evaluator's docstrings (module, ``test``), ``TrainResult.summary_line`` (reads
``report["summaries"]["learned"]``) and the episodes in the report itself, aggregated by hand.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from baselines.learned.config import load_train_config, resolve
from baselines.learned.evaluation import FormationEvaluator

#: A 2-second churn episode with one join and one leave (the shipped ones last 60 s).
SHORT_CHURN = {
    "name": "short_churn",
    "world": {"max_time": 2.0},
    "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    "events": [
        {
            "type": "random",
            "join_rate": 2.0,
            "leave_rate": 1.0,
            "max_joins": 1,
            "max_leaves": 1,
            "start": 0.5,
            "stop": 1.5,
        }
    ],
}
TEST_SEEDS = [5, 7]


def _zero(rows: np.ndarray) -> np.ndarray:
    return np.zeros((len(rows), 2), np.float32)


@pytest.fixture(scope="module")
def evaluator() -> FormationEvaluator:
    config = load_train_config(
        "formation",
        [
            f"evaluation.churn={json.dumps(SHORT_CHURN)}",
            f"evaluation.test_seeds={json.dumps(TEST_SEEDS)}",
            "evaluation.validation_seeds=[1,2]",
            "evaluation.scenarios=[]",
        ],
    )
    return FormationEvaluator(*resolve(config))


@pytest.fixture(scope="module")
def report(evaluator) -> dict:
    return evaluator.test(_zero)


def test_the_report_has_results_and_summaries_of_the_learned_policy_and_the_thesis_controller(report):
    assert set(report) == {"results", "summaries"}
    assert set(report["results"]) == {"learned", "thesis"} == set(report["summaries"])
    for name, per in report["results"].items():
        assert set(per) == {"churn"}  # no evaluation.scenarios
        assert set(per["churn"]) == {"summary", "episodes"}
        assert report["summaries"][name] == per["churn"]["summary"]


def test_the_churn_episodes_are_the_test_seeds(report):
    for per in report["results"].values():
        episodes = per["churn"]["episodes"]
        assert [e["seed"] for e in episodes] == list(range(*TEST_SEEDS))
        for episode in episodes:
            assert set(episode) == {
                "seed",
                "settling_time",
                "steady_rms",
                "final_max_abs_error",
                "collisions",
                "events",
                "resettled",
                "resettling_times",
            }


def _mean(values: list) -> float | None:
    kept = [v for v in values if v is not None]
    return sum(kept) / len(kept) if kept else None


def test_each_summary_aggregates_its_episodes(report):
    settled_somewhere = False
    for per in report["results"].values():
        episodes, summary = per["churn"]["episodes"], per["churn"]["summary"]
        times = sorted(t for e in episodes for t in e["resettling_times"] if t is not None)
        want = {
            "episodes": len(episodes),
            "steady_rms_mean": _mean([e["steady_rms"] for e in episodes]),
            "settling_time_mean": _mean([e["settling_time"] for e in episodes]),
            "collision_steps_mean": _mean([e["collisions"] for e in episodes]),
            "episodes_with_collisions": sum(1 for e in episodes if e["collisions"]),
            "events": sum(e["events"] for e in episodes),
            "resettled": sum(e["resettled"] for e in episodes),
            "resettling_time_median": float(np.median(times)) if times else None,
        }
        assert summary.keys() == want.keys()
        for key, value in want.items():
            if value is None:
                assert summary[key] is None, key
            else:
                assert summary[key] == pytest.approx(value, rel=1e-12), key
        settled_somewhere |= summary["settling_time_mean"] is not None
    assert settled_somewhere  # the settling-time mean was worked out at least once


def test_a_validation_row_takes_the_rollouts_mean_return(evaluator):
    row, line = evaluator.validate(_zero, 96, 12.34, {"return_mean": -2.5})
    assert set(row) == {
        "timesteps",
        "wall_s",
        "steady_rms",
        "collision_steps",
        "resettled_fraction",
        "life_return_mean",
    }
    assert row["timesteps"] == 96 and row["wall_s"] == 12.3
    assert row["life_return_mean"] == -2.5
    assert row["steady_rms"] > 0 and line.startswith("step 96: steady RMS ")
    row, _ = evaluator.validate(_zero, 0, 0.0, {})
    assert math.isnan(row["life_return_mean"])
