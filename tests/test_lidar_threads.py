"""The LIDAR on several threads and for several worlds at once: the same scans bit for bit.

``cast`` on one thread or several, ``cast_many`` against one ``cast`` per world, and
``Lidar.scan_many`` against one ``scan`` per world (noise and generator states included) must
agree exactly (``np.array_equal``), not within a tolerance: the threads only share out the
robots, each robot's arithmetic is the serial kernel's. The serial compiled kernel itself is
held to pymunk's ray queries in ``test_lidar.py``; here it is also held to the numpy kernel on
big worlds.
"""

from __future__ import annotations

import math
import multiprocessing
import os

import numpy as np
import pytest

import formation_env
from formation_env.sensors import lidar_kernel
from formation_env.sensors.lidar import Lidar, cast, cast_many
from formation_env.sim import compiled
from formation_env.sim.lattice import triangular_lattice
from formation_env.sim.specs import (
    Arena,
    CircleObstacle,
    LidarSpec,
    PolygonObstacle,
    RobotSpec,
    SegmentObstacle,
)
from formation_env.sim.world import World

#: Compiled code runs (numba installed, and not NUMBA_DISABLE_JIT=1 as under ``make mutate``,
#: where the kernel would run as slow Python).
COMPILED = lidar_kernel.AVAILABLE and not compiled.numba.config.DISABLE_JIT
numba_only = pytest.mark.skipif(not COMPILED, reason="needs numba's compiled code")
two_threads = pytest.mark.skipif(compiled.max_threads() < 2, reason="needs two threads (cores)")


def _lattice_world(
    n: int, seed: int, *, walls: bool = True, obstacles: bool = True, body_visible: bool = False
) -> World:
    """Up to ``n`` robots on a triangular lattice (0.85 m) with random headings (30 % at 0),
    inside walls and around one obstacle of each kind; lattice sites the statics block stay
    empty."""
    rng = np.random.default_rng(seed)
    sites = triangular_lattice(n, 0.85, rotation=math.radians(15.0))
    half = float(np.abs(sites).max(initial=0.0)) + 1.0
    statics = []
    if obstacles:
        statics = [
            CircleObstacle(center=(0.4, 0.3), radius=0.35),
            SegmentObstacle(a=(-half * 0.5, half * 0.3), b=(-half * 0.5 + 0.9, half * 0.3 + 0.4)),
            PolygonObstacle(
                vertices=[
                    (half * 0.4, -half * 0.5),
                    (half * 0.4 + 0.8, -half * 0.5),
                    (half * 0.4, -half * 0.5 + 0.7),
                ]
            ),
        ]
    arena = Arena(width=2 * half + 1.0, height=2 * half + 1.0) if walls else None
    world = World(RobotSpec(body_visible=body_visible), arena=arena, obstacles=statics)
    for site in sites:
        if world.blocking(site):
            continue
        heading = 0.0 if rng.random() < 0.3 else float(rng.uniform(-math.pi, math.pi))
        world.add_robot(f"nexus_{len(world) + 1}", site, heading)
    return world


@pytest.fixture(scope="module")
def big_world() -> World:
    return _lattice_world(400, seed=1)


@numba_only
@two_threads
def test_parallel_cast_equals_serial_on_a_big_world(big_world, monkeypatch):
    """400 robots (walls, obstacles, rotated headings, bearing jitter, bodies seen or not): two
    threads give the serial kernel's distances bit for bit, and both agree with the numpy
    kernel (hit for hit, 1e-9 m)."""
    launches = []
    parallel = lidar_kernel._compiled_worlds_parallel
    monkeypatch.setattr(
        lidar_kernel, "_compiled_worlds_parallel", lambda *a: launches.append(1) or parallel(*a)
    )
    geometry = big_world.geometry()
    n = len(geometry.origins)
    assert n > 300 and geometry.rotated and len(geometry.segment_a) > 4
    spec = LidarSpec()
    jitter = 0.003 * np.random.default_rng(2).standard_normal((n, spec.rays))
    for bearing_jitter in (None, jitter):
        launches.clear()
        serial = cast(geometry, spec, bearing_jitter, backend="numba", threads=1)
        assert not launches
        threaded = cast(geometry, spec, bearing_jitter, backend="numba", threads=2)
        assert launches
        assert np.array_equal(threaded, serial)
        reference = cast(geometry, spec, bearing_jitter, backend="numpy")
        np.testing.assert_array_equal(np.isfinite(serial), np.isfinite(reference))
        hit = np.isfinite(reference)
        assert hit.mean() > 0.5 and np.max(np.abs(serial[hit] - reference[hit])) <= 1e-9


def _worlds() -> list[World]:
    """Worlds of 0, 1, 7, 70 and 150 robots with and without statics, bodies seen in one."""
    return [
        _lattice_world(0, seed=3),
        _lattice_world(1, seed=4, obstacles=False),
        _lattice_world(7, seed=5, walls=False, obstacles=False),
        _lattice_world(70, seed=6, body_visible=True),
        _lattice_world(150, seed=7, walls=False),
    ]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_cast_many_equals_one_cast_per_world(backend, threads):
    if backend == "numba" and not COMPILED:
        pytest.skip("needs numba's compiled code")
    geometries = [w.geometry() for w in _worlds()]
    spec = LidarSpec(rays=90, range_max=6.0)
    rng = np.random.default_rng(8)
    jitters = [
        None if k % 2 else 0.004 * rng.standard_normal((len(g.origins), 90)) for k, g in enumerate(geometries)
    ]
    for per_world in (None, jitters):
        many = cast_many(geometries, spec, per_world, backend=backend, threads=threads)
        assert len(many) == len(geometries)
        for k, (geometry, got) in enumerate(zip(geometries, many, strict=True)):
            jitter = None if per_world is None else per_world[k]
            expected = cast(geometry, spec, jitter, backend=backend, threads=1)
            assert got.dtype == np.float64 and got.shape == (len(geometry.origins), 90)
            assert np.array_equal(got, expected), k
    assert cast_many([], spec, backend=backend) == []
    with pytest.raises(ValueError, match="jitters"):
        cast_many(geometries, spec, jitters[:2], backend=backend)


