"""``formation-env reproduce``: resumable, atomic, reruns what is out of date, an index beside
the thesis's claims that docs/reproduction.md quotes."""

from __future__ import annotations

import io
import json
import re
import sys
from pathlib import Path

import pytest

from formation_env.config import CONFIG_DIR, load_config
from formation_env.experiments import keys
from formation_env.experiments import reproduce as reproduce_module
from formation_env.experiments.progress import Milestones, bars_shown
from formation_env.experiments.reproduce import ABLATION, UnknownExperimentError, reproduce

ROOT = Path(__file__).resolve().parents[1]


def test_reproduce_runs_once_then_resumes(tmp_path):
    out = tmp_path / "thesis"
    index = reproduce(out, only=["basic_4"], progress=False)
    metrics = out / "basic_4" / "metrics.json"
    stamp = metrics.stat().st_mtime_ns
    text = index.read_text()
    assert "[basic_4](#basic_4)" in text and "Fig. 10-12" in text and "basic_4/perceived_errors.png" in text
    assert not (out / "extraction").exists()  # only what was asked for
    reproduce(out, only=["basic_4"], progress=False)
    assert metrics.stat().st_mtime_ns == stamp  # complete results are not recomputed
    # An interrupted run leaves only a hidden temporary directory, which is not a result.
    (out / ".extraction.tmp-123").mkdir()
    reproduce(out, only=["basic_4"], progress=False)
    assert "[extraction]" not in (out / "index.md").read_text()


def test_unknown_experiment_is_named(tmp_path):
    out = tmp_path / "thesis"
    with pytest.raises(UnknownExperimentError, match=r"^only: unknown experiment names \['nope'\]") as info:
        reproduce(out, only=["nope", "basic_4"], progress=False)
    assert info.value.unknown == ["nope"]
    assert {"basic_4", "ablation", "ablation/none_deadzone"} <= set(info.value.known)
    assert not out.exists()  # checked before anything is created


def test_ablation_separates_estimator_and_dead_zone():
    labels = {(a.options.get("estimator"), a.options.get("v_min")) for a in ABLATION}
    for estimator in (None, "appendix", "corrected"):
        assert {(estimator, 0.02), (estimator, 0.0)} <= labels


# ---------------------------------------------------------------------- out-of-date results
def _short_copy(folder: Path, name: str = "basic_4", max_time: float = 1.0, policy: str = "{name: thesis}"):
    """``configs/thesis/basic_4.yaml`` as ``folder/<name>.yaml``, ``max_time`` s long."""
    text = (CONFIG_DIR / "thesis" / "basic_4.yaml").read_text()
    text = text.replace("name: basic_4", f"name: {name}").replace("max_time: 60.0", f"max_time: {max_time}")
    text = re.sub(r"policy:\n  name: thesis\n?", f"policy: {policy}\n", text)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.yaml").write_text(text)


def _run(out: Path, configs: Path, capsys, **kw) -> list[str]:
    """Reproduce; returns the stderr lines it wrote."""
    capsys.readouterr()
    reproduce(out, config_dir=configs, progress=False, **kw)
    return capsys.readouterr().err.splitlines()


def _stamp(out: Path, name: str = "basic_4") -> int:
    return (out / name / "metrics.json").stat().st_mtime_ns


def test_edited_config_reruns_and_unchanged_inputs_skip(tmp_path, capsys):
    configs, out = tmp_path / "configs", tmp_path / "runs"
    _short_copy(configs)
    assert _run(out, configs, capsys) == []
    assert (
        json.loads((out / "basic_4" / "key.json").read_text())["parts"]["scenario"]["world"]["max_time"]
        == 1.0
    )
    stamp = _stamp(out)
    assert _run(out, configs, capsys) == []  # same inputs: skipped, silently
    assert _stamp(out) == stamp
    _short_copy(configs, max_time=1.5)  # the edit of the issue: a longer run
    assert _run(out, configs, capsys) == ["basic_4: config changed since the last run; running again"]
    assert json.loads((out / "basic_4" / "metrics.json").read_text())["t_end"] == pytest.approx(1.5)
    stamp = _stamp(out)
    assert _run(out, configs, capsys, force=True) == []  # --force reruns what is up to date
    assert _stamp(out) != stamp


def test_changed_policy_option_or_code_reruns(tmp_path, capsys, monkeypatch):
    configs, out = tmp_path / "configs", tmp_path / "runs"
    _short_copy(configs)
    _run(out, configs, capsys)
    _short_copy(configs, policy="{name: thesis, options: {v_min: 0.0}}")
    assert _run(out, configs, capsys) == ["basic_4: policy options changed since the last run; running again"]
    assert json.loads((out / "basic_4" / "metrics.json").read_text())["policy"]["options"] == {"v_min": 0.0}
    real = keys._package_code

    def edited(package: str) -> dict[str, str]:  # as if a controller module had been edited
        code = real(package)
        return {**code, "source_sha256": "0" * 64} if package == "baselines" else code

    monkeypatch.setattr(keys, "_package_code", edited)
    assert _run(out, configs, capsys) == [
        "basic_4: code (baselines) changed since the last run; running again"
    ]
    assert _run(out, configs, capsys) == []


