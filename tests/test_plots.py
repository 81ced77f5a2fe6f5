"""Figures (formation_env.viz.plots, viz.trajectories) and replays (viz.animation) of synthetic recordings."""

from __future__ import annotations

import math
import os
import stat
import subprocess
import sys
import textwrap
import threading

import imageio.v3 as iio
import numpy as np
import pytest

from formation_env.analysis.recording import AgentRow, Recording, RecordingBuilder
from formation_env.viz import animation, plots, trajectories

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAST = 0.05
META = {
    "config": "synthetic",
    "policy": "scripted",
    "mast_radius": MAST,
    "body_radius": 0.2,
    "neighbor_range": 1.2,
    "control_dt": 0.1,
}
DT = 0.1
T_END = 6.0
SIDE = 0.85  # centre distance = desired 0.8 + mast 0.05


def _triangle() -> dict[str, np.ndarray]:
    return {
        "nexus_1": np.array([0.0, 0.0]),
        "nexus_2": np.array([SIDE, 0.0]),
        "nexus_3": np.array([SIDE / 2, SIDE * math.sqrt(3) / 2]),
    }


def make_recording() -> Recording:
    """Triangle 1-2-3; nexus_4 spawns at 2 s (scripted approach), joins at 3 s; nexus_2 exits at
    4 s (scripted) and is removed at 5 s. nexus_3 reports nothing between 1.0 and 1.4 s."""
    b = RecordingBuilder(meta=META)
    base = _triangle()
    slot = base["nexus_1"] + base["nexus_3"] - base["nexus_2"]  # nexus_4's lattice slot by 1 and 3
    for k in range(round(T_END / DT) + 1):
        t = k * DT
        pos = {n: p + np.array([0.02 * math.sin(t), 0.0]) for n, p in base.items()}
        ctrl = {n: True for n in pos}
        if t >= 2.0 - 1e-9:
            pos["nexus_4"] = slot + np.array([-max(0.0, 3.0 - t) * 0.5, 0.0])
            ctrl["nexus_4"] = t >= 3.0 - 1e-9
        if t >= 4.0 - 1e-9:
            pos["nexus_2"] = pos["nexus_2"] + np.array([(t - 4.0) * 0.8, 0.0])
            ctrl["nexus_2"] = False
        if t >= 5.0 - 1e-9:
            del pos["nexus_2"], ctrl["nexus_2"]
        rows = {}
        for n, p in pos.items():
            seen = []  # (bearing rad, error m) of every neighbour in range: a perfect perception
            if ctrl[n] and not (n == "nexus_3" and 1.0 - 1e-9 <= t <= 1.4 + 1e-9):
                for m, q in pos.items():
                    d = float(np.linalg.norm(p - q)) - MAST
                    if m != n and d <= META["neighbor_range"]:
                        seen.append((math.atan2(q[1] - p[1], q[0] - p[0]), d - 0.8))
            seen.sort()  # scan order: ascending bearing from -pi (heading 0)
            rows[n] = AgentRow(
                position=p,
                velocity=(0.0, 0.0),
                command=(0.1 * math.cos(t + len(n)), -0.05 * math.sin(t)) if k < 60 else (math.nan,) * 2,
                controlled=ctrl[n],
                collision=False,
                desired=0.8,
                perceived_error=[e for _, e in seen],
                perceived_bearing=[b for b, _ in seen],
                heading=0.0,
            )
        b.append(t, rows)
    b.add_event(2.0, "approach", "nexus_4")
    b.add_event(3.0, "join", "nexus_4")
    b.add_event(4.0, "exit", "nexus_2")
    b.add_event(5.0, "exit_done", "nexus_2")
    return b.build()


@pytest.fixture(scope="module")
def rec() -> Recording:
    return make_recording()


def data_lines(ax):
    """Lines with a legend label (helper lines have labels starting with '_')."""
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


# ---------------------------------------------------------------------- figures
BUILDERS = {
    "perceived_errors": plots.build_perceived_errors_figure,
    "true_errors": plots.build_true_errors_figure,
    "velocities": plots.build_velocities_figure,
}
TITLES = {
    "perceived_errors": "Inter-agent distance error measured by Nexus {}",
    "true_errors": "True inter-agent distance error of Nexus {}",
    "velocities": "Input velocity Nexus {}",
}


