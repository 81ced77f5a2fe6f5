"""``pairs_within`` on its grid path when the points span a huge area.

Above ``DENSE_PAIRS`` candidate pairs the search hashes grid cells of side ``reach`` into
integer keys ``cx * span_y + cy``; with two robots a billion metres from a crowd those keys
reach ~1e18, beyond the integers a float64 holds exactly. The documented result is still
every (query, target) pair with ``|target - query| <= reach``, each exactly once, grouped by
query: checked here against a brute-force distance matrix.
"""

from __future__ import annotations

import numpy as np

from formation_env.sim.spatial import DENSE_PAIRS, pairs_within


def _brute(queries, targets, reach):
    d2 = ((targets[None, :, :] - queries[:, None, :]) ** 2).sum(-1)
    qi, ti = np.nonzero(d2 <= reach * reach)
    return list(zip(qi.tolist(), ti.tolist(), strict=True))


def test_pairs_far_from_the_crowd_are_found_exactly_once():
    rng = np.random.default_rng(0)
    crowd = rng.uniform(0.0, 20.0, (600, 2))
    far = np.array([[1e9, 1e9], [1e9 + 0.5, 1e9]])  # 0.5 m apart, 1.4e9 m from the crowd
    points = np.vstack([crowd, far])
    assert len(points) ** 2 > DENSE_PAIRS  # the grid path
    qi, ti, dx, dy, d2 = pairs_within(points, points, 1.0)
    got = list(zip(qi.tolist(), ti.tolist(), strict=True))
    assert len(got) == len(set(got))  # no pair twice
    assert sorted(got) == _brute(points, points, 1.0)
    assert np.all(np.diff(qi) >= 0)  # grouped by query
    far_pairs = sorted(p for p in got if p[0] >= 600)
    assert far_pairs == [(600, 600), (600, 601), (601, 600), (601, 601)]
    k = got.index((600, 601))
    assert (dx[k], dy[k], d2[k]) == (0.5, 0.0, 0.25)
