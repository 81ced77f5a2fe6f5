"""``formation-env scan``: one robot's LIDAR scan of a small lattice, drawn to a PNG."""

from __future__ import annotations

from pathlib import Path

from formation_env.sensors.lidar import Lidar
from formation_env.sim.world import lattice_world

__all__ = ["write_lattice_scan"]


def write_lattice_scan(robots: int, out: Path) -> Path:
    """Draw ``nexus_1``'s ideal scan of a ``robots``-robot lattice (0.85 m spacing) to ``out``."""
    from formation_env.viz.scan_plot import plot_scan  # matplotlib: the optional 'render' extra

    return plot_scan(lattice_world(robots), Lidar(), "nexus_1", out)
