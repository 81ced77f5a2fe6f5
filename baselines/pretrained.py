"""The models that ship with the project, by name: ``learned:join_near``, ``learned:formation`` ...

Each is a model trained by ``train.py`` and committed in ``results/train/<name>/`` beside the
resolved ``config.yaml`` and the ``eval.json`` of its held-out evaluation (the README's
"Learning to join and to leave" and "One shared policy while robots come and go" say how each
was trained and what it reached). ``baselines/_models`` links to ``results/train`` so that
wheels carry the files as package data.

====================================  =======================================================
name                                  what the model does (observation: the nearest objects
                                      of the robot's own scan)
====================================  =======================================================
``join_near``                         drives one robot into a formation it already senses
                                      (PPO)
``join_near_dagger``                  the same, cloned (DAgger) from the privileged slot
                                      teacher: half the controller's disturbance of the
                                      incumbents
``join_far``                          finds a formation from 2-5 m away, out of range, and
                                      joins it
``join_far_dagger``                   the same, cloned (DAgger) from the privileged slot
                                      teacher
``leave``                             drives one robot out of sensing range of a formation's
                                      boundary
``leave_interior_dagger``             slips out of a formation's interior between two
                                      neighbours, cloned (DAgger) from the privileged gap
                                      teacher (12 objects)
``formation``                         the shared policy: every robot runs it (MaskedPPO over
                                      slots)
``formation_residual``                every robot: the thesis controller plus a learned
                                      correction
``formation_dagger``                  every robot, cloned (DAgger) from the memoryless
                                      gradient law
``formation_dagger_ppo_hysteresis``   every robot: PPO from ``formation_dagger``, acting
                                      through the thesis's anti-shake rule (a dead zone with
                                      a memory of two outputs)
``formation_dagger_ppo_explore``      the same start and rule, PPO exploring at 0.074 m/s
                                      (chosen by the ablation on validation churn): tighter
                                      small formations, weaker on large lattices and joins
``formation_dagger_mappo``            the same start and rule, PPO exploring at 0.074 m/s with
                                      a centralised critic and the speed term (no common
                                      drift): the shared policy that meets its targets
``formation_dagger_ppo_rllib``        ``formation_dagger_ppo_explore``'s recipe trained with
                                      RLlib's PPO (``--backend rllib``)
====================================  =======================================================

:data:`MODELS` maps each name to its ``model.zip``; :mod:`formation_env.policies` finds it
through the ``formation_env.pretrained`` entry point of this package, so a spec
``learned:NAME`` works wherever a policy name does (``formation-env run --policy
learned:formation``, ``learned:join_near@learner+thesis``). Loading one needs the ``train``
extra (stable-baselines3, torch); this module imports neither.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["MODELS", "MODEL_DIR"]

#: Where the shipped models are (a link to the repository's ``results/train``).
MODEL_DIR = Path(__file__).resolve().parent / "_models"

#: ``{name: model.zip}`` of every shipped model.
MODELS: dict[str, Path] = {
    name: MODEL_DIR / name / "model.zip"
    for name in (
        "join_near",
        "join_near_dagger",
        "join_far",
        "join_far_dagger",
        "leave",
        "leave_interior_dagger",
        "formation",
        "formation_residual",
        "formation_dagger",
        "formation_dagger_ppo_hysteresis",
        "formation_dagger_ppo_explore",
        "formation_dagger_mappo",
        "formation_dagger_ppo_rllib",
    )
}
