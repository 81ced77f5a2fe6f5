"""Tests of formation_env.viz.render: frame format, pixel placement, colours, rays, walls, modes."""

import os

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import math
import subprocess
import sys

import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from formation_env.sensors.lidar import Lidar  # noqa: E402
from formation_env.sensors.scan import ray_bearings  # noqa: E402
from formation_env.sim.specs import Arena, LidarSpec  # noqa: E402
from formation_env.sim.world import World  # noqa: E402
from formation_env.viz.render import Renderer  # noqa: E402
from formation_env.viz.style import (  # noqa: E402
    AGENT_COLOR,
    BACKGROUND,
    HIT_COLOR,
    SCRIPTED_COLOR,
    UNKNOWN_EDGE_COLOR,
    WALL_COLOR,
    error_color,
)

SIZE = (400, 300)  # deliberately not square: W != H
VIEW = (-2.0, 2.0, -1.5, 1.5)  # 100 px/m in both axes for SIZE


def pixel(frame: np.ndarray, renderer: Renderer, point) -> tuple[int, int, int]:
    """RGB of the frame at world ``point`` (m)."""
    col, row = renderer.world_to_pixel(point).tolist()
    return tuple(int(v) for v in frame[row, col])


def pair_world(gap: float = 2.0) -> World:
    world = World()
    world.add_robot("nexus_1", (-gap / 2, 0.0))
    world.add_robot("nexus_2", (gap / 2, 0.0))
    return world


@pytest.fixture
def renderer():
    r = Renderer("rgb_array", size=SIZE, view=VIEW)
    yield r
    r.close()


def test_frame_shape_dtype_and_writable(renderer):
    frame = renderer.draw(pair_world())
    assert frame.shape == (SIZE[1], SIZE[0], 3)
    assert frame.dtype == np.uint8
    assert frame.flags.writeable and frame.flags.c_contiguous
    frame[:] = 0  # the caller owns the array: the next frame is unaffected
    assert renderer.draw(pair_world()).max() > 0


def test_world_to_pixel_flips_y(renderer):
    assert renderer.scale == pytest.approx(100.0)
    assert renderer.world_to_pixel((0.0, 0.0)).tolist() == [200, 150]
    assert renderer.world_to_pixel((1.0, 1.0)).tolist() == [300, 50]  # y up -> row up
    assert renderer.world_to_pixel([(-2.0, -1.5)]).tolist() == [[0, 300]]


def test_robot_body_at_expected_pixel_and_background_elsewhere(renderer):
    world = World()
    world.add_robot("nexus_1", (0.5, -0.3))
    frame = renderer.draw(world)
    # Inside the body (0.2 m) but off the mast (0.05 m), below the centre (tick points +x, label up).
    assert pixel(frame, renderer, (0.5, -0.3 - 0.12)) == AGENT_COLOR
    assert pixel(frame, renderer, (0.5 - 0.12, -0.3)) == AGENT_COLOR
    # Just outside the body, and far away (mid grid cell), is background.
    assert pixel(frame, renderer, (0.3, -0.3 - 0.25)) == BACKGROUND
    assert pixel(frame, renderer, (-1.25, -0.75)) == BACKGROUND
    assert pixel(frame, renderer, (1.25, 0.75)) == BACKGROUND


def test_scripted_robots_have_their_own_color(renderer):
    frame = renderer.draw(pair_world(), controlled={"nexus_1"})
    assert pixel(frame, renderer, (-1.0, -0.12)) == AGENT_COLOR
    assert pixel(frame, renderer, (1.0, -0.12)) == SCRIPTED_COLOR


def test_edge_color_by_error_at_midpoint(renderer):
    world = pair_world()
    green = pixel(renderer.draw(world, edges=[("nexus_1", "nexus_2", 0.0)]), renderer, (0.0, 0.0))
    red = pixel(renderer.draw(world, edges=[("nexus_1", "nexus_2", 0.3)]), renderer, (0.0, 0.0))
    assert green[1] > 150 and green[0] < 60 and green[2] < 60, green
    assert red[0] > 180 and red[1] < 60 and red[2] < 60, red
    # No edge: neither colour at the same pixel (it lies on grid lines).
    assert pixel(renderer.draw(world), renderer, (0.0, 0.0)) not in (green, red)
    assert pixel(renderer.draw(world), renderer, (0.25, 0.25)) == BACKGROUND


def test_both_directions_split_the_edge(renderer):
    world = pair_world()
    edges = [("nexus_1", "nexus_2", 0.0), ("nexus_2", "nexus_1", -0.25)]
    frame = renderer.draw(world, edges=edges)
    assert pixel(frame, renderer, (-0.5, 0.0)) == error_color(0.0)
    assert pixel(frame, renderer, (0.5, 0.0)) == error_color(0.25)


