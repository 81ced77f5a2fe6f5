"""The learner wrappers' arguments and their documented defaults.

``make_learner_env(task, **kwargs)`` builds ``SingleAgentEnv(task, **kwargs)``; a display mode
outside ``metadata["render_modes"]`` is refused at construction with a message naming it, by
the learner env and the ParallelEnv alike; ``LearnerVectorEnv`` clips each learner's action to
``[-1, 1]`` before it is used anywhere (the command, the ``last_action`` slot of the next
observation, the action penalty); the objects encoding's row-by-row fallback (the path taken
without numba) and its ``no_return`` default of 0.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import formation_env
from formation_env.wrappers import SingleAgentEnv, make_learner_env
from formation_env.wrappers import observation as observation_module
from formation_env.wrappers.learner_vector import LearnerVectorEnv
from formation_env.wrappers.observation import encode_objects, encode_objects_batch

SHORT = ["max_time=1", "incumbents=[3, 3]", "noise_level=[0, 0]"]


def test_make_learner_env_passes_its_keyword_arguments_on() -> None:
    build = make_learner_env("join_near", overrides=["max_time=7"], lidar_backend="numpy")
    env = build()
    assert isinstance(env, SingleAgentEnv)
    assert env.task.name == "join_near" and env.task.max_time == 7.0
    assert env._lidar_backend == "numpy"
    assert build() is not env  # a fresh env per call


def test_learner_env_refuses_an_unknown_display_mode_naming_it() -> None:
    with pytest.raises(ValueError, match=r"^render_mode: 'bogus' is not one of \['rgb_array', 'human'\]$"):
        SingleAgentEnv("join_near", render_mode="bogus")


def test_parallel_env_checks_its_display_mode_at_construction() -> None:
    with pytest.raises(ValueError, match=r"^render_mode: 'bogus' is not one of \['human', 'rgb_array'\]$"):
        formation_env.parallel_env("basic_4", render_mode="bogus")
    env = formation_env.parallel_env("basic_4", render_mode="rgb_array")  # accepted; nothing drawn yet
    assert env.render_mode == "rgb_array"


def test_learner_vector_actions_outside_the_box_act_as_clipped_ones() -> None:
    """A learner action of (3, -7) is (1, -1) everywhere: in the next observation's
    ``last_action`` slot, in the reward (its action penalty) and in the command sent."""
    far = LearnerVectorEnv("join_near", num_worlds=1, seed=5, overrides=SHORT)
    edge = LearnerVectorEnv("join_near", num_worlds=1, seed=5, overrides=SHORT)
    far.reset()
    edge.reset()
    obs_far, reward_far, *_ = far.step(np.array([[3.0, -7.0]]))
    obs_edge, reward_edge, *_ = edge.step(np.array([[1.0, -1.0]]))
    assert obs_far[0, -2:].tolist() == [1.0, -1.0]
    np.testing.assert_array_equal(obs_far, obs_edge)
    np.testing.assert_array_equal(reward_far, reward_edge)
    learner = far.learner
    np.testing.assert_array_equal(
        far.parallel_envs[0].world.positions()[far.parallel_envs[0].world.names.index(learner)],
        edge.parallel_envs[0].world.positions()[edge.parallel_envs[0].world.names.index(learner)],
    )


def _scans() -> np.ndarray:
    rays = 16
    scans = np.zeros((3, rays), np.float32)
    scans[0, [2, 3]] = 1.0  # one object
    scans[0, [9, 10]] = 0.5  # a nearer one
    scans[1, [15, 0]] = 2.0  # one object across index 0
    return scans  # row 2: nothing seen


def test_objects_batch_without_numba_is_the_row_by_row_encoding(monkeypatch) -> None:
    scans = _scans()
    compiled = encode_objects_batch(scans, 3)
    monkeypatch.setattr(observation_module, "_encode_batch", None)  # as when numba is missing
    fallback = encode_objects_batch(scans, 3)
    assert fallback.shape == (3, 9) and fallback.dtype == np.float32
    np.testing.assert_array_equal(fallback, np.stack([encode_objects(s, 3) for s in scans]))
    np.testing.assert_array_equal(fallback, compiled)

    # by hand: ray i at bearing -pi + i pi / 8; each object the mean of its hit points
    def point(i: int, r: float) -> list[float]:
        b = -math.pi + i * math.pi / 8
        return [r * math.cos(b), r * math.sin(b)]

    near = np.mean([point(9, 0.5), point(10, 0.5)], axis=0)
    far = np.mean([point(2, 1.0), point(3, 1.0)], axis=0)
    wrap = np.mean([point(15, 2.0), point(0, 2.0)], axis=0)
    expected = [[1.0, *near, 1.0, *far, 0, 0, 0], [1.0, *wrap, 0, 0, 0, 0, 0, 0], [0.0] * 9]
    np.testing.assert_allclose(fallback, expected, atol=1e-6)


def test_objects_batch_treats_zero_as_no_return_by_default() -> None:
    """Readings of 0 m are no returns unless told otherwise: with ``no_return=-1`` the zeros
    of the scan are returns (at the robot's centre) and every ray is one wrapping object."""
    scans = _scans()
    np.testing.assert_array_equal(encode_objects_batch(scans, 3), encode_objects_batch(scans, 3, 0.0))
    assert encode_objects_batch(scans, 3)[2].tolist() == [0.0] * 9
    assert encode_objects_batch(scans[2:], 3, -1.0)[0, 0] == 1.0


@pytest.mark.parametrize("encoding", ["scan", "objects", "objects_range"])
def test_observation_space_bounds_by_hand_and_built_without_warnings(encoding) -> None:
    """Two frames of 4 rays / 2 objects and the last action: presence in [0, 1], coordinates in
    [-high, high] m, ranges in [low, high] m, the action in [-1, 1]; float32 bounds built
    without Gymnasium's precision warning (which a float64 bound would raise)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        box = observation_module.observation_space(4, 2, True, 0.0, 3.0, encoding, 2)
    frame = {
        "scan": ([0.0] * 4, [3.0] * 4),
        "objects": ([0.0, -3.0, -3.0] * 2, [1.0, 3.0, 3.0] * 2),
        "objects_range": ([0.0, -3.0, -3.0, 0.0] * 2, [1.0, 3.0, 3.0, 3.0] * 2),
    }[encoding]
    assert box.dtype == np.float32 and box.low.dtype == np.float32 and box.high.dtype == np.float32
    assert box.low.tolist() == frame[0] * 2 + [-1.0, -1.0]
    assert box.high.tolist() == frame[1] * 2 + [1.0, 1.0]


def test_objects_range_rows_spell_out_each_objects_range() -> None:
    """``[present, x, y]`` -> ``[present, x, y, hypot(x, y)]`` per object, 0 for absent ones."""
    frames = np.array([[1.0, 3.0, 4.0, 1.0, -0.6, 0.8, 0.0, 0.0, 0.0], [0.0] * 9], np.float32)
    rows = observation_module.with_ranges(frames, 3)
    assert rows.dtype == np.float32 and rows.shape == (2, 12)
    np.testing.assert_allclose(
        rows, [[1, 3, 4, 5, 1, -0.6, 0.8, 1.0, 0, 0, 0, 0], [0.0] * 12], rtol=1e-6, atol=1e-7
    )
    # the history's objects_range frame of a scan is its objects frame with the ranges added
    scan = _scans()[0]
    history = observation_module.ObservationHistory(16, 1, False, "objects_range", 3)
    np.testing.assert_array_equal(
        history.reset(scan), observation_module.with_ranges(encode_objects(scan, 3)[None], 3)[0]
    )
    # the nearest object: two hits 0.5 m away, 22.5 deg apart: mean point 0.5 cos(11.25 deg) m away
    assert history.reset(scan)[3] == pytest.approx(0.5 * math.cos(math.pi / 16), abs=1e-6)
