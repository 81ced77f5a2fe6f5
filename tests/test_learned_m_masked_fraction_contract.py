"""``MaskedPPO``'s ``rollout/active_fraction`` log figure: the share of the rollout's stored rows
that held a robot, a fraction in ``[0, 1]`` equal to the rows the env reports as having acted
after each stored step over all stored rows; below 1 on a churn timeline where slots stand idle.

Truth: ``baselines.learned.masked``'s docstring (each stored step records the env's ``acted``
mask, whether the row held a robot when the action was taken) and the env's own ``acted``
masks, recorded after every step as the rollout runs."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.logger import configure

from baselines.learned.masked import MaskedPPO
from formation_env.integrations.sb3 import SB3VecEnv

CHURN = {
    "world": {"max_time": 2.0},
    "events": [
        dict(type="random", join_rate=2.0, leave_rate=1.5, max_joins=3, max_leaves=3, start=0.2, stop=1.8,
             leave_mode="despawn"),
    ],
}  # fmt: skip


def test_the_active_fraction_is_the_share_of_rows_that_held_a_robot() -> None:
    env = SB3VecEnv("random_churn", num_worlds=1, seed=2, **CHURN)
    model = MaskedPPO("MlpPolicy", env, n_steps=12, batch_size=12, seed=0, device="cpu")
    model.set_logger(configure(None, []))
    acted = []
    inner_wait = env.step_wait

    def keep():
        out = inner_wait()
        acted.append(np.asarray(env.acted, dtype=bool).copy())  # the rows that took this step's action
        return out

    env.step_wait = keep
    _, callback = model._setup_learn(model.n_steps * model.n_envs, callback=None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    fraction = model.logger.name_to_value["rollout/active_fraction"]
    want = np.stack(acted).mean()
    assert fraction == pytest.approx(want, abs=1e-12)
    assert 0.0 < fraction < 1.0  # idle slots on this timeline