@pytest.mark.parametrize("name", list(BUILDERS))
def test_one_subplot_per_robot_with_titles(rec, name):
    fig = BUILDERS[name](rec)
    assert [ax.get_label() for ax in fig.axes] == rec.agents == [f"nexus_{k}" for k in (1, 2, 3, 4)]
    assert [ax.get_title() for ax in fig.axes] == [TITLES[name].format(k) for k in (1, 2, 3, 4)]
    # The late joiner has data, on the same (whole-run) time axis as everyone else.
    late = fig.axes[3]
    assert data_lines(late)
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx((0.0, T_END))
        assert ax.get_xlabel() in ("", "time (s)")
    assert {ax.get_xlabel() for ax in fig.axes} == {"", "time (s)"}


@pytest.mark.parametrize("name", list(BUILDERS))
def test_events_and_zero_line(rec, name):
    fig = BUILDERS[name](rec)
    for ax in fig.axes:
        events = [ln for ln in ax.get_lines() if ln.get_label() == "_event"]
        assert sorted(ln.get_xdata()[0] for ln in events) == pytest.approx([2.0, 3.0, 4.0, 5.0])
        assert all(ln.get_linestyle() == "--" for ln in events)
        zero = [ln for ln in ax.get_lines() if ln.get_label() == "_zero"]
        assert len(zero) == 1 and list(zero[0].get_ydata()) == [0, 0]
        texts = {t.get_text().strip() for t in ax.texts}
        assert {"nexus_4 approach", "nexus_4 join", "nexus_2 exit", "nexus_2 exit_done"} <= texts


def test_perceived_error_lines_have_nan_gaps(rec):
    fig = plots.build_perceived_errors_figure(rec)
    t = rec.times
    labels = {ax.get_label(): [ln.get_label() for ln in data_lines(ax)] for ax in fig.axes}
    assert labels == {  # by neighbour id, whatever the scan order; never seen: no line
        "nexus_1": ["Nexus 2", "Nexus 3", "Nexus 4"],
        "nexus_2": ["Nexus 1", "Nexus 3"],  # scripted from 4 s: reports nothing of nexus_4
        "nexus_3": ["Nexus 1", "Nexus 2", "Nexus 4"],
        "nexus_4": ["Nexus 1", "Nexus 3"],  # an agent only from 3 s, when nexus_2 is scripted
    }
    for ax in fig.axes:
        for ln in data_lines(ax):
            np.testing.assert_array_equal(ln.get_xdata(), t)
    # nexus_3 reported nothing in 1.0-1.4 s: a gap in the middle of its line to nexus_1.
    y = data_lines(fig.axes[2])[0].get_ydata()
    gap = (t > 0.95) & (t < 1.45)
    assert np.isnan(y[gap]).all() and np.isfinite(y[(t < 0.95) | ((t > 1.45) & (t < 3.9))]).all()
    # nexus_4 is absent before 2 s and scripted until 3 s: NaN there.
    y4 = data_lines(fig.axes[3])[0].get_ydata()
    assert np.isnan(y4[t < 2.95]).all() and np.isfinite(y4[t > 3.05]).all()


def test_true_errors_are_ground_truth_edges(rec):
    fig = plots.build_true_errors_figure(rec)
    ax = fig.axes[0]  # nexus_1
    labels = [ln.get_label() for ln in data_lines(ax)]
    assert labels == ["Nexus 2", "Nexus 3", "Nexus 4"]
    line = dict(zip(labels, data_lines(ax), strict=True))
    p = rec.positions
    dist12 = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    expected = np.where(dist12 - MAST <= 1.2, dist12 - MAST - rec.desired[0], np.nan)
    np.testing.assert_allclose(line["Nexus 2"].get_ydata(), expected, atol=1e-12)
    assert np.isnan(line["Nexus 2"].get_ydata()[rec.times > 5.05]).all()  # removed
    dist14 = np.linalg.norm(p[:, 0] - p[:, 3], axis=1)
    expected = np.where(dist14 - MAST <= 1.2, dist14 - MAST - 0.8, np.nan)
    np.testing.assert_allclose(line["Nexus 4"].get_ydata(), expected, atol=1e-12)
    # Colour by neighbour, the same in every subplot.
    colors = {}
    for a in fig.axes:
        for ln in data_lines(a):
            assert colors.setdefault(ln.get_label(), ln.get_color()) == ln.get_color()
    # Only metric-counted edges: nothing touching nexus_2 after it starts to exit.
    fig = plots.build_true_errors_figure(rec, include_scripted=False)
    y = {ln.get_label(): ln.get_ydata() for ln in data_lines(fig.axes[0])}
    assert np.isnan(y["Nexus 2"][rec.times > 3.95]).all()
    assert np.isnan(y["Nexus 4"][rec.times < 2.95]).all()