@pytest.mark.parametrize(
    "fields",
    [
        {},
        {"noise_std": 0.01, "noise_rel": 0.01},
        {"dropout": 0.2, "resolution": 0.05},
        {"bearing_std": 0.003, "noise_std": 0.02, "dropout": 0.1, "resolution": 0.01},
    ],
    ids=["ideal", "noise", "dropout-resolution", "everything"],
)
@pytest.mark.parametrize("threads", [1, 2])
def test_scan_many_equals_one_scan_per_world(fields, threads):
    """Same readings as one ``scan`` per world, and every generator ends in the same state."""
    geometries = [w.geometry() for w in _worlds()]
    lidar = Lidar(LidarSpec(rays=90, range_max=6.0, **fields), threads=threads)
    seeds = [11, 12, 13, 14, 15]
    loop_rngs = [np.random.default_rng(s) for s in seeds]
    expected = [lidar.scan(g, r) for g, r in zip(geometries, loop_rngs, strict=True)]
    many_rngs = [np.random.default_rng(s) for s in seeds]
    got = lidar.scan_many(geometries, many_rngs)
    for a, b in zip(got, expected, strict=True):
        assert a.dtype == np.float32 and np.array_equal(a, b)
    for a, b in zip(many_rngs, loop_rngs, strict=True):
        assert a.bit_generator.state == b.bit_generator.state
    # One generator for every world is drawn world after world, as the loop draws it.
    shared = np.random.default_rng(16)
    loop_shared = np.random.default_rng(16)
    got = lidar.scan_many(geometries, [shared] * len(geometries))
    expected = [lidar.scan(g, loop_shared) for g in geometries]
    assert all(np.array_equal(a, b) for a, b in zip(got, expected, strict=True))
    assert shared.bit_generator.state == loop_shared.bit_generator.state


def test_scan_many_checks_its_generators():
    geometries = [w.geometry() for w in _worlds()[:2]]
    with pytest.raises(ValueError, match="rngs"):
        Lidar().scan_many(geometries, [None])
    with pytest.raises(ValueError, match=r"needs a numpy Generator \(rng\)"):
        Lidar(LidarSpec(noise_std=0.01)).scan_many(geometries)


@numba_only
@two_threads
def test_thread_count_never_changes_scans(big_world):
    """Ideal readings straight from the kernel (big world) on one or two threads, a noisy
    sensor, and the env's ``num_threads``: identical results."""
    geometry = big_world.geometry()
    for spec in (LidarSpec(), LidarSpec(noise_std=0.01, bearing_std=0.002, dropout=0.05)):
        one = Lidar(spec, threads=1).scan(geometry, np.random.default_rng(3))
        two = Lidar(spec, threads=2).scan(geometry, np.random.default_rng(3))
        assert np.array_equal(one, two)
    config = {"name": "lattice_100", "agents": {"lattice": {"n": 100, "spacing": 0.85}}}
    traces = []
    for threads in (1, 2):
        env = formation_env.parallel_env(
            config, num_threads=threads, lean_infos=True, lidar={"noise_std": 0.01}
        )
        assert env.lidar.threads == threads
        obs, _ = env.reset(seed=5)
        trace = [obs]
        for _ in range(3):
            obs, *_ = env.step({a: np.array([0.1, -0.05]) for a in env.agents})
            trace.append(obs)
        traces.append(trace)
    for a, b in zip(*traces, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_bad_thread_count_names_threads(bad):
    with pytest.raises(ValueError, match="threads"):
        Lidar(threads=bad)
    with pytest.raises(ValueError, match="threads"):
        formation_env.parallel_env("basic_4", num_threads=bad)


def test_thread_count_defaults_to_all_cores_and_is_capped():
    assert Lidar().threads == compiled.max_threads()
    assert Lidar(threads=10_000).threads == compiled.max_threads()
    assert Lidar(threads=np.int64(1)).threads == 1
    assert Lidar(backend="numpy", threads=1).threads == 1


def _scan_in_child(queue) -> None:  # pragma: no cover - runs in a forked child
    world = _lattice_world(100, seed=9)
    queue.put(Lidar(threads=2).scan(world.geometry()))


@numba_only
@two_threads
@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_scans_in_a_process_forked_after_threads_ran(big_world):
    """numba terminates a child forked after GNU OpenMP threads ran in its parent as soon as
    the child starts parallel work; such a child scans serially instead (same readings)."""
    Lidar(threads=2).scan(big_world.geometry())  # threads have run in this process
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_scan_in_child, args=(queue,))
    child.start()
    scan = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0
    assert np.array_equal(scan, Lidar(threads=1).scan(_lattice_world(100, seed=9).geometry()))
