"""Recording container, on-disk format and incremental builder."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from formation_env.analysis.recording import AgentRow, Recording, RecordingBuilder

NAN = math.nan


def _recording(t: int = 4, n: int = 3, k: int = 2) -> Recording:
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(t, n, 2))
    pos[0, 2] = NAN  # robot 3 absent at the reset row
    vel = rng.normal(size=(t, n, 2))
    vel[0, 2] = NAN
    cmd = rng.normal(size=(t, n, 2))
    cmd[0] = NAN  # nothing commanded at the reset row
    controlled = np.ones((t, n), dtype=bool)
    controlled[0, 2] = False
    controlled[-1, 1] = False  # scripted exit
    collisions = np.zeros((t, n), dtype=bool)
    collisions[2, 0] = True
    perr = np.full((t, n, k), NAN)
    perr[1:, :, 0] = rng.normal(size=(t - 1, n))
    pbear = np.full((t, n, k), NAN)
    pbear[1:, :, 0] = rng.uniform(-np.pi, np.pi, size=(t - 1, n))
    # A NaN with a non-default payload must survive bit for bit.
    perr[1, 1, 1] = np.frombuffer(np.uint64(0x7FF8000000000123).tobytes(), dtype=np.float64)[0]
    return Recording(
        times=np.arange(t) * 0.1,
        agents=[f"nexus_{i + 1}" for i in range(n)],
        positions=pos,
        velocities=vel,
        commands=cmd,
        controlled=controlled,
        collisions=collisions,
        desired=np.array([0.8, 0.8, 1.0]),
        perceived_error=perr,
        perceived_bearing=pbear,
        events=[
            {"time": 0.1, "type": "spawn", "agent": "nexus_3"},
            {"time": 0.3, "type": "exit", "agent": "nexus_2", "speed": 0.4},
        ],
        meta={"config": "basic_4", "seed": 7, "mast_radius": 0.05, "neighbor_range": 1.2},
    )


ARRAYS = (
    "times",
    "positions",
    "velocities",
    "commands",
    "controlled",
    "collisions",
    "desired",
    "perceived_error",
    "perceived_bearing",
)


def _assert_bit_equal(a: Recording, b: Recording) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name
    assert a.agents == b.agents
    assert a.events == b.events
    assert a.meta == b.meta


def test_round_trip_is_bit_exact(tmp_path):
    rec = _recording()
    path = rec.save(tmp_path / "run.npz")
    loaded = Recording.load(path)
    _assert_bit_equal(rec, loaded)
    assert np.isnan(loaded.positions[0, 2]).all()
    assert loaded.perceived_error[1, 1, 1:].view(np.uint64)[0] == 0x7FF8000000000123
    assert loaded.events[1]["speed"] == 0.4


def test_file_is_plain_npz_without_pickle(tmp_path):
    path = _recording().save(tmp_path / "run.npz")
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(str(npz["header"]))
        assert header["format"] == "formation_env.analysis.recording"
        assert header["version"] == 2
        assert header["agents"] == ["nexus_1", "nexus_2", "nexus_3"]
        assert npz["positions"].shape == (4, 3, 2)


def test_save_is_atomic_and_leaves_no_temp_file(tmp_path):
    target = tmp_path / "run.npz"
    _recording(t=3).save(target)
    _recording(t=5).save(target)  # overwrite in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]
    assert Recording.load(target).n_steps == 5


def test_failed_save_keeps_old_file_and_cleans_up(tmp_path, monkeypatch):
    target = tmp_path / "run.npz"
    _recording(t=3).save(target)
    before = target.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        _recording(t=5).save(target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_numpy_values_in_meta_are_serialized(tmp_path):
    rec = _recording()
    rec.meta["seed"] = np.int64(3)
    rec.meta["gain"] = np.float64(0.5)
    rec.meta["offsets"] = np.array([1.0, 2.0])
    loaded = Recording.load(rec.save(tmp_path / "r.npz"))
    assert loaded.meta["seed"] == 3 and isinstance(loaded.meta["seed"], int)
    assert loaded.meta["gain"] == 0.5
    assert loaded.meta["offsets"] == [1.0, 2.0]


def test_load_rejects_foreign_npz(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a formation_env recording"):
        Recording.load(path)


def test_derived_views():
    rec = _recording()
    assert rec.n_steps == 4 and rec.n_agents == 3
    assert rec.present.shape == (4, 3)
    assert not rec.present[0, 2] and rec.present[1, 2]
    assert rec.index("nexus_2") == 1
    with pytest.raises(KeyError, match="nexus_9"):
        rec.index("nexus_9")


def _fields(**override):
    rec = _recording()
    kw = {name: getattr(rec, name) for name in ARRAYS}
    kw.update(agents=rec.agents, events=rec.events, meta=rec.meta)
    kw.update(override)
    return kw


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("times", np.zeros((4, 1)), "times: expected shape"),
        ("times", np.array([0.0, 0.2, 0.1, 0.3]), "times: must be non-decreasing"),
        ("times", np.array([0.0, NAN, 0.2, 0.3]), "times: must be finite"),
        ("positions", np.zeros((4, 3, 3)), r"positions: expected shape \(4, 3, 2\)"),
        ("velocities", np.zeros((5, 3, 2)), "velocities"),
        ("commands", np.zeros((4, 2, 2)), "commands"),
        ("controlled", np.ones((4, 2), dtype=bool), "controlled"),
        ("controlled", np.full((4, 3), 0.5), "controlled: expected a bool array"),
        ("collisions", np.zeros((4,), dtype=bool), "collisions"),
        ("desired", np.ones(2), r"desired: expected shape \(3,\)"),
        ("desired", np.array([0.8, NAN, 0.8]), "desired: must be finite"),
        ("perceived_error", np.zeros((4, 3)), "perceived_error"),
        ("perceived_bearing", np.zeros((4, 3, 5)), r"perceived_bearing: expected shape \(4, 3, 2\)"),
        ("agents", ["a", "a", "b"], "agents: ids must be unique"),
        ("agents", ["a", "b"], "positions"),
        ("events", [{"time": 1.0, "type": "spawn"}], r"events\[0\]: missing key 'agent'"),
        ("events", [{"time": "x", "type": "spawn", "agent": "a"}], r"events\[0\].time"),
    ],
)
def test_bad_fields_raise_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        Recording(**_fields(**{field: value}))


def test_controlled_robot_must_be_present():
    kw = _fields()
    controlled = kw["controlled"].copy()
    controlled[0, 2] = True  # nexus_3 has no position at row 0
    with pytest.raises(ValueError, match="controlled: nexus_3"):
        Recording(**{**kw, "controlled": controlled})


# ---------------------------------------------------------------------- builder
def test_builder_grows_columns_and_pads_absent_rows():
    b = RecordingBuilder(meta={"seed": np.int64(1)})
    b.append(
        0.0,
        {
            "nexus_1": AgentRow(position=(0.0, 0.0), desired=0.8),
            "nexus_3": AgentRow(position=(1.0, 0.0), desired=0.9),
        },
    )
    b.append(
        0.1,
        {
            "nexus_1": AgentRow(
                position=(0.0, 0.1),
                velocity=(0.0, 1.0),
                command=(0.0, 0.2),
                perceived_error=[0.1, -0.2, 0.3],
                perceived_bearing=[0.0, 1.0, 2.0],
            ),
            "nexus_2": AgentRow(position=(0.5, 0.5), desired=1.0, controlled=False, collision=True),
        },
    )
    b.add_event(0.1, "spawn", "nexus_2", source="script")
    assert len(b) == 2 and b.agents == ["nexus_1", "nexus_3", "nexus_2"]
    rec = b.build()
    assert rec.agents == ["nexus_1", "nexus_3", "nexus_2"]
    np.testing.assert_array_equal(rec.times, [0.0, 0.1])
    np.testing.assert_array_equal(rec.desired, [0.8, 0.9, 1.0])
    assert rec.positions.shape == (2, 3, 2)
    assert np.isnan(rec.positions[0, 2]).all()  # nexus_2 not yet in the world
    assert np.isnan(rec.positions[1, 1]).all()  # nexus_3 gone
    np.testing.assert_array_equal(rec.positions[1, 0], [0.0, 0.1])
    np.testing.assert_array_equal(rec.velocities[1, 0], [0.0, 1.0])
    np.testing.assert_array_equal(rec.commands[1, 0], [0.0, 0.2])
    assert np.isnan(rec.commands[0]).all()
    np.testing.assert_array_equal(rec.controlled, [[True, True, False], [True, False, False]])
    np.testing.assert_array_equal(rec.collisions, [[False, False, False], [False, False, True]])
    assert rec.perceived_error.shape == (2, 3, 3)  # K = widest perception
    np.testing.assert_array_equal(rec.perceived_error[1, 0], [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(rec.perceived_bearing[1, 0], [0.0, 1.0, 2.0])
    assert np.isnan(rec.perceived_error[0]).all()
    assert rec.events == [{"time": 0.1, "type": "spawn", "agent": "nexus_2", "source": "script"}]
    assert rec.meta == {"seed": 1}


def test_builder_fixed_width_and_limits():
    b = RecordingBuilder(max_neighbors=2)
    b.append(0.0, {"a": AgentRow(position=(0, 0), desired=0.8)})
    assert b.build().perceived_error.shape == (1, 1, 2)
    with pytest.raises(ValueError, match=r"rows\[a\].perceived_error: 3 neighbors exceed"):
        row = AgentRow(position=(0, 0), perceived_error=[1, 2, 3], perceived_bearing=[1, 2, 3])
        b.append(0.1, {"a": row})


@pytest.mark.parametrize(
    ("row", "message"),
    [
        (AgentRow(position=(0.0, 0.0, 0.0), desired=0.8), r"rows\[b\].position: expected shape"),
        (AgentRow(position=(NAN, 0.0), desired=0.8), r"rows\[b\].position: must be finite"),
        (AgentRow(position=(0, 0), velocity=(1.0,), desired=0.8), r"rows\[b\].velocity"),
        (AgentRow(position=(0, 0), command=np.zeros(3), desired=0.8), r"rows\[b\].command"),
        (
            AgentRow(position=(0, 0), perceived_error=[1.0], perceived_bearing=[], desired=0.8),
            r"rows\[b\].perceived_bearing",
        ),
        (AgentRow(position=(0, 0), desired=NAN), r"desired\[b\]: must be finite"),
    ],
)
def test_builder_bad_rows_raise_and_leave_builder_unchanged(row, message):
    b = RecordingBuilder()
    b.append(0.0, {"a": AgentRow(position=(0, 0), desired=0.8)})
    with pytest.raises(ValueError, match=message):
        b.append(0.1, {"a": AgentRow(position=(0, 0)), "b": row})
    assert len(b) == 1 and b.agents == ["a"]
    rec = b.build()
    assert rec.agents == ["a"] and rec.n_steps == 1


def test_builder_time_desired_and_missing_desired():
    b = RecordingBuilder()
    b.append(1.0, {"a": AgentRow(position=(0, 0), desired=0.8)})
    with pytest.raises(ValueError, match=r"time: 0\.5 is before"):
        b.append(0.5, {"a": AgentRow(position=(0, 0))})
    with pytest.raises(ValueError, match=r"desired\[a\]: changed from 0.8 to 0.9"):
        b.append(1.5, {"a": AgentRow(position=(0, 0), desired=0.9)})
    b.append(2.0, {"c": AgentRow(position=(1, 0))})
    with pytest.raises(ValueError, match=r"desired: no desired distance given for \['c'\]"):
        b.build()
    b.set_desired("c", 1.1)
    np.testing.assert_array_equal(b.build().desired, [0.8, 1.1])


def test_builder_output_round_trips(tmp_path):
    b = RecordingBuilder(meta={"policy": "thesis"})
    for k in range(5):
        rows = {"nexus_1": AgentRow(position=(0.1 * k, 0.0), desired=0.8)}
        if k >= 2:
            rows["nexus_2"] = AgentRow(
                position=(1.0, 0.0), desired=0.8, perceived_error=[0.05], perceived_bearing=[math.pi]
            )
        b.append(0.1 * k, rows)
    b.add_event(0.2, "spawn", "nexus_2")
    rec = b.build()
    _assert_bit_equal(rec, Recording.load(rec.save(tmp_path / "b.npz")))


# ---------------------------------------------------------------------- static geometry and headings (version 2)
def _v1_file(rec: Recording, path) -> None:
    """Write ``rec`` the way version 1 did: no ``headings`` array, no ``world`` in the header."""
    header = {"format": "formation_env.analysis.recording", "version": 1}
    header.update(agents=rec.agents, events=rec.events, meta=rec.meta)
    np.savez_compressed(path, header=np.array(json.dumps(header)), **{n: getattr(rec, n) for n in ARRAYS})


def test_statics_and_headings_round_trip(tmp_path):
    from formation_env.sim.specs import Arena, CircleObstacle, PolygonObstacle, SegmentObstacle

    statics = {
        "arena": Arena(width=6.0, height=4.0, center=(1.0, -0.5)),
        "obstacles": [
            CircleObstacle(center=(1.8, 0.0), radius=0.1),
            SegmentObstacle(a=(-2.0, -2.0), b=(-2.0, 1.0)),
            PolygonObstacle(vertices=[(0.8, -2.2), (1.6, -2.2), (1.6, -1.6)]),
        ],
    }
    b = RecordingBuilder(**statics)
    b.append(0.0, {"nexus_1": AgentRow(position=(0.0, 0.0), desired=0.8, heading=0.3)})
    b.append(
        0.1, {"nexus_1": AgentRow(position=(0.0, 0.0), heading=0.3), "nexus_2": AgentRow((1, 0), desired=0.8)}
    )
    rec = b.build()
    np.testing.assert_array_equal(rec.headings, [0.3, NAN])  # nexus_2 never said: unknown
    loaded = Recording.load(rec.save(tmp_path / "s.npz"))
    assert loaded.arena == statics["arena"] and loaded.obstacles == statics["obstacles"]
    np.testing.assert_array_equal(loaded.headings, [0.3, NAN])
    with np.load(tmp_path / "s.npz", allow_pickle=False) as npz:
        world = json.loads(str(npz["header"]))["world"]
    assert world["arena"] == {"width": 6.0, "height": 4.0, "center": [1.0, -0.5]}
    assert [o["type"] for o in world["obstacles"]] == ["circle", "segment", "polygon"]


def test_version_1_file_loads_without_statics(tmp_path):
    rec = _recording()
    _v1_file(rec, tmp_path / "old.npz")
    old = Recording.load(tmp_path / "old.npz")
    _assert_bit_equal(rec, old)
    assert old.arena is None and old.obstacles == []
    assert old.headings.shape == (3,) and np.isnan(old.headings).all()


def test_heading_must_stay_fixed_and_statics_must_be_specs():
    b = RecordingBuilder()
    b.append(0.0, {"nexus_1": AgentRow(position=(0.0, 0.0), desired=0.8, heading=0.0)})
    with pytest.raises(ValueError, match=r"rows\[nexus_1\]\.heading: must be finite and fixed"):
        b.append(0.1, {"nexus_1": AgentRow(position=(0.0, 0.0), heading=0.5)})
    with pytest.raises(ValueError, match=r"obstacles\[0\]: not an obstacle spec"):
        RecordingBuilder(obstacles=[{"type": "circle", "center": [0, 0], "radius": -1.0}])
    with pytest.raises(ValueError, match="arena: expected an Arena"):
        Recording(**_fields(), arena={"width": 1.0})
    with pytest.raises(ValueError, match="headings: expected shape"):
        Recording(**_fields(), headings=np.zeros(2))


# ---------------------------------------------------------------------- bulk appends
def _columns(rows: dict[str, AgentRow]) -> dict:
    """``rows`` as the arrays of :meth:`RecordingBuilder.append_arrays`."""
    get = lambda field: [getattr(r, field) for r in rows.values()]  # noqa: E731
    return dict(
        names=list(rows),
        positions=np.array(get("position"), dtype=float),
        velocities=np.array(get("velocity"), dtype=float),
        commands=np.array(get("command"), dtype=float),
        controlled=np.array(get("controlled")),
        collisions=np.array(get("collision")),
        desired=np.array(get("desired"), dtype=float),
        headings=np.array(get("heading"), dtype=float),
        perceived_error=[np.asarray(e, dtype=float) for e in get("perceived_error")],
        perceived_bearing=[np.asarray(e, dtype=float) for e in get("perceived_bearing")],
    )


def test_bulk_append_builds_the_same_recording_as_rows(tmp_path):
    """Robots joining, leaving and coming back, perceived neighbours of varying counts: the
    arrays path and the rows path give recordings equal bit for bit."""
    rng = np.random.default_rng(3)
    rows_b, bulk_b = RecordingBuilder(), RecordingBuilder()
    for k in range(6):
        names = ["nexus_1", "nexus_3"] + (["nexus_2"] if 1 <= k <= 3 else [])
        rows = {}
        for name in names:
            n = int(rng.integers(0, 4))
            rows[name] = AgentRow(
                position=rng.normal(size=2),
                velocity=rng.normal(size=2),
                command=rng.normal(size=2) if k < 5 else (NAN, NAN),
                controlled=name != "nexus_3",
                collision=bool(k % 2),
                desired=0.8 if name != "nexus_2" else 0.9,
                perceived_error=rng.normal(size=n),
                perceived_bearing=rng.normal(size=n),
                heading=0.5 if name == "nexus_3" else NAN,
            )
        rows_b.append(0.1 * k, rows)
        bulk_b.append_arrays(0.1 * k, **_columns(rows))
    _assert_bit_equal(rows_b.build(), bulk_b.build())


@pytest.mark.parametrize(
    ("row", "message"),
    [
        (AgentRow(position=(NAN, 0.0), desired=0.8), r"rows\[b\].position: must be finite"),
        (
            AgentRow(position=(0, 0), perceived_error=[1.0], perceived_bearing=[], desired=0.8),
            r"rows\[b\].perceived_bearing",
        ),
        (AgentRow(position=(0, 0), desired=NAN), r"desired\[b\]: must be finite"),
        (AgentRow(position=(0, 0), desired=0.9), r"desired\[b\]: changed from 0.8 to 0.9"),
        (AgentRow(position=(0, 0), desired=0.8, heading=1.0), r"rows\[b\].heading: must be finite and fixed"),
    ],
)
def test_bulk_append_bad_arrays_raise_naming_robot_and_field(row, message):
    b = RecordingBuilder()
    first = {"b": AgentRow(position=(0, 0), desired=0.8, heading=0.5)}
    b.append_arrays(0.0, **_columns(first))
    with pytest.raises(ValueError, match=message):
        b.append_arrays(0.1, **_columns({"a": AgentRow(position=(0, 0), desired=0.7), "b": row}))
    assert len(b) == 1 and b.agents == ["b"]  # nothing of the failed step was kept
    with pytest.raises(ValueError, match=r"desired: expected one entry per robot \(1\), got 2"):
        b.append_arrays(0.2, **{**_columns(first), "desired": np.array([0.8, 0.8])})
