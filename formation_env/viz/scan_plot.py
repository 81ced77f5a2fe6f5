"""A picture of one robot's scan: the world from above with its rays, and the polar readings."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from formation_env.sensors.lidar import Lidar
from formation_env.sensors.scan import ray_bearings
from formation_env.sim.ids import robot_label
from formation_env.sim.world import World


def plot_scan(
    world: World, lidar: Lidar, name: str, path: Path, rng: np.random.Generator | None = None
) -> Path:
    """Draw robot ``name``'s scan of ``world`` to a PNG at ``path`` and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scans = lidar.scan(world.geometry(), rng)
    row = world.names.index(name)
    readings = scans[row].astype(np.float64)
    robot = world.robot(name)
    angles = ray_bearings(lidar.spec.rays) + robot.heading
    hit = readings != lidar.spec.no_return

    fig, (top, polar_ax) = plt.subplots(1, 2, figsize=(10, 4.6))
    origin = robot.position
    for k in np.flatnonzero(hit):
        end = origin + readings[k] * np.array([np.cos(angles[k]), np.sin(angles[k])])
        top.plot([origin[0], end[0]], [origin[1], end[1]], color="tab:red", lw=0.4, alpha=0.6)
    spec = world.robot_spec
    for other in world.names:
        p = world.robot(other).position
        top.add_patch(plt.Circle(p, spec.body_radius, fc="khaki", ec="k", lw=0.8))
        top.add_patch(plt.Circle(p, spec.mast_radius, fc="k"))
        top.annotate(robot_label(other), p + 0.22, fontsize=9)
    top.set_aspect("equal")
    top.autoscale_view()
    top.set_title(f"{name}: {int(hit.sum())} of {lidar.spec.rays} rays return")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    polar_ax.plot(np.arange(lidar.spec.rays), readings, ".", ms=3)
    polar_ax.set_xlabel("ray index (0 = straight back, 180 = ahead)")
    polar_ax.set_ylabel("reading (m), 0 = no return")
    polar_ax.set_title("scan as the thesis indexes it")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
