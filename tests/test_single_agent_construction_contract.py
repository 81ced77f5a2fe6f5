"""``SingleAgentEnv``'s constructor: its default task, its render modes, and what it reads
from the task before any episode exists.

Truth: the constructor's signature and docstring (``task="join_near"``, ``render_mode`` one of
``metadata["render_modes"]``), Gymnasium's render API (the mode is stored as given), and the
shipped ``join_near`` task (robot.max_speed 0.6 m/s, control period 0.1 s, 360 rays).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from formation_env.wrappers import SingleAgentEnv


def test_the_default_task_is_join_near():
    env = SingleAgentEnv()
    assert env.task.name == "join_near" and env.task == SingleAgentEnv("join_near").task


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_a_supported_render_mode_is_kept_as_given(mode):
    assert SingleAgentEnv(render_mode=mode).render_mode == mode
    assert SingleAgentEnv().render_mode is None


@pytest.mark.parametrize("mode", ["ansi", "rgb", ""])
def test_an_unsupported_render_mode_is_refused_listing_the_supported_ones(mode):
    message = f"render_mode: {mode!r} is not one of ['rgb_array', 'human']"
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        SingleAgentEnv(render_mode=mode)


def test_before_any_episode_it_knows_its_speed_rate_and_spaces():
    env = SingleAgentEnv()
    assert env.max_speed == 0.6 and env.metadata["render_fps"] == 10
    assert env.metadata["render_modes"] == ["rgb_array", "human"]
    # join_near observes one 360-ray scan and its last action (observation: {history: 1, last_action: true})
    assert env.observation_space.shape == (362,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (2,) and (env.action_space.low == -1).all()
    assert env.parallel_env is None and env.plan is None and env.measures is None
