"""Physics of the Nexus world: bounded-force velocity tracking, contacts, walls, bad input."""

from __future__ import annotations

import math
import re

import numpy as np
import pymunk
import pytest

import formation_env
from formation_env.sensors.lidar import pymunk_cast
from formation_env.sim.specs import (
    Arena,
    CircleObstacle,
    LidarSpec,
    PolygonObstacle,
    RobotSpec,
    SegmentObstacle,
)
from formation_env.sim.world import World, lattice_world


def test_commanded_velocity_is_reached_at_the_force_bound():
    spec = RobotSpec(mass=6.0, max_accel=2.0)  # 12 N: 0.2 m/s takes 0.1 s
    world = World(spec, control_dt=0.02, physics_substeps=4)
    world.add_robot("nexus_1", (0.0, 0.0))
    world.set_command("nexus_1", (0.2, 0.0))
    speeds = []
    for _ in range(10):
        world.step()
        speeds.append(world.velocities()[0, 0])
    # Linear ramp at F/m = 2 m/s^2 until the command is met, then held.
    np.testing.assert_allclose(speeds[:4], [0.04, 0.08, 0.12, 0.16], atol=2e-3)
    assert speeds[4] == pytest.approx(0.2, abs=2e-3)
    np.testing.assert_allclose(speeds[5:], 0.2, atol=1e-6)
    assert world.positions()[0, 1] == 0.0
    assert world.time == pytest.approx(0.2)


def test_force_bound_from_max_force():
    world = World(RobotSpec(mass=2.0, max_force=1.0), control_dt=0.1, physics_substeps=10)
    world.add_robot("nexus_1", (0.0, 0.0))
    world.set_command("nexus_1", (0.0, -0.5))
    world.step()
    assert world.velocities()[0, 1] == pytest.approx(-0.05, abs=1e-3)  # 0.5 m/s^2 for 0.1 s


def test_robots_driven_into_each_other_do_not_overlap():
    world = World()
    world.add_robot("nexus_1", (-0.5, 0.0))
    world.add_robot("nexus_2", (0.5, 0.0))
    min_gap = np.inf
    for _ in range(60):
        world.set_command("nexus_1", (0.6, 0.0))
        world.set_command("nexus_2", (-0.6, 0.0))
        world.step()
        p = world.positions()
        min_gap = min(min_gap, np.linalg.norm(p[0] - p[1]) - 0.4)
    assert min_gap > -0.003  # at most a few mm of interpenetration
    assert min_gap < 0.01  # and they did meet
    assert all(world.in_contact().values())


def test_robot_pushes_a_resting_robot():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.5, 0.0))
    for _ in range(30):
        world.set_command("nexus_1", (0.3, 0.0))
        world.step()
    assert world.positions()[1, 0] > 0.6  # pushed along, not passed through


def test_robot_driven_into_a_wall_stops():
    world = World(arena=Arena(width=2.0, height=2.0))
    world.add_robot("nexus_1", (0.0, 0.0))
    for _ in range(80):
        world.set_command("nexus_1", (0.6, 0.0))
        world.step()
    x = world.positions()[0, 0]
    assert abs(x - (1.0 - 0.2)) <= 0.003  # against the wall, within a few mm
    assert abs(world.velocities()[0, 0]) < 0.05
    assert world.in_contact()["nexus_1"]


def test_add_and_remove_while_running():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.set_command("nexus_1", (0.1, 0.0))
    world.step()
    world.add_robot("nexus_2", (2.0, 0.0))
    world.step()
    world.remove_robot("nexus_1")
    world.step()
    assert world.names == ["nexus_2"] and len(world.space.bodies) == 2  # body + control body
    world.add_robot("nexus_3", (0.0, 0.0))
    assert world.names == ["nexus_2", "nexus_3"]


