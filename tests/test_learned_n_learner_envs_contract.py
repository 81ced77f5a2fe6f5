"""The learner backend's training envs and DAgger labels, without training:
``make_vec_env`` with ``vec_env: subproc`` runs the ``n_envs`` envs in worker processes, env
``rank`` seeded as in this process (the same first observations as ``vec_env: dummy``); the
``sb3`` backend's DAgger labeller of a learner task asks the env's teacher with the config's
``imitation.teacher``, ``gain`` and ``speed``.

Truth: ``make_vec_env``'s docstring (env ``rank`` seeded with ``training_seed(config.seed,
rank, ...)``), the config's ``vec_env`` field (``subproc``: SB3's ``SubprocVecEnv``) and
``imitation.speed`` / ``imitation.gain`` (the gap teacher's exit speed, m/s, and gain, 1/s);
``SingleAgentEnv.teacher_action`` with those arguments on the same env.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from baselines.learned.config import load_train_config, resolve
from baselines.learned.envs import make_vec_env
from baselines.learned.sb3_backend import SB3Backend

TINY = ["hyperparameters.n_steps=16", "hyperparameters.batch_size=16", "network.net_arch=[8]"]


def test_subprocess_envs_are_seeded_as_the_in_process_ones() -> None:
    first = {}
    for kind, cls in (("dummy", DummyVecEnv), ("subproc", SubprocVecEnv)):
        config, task = resolve(load_train_config("join_near", [*TINY, "n_envs=2", f"vec_env={kind}"]))
        venv = make_vec_env(config, task)
        try:
            assert isinstance(venv.venv, cls) and venv.num_envs == 2
            first[kind] = venv.reset()
        finally:
            venv.close()
    assert first["subproc"].shape == (2, *first["dummy"].shape[1:])
    np.testing.assert_array_equal(first["subproc"], first["dummy"])
    assert not np.array_equal(first["dummy"][0], first["dummy"][1])  # two ranks, two episodes


def test_the_dagger_labels_of_a_leave_task_use_the_configs_gap_teacher_settings() -> None:
    overrides = [*TINY, "imitation.speed=0.3", "imitation.gain=5.0", "imitation.samples_per_round=16"]
    config, task = resolve(load_train_config("leave_interior_dagger", overrides))
    backend = SB3Backend()
    backend.start(config, task, None, seed=0)
    try:
        labeller = backend.dagger.labeller
        assert (labeller.teacher, labeller.gain, labeller.speed) == ("gap", 5.0, 0.3)
        backend.venv.reset()
        labels, active = labeller()
        env = backend.venv.venv.envs[0].unwrapped
        np.testing.assert_array_equal(labels[0], env.teacher_action("gap", 5.0, 0.3))
        assert active.all()
    finally:
        backend.close()
