"""What happens in an episode besides physics: the event timeline and the task's rewards.

======================  =====================================================================
module                  contents
======================  =====================================================================
``scenario.events``     :class:`EventEngine`: spawn, approach, despawn, exit, random churn
``scenario.tasks``      reward functions by ``task.name`` and the ground truth they receive
======================  =====================================================================

Imports :mod:`formation_env.config`, :mod:`formation_env.sensors` and :mod:`formation_env.sim`.
"""
