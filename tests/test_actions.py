"""Actions as the robots receive them: body-frame rotation, the clip on both sides, ignored ids.

Each expected command is worked by hand from the env reference (module docstring of
``formation_env/env.py``): an action is a body-frame velocity (vx, vy) in m/s, clipped to the
action box, rotated by the robot's heading into the world frame; actions for possible ids that
are not agents at the moment are ignored.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env


def test_body_frame_action_with_both_components_is_rotated_by_the_heading():
    """Heading 30 deg: world = (c vx - s vy, s vx + c vy) with c = sqrt(3)/2, s = 1/2."""
    env = formation_env.parallel_env("basic_4", world={"heading": math.pi / 6})
    env.reset(seed=0)
    env.step({"nexus_1": np.array([0.2, 0.1]), "nexus_2": np.array([-0.1, 0.3])})
    c, s = math.sqrt(3) / 2, 0.5
    np.testing.assert_allclose(env.world.robot("nexus_1").command, [0.2 * c - 0.1 * s, 0.2 * s + 0.1 * c])
    np.testing.assert_allclose(env.world.robot("nexus_2").command, [-0.1 * c - 0.3 * s, -0.1 * s + 0.3 * c])
    np.testing.assert_allclose(env.last_commands["nexus_1"], env.world.robot("nexus_1").command)


def test_actions_are_clipped_on_both_sides_of_the_box():
    env = formation_env.parallel_env("basic_4")  # heading 0: body frame = world frame
    env.reset(seed=0)
    env.step({"nexus_1": np.array([-5.0, 0.7]), "nexus_2": np.array([0.61, -0.75])})
    assert env.world.robot("nexus_1").command.tolist() == [-0.6, 0.6]
    assert env.world.robot("nexus_2").command.tolist() == [0.6, -0.6]


def test_integer_actions_count_and_bool_text_or_complex_ones_are_refused():
    """util.actions: real numbers of any float or integer dtype; others raise naming the agent
    and the dtype, before the world moves."""
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    env.step({"nexus_1": (1, 0), "nexus_2": np.array([0, -1], np.int64)})
    assert env.world.robot("nexus_1").command.tolist() == [0.6, 0.0]
    assert env.world.robot("nexus_2").command.tolist() == [0.0, -0.6]
    before = env.world.positions().copy()
    for action, dtype in [((True, False), "bool"), (("0.1", "0"), "<U3"), ((0.1j, 0.0), "complex128")]:
        with pytest.raises(
            ValueError, match=rf"^action for 'nexus_3' is not a pair of numbers: .*dtype {dtype}"
        ):
            env.step({"nexus_1": (0.1, 0.0), "nexus_3": action})
    np.testing.assert_array_equal(env.world.positions(), before)


def test_a_missing_agent_commands_zero():
    """DESIGN: an agent missing from the dict commands zero (the step() docstring says so)."""
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    env.step({"nexus_1": (0.3, 0.0), "nexus_2": (0.0, 0.2)})
    env.step({"nexus_1": (0.3, 0.0)})
    assert env.world.robot("nexus_2").command.tolist() == [0.0, 0.0]
    assert env.last_commands["nexus_2"].tolist() == [0.0, 0.0]
    assert "missing from the dict" in formation_env.FormationParallelEnv.step.__doc__


def test_an_ignored_id_does_not_stop_the_actions_after_it():
    """nexus_4 joins at 1 s: before that its action is ignored, and the ones after it still count."""
    env = formation_env.parallel_env(
        "basic_4",
        agents=[
            {"name": "nexus_1", "position": [0.0, 0.0]},
            {"name": "nexus_2", "position": [0.85, 0.0]},
            {"name": "nexus_3", "position": [0.425, 0.736]},
        ],
        events=[{"type": "spawn", "time": 1.0, "name": "nexus_4", "position": [0.425, -0.736]}],
    )
    env.reset(seed=0)
    env.step({"nexus_4": (0.3, 0.0), "nexus_1": (0.1, 0.0), "nexus_3": (0.0, -0.2)})
    assert "nexus_4" not in env.world
    assert env.world.robot("nexus_1").command.tolist() == [0.1, 0.0]
    assert env.world.robot("nexus_3").command.tolist() == [0.0, -0.2]
    assert env.world.robot("nexus_2").command.tolist() == [0.0, 0.0]  # missing: commands zero
