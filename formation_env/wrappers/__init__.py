"""Other views of the environment (torch-free).

==========================  ===============================================================
module                      contents
==========================  ===============================================================
``wrappers.single_agent``   :class:`SingleAgentEnv`: one learner robot as a Gymnasium env,
                            the others run by a policy (ids ``formation_env/JoinNear-v0``...)
``wrappers.observation``    :class:`ObservationHistory`: the learner's stacked scans and
                            last action, shared with ``baselines.learned``
``wrappers.slots``          :class:`SlotParallelEnv`: a ParallelEnv over fixed slots
                            ``slot_0..slot_{K-1}`` for libraries that need a fixed agent set
==========================  ===============================================================
"""

from formation_env.wrappers.observation import ObservationHistory, observation_space
from formation_env.wrappers.single_agent import TASK_FOLDER, SingleAgentEnv, load_task, make_learner_env
from formation_env.wrappers.slots import SlotParallelEnv

__all__ = [
    "TASK_FOLDER",
    "ObservationHistory",
    "SingleAgentEnv",
    "SlotParallelEnv",
    "load_task",
    "make_learner_env",
    "observation_space",
]
