"""The thesis controllers' contract at their edges: ``act_batch``'s error messages name what
they got, the common-heading refusal names an estimator object by its class, and an estimator
that is not a shipped class runs (on the batched controller's numpy path) and hands back its
own outputs as ``last_estimates`` (baselines/thesis/controller.py, batched.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import ReferenceThesisController, ThesisController
from baselines.thesis.estimator import AppendixEstimator, EstimatorOutput
from formation_env.config import ConfigError

G = 360


def _mast_scan(masts: list[tuple[float, float]], rays: int = G) -> np.ndarray:
    """Exact ray-circle hits of masts of radius 0.05 m at (distance m, bearing rad); ray ``i``
    points at ``-pi + i * 2 pi / rays``; 0 = no return."""
    theta = -math.pi + np.arange(rays) * (2.0 * math.pi / rays)
    best = np.full(rays, np.inf)
    for dist, phi in masts:
        cx, cy = dist * math.cos(phi), dist * math.sin(phi)
        b = np.cos(theta) * cx + np.sin(theta) * cy
        disc = b * b - (cx * cx + cy * cy - 0.05**2)
        t = b - np.sqrt(np.where(disc >= 0, disc, 0.0))
        best = np.where((disc >= 0) & (t > 0) & (t < best), t, best)
    return np.where(np.isfinite(best), best, 0.0).astype(np.float32)


@pytest.mark.parametrize(
    ("field", "value", "got"),
    [
        ("active", [[True, True]], "list"),
        ("active", (True, True), "tuple"),
        ("active", np.ones((1, 2), dtype=np.int64), r"int64 \(1, 2\)"),
        ("active", np.ones((2, 1), dtype=bool), r"bool \(2, 1\)"),
        ("agent_id", [[1, 2]], "list"),
        ("agent_id", np.ones((1, 2)), r"float64 \(1, 2\)"),
    ],
)
def test_act_batch_mask_errors_say_what_was_given(field, value, got):
    args = {
        "scans": np.zeros((1, 2, G), dtype=np.float32),
        "active": np.ones((1, 2), dtype=bool),
        "agent_id": np.array([[1, 2]]),
    }
    args[field] = value
    what = "bool" if field == "active" else "integer"
    with pytest.raises(ValueError, match=rf"^{field}: expected a {what} array of shape \(1, 2\), got {got}$"):
        ThesisController({"nexus_1": 0.8, "nexus_2": 0.8}, backend="numpy").act_batch(**args)


def test_act_batch_accepts_unsigned_ids_and_rejects_a_list_of_episode_starts():
    policy = ThesisController(0.8, backend="numpy")
    scans = np.zeros((1, 2, G), dtype=np.float32)
    out = policy.act_batch(scans, np.ones((1, 2), dtype=bool), np.array([[1, 2]], dtype=np.uint8))
    assert out.shape == (1, 2, 2)
    with pytest.raises(ValueError, match=r"^episode_start: expected a bool array of shape \(1,\), got list$"):
        policy.act_batch(scans, np.ones((1, 2), dtype=bool), episode_start=[True])


@pytest.mark.parametrize("cls", [ReferenceThesisController, ThesisController])
def test_heading_refusal_names_an_estimator_object_by_its_class(cls):
    headings = {"nexus_1": 0.0, "nexus_2": math.pi}
    with pytest.raises(ConfigError) as exc:
        cls(0.8, estimator=AppendixEstimator(), headings=headings)
    ((where, message),) = exc.value.problems
    assert where == "policy.options.estimator"
    assert message.startswith("the mismatch estimator ('AppendixEstimator') needs every robot")
    with pytest.raises(ConfigError, match=r"the mismatch estimator \('corrected'\) needs"):
        cls(0.8, estimator="corrected", headings=headings)


class _Recording(AppendixEstimator):
    """The appendix estimator as a user's own class: remembers every output it returned."""

    def __init__(self) -> None:
        super().__init__()
        self.returned: list[EstimatorOutput] = []

    def __call__(self, neighbors, errors, dt, state):
        out = super().__call__(neighbors, errors, dt, state)
        self.returned.append(out)
        return out


def test_an_estimator_of_another_class_runs_and_its_outputs_are_the_last_estimates():
    # Two neighbors: one at 1 m straight ahead, one at 0.7 m to the left (+pi/2).
    scans = {
        "nexus_1": _mast_scan([(1.0, 0.0), (0.7, math.pi / 2)]),
        "nexus_2": _mast_scan([(0.9, -math.pi / 2), (1.1, math.pi)]),
    }
    own = _Recording()
    fast = ThesisController(0.8, backend="numpy", estimator=own, control_dt=0.1)
    ref = ReferenceThesisController(0.8, estimator=AppendixEstimator(), control_dt=0.1)
    plain = ReferenceThesisController(0.8, control_dt=0.1)
    for step in range(3):
        got, want = fast.act(scans), ref.act(scans)
        for name in scans:
            np.testing.assert_array_equal(got[name], want[name], err_msg=f"step {step} {name}")
        # the estimator's very outputs, in call order, are the records
        estimates = fast.last_estimates
        assert list(estimates) == list(scans)
        assert all(a is b for a, b in zip([estimates[n] for n in scans], own.returned[-2:], strict=True))
    # the estimator changes the command (it is not silently dropped)
    assert not np.array_equal(plain.act(scans)["nexus_1"], got["nexus_1"])
    assert len(own.returned) == 6


