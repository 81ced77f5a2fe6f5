"""Every example in the docs runs: the ```python blocks of the Markdown pages (the README and
every page of the site in ``docs/``) and the ``>>>`` doctests of every module of
``formation_env`` and ``baselines``; the generated pages are up to date; the README's headline
numbers are the committed results'.

Each block runs in a fresh namespace with the working directory set to a temporary directory
in which ``configs/`` points at the repository's scenarios, so examples may name configs
either way (``"basic_4"`` or ``"configs/thesis/basic_4.yaml"``) and write files freely.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import json
import pkgutil
import re
from pathlib import Path

import pytest

import baselines
import formation_env

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "configs" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

_FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)

#: Optional dependencies of the viz modules; their doctests are skipped when one is missing.
_VIZ_DEPENDENCIES = ("pygame", "matplotlib", "PIL")


def python_blocks(text: str) -> list[tuple[int, str]]:
    """The ```python blocks of a Markdown text as ``(first line number, source)`` pairs."""
    return [(text.count("\n", 0, match.start(1)) + 1, match.group(1)) for match in _FENCE.finditer(text)]


def _block_cases() -> list:
    cases = []
    for page in PAGES:
        for line, source in python_blocks(page.read_text(encoding="utf-8")):
            name = f"{page.relative_to(ROOT)}:{line}"
            cases.append(pytest.param(name, source, id=name))
    return cases


def run_block(name: str, source: str) -> dict:
    """Execute one block in a fresh namespace (its tracebacks name ``name``)."""
    namespace: dict = {"__name__": "__docs__"}
    exec(compile(source, name, "exec"), namespace)
    return namespace


@pytest.fixture
def docs_cwd(tmp_path, monkeypatch) -> Path:
    """A temporary working directory in which ``configs/`` is the repository's."""
    (tmp_path / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(("name", "source"), _block_cases())
def test_markdown_python_block_runs(name: str, source: str, docs_cwd: Path) -> None:
    run_block(name, source)


def test_every_page_has_its_examples() -> None:
    counts = {
        str(page.relative_to(ROOT)): len(python_blocks(page.read_text(encoding="utf-8"))) for page in PAGES
    }
    assert counts["README.md"] >= 1 and counts["configs/README.md"] >= 1
    assert counts["docs/conventions.md"] >= 2 and counts["docs/thesis.md"] >= 3
    # The examples that moved from the README to the site's pages.
    assert counts["docs/environment.md"] >= 2 and counts["docs/vector.md"] >= 1
    assert counts["docs/learner-tasks.md"] >= 1 and counts["docs/ray.md"] >= 1


def test_schema_page_is_generated() -> None:
    """``configs/README.md`` (the site's schema, included by docs/scenarios.md) is what
    ``python -m formation_env.config`` prints today."""
    import contextlib
    import io

    from formation_env.config.reference import main

    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main([]) == 0
    assert (ROOT / "configs" / "README.md").read_text(encoding="utf-8") == text.getvalue(), (
        "configs/README.md is stale: python -m formation_env.config > configs/README.md"
    )


def test_every_page_is_in_the_site() -> None:
    """Each Markdown page of docs/ is in a toctree of docs/index.md (Sphinx warns otherwise)."""
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"^([\w-]+(?:/[\w-]+)?)$", index, re.MULTILINE))
    for page in sorted((ROOT / "docs").glob("*.md")):
        if page.stem != "index":
            assert page.stem in listed, f"docs/{page.name} is in no toctree of docs/index.md"


# ------------------------------------------------------------------ README rows = committed results


def _table_rows(text: str) -> list[list[str]]:
    """The cells of every Markdown table row of ``text`` (separator rows left out)."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not re.fullmatch(r"[|\-: ]+", line):
            rows.append([cell.strip() for cell in line.strip().strip("|").split(" | ")])
    return rows


def _summary_sections(text: str, task: str) -> list[str]:
    """The ``### task: ...`` and ``### run (task task): ...`` sections of results/train/summary.md."""
    sections = text.split("\n### ")[1:]
    return [s for s in sections if s.startswith(f"{task}:") or s.split(":", 1)[0].endswith(f"(task {task})")]


def test_readme_learner_rows_are_the_committed_results() -> None:
    """Each row of the README's learner-task table repeats its driver's row of
    ``results/train/summary.md`` (success, time to success, peak displacement) in a section of
    that task."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    summary = (ROOT / "results" / "train" / "summary.md").read_text(encoding="utf-8")
    rows = [
        row for row in _table_rows(readme) if row[0] in ("join_near", "join_far", "leave", "leave_interior")
    ]
    assert len(rows) >= 11
    for task, driver, *cells in rows:
        committed = [
            row
            for section in _summary_sections(summary, task)
            for row in _table_rows(section)
            if row[0] == driver
        ]
        assert [row[1:4] for row in committed].count(cells) >= 1, (task, driver, committed)


def test_readme_shared_policy_rows_are_the_committed_results() -> None:
    """The README's shared-policy rows repeat the churn rows of the runs' summary.md files."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    header = "churn episodes (60 s)"
    columns = ("steady RMS edge error, m", "episodes with collisions", "events re-settled")
    #: README row -> (run folder under results/train, driver row of its summary.md)
    sources = {
        "learned (PPO from scratch, `learned:formation`)": ("formation", "learned"),
        "learned (DAgger, `learned:formation_dagger`)": ("formation_dagger", "learned"),
        "learned (DAgger, then PPO; memoryless dead zone)": ("experiments/formation_dagger_ppo", "learned"),
        "learned (DAgger, then PPO through the thesis's anti-shake rule, "
        "`learned:formation_dagger_ppo_hysteresis`)": ("formation_dagger_ppo_hysteresis", "learned"),
        "learned (the same, PPO exploring at 0.074 m/s, `learned:formation_dagger_ppo_explore`)": (
            "formation_dagger_ppo_explore",
            "learned",
        ),
        "learned (the same on RLlib, `learned:formation_dagger_ppo_rllib`)": (
            "formation_dagger_ppo_rllib",
            "learned",
        ),
        "learned (DAgger, then PPO exploring with a centralised critic and the speed term, "
        "`learned:formation_dagger_mappo`)": ("formation_dagger_mappo", "learned"),
        "thesis": ("formation", "thesis"),
    }

    def table(text: str) -> dict[str, dict[str, str]]:
        rows = _table_rows(text)
        start = next(i for i, row in enumerate(rows) if row[0] == header)
        names, out = rows[start], {}
        for row in rows[start + 1 :]:
            if len(row) != len(names) or row[0] in out:
                break
            out[row[0]] = dict(zip(names, row, strict=True))
        return out

    ours = table(readme)
    assert set(ours) == set(sources)
    for driver, row in ours.items():
        run, name = sources[driver]
        committed = table((ROOT / "results" / "train" / run / "summary.md").read_text(encoding="utf-8"))
        assert {c: row[c] for c in columns} == {c: committed[name][c] for c in columns}, driver


def test_readme_ablation_rows_are_the_committed_results() -> None:
    """The README's single-change ablation rows repeat ``results/train/ablation/ablation.json``."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    committed = json.loads((ROOT / "results" / "train" / "ablation" / "ablation.json").read_text())
    #: README row (its first cell, up to any note in brackets) -> ablation variant
    variants = {
        "none: the thesis controller": "thesis",
        "none: the recipe": "base",
        "exploration 7x wider (log std -1)": "exploration_wide",
        "no root error term": "no_root_error",
        "no critic warm-up": "no_critic_warmup",
        "centralised critic on `state()`": "state_critic",
        "memoryless dead zone": "memoryless_dead_zone",
        "no DAgger start (PPO from scratch)": "from_scratch",
        "action range 0.6 m/s instead of 0.2 m/s": "action_full_range",
        "objects without their ranges": "no_ranges",
        "speed term 0.5": "speed_term",
    }
    rows = {row[0]: row[1:] for row in _table_rows(readme) if row[0] in variants}
    assert set(rows) == set(variants)
    reference = committed["thesis"]["steady_rms_mean"]
    for label, (steady, collisions, resettled, scenarios) in rows.items():
        row = committed[variants[label]]
        mean = row["steady_rms_mean"]
        assert steady == f"{mean:.4f} m ({mean / reference:.2f}x)", label
        assert collisions == f"{row['episodes_with_collisions']}/{row['episodes']}", label
        assert resettled == f"{row['resettled']}/{row['events']}", label
        run = row["larger_episodes"] == 40
        assert scenarios.split(" (")[0] == (f"{row['larger_success']}/40" if run else "–"), label


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def heading_anchors(text: str) -> set[str]:
    """GitHub's anchors of the Markdown headings in ``text`` (lower case, punctuation dropped,
    spaces to hyphens)."""
    headings = re.findall(r"^#+[ \t]+(.+?)[ \t]*$", text, re.MULTILINE)
    return {re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-") for heading in headings}


def test_heading_anchors_follow_github() -> None:
    assert heading_anchors("# Title\n## Perception (Algorithms 1-6)\n") == {
        "title",
        "perception-algorithms-1-6",
    }


@pytest.mark.parametrize("page", PAGES, ids=lambda page: str(page.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    """Links between the pages point at files of the repository (and at headings that exist)."""
    for target in _LINK.findall(page.read_text(encoding="utf-8")):
        if re.match(r"^[a-z]+:", target):
            continue  # an external address
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        assert linked.exists(), f"{page.name}: link to a missing file {target}"
        if anchor:
            assert anchor in heading_anchors(linked.read_text(encoding="utf-8")), (
                f"{page.name}: no heading #{anchor}"
            )


def test_block_extraction_finds_only_python_fences() -> None:
    text = "intro\n```bash\nmake demo\n```\n\n```python\nx = 1\ny = 2\n```\ntail\n```python\nz = 3\n```\n"
    assert python_blocks(text) == [(7, "x = 1\ny = 2\n"), (12, "z = 3\n")]


def test_a_broken_block_fails(docs_cwd: Path) -> None:
    source = 'import formation_env\nformation_env.parallel_env("no_such_scenario")\n'
    with pytest.raises(formation_env.ConfigError, match="no_such_scenario"):
        run_block("README.md:1", source)
    with pytest.raises(AssertionError, match="broken example") as info:
        run_block("README.md:2", 'assert 1 + 1 == 3, "broken example"\n')
    assert info.traceback[-1].frame.code.raw.co_filename == "README.md:2"  # names page and line


# --------------------------------------------------------------------------- doctests


def _modules() -> list[str]:
    names = []
    for package in (formation_env, baselines):
        names.append(package.__name__)
        for info in pkgutil.walk_packages(package.__path__, prefix=f"{package.__name__}."):
            if info.name.rsplit(".", 1)[-1] != "__main__":
                names.append(info.name)
    return sorted(names)


MODULES = _modules()


def _examples(module_name: str) -> list[doctest.DocTest]:
    module = importlib.import_module(module_name)
    tests = doctest.DocTestFinder(exclude_empty=True).find(module, module_name)
    # under mutmut every function also has copies named x_<name>__mutmut_<k> that carry its
    # docstring: run each example once, through the function itself
    return [test for test in tests if test.examples and "__mutmut_" not in test.name]


@pytest.mark.parametrize("module_name", MODULES)
def test_module_doctests_run(module_name: str, docs_cwd: Path) -> None:
    if module_name.startswith("formation_env.viz"):
        for dependency in _VIZ_DEPENDENCIES:
            if importlib.util.find_spec(dependency) is None:
                pytest.skip(f"{module_name} needs {dependency} (the render extra)")
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in _examples(module_name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, (
        f"{result.failed} of {result.attempted} doctest examples failed in {module_name}"
    )


def test_doctests_cover_the_teaching_examples() -> None:
    with_examples = {name for name in MODULES if _examples(name)}
    assert {
        "formation_env",
        "formation_env.sim.ids",
        "formation_env.sim.lattice",
        "formation_env.config.errors",
        "formation_env.analysis.recording",
    } <= with_examples


def test_the_benchmark_pages_tables_are_the_committed_sweeps():
    """docs/benchmark.md's tables are what benchmarks/bench_tables.py makes of results/bench/summary.csv."""
    from benchmarks.bench_tables import BEGIN, END, tables

    page = (ROOT / "docs" / "benchmark.md").read_text(encoding="utf-8")
    shown = page[page.index(BEGIN) + len(BEGIN) : page.index(END)].strip()
    assert shown == tables(ROOT / "results" / "bench" / "summary.csv").strip()


def test_a_policy_the_tables_do_not_name_gets_a_column_of_its_own(tmp_path):
    """A benchmarked policy missing from bench_tables.COLUMNS is shown under its spec, after the
    named ones, not dropped."""
    import csv

    from benchmarks.bench_tables import tables

    with (ROOT / "results" / "bench" / "summary.csv").open(newline="") as file:
        rows = list(csv.DictReader(file))
    for row in rows:
        if row["policy"] == "zero":
            row["policy"] = "runs/mine/model.zip"
    path = tmp_path / "summary.csv"
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    head = next(line for line in tables(path).splitlines() if line.startswith("| scenario"))
    assert head.endswith("| random | runs/mine/model.zip |") and "| zero |" not in head


def test_the_ablation_table_is_the_committed_episodes():
    """docs/starting-right.md's ablation table is what benchmarks/shared_policy_ablation.py
    makes of results/train/ablation/episodes.jsonl."""
    from benchmarks.shared_policy_ablation import BEGIN, END, markdown, read_episodes, summarise

    page = (ROOT / "docs" / "starting-right.md").read_text(encoding="utf-8")
    shown = page[page.index(BEGIN) + len(BEGIN) : page.index(END)].strip()
    assert shown == markdown(summarise(read_episodes(ROOT / "results" / "train" / "ablation"))).strip()
