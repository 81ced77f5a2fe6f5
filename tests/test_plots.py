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
            errors = []
            if ctrl[n] and not (n == "nexus_3" and 1.0 - 1e-9 <= t <= 1.4 + 1e-9):
                for m, q in pos.items():
                    d = float(np.linalg.norm(p - q)) - MAST
                    if m != n and d <= META["neighbor_range"]:
                        errors.append(d - 0.8)
            rows[n] = AgentRow(
                position=p,
                velocity=(0.0, 0.0),
                command=(0.1 * math.cos(t + len(n)), -0.05 * math.sin(t)) if k < 60 else (math.nan,) * 2,
                controlled=ctrl[n],
                collision=False,
                desired=0.8,
                perceived_error=errors,
                perceived_bearing=np.zeros(len(errors)),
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
    for col, ax in enumerate(fig.axes):
        lines = data_lines(ax)
        slots = [
            k
            for k in range(rec.perceived_error.shape[2])
            if np.isfinite(rec.perceived_error[:, col, k]).any()
        ]
        assert [ln.get_label() for ln in lines] == [f"$e_{{{k + 1}}}$" for k in slots]
        for ln, k in zip(lines, slots, strict=True):
            np.testing.assert_array_equal(ln.get_xdata(), t)
            np.testing.assert_array_equal(ln.get_ydata(), rec.perceived_error[:, col, k])  # NaN == NaN
    # nexus_3 reported nothing in 1.0-1.4 s: a gap in the middle of e_1, finite on both sides.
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
        return tuple(img[y, x + body_px // 2])  # between the mast dot and the outline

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


def test_300_frame_gif_is_fast_and_small(tmp_path):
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
    import time

    t0 = time.perf_counter()
    path = animation.write_animation(long, tmp_path / "long.gif")
    elapsed = time.perf_counter() - t0
    assert iio.improps(path, index=None).shape == (300, 480, 480, 3)
    assert path.stat().st_size < 1_500_000
    assert elapsed < 10.0, elapsed
