"""The vectorised LIDAR against pymunk's own ray queries, hand-checked scans, sensor noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import formation_env
from formation_env.sensors import lidar_kernel
from formation_env.sensors.lidar import Lidar, cast, pymunk_cast, resolve_backend, to_readings
from formation_env.sensors.scan import ray_bearings
from formation_env.sim.specs import (
    Arena,
    CircleObstacle,
    LidarSpec,
    PolygonObstacle,
    RobotSpec,
    SegmentObstacle,
)
from formation_env.sim.world import World

MAST = 0.05
BACKENDS = ("numba", "numpy") if lidar_kernel.AVAILABLE else ("numpy",)


def _random_world(
    seed: int, n: int, walls: bool, obstacles: bool, body_visible: bool, range_max: float = 12.0
) -> World:
    """Up to ``n`` non-overlapping robots with random headings, some straddling index 0 and some
    with their mast surface 1 um either side of ``range_max``."""
    rng = np.random.default_rng(seed)
    statics = []
    if obstacles:
        statics = [
            CircleObstacle(center=(3.2, 2.1), radius=0.35),
            SegmentObstacle(a=(-3.5, 2.5), b=(-2.0, 3.4)),
            PolygonObstacle(vertices=[(2.0, -3.0), (3.0, -3.2), (2.6, -2.2)]),
        ]
    arena = Arena(width=9.0, height=8.0) if walls else None
    world = World(RobotSpec(body_visible=body_visible), arena=arena, obstacles=statics)
    placed = 0
    for _ in range(40 * n):
        if placed == n:
            break
        if placed and rng.random() < 0.3:
            # Directly behind an existing robot (its scan's reference point, index 0), at a
            # distance that may sit just inside/outside the range limits.
            anchor = world.robot(world.names[rng.integers(placed)])
            edge = range_max + MAST
            dist = rng.choice([0.45, 0.8, 1.15, 2.0, edge - 1e-6, edge + 1e-6])
            offset = rng.choice([0.0, 1e-4, -1e-4, 0.02])
            pos = anchor.position + dist * np.array([-math.cos(anchor.heading), -math.sin(anchor.heading)])
            pos = pos + offset * np.array([math.sin(anchor.heading), -math.cos(anchor.heading)])
        else:
            pos = rng.uniform([-4.2, -3.7], [4.2, 3.7])
        if world.blocking(pos):
            continue
        heading = 0.0 if rng.random() < 0.4 else float(rng.uniform(-math.pi, math.pi))
        world.add_robot(f"nexus_{placed + 1}", pos, heading)
        placed += 1
    return world


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 50),
    walls=st.booleans(),
    obstacles=st.booleans(),
    body_visible=st.booleans(),
    rays=st.sampled_from([360, 360, 90, 7]),
    range_max=st.sampled_from([12.0, 4.0, 1.2]),
    range_min=st.sampled_from([0.15, 0.35]),
)
def test_cast_matches_pymunk_segment_queries(
    seed, n, walls, obstacles, body_visible, rays, range_max, range_min
):
    world = _random_world(seed, n, walls, obstacles, body_visible, range_max)
    spec = LidarSpec(rays=rays, range_max=range_max, range_min=range_min)
    oracle = pymunk_cast(world, spec)
    hit = np.isfinite(oracle)
    for backend in BACKENDS:
        ours = cast(world.geometry(), spec, backend=backend)
        assert ours.dtype == np.float64 and ours.shape == oracle.shape == (len(world), rays)
        np.testing.assert_array_equal(np.isfinite(ours), hit, err_msg=backend)
        assert np.max(np.abs(ours[hit] - oracle[hit]), initial=0.0) <= 1e-9, backend
        # Readings apply the same range rule to both.
        np.testing.assert_array_equal(to_readings(ours, spec), to_readings(oracle, spec))


def test_mast_ahead_hits_index_180_with_surface_distance():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (1.0, 0.0))
    scan = Lidar().scan(world.geometry())
    assert scan.dtype == np.float32 and scan.shape == (2, 360)
    row = scan[0]
    assert row[180] == pytest.approx(1.0 - MAST, abs=1e-6)
    # The mast subtends 2 asin(0.05) = 5.73 deg: rays 178..182 hit, nothing else.
    np.testing.assert_array_equal(np.flatnonzero(row), [178, 179, 180, 181, 182])
    # Off-centre rays read the chord entry point, farther than the central reading.
    expected_179 = math.cos(math.radians(1)) - math.sqrt(MAST**2 - math.sin(math.radians(1)) ** 2)
    assert row[179] == pytest.approx(expected_179, abs=1e-6)
    assert row[181] == pytest.approx(expected_179, abs=1e-6)
    # Robot 2 sees robot 1 straight behind: around index 0.
    assert scan[1, 0] == pytest.approx(1.0 - MAST, abs=1e-6)


def test_mast_behind_straddles_last_and_first_index():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (-1.0, 0.0))
    row = Lidar().scan(world.geometry())[0]
    hits = np.flatnonzero(row)
    np.testing.assert_array_equal(hits, [0, 1, 2, 358, 359])
    assert row[0] == pytest.approx(1.0 - MAST, abs=1e-6)
    assert row[359] == pytest.approx(row[1], abs=1e-7)


def test_readings_outside_range_report_no_return():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.0, 1.0))  # reading 0.95 (left, index 270)
    spec = LidarSpec(range_min=0.97, range_max=5.0, no_return=0.0)  # farthest chord hit 0.964
    assert not np.any(Lidar(spec).scan(world.geometry())[0])
    spec = LidarSpec(range_min=0.15, range_max=0.94)
    assert not np.any(Lidar(spec).scan(world.geometry())[0])
    spec = LidarSpec(range_min=0.15, range_max=0.96, no_return=-1.0)
    row = Lidar(spec).scan(world.geometry())[0]
    assert row[270] == pytest.approx(0.95, abs=1e-6) and row[0] == -1.0


def test_heading_rotates_the_scan():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0), heading=math.pi / 2)
    world.add_robot("nexus_2", (0.0, 1.0))  # straight ahead of a robot facing +y
    row = Lidar().scan(world.geometry())[0]
    assert row[180] == pytest.approx(0.95, abs=1e-6)


def test_bearings_follow_the_thesis_convention():
    b = ray_bearings(360)
    assert b[0] == -math.pi and b[90] == pytest.approx(-math.pi / 2) and b[180] == pytest.approx(0.0)
    assert b[270] == pytest.approx(math.pi / 2)


def _noise_world() -> World:
    world = World(arena=Arena(width=6.0, height=6.0))
    world.add_robot("nexus_1", (0.0, 0.0))
    return world


def test_range_noise_statistics():
    world = _noise_world()
    exact = cast(world.geometry(), LidarSpec())
    spec = LidarSpec(noise_std=0.01, noise_rel=0.02)
    rng = np.random.default_rng(1)
    samples = np.stack([to_readings(exact, spec, rng)[0] for _ in range(400)]).astype(np.float64)
    err = samples - exact[0]
    sigma = 0.01 + 0.02 * exact[0]
    z = err / sigma
    assert abs(z.mean()) < 0.02  # 144k samples: standard error 0.003
    assert z.std() == pytest.approx(1.0, abs=0.02)


def test_dropout_fraction_and_quantisation():
    world = _noise_world()
    exact = cast(world.geometry(), LidarSpec())
    rng = np.random.default_rng(2)
    spec = LidarSpec(dropout=0.25, resolution=0.05)
    samples = np.stack([to_readings(exact, spec, rng)[0] for _ in range(200)])
    lost = samples == 0.0
    assert lost.mean() == pytest.approx(0.25, abs=0.01)
    kept = samples[~lost].astype(np.float64)
    np.testing.assert_allclose(kept / 0.05, np.round(kept / 0.05), atol=1e-4)


@pytest.mark.parametrize("backend", BACKENDS)
def test_bearing_jitter_spreads_hits_and_matches_jittered_geometry(backend):
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (2.0, 0.0))
    spec = LidarSpec(bearing_std=0.01)
    lidar = Lidar(spec, backend=backend)
    rng = np.random.default_rng(3)
    jitter = 0.01 * np.random.default_rng(3).standard_normal((2, 360))
    # Same draws, same result: distances() draws the jitter first from the generator.
    d = lidar.distances(world.geometry(), rng)
    np.testing.assert_array_equal(d, cast(world.geometry(), spec, jitter, backend=backend))
    # Each jittered ray hits exactly when its perturbed direction passes within the mast.
    angles = ray_bearings(360) + jitter[0]
    perp = np.abs(2.0 * np.sin(angles))
    expected = (perp <= MAST) & (np.cos(angles) > 0)
    np.testing.assert_array_equal(np.isfinite(d[0]), expected)


def test_same_seed_same_scans_and_noise_needs_rng():
    world = _noise_world()
    spec = LidarSpec(noise_std=0.02, dropout=0.1, bearing_std=0.005)
    lidar = Lidar(spec)
    a = lidar.scan(world.geometry(), np.random.default_rng(7))
    b = lidar.scan(world.geometry(), np.random.default_rng(7))
    c = lidar.scan(world.geometry(), np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    with pytest.raises(ValueError, match="rng"):
        lidar.scan(world.geometry())


@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"rays": 0}, "rays"),
        ({"range_min": 2.0, "range_max": 1.0}, "range_min"),
        ({"dropout": 1.5}, "dropout"),
    ],
)
def test_bad_lidar_spec_names_the_field(fields, name):
    with pytest.raises(ValueError, match=name):
        LidarSpec(**fields)


def test_backend_selection(monkeypatch):
    assert resolve_backend("numpy") == "numpy"
    monkeypatch.setenv("FORMATION_ENV_LIDAR", "numpy")
    assert resolve_backend("auto") == "numpy"
    monkeypatch.delenv("FORMATION_ENV_LIDAR")
    assert resolve_backend("auto") == ("numba" if lidar_kernel.AVAILABLE else "numpy")
    with pytest.raises(ValueError, match="backend"):
        resolve_backend("cuda")


def _forbid_compiled(monkeypatch) -> None:
    """Make every compiled LIDAR entry point raise, as if numba's functions were unavailable."""

    def unavailable(*_args, **_kwargs):
        raise RuntimeError("compiled LIDAR code ran")

    for name in (
        "cast_compiled",
        "cast_many_compiled",
        "ideal_readings",
        "_compiled",
        "_compiled_worlds",
        "_compiled_worlds_parallel",
        "_ideal_readings_impl",
    ):
        monkeypatch.setattr(lidar_kernel, name, unavailable)


