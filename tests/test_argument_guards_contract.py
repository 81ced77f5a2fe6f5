"""Argument guards: every check a public constructor or function makes on its arguments raises
the documented exception with its whole message, and a valid boundary value passes.

Messages are matched whole (``^...$``), since users read them: a guard that fires with a
garbled or truncated message is a defect too. Each case states the value refused and, where a
boundary exists, the value next to it that is accepted.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from baselines.thesis import ReferenceThesisController
from baselines.thesis.perception import Perception
from baselines.trivial import RandomPolicy
from formation_env.config.errors import ConfigError
from formation_env.scenario.tasks.teacher import gap_teacher_command
from formation_env.sim.ids import agent_index
from formation_env.sim.lattice import free_boundary_slots, triangular_lattice
from formation_env.wrappers.observation import ObservationHistory


def _whole(message: str) -> str:
    return f"^{re.escape(message)}$"


# --------------------------------------------------------------------------- lattices
def test_triangular_lattice_refuses_a_negative_count_and_a_non_positive_spacing():
    with pytest.raises(ValueError, match=_whole("n must be >= 0, got -1")):
        triangular_lattice(-1, spacing=1.0)
    for spacing in (0.0, -0.5, float("nan")):
        with pytest.raises(ValueError, match=_whole(f"spacing must be > 0, got {spacing}")):
            triangular_lattice(3, spacing=spacing)
    assert triangular_lattice(0, spacing=1.0).shape == (0, 2)  # the boundary n = 0 is allowed


def test_free_boundary_slots_refuses_a_non_positive_spacing_and_a_negative_tolerance():
    square = [[0.0, 0.0], [1.0, 0.0]]
    with pytest.raises(ValueError, match=_whole("spacing must be > 0, got 0.0")):
        free_boundary_slots(square, spacing=0.0)
    with pytest.raises(ValueError, match=_whole("tol must be >= 0, got -0.01")):
        free_boundary_slots(square, spacing=1.0, tol=-0.01)
    # tol = 0 is the boundary: allowed; two robots 1 m apart leave one slot on each side
    slots = free_boundary_slots(square, spacing=1.0, tol=0.0)
    assert [pair for _, pair in slots] == [(0, 1), (0, 1)]
    np.testing.assert_allclose(sorted(xy[1] for xy, _ in slots), [-np.sqrt(3) / 2, np.sqrt(3) / 2])


# --------------------------------------------------------------------------- ids
@pytest.mark.parametrize("name", ["nexus_0", "nexus_01", "Nexus_1", "nexus_", "robot_1", "nexus_1 "])
def test_agent_index_refuses_what_is_not_an_agent_id(name):
    with pytest.raises(
        ValueError, match=_whole(f"not an agent id: {name!r} (expected nexus_1, nexus_2, ...)")
    ):
        agent_index(name)


def test_agent_index_is_the_number_after_the_underscore():
    assert [agent_index(n) for n in ("nexus_1", "nexus_9", "nexus_10", "nexus_123")] == [1, 9, 10, 123]


# --------------------------------------------------------------------------- observation history
def test_observation_history_refuses_no_frames_and_no_objects():
    with pytest.raises(ValueError, match=_whole("history: must be >= 1 frames, got 0")):
        ObservationHistory(36, history=0)
    with pytest.raises(ValueError, match=_whole("objects: must be >= 1, got 0")):
        ObservationHistory(36, encoding="objects", objects=0)
    ObservationHistory(36, encoding="scan", objects=0)  # objects is read by the object encoding only
    kept = ObservationHistory(36, history=1, encoding="objects", objects=1)  # both boundaries allowed
    assert (kept.history, kept.objects) == (1, 1)


# --------------------------------------------------------------------------- policies
@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan")])
def test_random_policy_refuses_a_non_positive_speed(bad):
    with pytest.raises(ValueError, match=_whole(f"max_speed must be > 0 m/s, got {bad}")):
        RandomPolicy(bad)


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan")])
def test_reference_controller_refuses_a_non_positive_control_period(bad):
    with pytest.raises(ValueError, match=_whole(f"control_dt must be > 0 s, got {bad}")):
        ReferenceThesisController(1.0, control_dt=bad)


def test_reference_controller_takes_a_perception_object_as_it_is_and_refuses_a_wrong_scan():
    perception = Perception(mode="robust", max_range=1.0)
    controller = ReferenceThesisController(1.0, rays=36, perception=perception)
    assert controller.perception is perception
    state = controller.initial_state("nexus_1")
    with pytest.raises(ValueError, match=_whole("observation of 'nexus_1' has shape (35,), expected (36,)")):
        controller.act_agent("nexus_1", np.ones(35), state)
    with pytest.raises(
        ValueError, match=_whole("observation of 'nexus_2' has shape (1, 36), expected (36,)")
    ):
        controller.act_agent("nexus_2", np.ones((1, 36)), state)


def test_perception_refuses_a_negative_gap_and_takes_zero():
    with pytest.raises(ValueError, match=_whole("gap must be >= 0, got -1")):
        Perception(gap=-1)
    assert Perception(gap=0).gap == 0


# --------------------------------------------------------------------------- the gap teacher
def test_gap_teacher_refuses_a_non_positive_speed_and_a_negative_gain():
    names = ["nexus_1", "nexus_2", "nexus_3"]
    positions = np.array([[0.0, 2.0], [-0.5, 0.0], [0.5, 0.0]])
    args = (("nexus_2", "nexus_3"), positions[0].copy(), "nexus_1", names, positions, np.zeros(3), 0.2)
    with pytest.raises(ValueError, match=_whole("speed must be > 0 (m/s), got 0.0")):
        gap_teacher_command(*args, speed=0.0)
    with pytest.raises(ValueError, match=_whole("gain must be >= 0 (1/s), got -1.0")):
        gap_teacher_command(*args, gain=-1.0)
    command = gap_teacher_command(*args, gain=0.0)  # gain 0 is allowed
    assert command.shape == (2,) and np.all(np.isfinite(command))


# --------------------------------------------------------------------------- config errors
def test_config_error_refuses_origins_that_do_not_pair_with_its_problems():
    problems = [("world.max_time", "must be > 0"), ("lidar.rays", "must be >= 1")]
    with pytest.raises(ValueError, match=_whole("origins: 1 entries for 2 problems")):
        ConfigError(problems, origins=[()])
    error = ConfigError(problems, origins=[(), ()])
    assert error.origins == [(), ()] and len(error.problems) == 2


# --------------------------------------------------------------------------- observation types
def _scans_of_basic_4() -> dict[str, np.ndarray]:
    import formation_env

    env = formation_env.parallel_env("basic_4")
    observations, _ = env.reset(seed=2)
    return {agent: np.asarray(scan, dtype=np.float64) for agent, scan in observations.items()}


def _controller():
    import formation_env
    from baselines.thesis import ThesisController

    return ThesisController.from_env(formation_env.parallel_env("basic_4"))


def test_the_controller_takes_scans_as_lists_or_integer_arrays_as_their_float64_values():
    scans = _scans_of_basic_4()
    reference = _controller().act(scans)
    as_lists = _controller().act({agent: scan.tolist() for agent, scan in scans.items()})
    millimetres = {agent: np.round(scan * 1000).astype(np.int64) for agent, scan in scans.items()}
    as_integers = _controller().act(millimetres)  # whole metres would lose the geometry: mm, then compare
    in_mm = _controller().act({agent: scan.astype(np.float64) for agent, scan in millimetres.items()})
    for agent, command in reference.items():
        np.testing.assert_array_equal(as_lists[agent], command)
        np.testing.assert_array_equal(as_integers[agent], in_mm[agent])


def test_only_one_worlds_controller_memory_can_grow():
    from baselines.thesis.batched import SlotMemory

    with pytest.raises(ValueError, match=_whole("only one world's memory grows")):
        SlotMemory.zeros(2, 3, 4).grown(5)
    grown = SlotMemory.zeros(1, 3, 4).grown(5)
    assert grown.shape == (1, 5) and grown.tbear.shape[1] == 4
