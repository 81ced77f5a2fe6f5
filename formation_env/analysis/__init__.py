"""Data in, numbers out: episode recordings and the metrics computed from them.

======================  =====================================================================
module                  contents
======================  =====================================================================
``analysis.recording``  :class:`Recording` (npz + JSON, versioned) and its builder
``analysis.metrics``    settling, steady state, events, drift, separation, effort, rigidity
======================  =====================================================================

Imports :mod:`formation_env.sim` (and the file helpers of :mod:`formation_env.util`) only.
"""