@pytest.mark.parametrize(
    ("position", "match"),
    [((0.3, 0.0), "nexus_1"), ((3.0, 0.0), "obstacle"), ((-2.9, 0.0), "wall"), ((0.0, 2.1), "obstacle")],
)
def test_overlapping_placement_names_what_it_hits(position, match):
    world = World(
        arena=Arena(width=6.0, height=6.0),
        obstacles=[
            CircleObstacle(center=(3.0, 0.0), radius=0.5),
            PolygonObstacle(vertices=[(-1.0, 2.0), (1.0, 2.0), (0.0, 2.5)]),
        ],
    )
    world.add_robot("nexus_1", (0.0, 0.0))
    with pytest.raises(ValueError, match=match):
        world.add_robot("nexus_2", position)
    assert world.names == ["nexus_1"]


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (1.0,)])
def test_non_finite_pose_or_command_is_refused(bad):
    world = World()
    with pytest.raises(ValueError, match="nexus_1"):
        world.add_robot("nexus_1", bad)
    world.add_robot("nexus_1", (0.0, 0.0))
    with pytest.raises(ValueError, match="nexus_1"):
        world.set_command("nexus_1", bad)
    with pytest.raises(ValueError, match="heading"):
        world.add_robot("nexus_2", (1.0, 1.0), heading=math.nan)
    np.testing.assert_array_equal(world.robot("nexus_1").command, [0.0, 0.0])


def test_duplicate_name_and_bad_specs():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    with pytest.raises(ValueError, match="nexus_1"):
        world.add_robot("nexus_1", (5.0, 0.0))
    with pytest.raises(ValueError, match="body_radius"):
        RobotSpec(body_radius=0.0)
    with pytest.raises(ValueError, match="mast_radius"):
        RobotSpec(mast_radius=-0.1)
    with pytest.raises(ValueError, match="control_dt"):
        World(control_dt=0.0)
    with pytest.raises(ValueError, match="physics_substeps"):
        World(physics_substeps=0)


@pytest.mark.parametrize("n", [5, 40])  # 40: at and above 32 commands go in one pymunk.batch write
def test_set_commands_drives_each_named_robot_and_no_other(n):
    world = lattice_world(n)
    names = world.names
    chosen = names[::-1][: max(n - 5, 3)]  # reversed, a subset: rows are looked up by name
    commands = np.array([[0.01 * (k % 7) - 0.03, 0.02 - 0.005 * (k % 5)] for k in range(len(chosen))])
    start = world.positions().copy()
    world.set_commands(chosen, commands)
    for _ in range(10):  # 1 s: at 2 m/s^2 every command (< 0.05 m/s) is reached after 0.03 s
        world.step()
    velocity = dict(zip(names, world.velocities(), strict=True))
    for name, command in zip(chosen, commands, strict=True):
        np.testing.assert_allclose(velocity[name], command, atol=1e-9, err_msg=name)
        np.testing.assert_array_equal(world.robot(name).command, command, err_msg=name)
    for name in set(names) - set(chosen):
        np.testing.assert_array_equal(velocity[name], 0.0, err_msg=name)
    moved = dict(zip(names, world.positions() - start, strict=True))
    # 1 s at the command, less the ramp: 0.03 s at half speed (0.015 s of the command).
    for name, command in zip(chosen, commands, strict=True):
        np.testing.assert_allclose(moved[name], command * (1.0 - 0.0125), atol=2e-3, err_msg=name)


def test_a_removed_robot_neither_collides_nor_reflects_rays():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (1.0, 0.0))
    spec = LidarSpec()
    assert np.isfinite(pymunk_cast(world, spec)[0, 180])  # nexus_2's mast straight ahead
    world.remove_robot("nexus_2")
    assert "nexus_2" not in world and world.names == ["nexus_1"]
    assert not np.isfinite(pymunk_cast(world, spec)[0, 180])  # pymunk's own query: mast gone
    world.set_command("nexus_1", (0.3, 0.0))
    for _ in range(50):  # 5 s at 0.3 m/s: through where nexus_2's body was
        world.step()
        assert not world.in_contact()["nexus_1"]
    assert world.positions()[0, 0] > 1.2  # past its centre; bodies would have met at 0.6