def _batch_args() -> dict:
    """One world, two active slots (ids 1, 2), empty scans: the arguments the refusals vary."""
    return {
        "scans": np.zeros((1, 2, G), dtype=np.float32),
        "active": np.ones((1, 2), dtype=bool),
        "agent_id": np.array([[1, 2]]),
    }


def _nan_at(array: np.ndarray, where: tuple) -> np.ndarray:
    array = array.copy()
    array[where] = np.nan
    return array


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("scans", [[0.0] * G], r"^scans: expected an array of shape \(M, K, 360\), got list$"),
        (
            "scans",
            np.zeros((2, G), np.float32),
            r"^scans: expected an array of shape \(M, K, 360\), got \(2, 360\)$",
        ),
        (
            "scans",
            np.zeros((1, 2, G - 1), np.float32),
            r"^scans: expected an array of shape \(M, K, 360\), got \(1, 2, 359\)$",
        ),
        ("scans", np.zeros((1, 2, G)), r"^scans: expected dtype float32, got float64$"),
        (
            "scans",
            _nan_at(np.zeros((1, 2, G), np.float32), (0, 1, 5)),
            r"^scans\[0, 1\] \(world 0, slot 1\) holds a non-finite reading \(NaN or inf\)$",
        ),
        (
            "agent_id",
            np.array([[1, 2, 3]]),
            r"^agent_id: expected a integer array of shape \(1, 2\), got int64 \(1, 3\)$",
        ),
        (
            "episode_start",
            np.array([1]),
            r"^episode_start: expected a bool array of shape \(1,\), got int64 \(1,\)$",
        ),
        (
            "episode_start",
            np.ones(2, bool),
            r"^episode_start: expected a bool array of shape \(1,\), got bool \(2,\)$",
        ),
        ("desired", np.ones((2, 1)), r"^desired: expected shape \(1, 2\), got \(2, 1\)$"),
        ("desired", [[0.8, np.inf]], r"^desired\[0, 1\] \(world 0, slot 1\): inf is not finite$"),
    ],
)
def test_act_batch_refusals_name_the_argument_and_what_it_got(field, value, message):
    args = {**_batch_args(), field: value}
    with pytest.raises(ValueError, match=message):
        ThesisController(0.8, backend="numpy").act_batch(**args)


def test_act_batch_without_ids_needs_one_desired_distance_for_every_agent():
    args = _batch_args()
    del args["agent_id"]
    with pytest.raises(
        ValueError, match=r"^act_batch: the desired distance differs per agent; pass agent_id \(or desired\)$"
    ):
        ThesisController({"nexus_1": 0.8, "nexus_2": 0.9}, backend="numpy").act_batch(**args)


def test_act_batch_over_worlds_and_slots_by_hand():
    """Two worlds of three slots, each active slot sees one mast whose nearest reading is
    1.0 m at +pi/2: the thesis law's left command is 0.5 (1.0 - d) m/s (d from the slot's id,
    or the ``desired`` given), every other entry 0; float32 (M, K, 2)."""
    d = {f"nexus_{i}": 0.6 + 0.1 * i for i in range(1, 7)}  # 0.7 .. 1.2 m
    scans = np.stack([[_mast_scan([(1.05, math.pi / 2)])] * 3] * 2)
    active = np.array([[True, False, True], [True, True, False]])
    ids = np.array([[1, 2, 3], [4, 5, 6]])
    policy = ThesisController(d, v_min=0.0, backend="numpy")
    out = policy.act_batch(scans, active, ids)
    assert out.shape == (2, 3, 2) and out.dtype == np.float32
    want = np.array(
        [[0.5 * (1.0 - 0.7), 0.0, 0.5 * (1.0 - 0.9)], [0.5 * (1.0 - 1.0), 0.5 * (1.0 - 1.1), 0.0]]
    )
    np.testing.assert_allclose(out[..., 1], want, atol=2e-4)
    np.testing.assert_allclose(out[..., 0], 0.0, atol=2e-4)
    desired = np.array([[0.8, np.nan, 0.6], [0.9, 1.0, np.nan]])  # inactive slots: not validated
    out = policy.act_batch(scans, active, ids, desired=desired)
    want = np.array([[0.5 * 0.2, 0.0, 0.5 * 0.4], [0.5 * 0.1, 0.0, 0.0]])
    np.testing.assert_allclose(out[..., 1], want, atol=2e-4)
    assert not out[~active].any()
