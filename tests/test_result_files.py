"""Result files: permissions follow the umask, and the progress bars cover the whole run."""

from __future__ import annotations

import io
import json
import os
import stat
import sys

import pytest

from formation_env.analysis.recording import Recording
from formation_env.config import load_config
from formation_env.experiments.keys import read_key
from formation_env.experiments.runner import ResultExistsError, experiment_key, run_experiment
from formation_env.util.atomic import write_text_atomic


@pytest.fixture
def umask():
    """Set the process umask for one test and restore it afterwards."""
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _short_config():
    return load_config("basic_4", world={"max_time": 2.0})


def test_run_directory_and_files_follow_the_umask(tmp_path, umask):
    umask(0o027)
    out = tmp_path / "run"
    run_experiment(_short_config(), out, progress=False)
    assert _mode(out) == 0o750  # 0o777 & ~0o027
    files = sorted(p for p in out.iterdir())
    assert {"metrics.json", "recording.npz", "config.yaml", "animation.gif", "trajectories.png"} <= {
        p.name for p in files
    }
    assert {p.name: _mode(p) for p in files} == {p.name: 0o640 for p in files}  # 0o666 & ~0o027


def test_atomic_file_follows_the_umask_and_a_replaced_file_keeps_its_mode(tmp_path, umask):
    umask(0o002)
    fresh = write_text_atomic(tmp_path / "new.txt", "x")
    assert _mode(fresh) == 0o664
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    kept.chmod(0o600)
    write_text_atomic(kept, "new")
    assert _mode(kept) == 0o600 and kept.read_text() == "new"


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal, so tqdm draws."""

    def isatty(self) -> bool:
        return True


def _final_lines(text: str) -> list[str]:
    """What a terminal shows at the end: the last carriage-return segment of each line."""
    return [line.split("\r")[-1].strip() for line in text.split("\n") if line.split("\r")[-1].strip()]


def test_progress_covers_simulation_and_every_file_and_stays(tmp_path, monkeypatch):
    stream = _Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    run_experiment(_short_config(), tmp_path / "run", progress=True)
    text = stream.getvalue()
    for name in ("recording.npz", "perceived_errors.png", "trajectories.png", "animation.gif"):
        assert name in text, f"{name} is not shown while it is written"
    shown = _final_lines(text)
    # Left on screen: 2.0 of 2.0 simulated s, then 3 data files + 4 figures + GIF + MP4 = 9 files.
    assert any(line.startswith("basic_4: 100%") and "2.0/2.0" in line for line in shown), shown
    assert any(line.startswith("basic_4: files: 100%") and "10/10" in line for line in shown), shown


def test_no_progress_when_stderr_is_not_a_terminal(tmp_path, monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    run_experiment(_short_config(), tmp_path / "run", progress=True, animate=False)
    assert stream.getvalue() == ""


# ---------------------------------------------------------------- run_experiment's record of its run
def test_a_run_records_its_policy_seed_and_key_and_a_second_one_needs_force(tmp_path, monkeypatch):
    """Defaults: the scenario's policy with its options, its seed; ``metrics.json`` is the
    returned dict; ``key.json`` the key of these inputs; no replay without ``animate``. An
    empty directory is no result; a complete one is refused (up to date) unless ``force``;
    then the given policy, options and seed are the ones recorded. (Figures are not drawn
    here: the tests above check them.)"""
    from formation_env.viz import plots

    figures = []
    monkeypatch.setattr(plots, "plot_all", lambda recording, directory, only: figures.append(only))
    config = load_config("basic_4", world={"max_time": 0.5})
    out = tmp_path / "run"
    out.mkdir()
    metrics = run_experiment(config, out, animate=False, progress=False)
    assert metrics["policy"] == {"name": config.policy.name, "options": dict(config.policy.options)}
    assert metrics["config"] == config.name == "basic_4"
    assert metrics["reproduces"] == config.reproduces
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(metrics))
    assert read_key(out).digest == experiment_key(config).digest
    assert not (out / "animation.gif").exists()
    assert sorted(k for (k,) in figures) == sorted(plots.FIGURE_FILES)  # each figure once
    recording = Recording.load(out / "recording.npz")
    assert recording.meta["policy"] == config.policy.name
    assert recording.meta["policy_options"] == dict(config.policy.options)
    assert recording.meta["seed"] == config.seed and recording.meta["max_time"] == 0.5
    assert load_config(out / "config.yaml") == config

    with pytest.raises(ResultExistsError, match="pass force=True to overwrite it") as caught:
        run_experiment(config, out, animate=False, progress=False)
    assert caught.value.path == out and caught.value.status.up_to_date

    options = {"v_min": 0.0}
    again = run_experiment(
        config,
        out,
        policy="thesis",
        policy_options=options,
        seed=7,
        force=True,
        animate=False,
        progress=False,
    )
    assert again["policy"] == {"name": "thesis", "options": options}
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(again))
    recording = Recording.load(out / "recording.npz")
    assert recording.meta["seed"] == 7 and recording.meta["policy_options"] == options
    key = experiment_key(config, policy="thesis", policy_options=options, seed=7)
    assert read_key(out).digest == key.digest != experiment_key(config).digest


def test_bad_policy_options_are_refused_naming_the_policy_before_running(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=r"^policy 'thesis': bad options \{'no_such_option': 1\}: "):
        run_experiment(
            _short_config(), out, policy="thesis", policy_options={"no_such_option": 1}, progress=False
        )
    assert not out.exists()