def test_the_env_builds_its_world_from_the_config():
    """Control period, robot spec, arena and obstacles of the config, each visible by hand:
    one 0.05 s step at a 1 m/s^2 force bound (2 N on 2 kg) reaches 0.05 m/s; pymunk's body circle
    has the config's radius; ray 180 reads the obstacle disc at 2.0 - 0.3 m, ray 0 the wall at 4 m."""
    env = formation_env.parallel_env(
        {
            "name": "built",
            "world": {
                "control_dt": 0.05,
                "max_time": 1.0,
                "arena": {"width": 8.0, "height": 8.0},
                "obstacles": [{"type": "circle", "center": [2.0, 0.0], "radius": 0.3}],
            },
            "robot": {"mass": 2.0, "max_accel": 1.0, "body_radius": 0.25},
            "agents": [
                {"name": "nexus_1", "position": [0.0, 0.0]},
                {"name": "nexus_2", "position": [0.0, 1.5]},
            ],
        }
    )
    env.reset(seed=0)
    obs, *_ = env.step({"nexus_1": (0.3, 0.0)})
    assert env.time == pytest.approx(0.05)
    assert env.world.velocities()[0, 0] == pytest.approx(0.05, abs=2e-3)
    assert env.world.robot("nexus_1").body_shape.radius == 0.25
    assert obs["nexus_1"][180] == pytest.approx(1.7, abs=5e-3)  # it moved ~1 mm towards it
    assert obs["nexus_1"][0] == pytest.approx(4.0, abs=5e-3)


def test_direct_chipmunk_step_and_commands_equal_pymunks_public_api(monkeypatch):
    """World.step/set_commands call Chipmunk directly when nothing is queued; the result must
    be the public ``Space.step`` / ``Body.velocity`` path's, bit for bit (robots colliding)."""
    import formation_env.sim.world as world_module

    rng = np.random.default_rng(3)
    commands = rng.normal(0.0, 0.5, (40, 7, 2))

    def run() -> np.ndarray:
        world = world_module.lattice_world(7, spacing=0.45)
        trace = []
        for c in commands:
            world.set_commands(world.names, c)
            world.step()
            trace.append(np.concatenate([world.positions(), world.velocities()]))
        assert any(world.in_contact().values())
        return np.array(trace)

    direct = run()
    monkeypatch.setattr(world_module, "_chipmunk", None)
    public = run()
    assert np.array_equal(direct, public)


# ---------------------------------------------------------------- construction, read back from pymunk
def _static_shapes(world):
    return [s for s in world.space.shapes if s.body is world.space.static_body]


def test_a_default_world_is_an_empty_gravity_free_space_at_time_zero():
    world = World()
    assert world.robot_spec == RobotSpec()
    assert world.control_dt == 0.1 and world.physics_substeps == 5
    assert type(world.control_dt) is float and type(world.physics_substeps) is int
    assert world.time == 0.0 and world.steps == 0
    assert world.names == [] and len(world) == 0 and world.arena is None and world.obstacles == []
    assert tuple(world.space.gravity) == (0.0, 0.0)
    assert world.space.iterations == 20
    # metres, not pixels: overlap allowed well under 1 mm, 30 % of it left per 1/60 s
    assert world.space.collision_slop == pytest.approx(2e-4)
    assert world.space.collision_bias == pytest.approx(0.7**60)
    assert len(world.space.shapes) == len(world.space.bodies) == 0
    g = world.geometry()
    assert g.segment_a.shape == g.segment_b.shape == (0, 2) and g.circle_radii.shape == (0,)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"control_dt": 0.0}, "control_dt: must be a positive finite number of seconds, got 0.0"),
        ({"control_dt": -0.1}, "control_dt: must be a positive finite number of seconds, got -0.1"),
        ({"control_dt": math.nan}, "control_dt: must be a positive finite number of seconds, got nan"),
        ({"control_dt": math.inf}, "control_dt: must be a positive finite number of seconds, got inf"),
        ({"physics_substeps": 0}, "physics_substeps: must be an integer >= 1, got 0"),
        ({"physics_substeps": -3}, "physics_substeps: must be an integer >= 1, got -3"),
        ({"physics_substeps": 2.5}, "physics_substeps: must be an integer >= 1, got 2.5"),
    ],
)
def test_bad_timing_is_refused_with_the_field_and_value(kwargs, message):
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        World(**kwargs)