@pytest.mark.parametrize("select", ["argument", "environment"])
def test_numpy_backend_runs_nothing_compiled(monkeypatch, select):
    world = _random_world(3, 12, walls=True, obstacles=True, body_visible=False, range_max=4.0)
    spec = LidarSpec(range_max=4.0)  # ideal: the readings path the compiled kernel also serves
    oracle = to_readings(pymunk_cast(world, spec), spec, backend="numpy")
    _forbid_compiled(monkeypatch)
    if select == "environment":
        monkeypatch.setenv("FORMATION_ENV_LIDAR", "numpy")
    lidar = Lidar(spec, backend="numpy" if select == "argument" else "auto")
    scan = lidar.scan(world.geometry())
    assert scan.dtype == np.float32 and scan.shape == (len(world), spec.rays)
    np.testing.assert_array_equal(scan != spec.no_return, oracle != spec.no_return)
    hit = oracle != spec.no_return
    assert np.max(np.abs(scan[hit] - oracle[hit]), initial=0.0) <= 1e-6


@pytest.mark.skipif(not lidar_kernel.AVAILABLE, reason="needs numba for the compiled side")
def test_numpy_and_compiled_backends_give_identical_ideal_readings(monkeypatch):
    world = _random_world(5, 20, walls=True, obstacles=False, body_visible=True, range_max=4.0)
    spec = LidarSpec(range_max=4.0, range_min=0.3)
    distances = cast(world.geometry(), spec, backend="numpy")
    compiled = to_readings(distances, spec, backend="numba")
    _forbid_compiled(monkeypatch)
    np.testing.assert_array_equal(to_readings(distances, spec, backend="numpy"), compiled)