def test_velocities_are_commands(rec):
    fig = plots.build_velocities_figure(rec)
    for col, ax in enumerate(fig.axes):
        vx, vy = data_lines(ax)
        assert (vx.get_label(), vy.get_label()) == ("$v_x$", "$v_y$")
        np.testing.assert_array_equal(vx.get_ydata(), rec.commands[:, col, 0])
        np.testing.assert_array_equal(vy.get_ydata(), rec.commands[:, col, 1])


def test_trajectories_figure(rec):
    fig = trajectories.build_trajectories_figure(rec)
    (ax,) = fig.axes
    paths = data_lines(ax)
    assert [ln.get_label() for ln in paths] == ["Nexus 1", "Nexus 2", "Nexus 3", "Nexus 4"]
    np.testing.assert_array_equal(paths[0].get_xdata(), rec.positions[:, 0, 0])
    assert ax.get_aspect() == 1.0
    lines = ax.get_lines()
    assert sum(ln.get_label() == "_start" and ln.get_marker() == "o" for ln in lines) == 4
    assert sum(ln.get_label() == "_end" and ln.get_marker() == "s" for ln in lines) == 4
    assert sum(ln.get_label() == "_scripted" for ln in lines) == 2  # nexus_2 and nexus_4
    markers = sorted(ln.get_marker() for ln in lines if ln.get_label() == "_event")
    assert markers == sorted(["*", "D", "^", "X"])
    circles = [p for p in ax.patches if p.get_radius() == pytest.approx(0.2)]
    assert len(circles) == 8  # fill + outline per robot
    # Removal marker where nexus_2 was last seen.
    removed = next(ln for ln in lines if ln.get_label() == "_event" and ln.get_marker() == "X")
    last = np.flatnonzero(rec.present[:, 1])[-1]
    np.testing.assert_allclose([removed.get_xdata()[0], removed.get_ydata()[0]], rec.positions[last, 1])
    # Final sensing graph: triangle 1-3-4 (nexus_2 gone).
    (graph,) = ax.collections
    assert len(graph.get_segments()) == 3
    assert {t.get_text() for t in ax.texts} >= {"1", "2", "3", "4"}


def test_event_location(rec):
    spawn = trajectories.event_location(rec, {"time": 2.0, "type": "approach", "agent": "nexus_4"})
    np.testing.assert_allclose(spawn, rec.positions[20, 3])
    assert trajectories.event_location(rec, {"time": 1.0, "type": "note", "agent": None}) is None
    assert trajectories.event_location(rec, {"time": 1.0, "type": "spawn", "agent": "nexus_9"}) is None


def test_robot_without_data_still_gets_a_subplot(rec):
    n = rec.n_agents
    pad = {
        name: np.concatenate([getattr(rec, name), np.full(getattr(rec, name)[:, :1].shape, np.nan)], axis=1)
        for name in ("positions", "velocities", "commands", "perceived_error", "perceived_bearing")
    }
    pad["headings"] = np.append(rec.headings, np.nan)
    ghost = Recording(
        **{
            **vars(rec),
            **pad,
            "agents": [*rec.agents, "scout"],
            "controlled": np.concatenate([rec.controlled, np.zeros((rec.n_steps, 1), bool)], axis=1),
            "collisions": np.concatenate([rec.collisions, np.zeros((rec.n_steps, 1), bool)], axis=1),
            "desired": np.append(rec.desired, 0.8),
            "events": [],
        }
    )
    for name, build in BUILDERS.items():
        fig = build(ghost)
        assert len(fig.axes) == n + 1, name
        assert fig.axes[-1].get_title().endswith("scout")
        assert "no data" in {t.get_text() for t in fig.axes[-1].texts}
    trajectories.build_trajectories_figure(ghost)  # does not fail on a never-present robot