def test_the_smallest_valid_timing_is_accepted_and_integral_floats_become_ints():
    world = World(control_dt=1e-6, physics_substeps=1.0)
    assert world.control_dt == 1e-6 and world.physics_substeps == 1
    assert type(world.physics_substeps) is int
    world.add_robot("nexus_1", (0.0, 0.0))
    world.step()
    assert world.steps == 1 and world.time == pytest.approx(1e-6)


def test_arena_walls_and_obstacles_are_static_pymunk_shapes_seen_by_bodies_and_rays():
    spec = RobotSpec(friction=0.7)
    arena = Arena(width=4.0, height=2.0, center=(1.0, -1.0))
    obstacles = [
        CircleObstacle(center=(2.0, -1.5), radius=0.25),
        SegmentObstacle(a=(-0.5, -1.8), b=(0.5, -1.8)),
        PolygonObstacle(vertices=[(0.0, -0.5), (0.5, -0.5), (0.25, -0.1)]),
    ]
    world = World(spec, arena=arena, obstacles=obstacles)
    assert world.arena is arena and world.obstacles == obstacles
    assert world.obstacles is not obstacles  # its own list
    shapes = _static_shapes(world)
    segments = [s for s in shapes if isinstance(s, pymunk.Segment)]
    circles = [s for s in shapes if isinstance(s, pymunk.Circle)]
    polys = [s for s in shapes if isinstance(s, pymunk.Poly)]
    assert len(segments) == 5 and len(circles) == 1 and len(polys) == 1 and len(shapes) == 7
    walls = {(tuple(s.a), tuple(s.b)) for s in segments}
    assert walls == {
        ((-1.0, -2.0), (3.0, -2.0)),
        ((3.0, -2.0), (3.0, 0.0)),
        ((3.0, 0.0), (-1.0, 0.0)),
        ((-1.0, 0.0), (-1.0, -2.0)),
        ((-0.5, -1.8), (0.5, -1.8)),
    }
    assert all(s.radius == 0.0 for s in segments)
    assert circles[0].radius == 0.25 and tuple(circles[0].offset) == (2.0, -1.5)
    assert sorted(map(tuple, polys[0].get_vertices())) == [(0.0, -0.5), (0.25, -0.1), (0.5, -0.5)]
    for s in shapes:
        assert s.friction == 0.7
        assert s.filter.categories == 0b0100  # static
        assert s.filter.mask == 0b0001 | 0b1000  # bodies and LIDAR queries, never masts
    # the LIDAR's flat view: 4 walls, the segment, then the polygon's 3 edges, and the disc
    g = World(spec, arena=arena, obstacles=obstacles).geometry()
    assert g.segment_a.dtype == g.segment_b.dtype == np.float64
    assert g.segment_a.tolist() == [
        [-1.0, -2.0], [3.0, -2.0], [3.0, 0.0], [-1.0, 0.0], [-0.5, -1.8],
        [0.0, -0.5], [0.5, -0.5], [0.25, -0.1],
    ]  # fmt: skip
    assert g.segment_b.tolist() == [
        [3.0, -2.0], [3.0, 0.0], [-1.0, 0.0], [-1.0, -2.0], [0.5, -1.8],
        [0.5, -0.5], [0.25, -0.1], [0.0, -0.5],
    ]  # fmt: skip
    assert g.circle_centers.tolist() == [[2.0, -1.5]] and g.circle_radii.tolist() == [0.25]
    assert g.circle_owner.tolist() == [-1]
    # and a body collides with them: pymunk's own point query from a robot's body filter
    world.add_robot("nexus_1", (1.0, -1.0))
    body_filter = world.robot("nexus_1").body_shape.filter
    for point in [(2.0, -1.5), (0.0, -1.8), (0.25, -0.3), (3.0, -1.0)]:
        hits = world.space.point_query(point, 0.01, body_filter)
        assert any(h.shape.body is world.space.static_body for h in hits), point