def _hand_worked_world() -> World:
    """nexus_1 at the origin (heading 0) in a 9 m x 8 m arena, with one obstacle of each kind on
    rays whose readings are known by hand, and nexus_2 off the axes."""
    obstacles = [
        CircleObstacle(center=(0.0, -2.0), radius=0.5),  # ray 90 (-y): 2.0 - 0.5
        SegmentObstacle(a=(-3.0, -1.0), b=(-3.0, 1.0)),  # ray 0 (-x): 3.0
        PolygonObstacle(vertices=[(2.0, 1.5), (3.0, 1.5), (3.0, 3.5), (2.0, 3.5)]),  # ray 225: 2 sqrt 2
    ]
    world = World(arena=Arena(width=9.0, height=8.0), obstacles=obstacles)
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (-1.5, 2.5), heading=0.7)
    return world


#: nexus_1's hand-worked readings (m) by ray index: walls at x = 4.5 (ray 180) and y = 4 (ray 270).
_HAND_WORKED = {0: 3.0, 90: 1.5, 180: 4.5, 225: 2.0 * math.sqrt(2.0), 270: 4.0}


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_each_kernel_matches_pymunk_ray_by_ray_with_walls_and_obstacles(backend):
    """Noise off, walls and all three obstacle kinds present: every ray of both robots agrees with
    pymunk's ``Space.segment_query_first`` (same hit/no-hit, 1e-9 m), and the rays whose
    readings are known by hand read them. The numpy kernel runs even when numba is installed."""
    if backend == "numba" and not lidar_kernel.AVAILABLE:
        pytest.skip("numba is not installed")
    world = _hand_worked_world()
    spec = LidarSpec()
    oracle = pymunk_cast(world, spec)
    ours = cast(world.geometry(), spec, backend=backend)
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(oracle))
    hit = np.isfinite(oracle)
    assert hit.sum() > 500  # the walls close every ray of both robots but those to a mast
    assert np.max(np.abs(ours[hit] - oracle[hit])) <= 1e-9
    scan = Lidar(spec, backend=backend).scan(world.geometry())
    for ray, reading in _HAND_WORKED.items():
        assert ours[0, ray] == pytest.approx(reading, abs=1e-9), ray
        assert oracle[0, ray] == pytest.approx(reading, abs=1e-9), ray
        assert scan[0, ray] == pytest.approx(reading, abs=1e-6), ray


