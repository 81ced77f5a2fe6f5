"""Tasks: what an episode rewards and when it succeeds.

=========================  ==================================================================
module                     contents
=========================  ==================================================================
``tasks.formation``        per-agent rewards of the ParallelEnv by ``task.name``
                           (:data:`REWARDS`, :class:`StepContext`, :func:`register_task`)
``tasks.episodes``         learner tasks: one draw of a join/leave episode
                           (:func:`draw_episode` -> :class:`EpisodePlan`)
``tasks.learner``          learner tasks: ground-truth measures (success, disturbance) and the
                           reward, term by term (:class:`LearnerMeasures`, :func:`learner_reward`)
=========================  ==================================================================
"""

from formation_env.scenario.tasks.episodes import EpisodePlan, SlotRef, draw_episode
from formation_env.scenario.tasks.formation import REWARDS, StepContext, register_task
from formation_env.scenario.tasks.learner import LearnerMeasures, MeasuresSnapshot, learner_reward

__all__ = [
    "REWARDS",
    "EpisodePlan",
    "LearnerMeasures",
    "MeasuresSnapshot",
    "SlotRef",
    "StepContext",
    "draw_episode",
    "learner_reward",
    "register_task",
]