def test_out_of_date_result_not_selected_is_marked_in_the_index(tmp_path, capsys):
    configs, out = tmp_path / "configs", tmp_path / "runs"
    _short_copy(configs)
    _short_copy(configs, name="basic_4_copy")
    _run(out, configs, capsys)
    _short_copy(configs, name="basic_4_copy", max_time=1.5)
    stamp = _stamp(out, "basic_4_copy")
    assert _run(out, configs, capsys, only=["basic_4"]) == [
        "basic_4_copy: config changed since the last run; not selected, so index.md marks it out of date"
    ]
    assert _stamp(out, "basic_4_copy") == stamp
    index = (out / "index.md").read_text()
    assert "[basic_4_copy](#basic_4_copy) (out of date)" in index
    assert (
        "**Out of date**: config changed since the last run; run `formation-env reproduce --only basic_4_copy`"
        in index
    )
    assert "[basic_4](#basic_4) |" in index  # the selected one is current


def test_result_of_an_older_version_reruns(tmp_path, capsys):
    configs, out = tmp_path / "configs", tmp_path / "runs"
    _short_copy(configs)
    _run(out, configs, capsys)
    (out / "basic_4" / keys.KEY_FILE).unlink()  # as written before results had keys
    assert _run(out, configs, capsys) == ["basic_4: no input key (made by an older version); running again"]
    assert (out / "basic_4" / keys.KEY_FILE).is_file()


# ---------------------------------------------------------------------- one number per claim
@pytest.fixture(scope="module")
def thesis_events(tmp_path_factory) -> str:
    """``index.md`` of the shipped addition and extraction experiments."""
    out = tmp_path_factory.mktemp("thesis")
    return reproduce(out, only=["addition", "extraction"], progress=False, log=lambda _line: None).read_text()


def _section(index: str, name: str) -> str:
    return index.split(f"\n## {name}\n", 1)[1].split("\n## ", 1)[0]


_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)? (?:m/s|m|s|edges)(?![\w/])")