def test_figures_need_no_pyplot_and_build_in_threads(rec, tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from formation_env.analysis.recording import Recording
        from formation_env.viz import animation, plots
        rec = Recording.load({str(tmp_path / "r.npz")!r})
        plots.build_velocities_figure(rec)
        assert "matplotlib.pyplot" not in sys.modules
        """
    )
    rec.save(tmp_path / "r.npz")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=60)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            plots.plot_velocities(rec, tmp_path / f"v{k}.png")
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert (tmp_path / "v0.png").read_bytes()[:8] == PNG_SIGNATURE


# ---------------------------------------------------------------------- files
def test_plot_all_writes_small_pngs_atomically(rec, tmp_path):
    out = tmp_path / "figs" / "run"
    paths = plots.plot_all(rec, out)
    assert paths == {k: out / v for k, v in plots.FIGURE_FILES.items()}
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["perceived_errors.png", "true_errors.png", "velocities.png", "trajectories.png"]
    )
    from PIL import Image

    for p in paths.values():
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE
        assert 3_000 < len(data) < 60_000
        with Image.open(p) as im:
            assert im.format == "PNG" and min(im.size) > 200
    with pytest.raises(ValueError, match="unknown figures"):
        plots.plot_all(rec, out, only=["nope"])


@pytest.mark.parametrize(
    "func",
    [
        plots.plot_perceived_errors,
        plots.plot_true_errors,
        plots.plot_velocities,
        trajectories.plot_trajectories,
    ],
)
def test_each_plot_function_returns_its_path(rec, tmp_path, func):
    path = func(rec, tmp_path / "x.png")
    assert path == tmp_path / "x.png"
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]


def test_failed_write_leaves_old_file_and_no_temp(rec, tmp_path, monkeypatch):
    target = tmp_path / "velocities.png"
    target.write_bytes(b"old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        plots.plot_velocities(rec, target)
    with pytest.raises(OSError, match="disk full"):
        animation.write_animation(rec, tmp_path / "a.gif", stride=30, size=(160, 200))
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["velocities.png"]


# ---------------------------------------------------------------------- animation
def test_gif_frames_size_and_loop(rec, tmp_path):
    path = animation.write_animation(rec, tmp_path / "replay.gif", fps=10, stride=2, size=(200, 240))
    assert path == tmp_path / "replay.gif"
    frames = iio.imread(path, index=None)
    assert len(animation.frame_rows(rec, 2)) == math.ceil(rec.n_steps / 2) == 31
    assert frames.shape == (31, 240, 200, 3)
    meta = iio.immeta(path, index=0)
    assert meta.get("loop") == 0 and meta.get("duration") == 100
    assert [p.name for p in tmp_path.iterdir()] == ["replay.gif"]
    # Flat colours only: every pixel is a palette colour, and frames differ over time.
    packed = frames.astype(np.uint32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)
    palette = {(r << 16) | (g << 8) | b for r, g, b in animation.PALETTE}
    assert set(np.unique(packed).tolist()) <= palette
    assert not np.array_equal(frames[0], frames[-1])
    # render_frames gives the same pictures (the GIF is lossless for these frames).
    rendered = np.stack(list(animation.render_frames(rec, stride=2, size=(200, 240))))
    np.testing.assert_array_equal(rendered, frames)


def test_gif_shows_controlled_and_scripted_colours(rec):
    replay = animation.Replay(rec, (240, 240))
    agent, scripted = animation.PALETTE[5], animation.PALETTE[6]
    body_px = round(0.2 * replay.scale)

    def body_color(row: int, col: int) -> tuple[int, ...]:
        img = replay.rgb(row)
        x, y = np.rint(replay._pix[row, col]).astype(int)
        return tuple(img[y + body_px // 2, x])  # between the mast dot and the outline, off the tick

    assert body_color(10, 0) == agent
    assert body_color(25, 3) == scripted  # nexus_4 approaching
    assert body_color(35, 3) == agent  # joined
    assert body_color(45, 1) == scripted  # nexus_2 exiting
    assert body_color(45, 0) == agent


def test_animation_argument_checks(rec, tmp_path):
    with pytest.raises(ValueError, match="stride"):
        animation.frame_rows(rec, 0)
    with pytest.raises(ValueError, match="fps"):
        animation.write_animation(rec, tmp_path / "a.gif", fps=0)
    with pytest.raises(ValueError, match="too small"):
        animation.Replay(rec, (40, 40))


def test_write_mp4_none_without_ffmpeg(rec, tmp_path, monkeypatch):
    monkeypatch.setattr(animation, "_ffmpeg_exe", lambda: None)
    assert animation.write_mp4(rec, tmp_path / "a.mp4") is None
    assert not list(tmp_path.iterdir())


def test_write_mp4_pipes_raw_frames_to_ffmpeg(rec, tmp_path, monkeypatch):
    fake = tmp_path / "ffmpeg"
    fake.write_text(
        f"#!{sys.executable}\n"
        "import sys\n"
        "data = sys.stdin.buffer.read()\n"
        "args = sys.argv[1:]\n"
        "open(args[-1], 'w').write(f\"{len(data)} {args[args.index('-s') + 1]}\")\n"
    )
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setattr(animation, "_ffmpeg_exe", lambda: str(fake))
    out = tmp_path / "out" / "a.mp4"
    path = animation.write_mp4(rec, out, stride=10, size=(161, 200))
    assert path == out
    n_bytes, size = out.read_text().split()
    assert size == "162x200"  # padded to even width
    assert int(n_bytes) == len(animation.frame_rows(rec, 10)) * 162 * 200 * 3
    assert [p.name for p in out.parent.iterdir()] == ["a.mp4"]


def test_300_frame_gif_is_small(tmp_path):
    """A 60 s, 7-robot run at 10 Hz, stride 2: 300 frames at 480 x 480."""
    rng = np.random.default_rng(0)
    b = RecordingBuilder(meta=META)
    start = rng.uniform(-1.2, 1.2, size=(7, 2))
    goal = np.array([[0.85 * (i % 3) + 0.42 * (i // 3), 0.74 * (i // 3)] for i in range(7)])
    for k in range(600):
        t = k * 0.1
        w = 1 - math.exp(-t / 5)
        p = start + (goal - start) * w
        b.append(t, {f"nexus_{i + 1}": AgentRow(position=p[i], desired=0.8) for i in range(7)})
    long = b.build()
    path = animation.write_animation(long, tmp_path / "long.gif")
    assert iio.improps(path, index=None).shape == (300, 480, 480, 3)
    assert path.stat().st_size < 1_500_000


# ---------------------------------------------------------------------- what the pictures show (issue 9)
from formation_env.sim.specs import Arena, CircleObstacle, PolygonObstacle, SegmentObstacle  # noqa: E402
from formation_env.viz import style  # noqa: E402

ARENA = Arena(width=5.0, height=4.0, center=(0.5, 0.3))
OBSTACLES = [
    CircleObstacle(center=(2.2, 1.4), radius=0.25),
    SegmentObstacle(a=(-1.5, -1.2), b=(-1.5, 1.0)),
    PolygonObstacle(vertices=[(1.6, -1.4), (2.6, -1.4), (2.6, -0.8), (1.6, -0.8)]),
]
#: Robots of the out-of-order recording: nexus_2 joins last, so it is the last column.
LATE_SPOTS = {
    "nexus_1": (0.0, 0.0),
    "nexus_3": (SIDE, 0.0),
    "nexus_4": (SIDE / 2, SIDE * math.sqrt(3) / 2),
    "nexus_2": (SIDE / 2, -SIDE * math.sqrt(3) / 2),
}
WALL_RETURN = (math.pi - 0.3, 1.1 - 0.8)  # nexus_1 sees a wall at bearing 2.84 rad, 1.1 m: (bearing, error)


def late_recording(*, statics: bool = True, events: list[tuple[float, str, str]] = ()) -> Recording:
    """Columns nexus_1, nexus_3, nexus_4, nexus_2 (joins at 1 s); every robot heading 0 except
    nexus_4 (pi/2). Perception is perfect (scan order = ascending bearing), plus: nexus_1 sees a
    wall return and, from 1.5 s, nexus_2 a second time (split) 4 mm too far."""
    b = RecordingBuilder(meta=META, **({"arena": ARENA, "obstacles": OBSTACLES} if statics else {}))
    headings = {"nexus_1": 0.0, "nexus_3": 0.0, "nexus_4": math.pi / 2, "nexus_2": 0.0}
    for k in range(31):
        t = k * DT
        here = {n: np.array(p) for n, p in LATE_SPOTS.items() if n != "nexus_2" or t >= 1.0 - 1e-9}
        rows = {}
        for n, p in here.items():
            seen = []
            for m, q in here.items():
                d = float(np.linalg.norm(q - p))
                if m != n and d - MAST <= 1.2:
                    bearing = math.remainder(math.atan2(q[1] - p[1], q[0] - p[0]) - headings[n], 2 * math.pi)
                    seen.append((bearing, d - MAST - 0.8))
                    if n == "nexus_1" and m == "nexus_2" and t >= 1.5 - 1e-9:
                        seen.append((bearing + 0.02, d - MAST - 0.8 + 0.004))
            if n == "nexus_1":
                seen.append(WALL_RETURN)
            seen.sort()
            rows[n] = AgentRow(
                position=p,
                desired=0.8,
                heading=headings[n],
                perceived_error=[e for _, e in seen],
                perceived_bearing=[b for b, _ in seen],
            )
        b.append(t, rows)
    for time, kind, agent in events:
        b.add_event(time, kind, agent)
    return b.build()


def true_error(a: str, b: str) -> float:
    """e_ab of the late recording, by hand: centre distance - mast - d."""
    return float(np.linalg.norm(np.subtract(LATE_SPOTS[a], LATE_SPOTS[b]))) - MAST - 0.8


def canvas_rgb(fig) -> np.ndarray:
    """The figure drawn by Agg, (H, W, 3) uint8, row 0 at the top."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def rgb_at(fig, ax, rgb: np.ndarray, point) -> tuple[int, int, int]:
    """Pixel of ``rgb`` at data ``point`` of ``ax`` (display y is up, image rows down)."""
    x, y = ax.transData.transform(point)
    row, col = rgb.shape[0] - 1 - round(y), round(x)
    assert 0 <= row < rgb.shape[0] and 0 <= col < rgb.shape[1], f"{point} is outside the picture"
    return tuple(int(v) for v in rgb[row, col])


def hex_rgb(color: str) -> tuple[int, int, int]:
    return tuple(int(color[k : k + 2], 16) for k in (1, 3, 5))


@pytest.mark.parametrize("name", [*BUILDERS, "trajectories"])
def test_panels_and_paths_come_in_robot_number_order(name):
    rec = late_recording()
    assert rec.agents == ["nexus_1", "nexus_3", "nexus_4", "nexus_2"]
    if name == "trajectories":
        (ax,) = trajectories.build_trajectories_figure(rec).axes
        assert [ln.get_label() for ln in data_lines(ax)] == ["Nexus 1", "Nexus 2", "Nexus 3", "Nexus 4"]
        return
    fig = BUILDERS[name](rec)
    assert [ax.get_title() for ax in fig.axes] == [TITLES[name].format(k) for k in (1, 2, 3, 4)]
    # Reading order: 1 top left, 2 top right, 3 bottom left, 4 bottom right.
    boxes = [ax.get_position() for ax in fig.axes]
    assert boxes[0].x0 < boxes[1].x0 and boxes[0].y0 == pytest.approx(boxes[1].y0)
    assert boxes[2].y0 < boxes[0].y0 and boxes[2].x0 == pytest.approx(boxes[0].x0)
    assert boxes[3].x0 == pytest.approx(boxes[1].x0) and boxes[3].y0 == pytest.approx(boxes[2].y0)


def test_perceived_lines_are_labelled_and_coloured_by_the_true_neighbour():
    rec = late_recording()
    perceived = {ax.get_label(): ax for ax in plots.build_perceived_errors_figure(rec).axes}
    true = {ax.get_label(): ax for ax in plots.build_true_errors_figure(rec).axes}
    t = rec.times
    ax = perceived["nexus_1"]
    lines = {ln.get_label(): ln for ln in data_lines(ax)}
    assert list(lines) == ["Nexus 2", "Nexus 2 (split)", "Nexus 3", "Nexus 4", style.UNMATCHED_LABEL]
    # Each line holds the error of the robot it names (perfect perception: the true e_1j).
    for j in ("nexus_2", "nexus_3", "nexus_4"):
        y = lines[f"Nexus {j[-1]}"].get_ydata()
        present = t >= 1.0 - 1e-9 if j == "nexus_2" else np.ones_like(t, bool)
        np.testing.assert_allclose(y[present], true_error("nexus_1", j), atol=1e-12)
        assert np.isnan(y[~present]).all()
    split = lines["Nexus 2 (split)"].get_ydata()
    np.testing.assert_allclose(split[t >= 1.5 - 1e-9], true_error("nexus_1", "nexus_2") + 0.004, atol=1e-12)
    assert np.isnan(split[t < 1.45]).all()
    np.testing.assert_allclose(lines[style.UNMATCHED_LABEL].get_ydata(), WALL_RETURN[1], atol=1e-12)
    # Same edge, same label and colour in both figures; nexus_4 (heading pi/2) included.
    for robot in rec.agents:
        true_colors = {ln.get_label(): ln.get_color() for ln in data_lines(true[robot])}
        seen = {ln.get_label(): ln.get_color() for ln in data_lines(perceived[robot])}
        for label, color in seen.items():
            if label in true_colors:
                assert color == true_colors[label], (robot, label)
        assert set(true_colors) <= set(seen), robot
    # The legend says it too.
    assert [tx.get_text() for tx in ax.get_legend().get_texts()] == list(lines)


def test_statics_are_drawn_in_the_trajectories_figure():
    rec = late_recording()
    fig = trajectories.build_trajectories_figure(rec)
    (ax,) = fig.axes
    rgb = canvas_rgb(fig)
    obstacle, wall = hex_rgb(style.OBSTACLE_HEX), hex_rgb(style.WALL_HEX)
    assert rgb_at(fig, ax, rgb, (2.2, 1.4)) == obstacle  # circle centre
    assert rgb_at(fig, ax, rgb, (2.1, -1.1)) == obstacle  # inside the box
    for point in [(-1.5, -0.1), (-2.0, 0.3), (3.0, 0.3), (0.5, 2.3), (0.5, -1.7)]:  # segment, 4 walls
        assert max(rgb_at(fig, ax, rgb, point)) <= max(wall) + 40, point
    assert rgb_at(fig, ax, rgb, (-1.2, 1.7)) == (255, 255, 255)  # open floor between grid lines
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 < -2.0 and x1 > 3.0 and y0 < -1.7 and y1 > 2.3  # the view holds the arena
    labels = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert labels[:2] == [style.AGENT_LABEL, style.SCRIPTED_LABEL] == ["agent", "scripted"]
    assert {"arena wall", "obstacle"} <= set(labels)


def replay_lookup(rec: Recording, row: int = 20):
    """(replay, colour at a world point of row ``row``'s frame)."""
    replay = animation.Replay(rec, (320, 360))
    img = replay.rgb(row)

    def lookup(point) -> tuple[int, ...]:
        col, r = np.rint(replay._to_pixel(np.array(point, dtype=float))).astype(int)
        assert 0 <= r < img.shape[0] and 0 <= col < img.shape[1], f"{point} is outside the picture"
        return tuple(int(v) for v in img[r, col])

    return img, lookup


def test_statics_are_drawn_in_the_gif():
    _, lookup = replay_lookup(late_recording())
    assert lookup((2.2, 1.4)) == style.OBSTACLE_COLOR  # circle centre
    assert lookup((2.1, -1.1)) == style.OBSTACLE_COLOR  # inside the box
    for point in [(-1.5, -0.1), (-2.0, 0.3), (3.0, 0.3), (0.5, 2.3), (0.5, -1.7)]:  # segment, 4 walls
        assert lookup(point) == style.WALL_COLOR, point
    assert lookup((-1.2, 1.7)) == style.BACKGROUND
    # The same recording without statics (as version 1 wrote it) draws no wall at all.
    img, _ = replay_lookup(Recording(**{**vars(late_recording()), "arena": None, "obstacles": []}))
    assert not (img == style.WALL_COLOR).all(axis=-1).any()


def test_heading_ticks_are_drawn_in_the_gif():
    rec = late_recording(statics=False)
    _, lookup = replay_lookup(rec)
    # nexus_1 points +x (heading 0), nexus_4 +y (pi/2): the tick is ahead of the centre, inside
    # the body and off the mast (0.12 m of 0.2 m), not behind it.
    for name, heading in (("nexus_1", 0.0), ("nexus_4", math.pi / 2)):
        p, u = np.array(LATE_SPOTS[name]), np.array([math.cos(heading), math.sin(heading)])
        assert lookup(p + 0.12 * u) == style.MAST_COLOR, name
        assert lookup(p - 0.12 * u) == style.AGENT_COLOR, name
    # Unknown headings (a version-1 recording): no tick.
    _, lookup = replay_lookup(Recording(**{**vars(rec), "headings": None}))
    assert lookup(np.add(LATE_SPOTS["nexus_1"], (0.12, 0.0))) == style.AGENT_COLOR


def test_every_picture_says_agent_and_scripted(monkeypatch):
    from formation_env.viz import pygame_support

    drawn: list[str] = []
    original = pygame_support.TextCache.__call__

    def spy(self, text, *args, **kwargs):
        drawn.append(text)
        return original(self, text, *args, **kwargs)

    monkeypatch.setattr(pygame_support.TextCache, "__call__", spy)
    animation.Replay(make_recording(), (240, 240)).draw(0)  # the GIF
    assert {"agent", "scripted"} <= set(drawn) and "controlled" not in drawn
    drawn.clear()
    from formation_env.sim.world import World
    from formation_env.viz.render import Renderer

    world = World()
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.85, 0.0))
    Renderer("rgb_array", size=(240, 240)).draw(world, controlled={"nexus_1"})  # env.render()
    assert {"agent", "scripted"} <= set(drawn) and "controlled" not in drawn
    # The trajectories figure: see test_statics_are_drawn_in_the_trajectories_figure.


