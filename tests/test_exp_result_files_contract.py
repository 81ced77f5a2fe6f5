"""The files of one result and the progress over them (``experiments.runner._write_files``),
with the recording, the figures and the bars stood in for (nothing is simulated or drawn):

* the recording, the resolved config, the metrics and the input key first, under their
  documented names (``recording.npz``, ``config.yaml``, ``metrics.json``, ``key.json``), then
  one figure per entry of ``FIGURE_FILES`` (each drawn alone), then, with ``animate``, the GIF
  and the MP4;
* the files bar is started with the number of files to come and counts each one as it is
  written, named while it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import formation_env.viz.plots as plots
from formation_env.experiments import runner
from formation_env.experiments.keys import ResultKey


class _Recording:
    def save(self, path):
        Path(path).write_bytes(b"npz")


class _Config:
    def to_yaml(self):
        return "name: stand-in\n"


class _Bars:
    def __init__(self):
        self.events = []

    def start_files(self, count):
        self.events.append(("start", count))

    def writing(self, name):
        bars = self

        class _Block:
            def __enter__(self):
                bars.events.append(("writing", name))

            def __exit__(self, *exc):
                bars.events.append(("written", name))

        return _Block()


@pytest.fixture
def drawn(monkeypatch):
    figures = []

    def plot_all(recording, directory, *, only):
        (figure,) = only
        figures.append(figure)
        (Path(directory) / plots.FIGURE_FILES[figure]).write_bytes(b"png")

    monkeypatch.setattr(plots, "plot_all", plot_all)
    return figures


def test_the_results_files_in_order_each_counted_on_the_bar(tmp_path, drawn):
    bars, key = _Bars(), ResultKey.of({"seed": 1})
    metrics = {"settling_time": 3.5, "events": []}
    runner._write_files(_Recording(), _Config(), metrics, tmp_path, False, bars, key)
    figures = list(plots.FIGURE_FILES.values())
    names = ["recording.npz", "config.yaml", "metrics.json", "key.json", *figures]
    assert bars.events[0] == ("start", len(names))
    assert bars.events[1:] == [e for name in names for e in (("writing", name), ("written", name))]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)
    assert (tmp_path / "recording.npz").read_bytes() == b"npz"
    assert (tmp_path / "config.yaml").read_text() == "name: stand-in\n"
    assert json.loads((tmp_path / "metrics.json").read_text()) == metrics
    assert json.loads((tmp_path / "key.json").read_text()) == {"key": key.digest, "parts": {"seed": 1}}
    assert drawn == list(plots.FIGURE_FILES)  # one figure at a time


def test_with_animate_the_replays_come_last(tmp_path, drawn, monkeypatch):
    import formation_env.viz.animation as animation

    made = []
    monkeypatch.setattr(animation, "write_animation", lambda rec, path: made.append(Path(path).name))
    monkeypatch.setattr(animation, "write_mp4", lambda rec, path: made.append(Path(path).name))
    bars = _Bars()
    runner._write_files(_Recording(), _Config(), {}, tmp_path, True, bars, ResultKey.of({}))
    assert bars.events[0] == ("start", 4 + len(plots.FIGURE_FILES) + 2)
    written = [name for kind, name in bars.events[1:] if kind == "written"]
    assert written[-2:] == ["animation.gif", "animation.mp4"] and made == written[-2:]