def test_env_numpy_backend_runs_nothing_compiled_when_forced(monkeypatch):
    monkeypatch.setenv("FORMATION_ENV_LIDAR", "numpy")
    env = formation_env.parallel_env("arena_obstacles")
    assert env.lidar.backend == "numpy"
    _forbid_compiled(monkeypatch)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step({a: np.full(2, 0.1) for a in env.agents})
    assert all(np.count_nonzero(o) > 10 for o in obs.values())


def test_pymunk_backend_refuses_bearing_jitter():
    with pytest.raises(ValueError, match="bearing jitter"):
        formation_env.parallel_env("basic_4", lidar_backend="pymunk", lidar={"bearing_std": 0.01})


@pytest.mark.skipif(not lidar_kernel.AVAILABLE, reason="needs numba for the compiled side")
def test_env_numpy_and_numba_backends_give_the_same_observations_on_churn(monkeypatch):
    """Random joins and leaves, noise and bearing jitter, the thesis controller in the loop: the
    two kernels' observations agree within 1e-9 m at every step, for every agent."""
    from baselines import ThesisController

    sections = {
        "world": {"max_time": 12.0},
        "lidar": {"noise_std": 0.01, "dropout": 0.05, "bearing_std": 0.002},
        "events": [
            {
                "type": "random",
                "join_rate": 0.5,
                "leave_rate": 0.3,
                "max_joins": 3,
                "max_leaves": 2,
                "start": 1.0,
            }
        ],
    }
    traces = {}
    for backend in ("numba", "numpy"):
        if backend == "numpy":
            _forbid_compiled(monkeypatch)  # the numpy side must not borrow the compiled kernel
        env = formation_env.parallel_env("random_churn", lidar_backend=backend, **sections)
        policy = ThesisController.from_env(env)
        obs, _ = env.reset(seed=4)
        policy.reset(4)
        trace = [obs]
        while env.agents:
            obs, *_ = env.step(policy.act(obs))
            trace.append(obs)
        traces[backend] = (trace, [(e["time"], e["type"], e["agent"]) for e in env.event_log])
    (a, events_a), (b, events_b) = traces["numba"], traces["numpy"]
    assert events_a == events_b and len(events_a) >= 3
    assert len(a) == len(b) == 121
    for step_a, step_b in zip(a, b, strict=True):
        assert step_a.keys() == step_b.keys()
        for agent in step_a:
            assert np.max(np.abs(step_a[agent].astype(np.float64) - step_b[agent])) <= 1e-9, agent