def test_version_1_recording_still_draws_every_picture(tmp_path):
    rec = late_recording()
    header = {"format": "formation_env.analysis.recording", "version": 1}
    header.update(agents=rec.agents, events=rec.events, meta=rec.meta)
    import json

    arrays = {n: getattr(rec, n) for n in ("times", "positions", "velocities", "commands", "controlled")}
    arrays.update(
        {n: getattr(rec, n) for n in ("collisions", "desired", "perceived_error", "perceived_bearing")}
    )
    np.savez_compressed(tmp_path / "v1.npz", header=np.array(json.dumps(header)), **arrays)
    old = Recording.load(tmp_path / "v1.npz")
    assert old.arena is None and old.obstacles == [] and np.isnan(old.headings).all()
    paths = plots.plot_all(old, tmp_path / "figs")
    assert all(p.read_bytes()[:8] == PNG_SIGNATURE for p in paths.values())
    animation.write_animation(old, tmp_path / "a.gif", stride=10, size=(200, 240))
    # Without headings the perceived lines cannot be matched: the thesis's scan-order labels.
    ax = plots.build_perceived_errors_figure(old).axes[0]
    assert [ln.get_label() for ln in data_lines(ax)] == [
        "$e_{1}$",
        "$e_{2}$",
        "$e_{3}$",
        "$e_{4}$",
        "$e_{5}$",
    ]


