"""The ParallelEnv's documented bounds and messages, beside the module docstring's table.

The observation space is ``Box(min(0, no_return), max(range_max, no_return), (rays,))`` for any
``lidar.no_return``; a non-finite action raises ``ValueError`` naming the agent and the value
it sent; and the true sensing graph's pair list (what the viewer draws as edges) holds each
neighbouring pair once, with the edge error ``infos`` report for it.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import formation_env


@pytest.mark.parametrize(
    ("no_return", "low", "high"),
    [(0.0, 0.0, 12.0), (0.5, 0.0, 12.0), (-1.0, -1.0, 12.0), (20.0, 0.0, 20.0)],
)
def test_observation_bounds_cover_zero_the_range_and_no_return(no_return, low, high) -> None:
    env = formation_env.parallel_env("basic_4", lidar={"no_return": no_return})
    assert env.config.lidar.range_max == 12.0  # the RPLidar A1 default of basic_4
    box = env.observation_space("nexus_1")
    assert box.shape == (360,) and box.dtype == np.float32
    assert box.low.tolist() == [low] * 360 and box.high.tolist() == [high] * 360


@pytest.mark.parametrize(
    ("action", "shown"), [((np.nan, 0.0), "[nan, 0.0]"), ((0.1, -np.inf), "[0.1, -inf]")]
)
def test_non_finite_action_names_the_agent_and_its_value(action, shown) -> None:
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    zero = (0.0, 0.0)
    actions = {"nexus_1": zero, "nexus_2": zero, "nexus_3": action, "nexus_4": zero}
    with pytest.raises(
        ValueError, match="^" + re.escape(f"action for 'nexus_3' is not finite: {shown}") + "$"
    ):
        env.step(actions)


def test_true_pair_list_holds_each_neighbouring_pair_once_with_its_info_error() -> None:
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=3)
    _, _, _, _, infos = env.step({a: (0.05, 0.0) for a in env.agents})
    pairs = env._last_truth.pair_errors()
    names = env.world.names
    assert pairs, "basic_4 starts as two triangles: five edges"
    seen = set()
    for a, b, error in pairs:
        assert names.index(a) < names.index(b)
        assert frozenset((a, b)) not in seen
        seen.add(frozenset((a, b)))
        assert type(error) is float
        assert error == infos[a]["neighbors"][b]["error"]
    # every edge of the infos appears (from its lower row)
    edges = {frozenset((a, b)) for a in env.agents for b in infos[a]["neighbors"]}
    assert seen == edges


def test_before_the_first_reset_there_are_no_robots() -> None:
    """Constructed, not reset: no agents, no contacts, time 0, an all-zero state vector."""
    env = formation_env.parallel_env("basic_4")
    assert env.agents == [] and env.collisions == {} and env.time == 0.0
    state = env.state()
    assert state.dtype == np.float32 and state.tolist() == [0.0] * 20
    assert env.state_space.shape == (20,)
