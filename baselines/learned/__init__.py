"""Learned policies for the learner tasks: training (``train.py``), model files, acting.

Placeholder of the ``issue10-train`` branch: the package's own reference page comes with
:mod:`baselines.learned.model_io` and :mod:`baselines.learned.policy`.
"""