@pytest.mark.parametrize("name", ["addition", "extraction"])
def test_docs_thesis_rows_quote_what_reproduce_prints(thesis_events, name):
    """The rows of the reproduction table (docs/reproduction.md, once the README's) quote
    numbers that a fresh ``reproduce`` prints."""
    page = (ROOT / "docs" / "reproduction.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith(f"| {name} ("))
    measured = row.split(" | ")[-1]
    quoted = _NUMBER.findall(measured)
    assert len(quoted) >= 7, quoted
    section = _section(thesis_events, name)
    for number in quoted:
        assert re.search(r"(?<![\w.])" + re.escape(number) + r"(?![\w/])", section), (number, section)


def test_report_explains_every_na_and_keeps_times_on_the_grid(thesis_events):
    assert re.findall(r"(?<!\w)n/a(?! \()", thesis_events) == []  # every n/a says why
    assert thesis_events.count("n/a (") == 5
    extraction = _section(thesis_events, "extraction")
    assert "n/a (did not re-settle before the next event, at 31.7 s)" in extraction
    assert (
        "n/a (nexus_2 has no counted edges in the window; a scripted robot's edges do not count)"
        in extraction
    )
    addition = _section(thesis_events, "addition")
    assert "n/a (every edge touches nexus_2 or its neighbours)" in addition
    # 3 significant digits everywhere: a time reads 31.7 s, never 31.70000000000018 s.
    numbers = re.findall(r"\d+\.\d+", thesis_events)
    assert numbers and all(len(n.replace(".", "").lstrip("0")) <= 3 for n in numbers), numbers


def test_config_and_ablation_options_reach_the_controller(tmp_path, monkeypatch):
    """``estimator_mismatch`` runs with its config's policy and options (appendix estimator,
    c2 = 2.9, dead zone on: the drift stops), an ablation row with its own (dead zone off: it
    drifts on). The scenario is cut to 20 s by patching what reproduce loads, not the path the
    options take to the controller; drift is measured over the last 10 s."""

    def short(name):
        return load_config(name, overrides=["world.max_time=20"])

    monkeypatch.setattr(
        reproduce_module, "thesis_experiments", lambda folder=None: [short("thesis/estimator_mismatch")]
    )
    monkeypatch.setattr(reproduce_module, "load_config", short)
    out = tmp_path / "thesis"
    index = reproduce(out, only=["estimator_mismatch", "ablation/appendix_nodeadzone"], progress=False)
    own = json.loads((out / "estimator_mismatch" / "metrics.json").read_text())
    row = json.loads((out / "ablation" / "appendix_nodeadzone" / "metrics.json").read_text())
    appendix = {"estimator": "appendix", "c2": 2.9}  # configs/thesis/estimator_mismatch.yaml
    assert own["policy"] == {"name": "thesis-estimator", "options": {**appendix, "v_min": 0.02}}
    assert row["policy"] == {"name": "thesis-estimator", "options": {**appendix, "v_min": 0.0}}
    assert own["centroid"]["drift_speed"] < 1e-9
    assert row["centroid"]["drift_speed"] > 1e-3
    assert (
        'Policy: `thesis-estimator` {"estimator": "appendix", "c2": 2.9, "v_min": 0.02}' in index.read_text()
    )


def test_the_report_compares_learned_policies_with_the_controller(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from formation_env.experiments import reproduce as module

    monkeypatch.setitem(module.COMPARISON, "scenarios", "thesis/addition")
    monkeypatch.setitem(module.COMPARISON, "seeds", "0")
    monkeypatch.chdir(tmp_path)  # reproduce --out runs, typed in tmp_path
    index = module.reproduce(Path("runs"), only=["learned_vs_controller"], progress=False, log=lambda _: None)
    tmp_path = tmp_path / "runs"
    text = index.read_text()
    assert "## Learned policies vs the thesis controller" in text
    # the regenerate command runs from where reproduce was run
    assert "--seeds 0 --out runs/learned_vs_controller`" in text
    assert (
        "--out runs/learned_vs_controller`" in (tmp_path / "learned_vs_controller" / "summary.md").read_text()
    )
    rows = [line for line in text.splitlines() if line.startswith("| addition |")]
    assert [row.split("|")[2].strip() for row in rows] == [
        "`thesis`",
        "`learned:join_near@learner+thesis`",
        "`learned:formation`",
    ]
    cells = (tmp_path / "learned_vs_controller" / "cells.csv").read_text().splitlines()
    assert len(cells) == 1 + 3
    # the thesis row quotes the same steady RMS as the thesis experiment's own metrics
    thesis = next(line for line in cells[1:] if line.startswith("thesis,"))
    assert f"{float(thesis.split(',')[6]):.4f}" in rows[0]


def test_without_the_models_the_comparison_is_skipped_and_said_so(tmp_path, monkeypatch):
    from formation_env.experiments import reproduce as module

    monkeypatch.setitem(module.COMPARISON, "policies", "learned:not_shipped")
    lines = []
    text = module.reproduce(
        tmp_path, only=["learned_vs_controller"], progress=False, log=lines.append
    ).read_text()
    assert "Skipped: --policies: learned:not_shipped" in text
    assert lines and "skipped" in lines[0]


def test_progress_without_a_terminal_is_a_line_per_finished_experiment(tmp_path, capsys, monkeypatch):
    """``make demo > log``: no bars (stderr is not a terminal), so one line per experiment with
    the count and the time so far; on a terminal the bars say it and these lines are not written."""
    configs = tmp_path / "configs"
    _short_copy(configs, "basic_4", max_time=1.0)
    _short_copy(configs, "basic_4_second", max_time=1.0)
    lines: list[str] = []
    reproduce(tmp_path / "log", config_dir=configs, progress=True, log=lines.append)
    assert lines[0] == "reproduce: 2 experiments to run, 0 up to date"
    assert [re.sub(r", \d+ s\)$", ", T s)", line) for line in lines[1:]] == [
        "basic_4: done (1 of 2, T s)",
        "basic_4_second: done (2 of 2, T s)",
    ]
    assert capsys.readouterr().err == ""  # tqdm drew nothing on the captured stream

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", Terminal())
    lines.clear()
    reproduce(tmp_path / "tty", config_dir=configs, progress=True, log=lines.append)
    assert lines == [] and "basic_4_second: files" in sys.stderr.getvalue()  # the bars instead


def test_milestones_count_items_or_tenths_with_the_time_so_far():
    ticks = iter([0.0, *range(1, 100)])
    lines: list[str] = []
    tenths = Milestones(40, lines.append, unit="cells", what="benchmark", clock=lambda: float(next(ticks)))
    for _ in range(40):
        tenths.done()
    assert lines == [f"benchmark: {k} of 40 cells ({k} s)" for k in range(4, 41, 4)]
    assert not bars_shown(io.StringIO()) and bars_shown(type("T", (), {"isatty": lambda self: True})())


def test_experiments_in_worker_processes_give_the_same_results(tmp_path):
    """``workers=2`` runs each experiment whole in a spawned process: every metrics file, key
    and the index equal a run here, and each finished experiment is one line on the log."""
    configs = tmp_path / "configs"
    _short_copy(configs, "basic_4", max_time=2.0)
    _short_copy(configs, "basic_4_second", max_time=1.5)
    here, there = tmp_path / "here", tmp_path / "there"
    reproduce(here, config_dir=configs, progress=False, log=lambda _: None)
    lines: list[str] = []
    reproduce(there, config_dir=configs, progress=False, log=lines.append, workers=2)
    assert sorted(line.split(": ")[0] for line in lines) == ["basic_4", "basic_4_second"]
    assert sorted(line.split(": ")[1].split(",")[0] for line in lines) == ["done (1 of 2", "done (2 of 2"]
    for name in ("basic_4", "basic_4_second"):
        for file in ("metrics.json", "key.json", "config.yaml"):
            assert (here / name / file).read_bytes() == (there / name / file).read_bytes()
    assert (here / "index.md").read_text() == (there / "index.md").read_text()
