"""The true sensing graph of a large crowd far from the world origin.

Above ``spatial.DENSE_PAIRS`` pairs ``sensing_graph`` finds neighbours on a grid whose cells
are indexed from the crowd's lowest coordinates. tests/test_graph.py's crowds are centred on
the origin; this one sits in the first quadrant, 100 m out, where cell indices computed from
the absolute instead of the relative coordinates would fall outside the grid. Checked
against the definition (every ordered pair with ``|p_j - p_i| - mast <= neighbor_range``,
``e = |p_j - p_i| - mast - d_i``) by a brute-force distance matrix.
"""

from __future__ import annotations

import numpy as np

from formation_env.sim.graph import sensing_graph
from formation_env.sim.spatial import DENSE_PAIRS

MAST, RANGE = 0.05, 1.2


def test_an_offset_crowd_on_the_grid_path_has_the_defined_edges():
    rng = np.random.default_rng(11)
    n = 600
    positions = rng.uniform(100.0, 130.0, (n, 2))
    desired = rng.uniform(0.7, 1.0, n)
    assert n * n > DENSE_PAIRS
    g = sensing_graph(positions, desired, MAST, RANGE)

    d = np.hypot(*(positions[None, :, :] - positions[:, None, :]).transpose(2, 0, 1))
    within = (d - MAST <= RANGE) & ~np.eye(n, dtype=bool)
    source, target = np.nonzero(within)  # row-major: by source, then target
    assert len(source) > n  # a crowd, not a few pairs
    np.testing.assert_array_equal(g.source, source)
    np.testing.assert_array_equal(g.target, target)
    np.testing.assert_allclose(g.distance, d[source, target], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.error, d[source, target] - MAST - desired[source], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(g.bounds, np.searchsorted(source, np.arange(n + 1)))
