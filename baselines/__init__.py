"""Policies that act on observations only: the thesis controller and trivial baselines.

========================  ==============================================================
module                    contents
========================  ==============================================================
``baselines.base``        :class:`Policy` protocol, :class:`PerAgentPolicy` base
``baselines.trivial``     :class:`ZeroPolicy`, :class:`RandomPolicy`
``baselines.thesis``      perception, gradient law, estimator, :class:`ThesisController`
========================  ==============================================================

Every policy is built from an env with ``from_env(env, **kw)``, or by its registered name
with :func:`formation_env.policies.make_policy` (the one registry: the
``formation_env.policies`` entry points of this package's ``pyproject.toml``). Policies read
only the sensor spec, control period, action bound and each agent's own desired distance from
the env, never positions. ``baselines`` imports ``formation_env``, never the reverse.
"""

from baselines.base import PerAgentPolicy, Policy
from baselines.thesis import (
    AppendixEstimator,
    CorrectedEstimator,
    DeadZoneMemory,
    EstimatorOutput,
    GradientLaw,
    Neighbors,
    Perception,
    ReferenceThesisController,
    ThesisController,
    estimates_neighbor,
    gradient_velocity,
    limit,
    make_estimator,
    perceive,
    thesis_index_bearing,
)
from baselines.trivial import RandomPolicy, ZeroPolicy

#: Modules of this package that train models but never act, left out of the code hash of
#: result keys (:mod:`formation_env.experiments.keys`): retraining code changes no result.
#: ``tests/test_keys.py`` checks that building and running every registered policy imports
#: none of them. (``algorithms``, the registry, is read by the manifest: result code.)
NOT_RESULT_CODE = tuple(
    f"learned/{name}.py"
    for name in (
        "central_critic",
        "checkpoints",
        "cli",
        "config",
        "curve",
        "envs",
        "evaluation",
        "imitation",
        "masked",
        "pipeline",
        "rllib_backend",
        "rllib_env",
        "rllib_start",
        "rundir",
        "sb3_backend",
        "signals",
        "timing",
    )
)

__all__ = [
    "NOT_RESULT_CODE",
    "AppendixEstimator",
    "CorrectedEstimator",
    "DeadZoneMemory",
    "EstimatorOutput",
    "GradientLaw",
    "Neighbors",
    "PerAgentPolicy",
    "Perception",
    "Policy",
    "RandomPolicy",
    "ReferenceThesisController",
    "ThesisController",
    "ZeroPolicy",
    "estimates_neighbor",
    "gradient_velocity",
    "limit",
    "make_estimator",
    "perceive",
    "thesis_index_bearing",
]