def test_edges_to_absent_robots_are_skipped(renderer):
    world = pair_world()
    plain = renderer.draw(world)
    frame = renderer.draw(world, edges=[("nexus_1", "nexus_9", 0.0)], scan_agent="nexus_9")
    np.testing.assert_array_equal(frame, plain)


def test_error_color_scale():
    assert error_color(0.0) == (0, 180, 0)
    assert error_color(0.2) == (220, 0, 0)
    assert error_color(-5.0) == error_color(5.0) == (220, 0, 0)
    mid = error_color(0.1)
    assert mid[0] > 200 and mid[1] > 180 and mid[2] < 40  # yellow
    assert error_color(math.nan) == UNKNOWN_EDGE_COLOR
    assert error_color(0.05, scale=0.1) == mid


def test_scan_agent_rays_and_hits_are_drawn():
    world = World(arena=Arena(width=3.0, height=2.6))
    world.add_robot("nexus_1", (-0.4, 0.1), heading=0.3)
    world.add_robot("nexus_2", (0.6, -0.2))
    lidar = Lidar(LidarSpec(rays=36))
    scans = lidar.scan(world.geometry())
    renderer = Renderer("rgb_array", size=SIZE, view=VIEW)
    plain = renderer.draw(world, scans=scans)  # no scan_agent: no rays
    frame = renderer.draw(world, scans=scans, scan_agent="nexus_1")
    origin = world.robot("nexus_1").position
    angles = ray_bearings(36) + 0.3
    checked = 0
    for k in np.flatnonzero(scans[0] > 0.6):
        direction = np.array([math.cos(angles[k]), math.sin(angles[k])])
        for frac in (0.5, 0.7):
            point = origin + frac * scans[0, k] * direction
            if np.linalg.norm(world.positions() - point, axis=1).min() < 0.3:
                continue  # under a robot body (bodies do not reflect rays; robots are drawn on top)
            col, row = renderer.world_to_pixel(point).tolist()
            near = np.s_[row - 1 : row + 2, col - 1 : col + 2]
            assert (frame[near] != plain[near]).any(), f"ray {k} not drawn at fraction {frac}"
            checked += 1
        end = origin + scans[0, k] * direction
        assert pixel(frame, renderer, end) == HIT_COLOR
    assert checked >= 20
    with pytest.raises(ValueError, match="scans"):
        renderer.draw(world, scans=scans[:1], scan_agent="nexus_1")


def test_arena_walls_at_the_border():
    world = World(arena=Arena(width=4.0, height=3.0, center=(1.0, -1.0)))
    world.add_robot("nexus_1", (1.0, -1.0))
    renderer = Renderer("rgb_array", size=(320, 240))
    frame = renderer.draw(world)
    for wall_mid in [(-1.0, -1.0), (3.0, -1.0), (1.0, -2.5), (1.0, 0.5)]:
        assert pixel(frame, renderer, wall_mid) == WALL_COLOR, wall_mid
    # The arena fills most of the frame: the walls are near its border.
    left, top = renderer.world_to_pixel((-1.0, 0.5)).tolist()
    right, bottom = renderer.world_to_pixel((3.0, -2.5)).tolist()
    assert 0 < left < 0.15 * 320 and 0.85 * 320 < right < 320
    assert 0 < top < 0.15 * 240 and 0.85 * 240 < bottom < 240
    assert pixel(frame, renderer, (0.0, -1.5)) != WALL_COLOR


def test_auto_view_fits_robots_grows_only_and_resets():
    world = World()
    for k, pos in enumerate([(0.0, 0.0), (3.0, 1.0), (1.0, -2.0)]):
        world.add_robot(f"nexus_{k + 1}", pos)
    renderer = Renderer("rgb_array", size=(400, 400))
    frame = renderer.draw(world)
    first = renderer.view
    for name, (x, y) in zip(world.names, world.positions(), strict=True):
        assert pixel(frame, renderer, (x, y - 0.12)) == AGENT_COLOR, name
    world.robot("nexus_2").body.position = (2.5, 0.5)  # moves inwards: view unchanged
    renderer.draw(world)
    assert renderer.view == first
    world.robot("nexus_2").body.position = (9.0, 1.0)  # leaves: view grows to keep it
    frame = renderer.draw(world)
    grown = renderer.view
    assert grown[1] > 9.2 and grown[0] <= first[0] and grown[2] <= first[2] and grown[3] >= first[3]
    assert pixel(frame, renderer, (9.0, 0.85)) == AGENT_COLOR
    renderer.reset_view()
    renderer.draw(world)
    assert renderer.view != grown


