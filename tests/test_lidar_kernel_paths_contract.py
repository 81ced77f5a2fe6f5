"""The compiled LIDAR's Python entry points on tiny worlds, also where numba does not compile.

``Lidar.packed`` / :class:`PackedScan` (the vector env's scan of quiet worlds) and
``cast_many(..., backend="numba")`` check their input and give the numpy kernel's readings; with
``NUMBA_DISABLE_JIT=1`` the kernel runs as plain Python, so these worlds are kept to a few
robots and 36 rays. Readings are held to hand-worked values (a mast 1 m straight ahead reads
``1 - mast_radius``) and to the numpy kernel, ray by ray.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.sensors import lidar_kernel
from formation_env.sensors.lidar import Lidar, PackedScan, cast, cast_many
from formation_env.sim.specs import LidarSpec, RobotSpec
from formation_env.sim.world import World

pytestmark = pytest.mark.skipif(not lidar_kernel.AVAILABLE, reason="needs numba (compiled or not)")

SPEC = LidarSpec(rays=36, range_max=3.0)  # ray i at bearing -pi + i * 10 deg; index 18 straight ahead
MAST = RobotSpec().mast_radius  # 0.05 m


def _world(*positions) -> World:
    world = World(RobotSpec())
    for k, p in enumerate(positions):
        world.add_robot(f"nexus_{k + 1}", p, 0.0)
    return world


def test_packed_scan_reads_the_masts_at_the_origins_it_is_given() -> None:
    worlds = [_world((0.0, 0.0), (1.0, 0.0)), _world((0.0, 0.0), (0.0, 2.0), (5.0, 5.0))]
    geometries = [w.geometry() for w in worlds]
    packed = Lidar(SPEC, backend="numba").packed(geometries)
    assert isinstance(packed, PackedScan)
    assert packed.starts.tolist() == [0, 2, 5] and packed.robots == 5
    origins = np.concatenate([g.origins for g in geometries])
    readings = packed.scan(origins)
    assert readings.dtype == np.float32 and readings.shape == (5, 36)
    # world 0: nexus_1 sees nexus_2's mast 1 m ahead (ray 18), nexus_2 sees nexus_1 behind (ray 0)
    assert readings[0, 18] == pytest.approx(1.0 - MAST, abs=1e-6)
    assert readings[1, 0] == pytest.approx(1.0 - MAST, abs=1e-6)
    # world 1: nexus_1 sees nexus_2 2 m to its left (ray 27); nexus_3 is out of range of both
    assert readings[2, 27] == pytest.approx(2.0 - MAST, abs=1e-6)
    assert (readings[4] == SPEC.no_return).all()  # nothing within 3 m: no returns, not inf
    numpy_lidar = Lidar(SPEC, backend="numpy")
    np.testing.assert_array_equal(readings, np.concatenate([numpy_lidar.scan(g) for g in geometries]))
    # the same packing scanned at moved centres: nexus_2 of world 0 now 1.5 m ahead
    moved = origins.copy()
    moved[1] = (1.5, 0.0)
    again = packed.scan(moved)
    assert again[0, 18] == pytest.approx(1.5 - MAST, abs=1e-6)
    worlds[0].robot("nexus_2").body.position = (1.5, 0.0)
    np.testing.assert_array_equal(again[:2], numpy_lidar.scan(worlds[0].geometry()))
    with pytest.raises(ValueError, match=r"origins: expected shape \(5, 2\), got \(4, 2\)"):
        packed.scan(origins[:4])


def test_packed_is_only_for_an_ideal_compiled_sensor() -> None:
    geometries = [_world((0.0, 0.0), (1.0, 0.0)).geometry()]
    assert Lidar(SPEC, backend="numpy").packed(geometries) is None
    assert (
        Lidar(LidarSpec(rays=36, range_max=3.0, noise_std=0.01), backend="numba").packed(geometries) is None
    )


def test_cast_many_on_the_compiled_side_checks_each_worlds_jitter_shape() -> None:
    geometries = [_world((0.0, 0.0), (1.0, 0.0)).geometry(), _world((0.0, 0.0)).geometry()]
    good = [np.zeros((2, 36)), None]
    many = cast_many(geometries, SPEC, good, backend="numba")
    for g, j, got in zip(geometries, good, many, strict=True):
        np.testing.assert_array_equal(got, cast(g, SPEC, j, backend="numpy"))
    assert many[0][0, 18] == pytest.approx(1.0 - MAST)
    with pytest.raises(
        ValueError, match=r"bearing_jitter: expected shape \(2, 36\) \(robots, rays\), got \(2, 35\)"
    ):
        cast_many(geometries, SPEC, [np.zeros((2, 35)), None], backend="numba")


def test_a_big_ideal_scan_on_the_compiled_side_is_the_numpy_kernels() -> None:
    """From ``lidar_kernel.PARALLEL_MIN_ROBOTS`` robots an ideal compiled scan takes readings
    straight from the kernel (no float64 pass): still the numpy kernel's, ray by ray."""
    n = lidar_kernel.PARALLEL_MIN_ROBOTS
    side = int(np.ceil(np.sqrt(n)))
    world = _world(*[(0.7 * (k % side), 0.7 * (k // side)) for k in range(n)])
    geometry = world.geometry()
    compiled = Lidar(SPEC, backend="numba", threads=1)
    assert compiled._fused(n)
    readings = compiled.scan(geometry)
    assert readings.dtype == np.float32 and readings.shape == (n, 36)
    assert readings[0, 18] == pytest.approx(0.7 - MAST, abs=1e-6)  # the next robot of its row
    np.testing.assert_array_equal(readings, Lidar(SPEC, backend="numpy").scan(geometry))