def _event_label_boxes(fig):
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    return {
        ax.get_label(): [
            (tx.get_text(), tx.get_window_extent(renderer)) for tx in ax.texts if tx.get_rotation() == 90
        ]
        for ax in fig.axes
    }


def _labelled(labels: list[str]) -> set[tuple[str, str]]:
    """(agent, type) pairs that labels like "nexus_2 spawn, join; nexus_5 join" name."""
    out = set()
    for label in labels:
        for part in label.strip().split("; "):
            agent, types = part.split(" ", 1)
            out |= {(agent, kind) for kind in types.split(", ")}
    return out


@pytest.mark.parametrize(
    "times",
    [(1.0, 1.05, 1.1, 2.5), (1.0, 1.2, 1.3, 2.5), (0.5, 0.52, 0.54, 0.56)],
    ids=["close", "apart", "four-in-a-row"],
)
def test_event_labels_never_overlap(times):
    # A spawn, its join and another join at the same moment, an exit, a despawn.
    t_spawn, t_join, t_exit, t_gone = times
    events = [(t_spawn, "spawn", "nexus_2"), (t_join, "join", "nexus_2"), (t_join, "join", "nexus_5")]
    events += [(t_exit, "exit", "nexus_3"), (t_gone, "despawn", "nexus_3")]
    rec = late_recording(events=events)
    for build in BUILDERS.values():
        for robot, labels in _event_label_boxes(build(rec)).items():
            for a in range(len(labels)):
                for b in range(a + 1, len(labels)):
                    assert not labels[a][1].overlaps(labels[b][1]), (robot, labels[a][0], labels[b][0])
            assert _labelled([t for t, _ in labels]) == {(a, k) for _, k, a in events}, robot


def test_figures_are_readable_at_readme_width(tmp_path):
    from PIL import Image

    rec = late_recording(events=[(1.0, "spawn", "nexus_2")])
    paths = plots.plot_all(rec, tmp_path)
    for name, path in paths.items():
        with Image.open(path) as im:
            assert im.size[0] >= 1000, (name, im.size)
    for build in [*BUILDERS.values(), trajectories.build_trajectories_figure]:
        fig = build(rec)
        fig.canvas.draw()
        texts = [
            t
            for t in fig.findobj(lambda a: hasattr(a, "get_fontsize") and hasattr(a, "get_text"))
            if t.get_text()
        ]
        assert len(texts) > 10
        small = [(t.get_text(), t.get_fontsize()) for t in texts if t.get_fontsize() < 9]
        assert not small, small