def test_text_time_and_events_change_the_frame(renderer):
    world = pair_world()
    a = renderer.draw(world, time=1.0)
    b = renderer.draw(world, time=12.3)
    assert (a[:40, :120] != b[:40, :120]).any()
    c = renderer.draw(world, time=1.0, events=["spawn nexus_2"], title="basic_4")
    assert (a[-40:, :150] != c[-40:, :150]).any()  # events, bottom left
    assert (a[:20, :120] != c[:20, :120]).any()  # title, top left


def test_rgb_array_opens_no_window(renderer):
    renderer.draw(pair_world(), edges=[("nexus_1", "nexus_2", 0.1)])
    assert pygame.display.get_surface() is None


def test_human_mode_runs_headless_and_returns_none():
    renderer = Renderer("human", size=(160, 120), fps=0)
    try:
        assert renderer.draw(pair_world(), title="human") is None
        assert pygame.display.get_surface() is not None
        assert renderer.draw(pair_world()) is None
    finally:
        renderer.close()
    assert pygame.display.get_surface() is None
    renderer.close()  # idempotent


def test_invalid_arguments():
    with pytest.raises(ValueError, match="mode"):
        Renderer("ansi")
    with pytest.raises(ValueError, match="size"):
        Renderer("rgb_array", size=(0, 10))
    with pytest.raises(ValueError, match="view"):
        Renderer("rgb_array", view=(1.0, -1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="fps"):
        Renderer("rgb_array", fps=-1)


def test_importing_the_module_does_not_import_pygame():
    code = "import sys, formation_env.viz.render; assert 'pygame' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_env_frame_after_a_step_draws_each_true_edge_between_its_robots():
    import formation_env

    env = formation_env.parallel_env("basic_4", render_mode="rgb_array")
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    frame = env.render()
    to_pixel = env._renderer.world_to_pixel
    clear_m = env.config.robot.body_radius + 0.05
    positions = np.array([infos[a]["position"] for a in infos])
    pairs = {tuple(sorted((a, b))) for a in infos for b in infos[a]["neighbors"]}
    assert len(pairs) >= 3
    for a, b in sorted(pairs):
        # The line is coloured by one of the two robots' own (ground-truth) errors of the edge.
        colors = {
            error_color(infos[a]["neighbors"][b]["error"]),
            error_color(infos[b]["neighbors"][a]["error"]),
        }
        p, q = infos[a]["position"], infos[b]["position"]
        found = 0
        for frac in np.linspace(0.3, 0.7, 9):
            point = p + frac * (q - p)
            if np.linalg.norm(positions - point, axis=1).min() < clear_m:
                continue  # under a robot body
            col, row = to_pixel(point).tolist()
            near = frame[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3)
            found += any(tuple(int(v) for v in rgb) in colors for rgb in near)
        assert found >= 3, (a, b)
    env.close()


def _body_pixels(env, frame) -> dict[str, tuple[int, int, int]]:
    """Colour of each robot's body 0.12 m below its centre (off the mast and the +x tick)."""
    out = {}
    for name, (x, y) in zip(env.world.names, env.world.positions(), strict=True):
        col, row = env._renderer.world_to_pixel((x, y - 0.12)).tolist()
        out[name] = tuple(int(v) for v in frame[row, col])
    return out


def test_env_render_after_truncation_still_draws_agents_as_agents():
    import formation_env

    exit_early = [{"type": "exit", "time": 0.5, "name": "nexus_2", "speed": 0.4, "timeout": 30.0}]
    env = formation_env.parallel_env(
        "extraction", render_mode="rgb_array", world={"max_time": 1.0}, events=exit_early
    )
    env.reset(seed=0)
    before = _body_pixels(env, env.render())
    assert set(before.values()) == {AGENT_COLOR}
    truncations = {}
    while env.agents:
        _, _, _, truncations, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert truncations and all(truncations.values()) and env.agents == []
    after = _body_pixels(env, env.render())
    # Robots that were agents in the last step are still agents; the exiting one is scripted.
    assert after == {
        "nexus_1": AGENT_COLOR,
        "nexus_2": SCRIPTED_COLOR,
        "nexus_3": AGENT_COLOR,
        "nexus_4": AGENT_COLOR,
    }


# ---------------------------------------------------------------- env.render(): what the frame shows
# Colours as documented in formation_env/viz/style.py (literal here, so that a changed constant
# shows): robot body, mast dot, scripted body, obstacle fill, wall line, ray, return, and the
# edge ramp's two ends (|e| = 0 green, |e| >= 0.2 m red).
DOC_BODY, DOC_MAST, DOC_SCRIPTED = (66, 133, 244), (25, 25, 25), (255, 152, 0)
DOC_OBSTACLE, DOC_WALL, DOC_RAY, DOC_HIT = (160, 160, 160), (60, 60, 60), (200, 185, 240), (120, 40, 200)
DOC_GREEN, DOC_RED = (0, 180, 0), (220, 0, 0)

SCENE = {
    "name": "scene",
    "agents": [
        {"name": "nexus_1", "position": [0.0, 0.0]},
        {"name": "nexus_2", "position": [1.15, 0.0]},  # e = 1.15 - 0.05 - 0.8 = 0.3 m: red edge
        {"name": "nexus_3", "position": [0.0, -2.0]},  # 2 m below nexus_1: no edge
        {"name": "nexus_4", "position": [0.85, -2.0]},  # e = 0 with nexus_3: green edge
    ],
    "world": {
        "obstacles": [
            {"type": "circle", "center": [2.5, 1.5], "radius": 0.4},
            {"type": "polygon", "vertices": [[-2.5, 0.5], [-1.5, 0.5], [-1.5, 1.5], [-2.5, 1.5]]},
            {"type": "segment", "a": [-2.5, -1.0], "b": [-1.5, -1.0]},
        ]
    },
}


def _env_frame(rays_of=None, events=()):
    """(env, frame, pixel) after reset; ``pixel(point)`` is the RGB at world ``point`` (m)."""
    import formation_env

    env = formation_env.parallel_env(
        {**SCENE, "events": list(events)}, render_mode="rgb_array", render_rays_of=rays_of
    )
    env.reset(seed=0)
    frame = env.render()
    to_pixel = env._renderer.world_to_pixel

    def at(point, frame=frame):
        col, row = to_pixel(point).tolist()
        return tuple(int(v) for v in frame[row, col])

    def near(point, frame=frame):
        col, row = to_pixel(point).tolist()
        return {
            tuple(int(v) for v in rgb) for rgb in frame[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3)
        }

    return env, frame, at, near


def test_env_frame_shows_obstacles_robots_and_true_edges_in_their_colors():
    env, frame, at, _ = _env_frame()
    assert at((2.5, 1.5)) == DOC_OBSTACLE and at((2.5, 1.8)) == DOC_OBSTACLE  # circle, inside
    assert at((2.5, 2.05)) not in (DOC_OBSTACLE, DOC_WALL)  # just outside its radius
    assert at((-2.0, 1.0)) == DOC_OBSTACLE  # polygon
    assert at((-2.0, -1.0)) == DOC_WALL  # segment
    for x, y in ((0.0, 0.0), (1.15, 0.0), (0.0, -2.0), (0.85, -2.0)):
        assert at((x, y)) == DOC_MAST  # the mast dot at the centre
        assert at((x, y - 0.12)) == DOC_BODY and at((x - 0.12, y)) == DOC_BODY  # body, off the mast
    # Edges run between the bodies: nexus_1-nexus_2 at y = 0, nexus_3-nexus_4 at y = -2.
    for x in (0.3, 0.575, 0.85):
        assert at((x, 0.0)) == DOC_RED, x
    assert at((0.425, -2.0)) == DOC_GREEN
    # No edge between nexus_1 and nexus_3 (2 m apart) nor nexus_2 and nexus_4.
    edge_colors = {DOC_RED, DOC_GREEN}
    assert at((0.0, -1.0)) not in edge_colors and at((1.0, -1.0)) not in edge_colors
    assert not np.all(frame == DOC_RAY, axis=2).any() and not np.all(frame == DOC_HIT, axis=2).any()
    env.close()


def test_env_frame_draws_the_rays_of_render_rays_of_only():
    # nexus_3's ray straight up (+y) returns from nexus_1's mast at (0, -0.05); nexus_1's ray
    # straight down returns from nexus_3's mast at (0, -1.95); nexus_1's rays towards the
    # circle obstacle cross (1.0, 0.6), where none of nexus_3's rays go.
    _, _, at, near = _env_frame("nexus_3")
    assert at((0.0, -0.05)) == DOC_HIT
    assert DOC_RAY in near((0.0, -1.0))
    assert at((0.0, -1.95)) != DOC_HIT  # nexus_1's return: nexus_1's rays are not drawn
    assert DOC_RAY not in near((1.0, 0.6))
    _, _, at, near = _env_frame("nexus_1")
    assert at((0.0, -1.95)) == DOC_HIT and DOC_RAY in near((1.0, 0.6))
    assert at((0.0, -0.05)) != DOC_HIT


def test_env_frame_draws_a_scripted_robot_in_its_own_color():
    env, _, _, _ = _env_frame(events=[{"type": "exit", "time": 0.1, "name": "nexus_4", "speed": 0.4}])
    env.step({})
    assert "nexus_4" in env.world and "nexus_4" not in env.agents  # exiting: scripted
    frame = env.render()
    to_pixel = env._renderer.world_to_pixel
    for name, color in (("nexus_4", DOC_SCRIPTED), ("nexus_3", DOC_BODY)):
        x, y = env.world.robot(name).position
        col, row = to_pixel((x, y - 0.12)).tolist()
        assert tuple(int(v) for v in frame[row, col]) == color, name
    env.close()
