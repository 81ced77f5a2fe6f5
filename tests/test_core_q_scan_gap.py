"""``scan.cluster_gap``: the thesis's 10-ray gap at 360 rays, scaled by ``rays / 360``.

The gap is 10 degrees of arc expressed in rays and rounded (Python's ``round``), at least 1.
tests/test_scan.py checks multiples of 36 rays, where the scaled gap is a whole number; these
are the counts where it is not, worked by hand: ``10 * rays / 360`` ...
"""

from __future__ import annotations

import pytest

from formation_env.sensors.scan import cluster_gap


@pytest.mark.parametrize(
    ("rays", "gap"),
    [
        (379, 11),  # 10.53 rays -> 11
        (54, 2),  # 1.5 -> 2 (round half to even)
        (126, 4),  # 3.5 -> 4
        (198, 6),  # 5.5 -> 6
        (200, 6),  # 5.56 -> 6
        (30, 1),  # 0.83 -> 1
        (18, 1),  # 0.5 rounds to 0: the floor of 1 applies
        (1, 1),
    ],
)
def test_cluster_gap_is_ten_degrees_rounded_to_whole_rays(rays, gap):
    assert cluster_gap(rays) == gap