# ---------------------------------------------------------------- add_robot, read back from pymunk
def test_an_added_robot_is_a_rotation_locked_body_tracking_a_kinematic_control_body():
    spec = RobotSpec(body_radius=0.3, mast_radius=0.07, mass=4.0, max_accel=1.5, friction=0.4)
    world = World(spec)
    robot = world.add_robot("nexus_1", [1.5, -2.0], heading=0.25)
    assert robot is world.robot("nexus_1") and world.names == ["nexus_1"]
    assert robot.name == "nexus_1" and robot.heading == 0.25 and robot.group == 1
    body, control = robot.body, robot.control
    assert body.body_type == pymunk.Body.DYNAMIC and body.mass == 4.0 and body.moment == math.inf
    assert tuple(body.position) == (1.5, -2.0) and body.angle == 0.25
    assert tuple(body.velocity) == (0.0, 0.0)
    assert control.body_type == pymunk.Body.KINEMATIC and tuple(control.position) == (1.5, -2.0)
    assert tuple(control.velocity) == (0.0, 0.0)
    assert robot.command.tolist() == [0.0, 0.0]
    # two circles centred on the body
    assert robot.body_shape.body is body and robot.mast_shape.body is body
    assert robot.body_shape.radius == 0.3 and robot.mast_shape.radius == 0.07
    assert tuple(robot.body_shape.offset) == tuple(robot.mast_shape.offset) == (0.0, 0.0)
    assert robot.body_shape.friction == 0.4 and robot.body_shape.elasticity == 0.0
    bf, mf = robot.body_shape.filter, robot.mast_shape.filter
    assert (bf.group, bf.categories, bf.mask) == (1, 0b0001, 0b0001 | 0b0100 | 0b1000)
    assert (mf.group, mf.categories, mf.mask) == (1, 0b0010, 0b1000)
    joint = robot.joint
    assert isinstance(joint, pymunk.PivotJoint) and joint.a is control and joint.b is body
    assert tuple(joint.anchor_a) == tuple(joint.anchor_b) == (0.0, 0.0)
    assert joint.max_bias == 0.0 and joint.max_force == pytest.approx(6.0)  # 4 kg * 1.5 m/s^2
    for thing in (body, control, robot.body_shape, robot.mast_shape):
        assert thing.space is world.space
    assert list(world.space.constraints) == [joint]
    assert set(world.space.bodies) == {body, control}
    # a second robot gets the next group, and appears in every array at once
    second = world.add_robot("nexus_2", (4.0, 0.0))
    assert second.group == 2 and second.heading == 0.0 and type(second.heading) is float
    assert world.positions().tolist() == [[1.5, -2.0], [4.0, 0.0]]
    assert world.geometry().headings.tolist() == [0.25, 0.0]


def test_add_robot_refusals_name_the_robot_and_the_problem():
    world = World(arena=Arena(width=6.0, height=6.0))
    world.add_robot("nexus_1", (0.0, 0.0))
    cases = [
        (("nexus_1", (5.0, 0.0)), {}, "robot 'nexus_1' is already in the world"),
        (("nexus_2", (math.nan, 0.0)), {}, "robot 'nexus_2' position: must be finite, got [nan, 0.0]"),
        (
            ("nexus_2", (1.0, 2.0, 3.0)),
            {},
            "robot 'nexus_2' position: expected a pair (x, y), got shape (3,)",
        ),
        (("nexus_2", (1.0, 1.0)), {"heading": math.inf}, "robot 'nexus_2' heading: must be finite, got inf"),
        (
            ("nexus_2", (0.3, 0.0)),
            {},
            "robot 'nexus_2' at (0.3, 0.0) overlaps nexus_1 (body_radius 0.2 m)",
        ),
        (
            ("nexus_2", (-2.9, 0.1)),
            {},
            "robot 'nexus_2' at (-2.9, 0.1) overlaps wall (body_radius 0.2 m)",
        ),
    ]
    for args, kwargs, message in cases:
        with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
            world.add_robot(*args, **kwargs)
    assert world.names == ["nexus_1"] and len(world.space.bodies) == 2
    # a refused robot takes no group: the next one is still the second
    assert world.add_robot("nexus_2", (1.0, 1.0)).group == 2


