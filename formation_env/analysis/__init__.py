"""Data in, numbers out: episode recordings and the metrics computed from them.

======================  =====================================================================
module                  contents
======================  =====================================================================
``analysis.recording``  :class:`Recording` (npz + JSON, versioned) and its builder
``analysis.edges``      the true sensing graph per row: edges, edge errors, rigidity
``analysis.metrics``    settling, steady state, events, drift, separation, effort, all at once
======================  =====================================================================

Imports :mod:`formation_env.sim` (and the file helpers of :mod:`formation_env.util`) only.
"""
