"""The thesis's distributed controller: perception, gradient law, mismatch estimator.

===============================  ==============================================================
module                           contents
===============================  ==============================================================
``baselines.thesis.perception``  scan -> :class:`Neighbors` (Algorithms 1-6, thesis and robust)
``baselines.thesis.gradient``    gradient law, saturation, dead zone (Algorithm 7)
``baselines.thesis.estimator``   mismatch estimator (Section 4.5, Algorithm 8), two variants
``baselines.thesis.controller``  :class:`ThesisController` composing the three (batched and
                                 compiled; :class:`ReferenceThesisController` agent by agent),
                                 the factories registered as ``thesis`` and ``thesis-estimator``
``baselines.thesis.batched``     ``act_batch`` on (M worlds, K slots) arrays: arguments, memory
                                 rules, backends (the reference page of the fast path)
``baselines.thesis.kernels``     the numba kernels behind it
===============================  ==============================================================
"""

from baselines.thesis.controller import (
    ReferenceThesisController,
    ThesisController,
    thesis_estimator_factory,
    thesis_factory,
)
from baselines.thesis.estimator import (
    AppendixEstimator,
    CorrectedEstimator,
    EstimatorOutput,
    estimates_neighbor,
    make_estimator,
)
from baselines.thesis.gradient import DeadZoneMemory, GradientLaw, gradient_velocity, limit
from baselines.thesis.perception import Neighbors, Perception, perceive, thesis_index_bearing

__all__ = [
    "AppendixEstimator",
    "CorrectedEstimator",
    "DeadZoneMemory",
    "EstimatorOutput",
    "GradientLaw",
    "Neighbors",
    "Perception",
    "ReferenceThesisController",
    "ThesisController",
    "estimates_neighbor",
    "gradient_velocity",
    "limit",
    "make_estimator",
    "perceive",
    "thesis_estimator_factory",
    "thesis_factory",
    "thesis_index_bearing",
]
