"""``FormationEvaluator`` (task ``formation``): the test report is ``{"results", "summaries"}``
with one entry per driver (``learned`` through the ``predict`` it is given, ``thesis``, and
``gradient-teacher`` for a run cloned from it, with its dead zone memory), each
with its churn episodes on the test seeds and their aggregate, and ``summaries`` are those
aggregates (no ``evaluation.scenarios`` here: no other entry); and a validation row with the
curve's figures of the learned policy on the validation seeds; without ``action.scale`` the
learned policy's unit action is the robot's ``max_speed``.

Truth: ``FormationEvaluator.test``'s docstring (``{"results": {learned|thesis|...: {"churn": ...,
scenario: ...}}}`` on the test seeds), the module docstring (``learned`` drives every robot
through ``predict``; curve rows: steady RMS edge error, collision steps, re-settled fraction,
mean robot-life return), ``RowsPolicy``'s docstring (actions clipped, times the config's action
scale, the robot's ``max_speed`` when unset), and a ``predict`` stand-in that records the rows it is asked about."""

from __future__ import annotations

import math

import numpy as np

from baselines.learned.config import FormationTrainConfig, resolve
from baselines.learned.evaluation import LEARNED, FormationEvaluator, evaluator

#: Three robots, 1 s episodes: a churn scenario that is over quickly.
SHORT = {"name": "short", "world": {"max_time": 1.0}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}


def _config(**evaluation):
    base = {
        "task": "formation",
        "scenario": SHORT,
        "num_worlds": 1,
        "observation": {"encoding": "objects_range", "objects": 4},
        "action": {"scale": 0.2},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": [8]},
        "total_timesteps": 1000,
        "evaluation": {
            "churn": SHORT, "scenarios": [], "validation_seeds": [5, 6], "test_seeds": [7, 9], **evaluation,
        },
    }  # fmt: skip
    return resolve(FormationTrainConfig.model_validate(base))


class _Recorder:
    """A ``predict`` that stands still and remembers what it was asked."""

    def __init__(self) -> None:
        self.batches: list[np.ndarray] = []

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        self.batches.append(np.array(rows, copy=True))
        return np.zeros((len(rows), 2), np.float32)


def test_the_test_report_has_the_learned_and_thesis_churn_episodes_and_their_summaries() -> None:
    config, scenario = _config()
    judge = evaluator(config, scenario)
    assert isinstance(judge, FormationEvaluator)
    predict = _Recorder()
    report = judge.test(predict)
    assert set(report) == {"results", "summaries"}
    assert list(report["results"]) == [LEARNED, "thesis"]
    for name, per in report["results"].items():
        assert list(per) == ["churn"]  # no evaluation.scenarios
        churn = per["churn"]
        assert [e["seed"] for e in churn["episodes"]] == [7, 8]
        assert churn["summary"]["episodes"] == 2
        assert report["summaries"][name] == churn["summary"]
    # the learned robots asked predict about their encoded rows: one frame of 4 objects x 4
    assert predict.batches and all(b.ndim == 2 and b.shape[1] == 16 for b in predict.batches)
    assert all(b.dtype == np.float32 for b in predict.batches)


def test_a_validation_row_has_the_curve_figures_of_the_learned_policy() -> None:
    config, scenario = _config()
    predict = _Recorder()
    row, line = evaluator(config, scenario).validate(predict, 320, 12.34, {"return_mean": -1.5})
    assert list(row) == [
        "timesteps", "wall_s", "steady_rms", "collision_steps", "resettled_fraction", "life_return_mean",
    ]  # fmt: skip
    assert row["timesteps"] == 320 and type(row["timesteps"]) is int
    assert row["wall_s"] == 12.3 and row["life_return_mean"] == -1.5
    assert math.isnan(row["resettled_fraction"])  # no churn events in this scenario
    assert line.startswith("step 320: steady RMS ") and predict.batches


def test_the_learned_policy_scales_actions_by_the_robots_max_speed_without_a_scale() -> None:
    from baselines.learned.evaluation import RowsPolicy
    from formation_env import parallel_env

    base = {
        "task": "formation", "scenario": SHORT, "num_worlds": 1,
        "observation": {"encoding": "objects_range", "objects": 4},
        "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        "network": {"net_arch": [8]}, "total_timesteps": 1000,
    }  # fmt: skip
    config, scenario = resolve(FormationTrainConfig.model_validate(base))
    env = parallel_env(scenario)
    observations, _ = env.reset(seed=1)
    policy = RowsPolicy(lambda rows: np.tile([[2.0, -0.5]], (len(rows), 1)).astype(np.float32), env, config)
    top = float(scenario.robot.max_speed)
    assert policy.max_speed == top
    actions = policy.act(observations)
    assert list(actions) == list(observations)
    for command in actions.values():
        np.testing.assert_allclose(command, [top, -0.5 * top], rtol=1e-6)  # clipped to 1, then x max_speed
    env.close()


def test_a_run_cloned_from_the_gradient_teacher_is_judged_beside_it() -> None:
    config, scenario = _config()
    imitation = {"teacher": "gradient", "rounds": 1, "samples_per_round": 16, "batch_size": 16, "epochs": 1}
    fields = {
        **config.model_dump(mode="json"),
        "imitation": imitation,
        "action": {"scale": 0.2, "dead_zone": 0.02, "dead_zone_memory": 2},
    }
    cloned, scenario = resolve(FormationTrainConfig.model_validate(fields))
    report = evaluator(cloned, scenario).test(_Recorder())
    assert list(report["results"]) == [LEARNED, "thesis", "gradient-teacher"]
    teacher = report["results"]["gradient-teacher"]["churn"]
    assert [e["seed"] for e in teacher["episodes"]] == [7, 8]
    assert report["summaries"]["gradient-teacher"] == teacher["summary"]
