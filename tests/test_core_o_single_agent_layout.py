"""The scan bounds of a learner's observation layout when ``no_return`` is not 0
(``wrappers.single_agent.SingleAgentEnv.observation_layout``).

Pins: ``low``/``high`` are ``min(0, no_return)`` and ``max(range_max, no_return)`` (m), the
same bounds the observation space puts on the scan entries, for a ``no_return`` inside the
range, above it and below 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.wrappers.single_agent import SingleAgentEnv


@pytest.mark.parametrize("no_return", [0.5, 5.0, -1.0])
def test_layout_scan_bounds_cover_zero_the_range_and_no_return(no_return):
    env = SingleAgentEnv(
        "join_near", overrides=["max_time=2", f'scenario={{"lidar": {{"no_return": {no_return}}}}}']
    )
    env.reset(seed=0)
    lidar = env.parallel_env.config.lidar
    assert lidar.no_return == no_return
    layout = env.observation_layout()
    assert (layout["low"], layout["high"]) == (min(0.0, no_return), max(lidar.range_max, no_return))
    scan = slice(0, layout["rays"])
    assert np.all(env.observation_space.low[scan] == np.float32(layout["low"]))
    assert np.all(env.observation_space.high[scan] == np.float32(layout["high"]))