def test_a_body_touching_another_exactly_is_placed():
    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.4, 0.0))  # 2 * 0.2 m apart: touching, not overlapping
    assert world.names == ["nexus_1", "nexus_2"]


# ---------------------------------------------------------------- set_commands, read back from pymunk
@pytest.mark.parametrize("n", [3, 31, 32, 40])  # below 32 per-body writes, from 32 one batch write
@pytest.mark.parametrize("which", ["all", "subset"])
def test_set_commands_writes_each_control_body_and_keeps_its_own_copy(n, which):
    world = lattice_world(n)
    names = world.names if which == "all" else world.names[::-2]
    given = [[0.01 * k, -0.02 * k] for k in range(len(names))]
    commands = np.array(given, dtype=np.float32).ravel()  # flat and float32: read as (len, 2) float64
    world.set_commands(names, commands)
    commands[:] = 9.0  # the caller's array is not the world's
    others = set(world.names) - set(names)
    for name, pair in zip(names, given, strict=True):
        robot = world.robot(name)
        expected = [float(np.float32(v)) for v in pair]
        assert tuple(robot.control.velocity) == pytest.approx(expected, abs=0.0), name
        assert robot.command.dtype == np.float64 and robot.command.tolist() == expected, name
        assert tuple(robot.body.velocity) == (0.0, 0.0)  # the body follows only when stepped
    for name in others:
        assert tuple(world.robot(name).control.velocity) == (0.0, 0.0), name
        assert world.robot(name).command.tolist() == [0.0, 0.0], name
    world.set_commands(list(names), [[0.1, 0.2]] * len(names))  # a list of pairs, a second time
    for name in names:
        assert world.robot(name).command.tolist() == [0.1, 0.2]
        assert tuple(world.robot(name).control.velocity) == (0.1, 0.2)


@pytest.mark.parametrize("n", [3, 40])
def test_set_commands_refuses_a_non_finite_velocity_naming_the_first_bad_robot(n):
    world = lattice_world(n)
    names = world.names
    velocities = np.full((n, 2), 0.1)
    velocities[1] = (0.3, math.inf)
    velocities[2] = (math.nan, 0.0)
    with pytest.raises(
        ValueError, match="^" + re.escape("robot 'nexus_2' command: must be finite, got [0.3, inf]") + "$"
    ):
        world.set_commands(names, velocities)
    velocities[1] = 0.1
    with pytest.raises(
        ValueError, match="^" + re.escape("robot 'nexus_3' command: must be finite, got [nan, 0.0]") + "$"
    ):
        world.set_commands(names, velocities)
    # nothing was written
    assert all(tuple(world.robot(m).control.velocity) == (0.0, 0.0) for m in names)
    assert all(world.robot(m).command.tolist() == [0.0, 0.0] for m in names)
    with pytest.raises(KeyError, match="nexus_99"):
        world.set_commands(["nexus_99"] * n, np.zeros((n, 2)))


def test_set_commands_accepts_huge_finite_velocities_and_no_robot_at_all():
    world = lattice_world(2)
    world.set_commands([], np.zeros((0, 2)))
    world.set_commands(world.names, [[1e308, 1e308], [-1e308, 1e308]])  # their sum overflows
    assert world.robot("nexus_1").command.tolist() == [1e308, 1e308]
    assert tuple(world.robot("nexus_2").control.velocity) == (-1e308, 1e308)
