"""Running things: an episode, a result directory, the thesis reproduction.

=========================  ===================================================================
module                     contents
=========================  ===================================================================
``experiments.rollout``    :func:`run_episode`: one episode of a policy, as a Recording
``experiments.runner``     :func:`run_experiment`: metrics, recording, figures, atomically
``experiments.progress``   :class:`RunProgress`: the simulation and file bars of one run
``experiments.keys``       :func:`result_key`: the hash of a result's inputs (up to date?)
``experiments.reproduce``  every thesis scenario plus the estimator ablation, ``index.md``
``experiments.report``     the text of ``index.md`` from the experiments' metrics
``experiments.scan``       the ``formation-env scan`` picture
=========================  ===================================================================

May import every other part of the package; nothing but :mod:`formation_env.cli` imports it.
"""
