"""The small parts of ``baselines.learned``: stop signals, the time split, the normaliser file,
the run directory rules. Truth: hand-worked numbers, real signals sent to this process,
stable-baselines3's own ``VecNormalize``, and directories built on disk."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import threading

import numpy as np
import pytest

from baselines.learned.curve import COLUMNS, curve_row, read_curve, write_curve
from baselines.learned.evaluation import json_ready
from baselines.learned.normalizer import ObservationNormalizer
from baselines.learned.rundir import RUN_ENTRIES, RunDirError, check_out, holds_run, remove_run
from baselines.learned.signals import StopFlag, stop_on_signals
from baselines.learned.timing import TimeSplit

# --- stop signals -------------------------------------------------------------------------


def test_a_fresh_flag_is_unset() -> None:
    flag = StopFlag()
    assert not flag.is_set() and flag.signum is None
    assert flag.name == "" and flag.exit_status == 128


def test_the_first_signal_wins_and_names_the_exit_status() -> None:
    flag = StopFlag()
    flag.set(signal.SIGTERM)
    flag.set(signal.SIGINT)
    assert flag.is_set() and flag.signum == 15 and type(flag.signum) is int
    assert flag.name == "SIGTERM" and flag.exit_status == 143


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_inside_the_block_sets_the_flag_and_handlers_come_back(signum, status) -> None:
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with stop_on_signals(StopFlag()) as flag:
        assert signal.getsignal(signal.SIGINT) is not before[signal.SIGINT]
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
        os.kill(os.getpid(), signum)
        assert flag.signum == signum and flag.exit_status == status
    assert {sig: signal.getsignal(sig) for sig in before} == before


def test_a_second_sigint_raises_keyboard_interrupt() -> None:
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt), stop_on_signals(StopFlag()) as flag:
        os.kill(os.getpid(), signal.SIGTERM)
        assert flag.is_set()
        os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before  # restored on the way out


def test_a_second_sigterm_exits_with_143() -> None:
    with pytest.raises(SystemExit) as exc, stop_on_signals(StopFlag()):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
    assert exc.value.code == 143


def test_outside_the_main_thread_nothing_is_installed() -> None:
    seen = {}

    def body() -> None:
        handler = signal.getsignal(signal.SIGINT)
        with stop_on_signals(StopFlag()) as flag:
            seen["same"] = signal.getsignal(signal.SIGINT) is handler
            seen["set"] = flag.is_set()

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == {"same": True, "set": False}


# --- time split ---------------------------------------------------------------------------


def test_other_is_wall_minus_the_five_parts() -> None:
    split = TimeSplit(env=1.0, policy=2.0, update=3.0, evaluation=4.0, checkpoint=5.0, wall=20.0)
    assert split.accounted == 15.0 and split.other == 5.0
    assert split.to_dict() == {
        "env": 1.0,
        "policy": 2.0,
        "update": 3.0,
        "evaluation": 4.0,
        "checkpoint": 5.0,
        "wall": 20.0,
        "other": 5.0,
    }


def test_plus_adds_part_by_part_and_from_dict_ignores_other() -> None:
    a = TimeSplit(env=1.0, policy=0.5, update=0.25, evaluation=2.0, checkpoint=4.0, wall=10.0)
    b = TimeSplit(env=3.0, policy=1.5, update=0.75, evaluation=1.0, checkpoint=8.0, wall=30.0)
    assert a.plus(b) == TimeSplit(env=4.0, policy=2.0, update=1.0, evaluation=3.0, checkpoint=12.0, wall=40.0)
    assert TimeSplit.from_dict({**a.to_dict(), "other": 99.0}) == a
    assert TimeSplit.from_dict({"wall": 2}) == TimeSplit(wall=2.0)


def test_measure_adds_the_block_time_to_its_part_only(monkeypatch) -> None:
    clock = iter([10.0, 12.5, 20.0, 20.25])
    monkeypatch.setattr("baselines.learned.timing.time.perf_counter", lambda: next(clock))
    split = TimeSplit(env=1.0)
    with split.measure("env"):
        pass
    with pytest.raises(RuntimeError), split.measure("update"):
        raise RuntimeError("the time of a failing block still counts")
    assert split == TimeSplit(env=3.5, update=0.25)


def test_summary_shares_of_wall() -> None:
    split = TimeSplit(env=2.0, policy=1.0, update=0.5, evaluation=0.25, checkpoint=0.25, wall=8.0)
    assert split.summary() == (
        "env 2.0 s (25 %), policy 1.0 s (12 %), update 0.5 s (6 %), evaluation 0.2 s (3 %), "
        "checkpoint 0.2 s (3 %), other 4.0 s (50 %)"
    )
    assert TimeSplit(env=0.0).summary().startswith("env 0.0 s (0 %)")  # no wall: no division by 0


# --- normaliser ---------------------------------------------------------------------------


def _normalizer(**kw) -> ObservationNormalizer:
    base = dict(mean=np.array([1.0, -2.0]), var=np.array([4.0, 0.25]), count=7.0, clip_obs=1.5, epsilon=0.0)
    return ObservationNormalizer(**{**base, **kw})


def test_normalize_by_hand() -> None:
    norm = _normalizer()
    out = norm.normalize(np.array([[3.0, -2.0], [-5.0, -1.875]]))
    # (3 - 1) / 2 = 1, (-2 + 2) / 0.5 = 0; (-5 - 1) / 2 = -3 -> -1.5, 0.125 / 0.5 = 0.25
    np.testing.assert_array_equal(out, np.array([[1.0, 0.0], [-1.5, 0.25]], np.float32))
    assert out.dtype == np.float32 and norm.size == 2
    eps = _normalizer(var=np.array([0.0, 0.0]), epsilon=1.0)
    np.testing.assert_array_equal(eps.normalize(np.array([2.0, -1.0])), np.array([1.0, 1.0], np.float32))


def test_normalize_matches_vec_normalize() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    class Fake:
        obs_rms = RunningMeanStd(shape=(3,))
        clip_obs = 2.0
        epsilon = 1e-8

    rng = np.random.default_rng(5)
    Fake.obs_rms.update(rng.normal(3.0, 2.0, (50, 3)))
    norm = ObservationNormalizer.from_vec_normalize(Fake)
    assert norm.count == Fake.obs_rms.count and norm.clip_obs == 2.0 and norm.epsilon == 1e-8
    obs = rng.normal(3.0, 4.0, (20, 3))
    expected = np.clip(
        (obs - Fake.obs_rms.mean) / np.sqrt(Fake.obs_rms.var + Fake.epsilon), -Fake.clip_obs, Fake.clip_obs
    ).astype(np.float32)
    np.testing.assert_array_equal(norm.normalize(obs), expected)


def test_dict_statistics_are_refused() -> None:
    fake = type("Fake", (), {})()
    fake.obs_rms = {"scan": None}
    with pytest.raises(ValueError, match="dict observations are not supported"):
        ObservationNormalizer.from_vec_normalize(fake)


def test_bytes_round_trip_keeps_every_number() -> None:
    norm = _normalizer(epsilon=1e-8)
    back = ObservationNormalizer.from_bytes(norm.to_bytes(), 2)
    np.testing.assert_array_equal(back.mean, norm.mean)
    np.testing.assert_array_equal(back.var, norm.var)
    assert (back.count, back.clip_obs, back.epsilon) == (7.0, 1.5, 1e-8)
    with np.load(io.BytesIO(norm.to_bytes()), allow_pickle=False) as npz:
        assert sorted(npz.files) == ["clip_obs", "count", "epsilon", "mean", "var"]


def _npz(**arrays) -> bytes:
    base = dict(mean=np.zeros(2), var=np.ones(2), count=1.0, clip_obs=10.0, epsilon=0.0)
    base.update(arrays)
    buffer = io.BytesIO()
    np.savez(buffer, **{k: v for k, v in base.items() if v is not None})
    return buffer.getvalue()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_npz()[:40], r"not a readable \.npz file \(BadZipFile"),  # truncated
        (_npz(var=None), r"missing array 'var'"),
        (_npz(mean=np.zeros(3)), r"mean: expected shape \(2,\), got \(3,\)"),
        (_npz(var=np.ones((2, 1))), r"var: expected shape \(2,\)"),
        (_npz(count=np.ones(1)), r"count: expected a scalar, got shape \(1,\)"),
        (_npz(epsilon=np.ones(2)), r"epsilon: expected a scalar"),
        (_npz(mean=np.array([0.0, np.nan])), r"mean: not finite"),
        (_npz(clip_obs=np.inf), r"clip_obs: not finite"),
        (_npz(var=np.array([1.0, -0.5])), r"var: negative variance"),
        (_npz(count=0.0), r"count and clip_obs must be > 0"),
        (_npz(clip_obs=0.0), r"count and clip_obs must be > 0"),
        (_npz(epsilon=-1e-9), r"epsilon >= 0"),
    ],
)
def test_bad_normalizer_files_name_the_array(data, message) -> None:
    with pytest.raises(ValueError, match=message):
        ObservationNormalizer.from_bytes(data, 2)


def test_zero_var_and_epsilon_are_allowed() -> None:
    back = ObservationNormalizer.from_bytes(_npz(var=np.zeros(2), epsilon=0.0), 2)
    assert back.epsilon == 0.0 and (back.var == 0).all()


# --- run directory ------------------------------------------------------------------------


def test_every_run_entry_marks_a_run(tmp_path) -> None:
    assert not holds_run(tmp_path)
    for name in RUN_ENTRIES:
        out = tmp_path / name.replace("/", "_")
        out.mkdir()
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("")
        assert holds_run(out), name


def test_new_runs_and_refusals(tmp_path) -> None:
    assert check_out(tmp_path / "missing", resume=False, force=False) is None
    assert check_out(tmp_path, resume=False, force=False) is None  # empty directory
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunDirError, match="is a file, not a directory"):
        check_out(tmp_path / "file", resume=False, force=True)
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_text("")
    with pytest.raises(RunDirError, match="holds another run; use --resume"):
        check_out(run, resume=False, force=False)
    assert check_out(run, resume=False, force=True) is None
    with pytest.raises(RunDirError, match=r"--resume: .* holds no run to resume \(no config.yaml\)"):
        check_out(run, resume=True, force=False)
    (run / "config.yaml").write_text("")
    with pytest.raises(RunDirError, match="no checkpoint in"):
        check_out(run, resume=True, force=False)
    with pytest.raises(RunDirError, match="exclude each other"):
        check_out(run, resume=True, force=True)
    for step in (20, 100, 3):  # numeric order, not the order of names
        (run / "checkpoints" / f"step_{step}").mkdir(parents=True)
        (run / "checkpoints" / f"step_{step}" / "state.json").write_text("{}")
    (run / "checkpoints" / "step_500").mkdir()  # incomplete: no state.json
    newest = check_out(run, resume=True, force=False)
    assert newest.step == 100 and newest.path == run / "checkpoints" / "step_100"
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("")
    with pytest.raises(RunDirError, match="holds no training run"):
        check_out(other, resume=False, force=True)


def test_remove_run_deletes_runs_only(tmp_path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("")
    remove_run(other)
    remove_run(tmp_path / "missing")
    assert (other / "notes.txt").exists()
    run = tmp_path / "run"
    run.mkdir()
    (run / "eval.json").write_text("{}")
    remove_run(run)
    assert not run.exists()


# --- learning curve and strict JSON -------------------------------------------------------


def test_curve_row_takes_the_summary_and_rollout_figures() -> None:
    summary = {
        "success_rate": 0.5,
        "time_to_success_median": 12.25,
        "peak_displacement_mean": 0.125,
        "peak_edge_error_mean": 0.0625,
        "collision_rate": 0.25,
        "return_mean": -3.5,
    }
    row = curve_row(1000, 61.5, summary, {"return_mean": 2.0})
    assert row == {
        "timesteps": 1000,
        "wall_seconds": 61.5,
        "success_rate": 0.5,
        "time_to_success": 12.25,
        "peak_displacement": 0.125,
        "peak_edge_error": 0.0625,
        "collision_rate": 0.25,
        "return_mean": -3.5,
        "rollout_return_mean": 2.0,
        "rollout_success_rate": row["rollout_success_rate"],
    }
    assert math.isnan(row["rollout_success_rate"]) and type(row["timesteps"]) is int
    assert list(row) == list(COLUMNS)


def test_curve_csv_by_hand_and_back(tmp_path) -> None:
    row = dict.fromkeys(COLUMNS, 0.5)
    row.update(timesteps=200, wall_seconds=1 / 3, time_to_success=math.nan)
    path = write_curve(tmp_path / "curve.csv", [row])
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS)
    assert lines[1] == "200,0.333333,0.5,nan,0.5,0.5,0.5,0.5,0.5,0.5"
    (back,) = read_curve(path)
    assert back["timesteps"] == 200 and type(back["timesteps"]) is int
    assert back["wall_seconds"] == 0.333333 and math.isnan(back["time_to_success"])
    assert read_curve(tmp_path / "missing.csv") == []


def test_a_curve_of_other_figures_keeps_its_own_columns(tmp_path) -> None:
    rows = [{"timesteps": 5, "rms_error": 0.25}, {"timesteps": 10, "rms_error": 1e-7}]
    path = write_curve(tmp_path / "formation.csv", rows)
    assert path.read_text() == "timesteps,rms_error\n5,0.25\n10,1e-07\n"
    assert write_curve(tmp_path / "empty.csv", []).read_text() == ",".join(COLUMNS) + "\n"


def test_json_ready_is_strict_json() -> None:
    value = {"a": math.nan, "b": (1, math.inf), "c": [np.float64(-math.inf), np.int64(3)], "d": "x", "e": 2.5}
    out = json_ready(value)
    assert out == {"a": None, "b": [1, None], "c": [None, 3], "d": "x", "e": 2.5}
    assert type(out["c"][1]) is int
    json.dumps(out, allow_nan=False)
