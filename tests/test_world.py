"""Physics of the Nexus world: bounded-force velocity tracking, contacts, walls, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env
from formation_env.sensors.lidar import pymunk_cast
from formation_env.sim.specs import Arena, CircleObstacle, LidarSpec, PolygonObstacle, RobotSpec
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