@pytest.mark.parametrize(
    ("noise_std", "noise_rel"), [(0.01, 0.0), (0.0, 0.02)], ids=["absolute-only", "proportional-only"]
)
def test_each_range_noise_term_alone_has_its_sigma(noise_std, noise_rel):
    """sigma = noise_std + noise_rel * r with only one term set: the z-scores of 144k samples
    have mean 0 and standard deviation 1 (standard errors 0.003 and 0.002; bounds 0.02)."""
    world = _noise_world()
    exact = cast(world.geometry(), LidarSpec())
    spec = LidarSpec(noise_std=noise_std, noise_rel=noise_rel)
    rng = np.random.default_rng(5)
    samples = np.stack([to_readings(exact, spec, rng)[0] for _ in range(400)]).astype(np.float64)
    z = (samples - exact[0]) / (noise_std + noise_rel * exact[0])
    assert abs(z.mean()) < 0.02
    assert z.std() == pytest.approx(1.0, abs=0.02)


def test_noisy_readings_outside_the_range_limits_report_no_return():
    """A wall 0.5 m ahead and range limits [0.5, 1.0] m: with 0.05 m noise half the readings fall
    below range_min and must read no_return (-1), the others stay within the limits."""
    world = World(obstacles=[SegmentObstacle(a=(0.5, -3.0), b=(0.5, 3.0))])
    world.add_robot("nexus_1", (0.0, 0.0))
    spec = LidarSpec(noise_std=0.05, range_min=0.5, range_max=1.0, no_return=-1.0)
    rng = np.random.default_rng(6)
    ahead = np.array([to_readings(cast(world.geometry(), spec), spec, rng)[0, 180] for _ in range(400)])
    lost = ahead == -1.0
    assert 0.4 < lost.mean() < 0.6  # P(below 0.5 m) = 1/2; 400 draws: 4 standard errors
    assert ((ahead[~lost] >= 0.5) & (ahead[~lost] <= 1.0)).all()


@pytest.mark.parametrize(
    "fields", [{"noise_std": 0.01}, {"noise_rel": 0.01}, {"dropout": 0.1}, {"bearing_std": 0.01}]
)
def test_any_random_term_needs_a_generator(fields):
    world = _noise_world()
    with pytest.raises(ValueError, match=r"needs a numpy Generator \(rng\)"):
        Lidar(LidarSpec(**fields)).scan(world.geometry())


@pytest.mark.parametrize("backend", BACKENDS)
def test_bearing_jitter_is_applied_in_the_robot_frame(backend):
    """The same jitter draws give the same hits for a robot facing +y with its neighbour 1 m
    ahead as for one facing +x with its neighbour 1 m ahead."""
    spec = LidarSpec(bearing_std=0.01)
    rows = []
    for heading, other in ((0.0, (1.0, 0.0)), (math.pi / 2, (0.0, 1.0))):
        world = World()
        world.add_robot("nexus_1", (0.0, 0.0), heading=heading)
        world.add_robot("nexus_2", other, heading=heading)
        rows.append(Lidar(spec, backend=backend).distances(world.geometry(), np.random.default_rng(3))[0])
    np.testing.assert_array_equal(np.isfinite(rows[0]), np.isfinite(rows[1]))
    assert np.isfinite(rows[0]).sum() >= 3
    np.testing.assert_allclose(rows[0][np.isfinite(rows[0])], rows[1][np.isfinite(rows[1])], atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_resolution_rounds_to_the_nearest_step(backend):
    # 1.236 m at 1 cm resolution reads 1.24 m (nearest step, not truncated to 1.23 m); 0.5049 m
    # reads 0.50 m; a miss (inf) stays a miss.
    spec = LidarSpec(rays=3, resolution=0.01)
    readings = to_readings(np.array([[1.236, 0.5049, np.inf]]), spec, backend=backend)
    np.testing.assert_allclose(readings[0, :2], [1.24, 0.50], atol=1e-6)
    assert readings[0, 2] == spec.no_return
