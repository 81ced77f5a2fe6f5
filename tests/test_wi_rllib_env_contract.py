"""``FormationMultiAgentEnv``'s options and ``encode_observations`` (``formation_env/integrations/rllib.py``),
no Ray instance: an unknown encoding's message lists the encodings; the compiled scan runs on
one thread by default ("Ray runs many envs side by side"); the object encodings' spaces hold
``objects`` rows; ``encode_observations`` gives float32 scans whatever the input dtype, treats
0 m as no return by default and keeps the dict's key order.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray")

from formation_env.integrations.rllib import FormationMultiAgentEnv, encode_observations


def test_an_unknown_observation_encoding_lists_the_encodings() -> None:
    with pytest.raises(ValueError, match=r"^observation: 'rows' is not one of scan, objects, objects_range$"):
        FormationMultiAgentEnv("thesis/basic_4", observation="rows")
    with pytest.raises(ValueError, match=r"^objects: must be >= 1, got 0$"):
        FormationMultiAgentEnv("thesis/basic_4", observation="objects", objects=0)


def test_the_compiled_scan_runs_on_one_thread_unless_told() -> None:
    assert FormationMultiAgentEnv("thesis/basic_4").par_env.lidar.threads == 1
    assert FormationMultiAgentEnv("thesis/basic_4", num_threads=1).par_env.lidar.threads == 1


@pytest.mark.parametrize(("encoding", "width"), [("objects", 3), ("objects_range", 4)])
def test_object_spaces_hold_the_requested_number_of_objects(encoding, width) -> None:
    env = FormationMultiAgentEnv("thesis/basic_4", observation={"encoding": encoding, "objects": 3})
    assert env.encoding == encoding and env.objects == 3
    space = env.observation_spaces["nexus_1"]
    assert space.shape == (3 * width,) and space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert all(space.contains(o) for o in obs.values())


def test_scan_observations_are_float32_whatever_the_input_dtype() -> None:
    scans = {"nexus_2": np.array([0.5, 1.25, 0.0]), "nexus_1": np.array([2.0, 0.0, 0.0])}
    out = encode_observations(scans)
    assert list(out) == ["nexus_2", "nexus_1"]
    assert all(o.dtype == np.float32 for o in out.values())
    assert out["nexus_2"].tolist() == [0.5, 1.25, 0.0]


def test_object_observations_treat_zero_as_no_return_by_default() -> None:
    """8 rays, 45 deg apart: robot b sees one return of 1 m straight ahead (ray 4), robot a a
    return of 1 m on every ray but one; by default the 0 m readings are nothing seen."""
    ahead = np.zeros(8, np.float32)
    ahead[4] = 1.0
    ring = np.ones(8, np.float32)
    ring[0] = 0.0
    out = encode_observations({"b": ahead, "a": ring}, "objects", 2)
    assert list(out) == ["b", "a"]
    np.testing.assert_allclose(out["b"], [1.0, 1.0, 0.0, 0.0, 0.0, 0.0], atol=1e-6)
    assert out["a"].reshape(2, 3)[:, 0].tolist() == [1.0, 0.0]  # the ring of returns: one object
    np.testing.assert_array_equal(out["b"], encode_observations({"b": ahead}, "objects", 2, 0.0)["b"])


def test_scan_spaces_are_the_parallel_envs_seeded_by_reset() -> None:
    """With the raw scan the spaces are the ParallelEnv's Boxes, which ``reset(seed)`` seeds:
    two envs reset with one seed sample the same observations and actions."""
    samples = []
    for _ in range(2):
        env = FormationMultiAgentEnv("thesis/basic_4")
        env.reset(seed=7)
        space = env.observation_spaces["nexus_2"]
        assert space == env.par_env.observation_space("nexus_2")
        samples.append((space.sample(), env.action_spaces["nexus_2"].sample()))
    np.testing.assert_array_equal(samples[0][0], samples[1][0])
    np.testing.assert_array_equal(samples[0][1], samples[1][1])


def test_object_observations_skip_the_given_no_return_reading() -> None:
    """With ``no_return=5`` the 5 m readings are nothing seen and 0 m is a return at the centre."""
    scan = np.full(8, 5.0, np.float32)
    scan[4] = 1.0
    np.testing.assert_allclose(
        encode_observations({"a": scan}, "objects", 2, 5.0)["a"], [1.0, 1.0, 0.0, 0.0, 0.0, 0.0], atol=1e-6
    )
    scan[0] = 0.0  # straight behind, at the robot's centre: the nearest object now
    np.testing.assert_allclose(
        encode_observations({"a": scan}, "objects_range", 2, 5.0)["a"],
        [1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0],
        atol=1e-6,
    )
