"""The whole package's mutation score from a seeded random sample of its mutants.

``make mutate`` runs every one of the 26,981 mutants, which does not fit two cores (a surviving one pays for every test that reaches its function: docs/testing.md). This
script runs a random sample of them through the same mutmut configuration
(``[tool.mutmut]`` in ``pyproject.toml``, its selection of in-process tests, the same environment) and
reports the share killed with a Wilson interval, per package and over the whole package:

1. **prepare**: mutmut generates every mutant into ``mutants/`` and maps each mutated
   function to the tests that reach it (its own first steps of ``mutmut run``);
2. **sample**: every mutant name is put in its package (the grouping of ``make mutate``'s
   table), and ``--size`` of them are drawn without replacement, stratified by package with
   proportional allocation, by a ``numpy`` generator seeded with ``--seed``: the same
   source, size and seed draw the same mutants. The draw is made once: a draw with a
   record keeps its recorded mutants (:func:`keep_draw`) when the source has changed since,
   so that a fix that adds or removes a few mutants re-judges what it changed instead of
   re-drawing every package after it (the generator's stream would move). A kept name whose
   function changed is judged again (it names the mutation at that place of the new code);
   a name that no longer exists is replaced by a seeded pick from its package;
3. **run**: ``mutmut run`` on the drawn names not yet checked (without its clean run of
   their tests, which the prepare step's stats run has just done); mutmut stores each
   verdict in ``mutants/`` as it comes, and a mutant with a verdict there (an interrupted
   run, or ``make mutate``) is not run again. Every ``--record-every`` seconds the drawn
   mutants' verdicts so far go to ``OUT/verdicts.json`` with the hash of each one's function
   (committed), and a run in another checkout restores them first: a killed mutant while
   its function's source is unchanged, a survivor while the test files that reach its
   function (and the shared ``conftest.py``) are unchanged too. A survivor whose reaching
   tests changed meets only the tests in new or changed files, or that its snapshot's
   selection left out (the record keeps each snapshot's; it has survived the others):
   tests added in one session cost the next one their own time, not the whole suite's. A
   sample of 800 takes several sessions (a surviving mutant of a function that every test
   calls runs ~600 s of tests), so it goes on where the last one stopped;
4. **score**: ``killed`` counts mutmut's killed, timeout and segfault verdicts, as
   ``make mutate`` does; ``no tests`` (no selected test reaches the function) and
   ``survived`` count against the score. Over the whole package the estimate is the
   stratified one, ``sum_p W_p k_p / n_p`` with ``W_p`` the package's share of all mutants,
   and its interval the Wilson interval at the effective sample size.

Each draw has its folder ``OUT/sample_<size>_seed_<seed>/``: ``verdicts.json`` (the record
above), and, once every drawn mutant has a verdict, ``sample.json`` (every drawn mutant with
its verdict, the per-package table and the source's hash), ``summary.md`` and
``survivors.txt`` (``mutmut show NAME`` prints a survivor's diff), each written atomically.

``--status`` prints where a draw stands from its committed record alone, without running
mutmut (``make mutate-status``): the table over the mutants judged so far, how many are still
unjudged and the best case if each of them is killed; for a finished draw it also rewrites
``summary.md`` from ``sample.json`` and the record. A survivor no test can tell from the
original (an equivalent mutant) may be listed in ``OUT/equivalent.json`` with the hash of
its function and a one-line reason; the status and ``summary.md`` then give the shares
without those as well, never instead, and an entry lapses when its function changes.

Seed 0 is the development draw: its survivors say which tests to write. The score is the
measured draw's, seed 1 (the Makefile's default), whose survivors are not used to write tests:
tests aimed at the very mutants that measure them would bias the estimate upwards. Run::

    make mutate-sample            # = python -m benchmarks.mutation_sample --size 800 --seed 1 --out results/mutation

It needs the mutate environment (``NUMBA_DISABLE_JIT=1 FORMATION_ENV_LIDAR=numpy
HYPOTHESIS_PROFILE=mutate``), which the Makefile target sets; run directly, the script sets
it for its mutmut children itself.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
import os
import subprocess
import sys
from collections import Counter
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from formation_env.experiments.benchmark.stats import wilson_interval
from formation_env.util.atomic import write_text_atomic

__all__ = [
    "KILLED",
    "MUTATE_ENV",
    "allocate",
    "draw",
    "equivalent_mutants",
    "keep_draw",
    "main",
    "package_of",
    "score",
    "standing",
    "status",
    "write_summary",
]

#: mutmut's verdicts that count as killed (as in ``make mutate``'s table).
KILLED = frozenset({"killed", "timeout", "segfault"})
#: The environment of ``make mutate`` (numba off: its kernels cannot take mutmut's trampolines).
MUTATE_ENV = {"NUMBA_DISABLE_JIT": "1", "FORMATION_ENV_LIDAR": "numpy", "HYPOTHESIS_PROFILE": "mutate"}

_PREPARE = """
from mutmut.__main__ import (copy_also_copy_files, copy_src_dir, create_mutants, collect_or_load_stats,
    get_mutant_runner, set_mutant_under_test, setup_source_paths, store_lines_covered_by_tests)
from pathlib import Path
Path("mutants").mkdir(exist_ok=True)
set_mutant_under_test("mutant_generation")
copy_src_dir(); copy_also_copy_files(); setup_source_paths(); store_lines_covered_by_tests()
create_mutants({children})
collect_or_load_stats(get_mutant_runner({children}), apply_config_invalidation=True)
"""

#: ``mutmut run NAMES`` without its clean run of the drawn mutants' tests: the prepare step's
#: stats run has just run every selected test on the same source and stops on a failure, and
#: the clean run (most of the suite in one process) would cost more than the mutants.
_RUN = """
import json
import mutmut.__main__ as cli
from pathlib import Path
runner_of = cli.get_mutant_runner
def without_clean_run(*args, **kwargs):
    runner = runner_of(*args, **kwargs)
    runner.run_clean_tests = lambda tests=None: 0
    return runner
cli.get_mutant_runner = without_clean_run
only_tests = json.loads(Path("{only}").read_text())
collect_or_load = cli.collect_or_load_stats
def with_only_tests(*args, **kwargs):
    collect_or_load(*args, **kwargs)
    for function, tests in only_tests.items():
        cli.state().tests_by_mangled_function_name[function] = set(tests)
cli.collect_or_load_stats = with_only_tests
cli._run(Path("{names}").read_text().split(), {children})
"""


def package_of(name: str) -> str:
    """The package of mutant ``name`` (``formation_env.sim.world.x_step__mutmut_3``) as
    ``make mutate``'s table groups them: ``sim``, ``env.py``, ``experiments/benchmark``,
    ``baselines/thesis``..."""
    parts = name.split(".")
    if parts[0] == "baselines":
        return f"baselines/{parts[1]}" if parts[1] in ("learned", "thesis") else "baselines"
    package = parts[1]
    if package in ("env", "vector"):
        return f"{package}.py"
    if package == "experiments" and parts[2] == "benchmark":
        return "experiments/benchmark"
    return package


def allocate(sizes: dict[str, int], total: int) -> dict[str, int]:
    """Proportional allocation of ``total`` draws over strata of ``sizes`` (largest remainders;
    every stratum gets at least one draw when ``total`` allows)."""
    population = sum(sizes.values())
    if not 0 < total <= population:
        raise ValueError(f"--size: must be in 1..{population} (the number of mutants), got {total}")
    exact = {p: total * n / population for p, n in sizes.items()}
    counts = {p: min(sizes[p], max(1, int(e))) if total >= len(sizes) else int(e) for p, e in exact.items()}
    order = sorted(sizes, key=lambda p: exact[p] - int(exact[p]), reverse=True)
    while sum(counts.values()) < total:
        for p in order:
            if sum(counts.values()) < total and counts[p] < sizes[p]:
                counts[p] += 1
    while sum(counts.values()) > total:  # the minimum of one overshot: take from the largest
        largest = max(counts, key=lambda p: counts[p])
        counts[largest] -= 1
    return counts


def draw(names: list[str], size: int, seed: int) -> list[str]:
    """``size`` of ``names`` drawn without replacement, stratified by :func:`package_of` with
    :func:`allocate`; sorted, and the same for the same names, size and seed."""
    strata: dict[str, list[str]] = {}
    for name in sorted(names):
        strata.setdefault(package_of(name), []).append(name)
    counts = allocate({p: len(v) for p, v in strata.items()}, size)
    rng = np.random.default_rng(seed)
    drawn = []
    for package in sorted(strata):
        members = strata[package]
        drawn += [members[i] for i in rng.choice(len(members), size=counts[package], replace=False)]
    return sorted(drawn)


def keep_draw(names: list[str], seed: int, previous: list[str]) -> list[str]:
    """The recorded draw ``previous`` on the population ``names`` of now; sorted.

    Every recorded name that still exists is kept. Each one that no longer exists (its
    function lost mutants or is gone) is replaced by a pick, from a generator seeded with
    ``seed``, among its package's mutants not in the draw, so each package keeps its count;
    one whose package has no other mutant left is dropped. The same names, seed and record
    give the same draw. New mutants enter the draw only as replacements: a bias bounded by
    the share of the population that changed since the draw was made.
    """
    present = set(names)
    kept = {n for n in previous if n in present}
    gone = sorted(n for n in previous if n not in present)
    rng = np.random.default_rng(seed)
    for name in gone:
        package = package_of(name)
        pool = sorted(n for n in names if package_of(n) == package and n not in kept)
        if pool:
            kept.add(pool[int(rng.integers(len(pool)))])
    return sorted(kept)


def _recorded_draw(out: Path, size: int, seed: int) -> list[str] | None:
    """The mutants ``OUT/verdicts.json`` records as drawn for this size and seed, if any."""
    path = out / "verdicts.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if (record.get("size"), record.get("seed")) != (size, seed) or "drawn" not in record:
        return None
    return list(record["drawn"])


def score(
    verdicts: dict[str, str], population: dict[str, int], *, confidence: float = 0.95
) -> dict[str, Any]:
    """Per package and in all: mutants drawn, killed, the share killed with its Wilson
    interval; over the whole package the stratified estimate weighted by ``population``
    (mutants per package), with the Wilson interval at the effective sample size."""
    rows: dict[str, dict[str, Any]] = {}
    for package in sorted(population):
        mine = [v for n, v in verdicts.items() if package_of(n) == package]
        if not mine:
            continue
        killed = sum(v in KILLED for v in mine)
        low, high = wilson_interval(killed, len(mine), confidence=confidence)
        rows[package] = {
            "mutants": population[package],
            "drawn": len(mine),
            "killed": killed,
            "no_tests": sum(v == "no tests" for v in mine),
            "share": killed / len(mine),
            "interval": [low, high],
        }
    total = sum(population[p] for p in rows)
    estimate = sum(population[p] / total * r["share"] for p, r in rows.items())
    variance = sum(
        (population[p] / total) ** 2 * r["share"] * (1 - r["share"]) / r["drawn"] for p, r in rows.items()
    )
    effective = (
        estimate * (1 - estimate) / variance if variance > 0 else sum(r["drawn"] for r in rows.values())
    )
    low, high = wilson_interval(round(estimate * effective), max(1, round(effective)), confidence=confidence)
    return {
        "packages": rows,
        "total": {
            "mutants": total,
            "drawn": sum(r["drawn"] for r in rows.values()),
            "killed": sum(r["killed"] for r in rows.values()),
            "no_tests": sum(r["no_tests"] for r in rows.values()),
            "share": estimate,
            "interval": [low, high],
            "effective_n": effective,
        },
    }


def equivalent_mutants(out: Path, record: dict[str, Any]) -> dict[str, str]:
    """The drawn survivors judged equivalent (no test can tell them from the original), with
    the reason for each: ``OUT/equivalent.json`` maps a mutant's name to ``{"function": its
    function's hash, "reason": one line}``. An entry counts only while the record holds the
    mutant as a survivor of the same function source (the hash of its ``verdicts.json``
    entry): an edit of the function, or a test that kills it, ends it. An entry without a
    reason, or of a mutant not drawn, is an error naming it."""
    path = out / "equivalent.json"
    if not path.is_file():
        return {}
    claims = json.loads(path.read_text())
    entries = record.get("mutants", {})
    equivalent = {}
    for name, claim in sorted(claims.items()):
        if not isinstance(claim, dict) or not str(claim.get("reason", "")).strip():
            raise ValueError(f"{path}: {name}: needs a non-empty 'reason'")
        if name not in record.get("drawn", entries):  # every judged mutant is a drawn one
            raise ValueError(f"{path}: {name}: not a mutant of this draw")
        entry = entries.get(name)
        if entry and entry[1] == "survived" and entry[0] == claim.get("function"):
            equivalent[name] = claim["reason"]
    return equivalent


def status(out: Path, population: dict[str, int] | None = None) -> str:
    """Where a draw stands from its record (``OUT/verdicts.json``, no mutmut run): the
    table of :func:`markdown` over the judged mutants, how many are still unjudged, the best
    case if every one of them is killed, and the share without the survivors judged
    equivalent (:func:`equivalent_mutants`). ``population`` (mutants per package) is the
    record's, else this one, else counted in ``mutants/``."""
    path = out / "verdicts.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no record of this draw (run it first)")
    record = json.loads(path.read_text())
    population = record.get("population") or population
    if not population and Path("mutants").is_dir():  # an older record: count mutmut's mutants
        population = dict(Counter(package_of(n) for n in _verdicts()))
    if not population:
        raise ValueError(f"{path}: records no population per package; run it once with mutants/ present")
    judged = {n: e[1] for n, e in record["mutants"].items()}
    result = {"size": record["size"], "seed": record["seed"], "score": score(judged, population)}
    drawn = result["score"]["total"]["drawn"]
    table = markdown(result).replace(
        f"from a random sample of {drawn} of",
        f"so far: the {drawn} judged mutants of a random sample of {record['size']} of",
    )
    return table + "\n" + standing(out, record)


def standing(out: Path, record: dict[str, Any]) -> str:
    """Two or three sentences on a draw's record: judged and killed so far, the best case if
    every unjudged mutant is killed, and both without the survivors judged equivalent."""
    judged = {n: e[1] for n, e in record["mutants"].items()}
    size = record["size"]
    killed = sum(v in KILLED for v in judged.values())
    equivalent = equivalent_mutants(out, record)
    lines = [
        f"{len(judged)} of {size} drawn mutants judged, {killed} killed ({100 * killed / max(1, len(judged)):.1f} %); "
        f"{size - len(judged)} not yet judged: if every one of them is killed, {100 * (killed + size - len(judged)) / size:.1f} %.",
    ]
    if equivalent:
        rest = {n: v for n, v in judged.items() if n not in equivalent}
        kept = sum(v in KILLED for v in rest.values())
        lines.append(
            f"{len(equivalent)} survivors are judged equivalent (`equivalent.json`, a reason each); without them "
            f"{kept} of {len(rest)} judged are killed ({100 * kept / max(1, len(rest)):.1f} %), at best "
            f"{100 * (kept + size - len(judged)) / (size - len(equivalent)):.1f} %."
        )
    return "\n".join(lines) + "\n"


def write_summary(out: Path) -> str:
    """Write ``OUT/summary.md`` (atomically) from the finished draw's ``sample.json`` (the
    table of :func:`markdown`) and its record (:func:`standing`, which reads
    ``equivalent.json``), and return it: the run writes it, and ``--status`` again, so that an
    equivalence claim added or lapsed after the run shows in it."""
    result = json.loads((out / "sample.json").read_text())
    summary = markdown(result) + "\n" + standing(out, json.loads((out / "verdicts.json").read_text()))
    write_text_atomic(out / "summary.md", summary)
    return summary


def _env() -> dict[str, str]:
    return {**os.environ, **MUTATE_ENV}


def _verdicts() -> dict[str, str]:
    """Every generated mutant's current verdict, read from mutmut's ``.meta`` files (what
    ``mutmut results --all`` prints)."""
    from mutmut.stats import status_by_exit_code

    verdicts = {}
    for meta in Path("mutants").glob("**/*.py.meta"):
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        verdicts.update({name: status_by_exit_code[code] for name, code in codes.items()})
    return verdicts


def _source_hash() -> str:
    """sha256 over every mutated file (``pyproject``'s ``only_mutate`` minus ``do_not_mutate``)."""
    import tomllib

    config = tomllib.loads(Path("pyproject.toml").read_text())["tool"]["mutmut"]
    digest = hashlib.sha256()
    for path in sorted(Path(".").glob("**/*.py")):
        text = str(path)
        if any(fnmatch.fnmatch(text, p) for p in config["only_mutate"]) and not any(
            fnmatch.fnmatch(text, p) for p in config.get("do_not_mutate", [])
        ):
            digest.update(text.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def markdown(result: dict[str, Any]) -> str:
    """The sample's table: per package and in all."""
    total = result["score"]["total"]
    lines = [
        f"Mutation score from a random sample of {total['drawn']} of {total['mutants']} mutants "
        f"(seed {result['seed']}, stratified by package; `python -m benchmarks.mutation_sample "
        f"--size {result['size']} --seed {result['seed']}`); 95 % Wilson intervals.",
        "",
        "| package | mutants | drawn | killed | no test reaches it | killed, share (95 % CI) |",
        "|---|---|---|---|---|---|",
    ]
    for package, row in [*result["score"]["packages"].items(), ("**whole package**", total)]:
        low, high = row["interval"]
        lines.append(
            f"| {package} | {row['mutants']} | {row['drawn']} | {row['killed']} | {row['no_tests']} | "
            f"{100 * row['share']:.0f} % ({100 * low:.0f}-{100 * high:.0f} %) |"
        )
    return "\n".join(lines) + "\n"


#: mutmut's exit code of each verdict a kept record restores.
_EXIT_CODES = {"killed": 1, "timeout": 36, "segfault": -11, "survived": 0}


def _meta_paths() -> dict[str, Path]:
    """Every generated mutant's name and the mutmut ``.meta`` file that holds its verdict."""
    paths = {}
    for meta in Path("mutants").glob("**/*.py.meta"):
        for name in json.loads(meta.read_text())["exit_code_by_key"]:
            paths[name] = meta
    return paths


def _stats() -> dict[str, Any]:
    """mutmut's stats (``mutants/mutmut-stats.json``: function hashes, the tests reaching each function)."""
    return json.loads((Path("mutants") / "mutmut-stats.json").read_text())


def _function_hashes(names: list[str], stats: dict[str, Any] | None = None) -> dict[str, str]:
    """mutmut's hash of the source of each mutant's function (``mutants/mutmut-stats.json``)."""
    from mutmut.utils.format_utils import mangled_name_from_mutant_name

    hashes = (_stats() if stats is None else stats)["function_hashes"]
    return {n: hashes.get(mangled_name_from_mutant_name(n.replace("__init__.", "")), "") for n in names}


def _test_files() -> dict[str, str]:
    """sha256 of every test file in mutmut's copy of the tests (``mutants/tests``, made when the
    run started: the live ``tests/`` may have changed since), by path under ``mutants/``. The
    hash of a file that imports other modules of ``tests/`` (:func:`_local_imports`) covers
    them too, so a changed helper counts as a change of each file that uses it."""
    root = Path("mutants")
    paths = sorted((root / "tests").glob("**/*.py"))
    plain = {str(path.relative_to(root)): hashlib.sha256(path.read_bytes()).hexdigest() for path in paths}
    imports = {name: _local_imports(name, plain) for name in plain}
    files = {}
    for name, digest in plain.items():
        helpers, todo = set(), list(imports[name])
        while todo:  # every helper it uses, also through other helpers
            helper = todo.pop()
            if helper not in helpers and helper != name:
                helpers.add(helper)
                todo.extend(imports[helper])
        if not helpers:
            files[name] = digest
        else:
            payload = json.dumps([digest, sorted((h, plain[h]) for h in helpers)])
            files[name] = hashlib.sha256(payload.encode()).hexdigest()
    return files


def _local_imports(name: str, files: dict[str, str]) -> set[str]:
    """The modules beside it (files in ``files`` other than ``conftest.py``: helper modules, and
    test files whose builders it reuses) that the test file ``name`` (a path under
    ``mutants/``) imports: ``import helper``, ``from helper import x``, ``from tests.helper
    import x`` or ``from .helper import x``, as paths like ``files``'."""
    import ast

    candidates = {
        Path(other).stem: other
        for other in files
        if Path(other).parent == Path(name).parent and not _is_shared(other)
    }
    found = set()
    try:
        tree = ast.parse((Path("mutants") / name).read_bytes())
    except SyntaxError:
        return found
    for node in ast.walk(tree):
        modules = []
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            modules = [base] + [f"{base}.{alias.name}".lstrip(".") for alias in node.names]
        for module in modules:
            parts = module.split(".")
            stem = parts[1] if parts[0] == "tests" and len(parts) > 1 else parts[0]
            if stem in candidates:
                found.add(candidates[stem])
    return found


def _snapshot_id(files: dict[str, str], selected: dict[str, list[str]] | None = None) -> str:
    """One digest for a set of test files and their hashes, and with ``selected`` (the tests
    mutmut runs, :func:`_selected_tests`) for the pair of them."""
    payload: Any = files if selected is None else {"files": files, "selected": selected}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _selected_tests(stats: dict[str, Any] | None = None) -> dict[str, list[str]]:
    """The tests of ``[tool.mutmut]``'s selection that reach a mutated function (every test in
    mutmut's stats), as test names by file: the tests a survivor has met are the ones among
    these that reach its function."""
    stats = _stats() if stats is None else stats
    by_file: dict[str, set[str]] = {}
    for tests in stats.get("tests_by_mangled_function_name", {}).values():
        for test in tests:
            path, _, name = test.partition("::")
            by_file.setdefault(path, set()).add(name)
    return {path: sorted(names) for path, names in sorted(by_file.items())}


def _tests_hash() -> str:
    """The digest of every test file mutmut runs (:func:`_test_files`)."""
    return _snapshot_id(_test_files())


def _is_shared(path: str) -> bool:
    """A file under ``tests/`` that any test may use without importing it (``conftest.py``): a
    change to it may change every test. A helper module counts only for the test files that
    import it (:func:`_test_files`)."""
    return Path(path).name == "conftest.py"


def _reaching_tests(names: list[str], stats: dict[str, Any] | None = None) -> dict[str, list[str]]:
    """The test ids that reach each mutant's function, per mutmut's stats (``mutants/mutmut-stats.json``)."""
    from mutmut.utils.format_utils import mangled_name_from_mutant_name

    stats = _stats() if stats is None else stats
    tests = stats.get("tests_by_mangled_function_name", {})
    return {
        n: sorted(tests.get(mangled_name_from_mutant_name(n.replace("__init__.", "")), [])) for n in names
    }


def _reaching_tests_hashes(
    names: list[str], files: dict[str, str] | None = None, reaching: dict[str, list[str]] | None = None
) -> dict[str, str]:
    """sha256, per mutant, over the test files of the tests that reach its function and every
    shared file (:func:`_is_shared`): a survivor stays a survivor while these are unchanged,
    whatever else changed in the tests."""
    files = _test_files() if files is None else files
    shared = {p for p in files if _is_shared(p)}
    hashes = {}
    reaching = _reaching_tests(names) if reaching is None else reaching
    for name in names:
        used = sorted({t.split("::")[0] for t in reaching[name]} | shared)
        hashes[name] = _snapshot_id({p: files.get(p, "<missing>") for p in used})
    return hashes


def _record(out: Path, size: int, seed: int, drawn: list[str]) -> dict[str, str]:
    """Write ``OUT/verdicts.json``: the verdict of every drawn mutant checked so far with its
    function's hash; for a survivor also the hash of the tests that reach it and the id of
    the test files' snapshot it was judged against (``snapshots``: every file's hash), so that
    a later change to the tests reruns it against the changed tests only. A drawn mutant not
    checked here but kept in the earlier record (a survivor waiting to be checked again) keeps
    its entry. Written atomically; a later run, in another checkout, restores them. Returns
    the verdicts checked here."""
    path = out / "verdicts.json"
    previous = json.loads(path.read_text()) if path.is_file() else {}
    if (previous.get("size"), previous.get("seed")) != (size, seed):
        previous = {}
    every = _verdicts()
    checked = {n: v for n, v in every.items() if v != "not checked"}
    verdicts = {n: checked[n] for n in drawn if n in checked}
    stats = _stats()  # one read of mutmut's stats per record
    hashes = _function_hashes(list(verdicts), stats)
    files, selected = _test_files(), _selected_tests(stats)
    snapshot = _snapshot_id(files, selected)
    survivors = [n for n, v in verdicts.items() if v not in KILLED]
    tests = _reaching_tests_hashes(survivors, files, _reaching_tests(survivors, stats))
    entries = {n: [hashes[n], v, *([tests[n], snapshot] if n in tests else [])] for n, v in verdicts.items()}
    waiting = set(drawn) - set(verdicts)
    entries.update({n: e for n, e in previous.get("mutants", {}).items() if n in waiting})
    used = {e[3] for e in entries.values() if len(e) > 3}
    snapshots = {k: v for k, v in previous.get("snapshots", {}).items() if k in used}
    selections = {k: v for k, v in previous.get("selections", {}).items() if k in used}
    if snapshot in used:
        snapshots[snapshot], selections[snapshot] = files, selected
    record = {
        "size": size,
        "seed": seed,
        "population": dict(sorted(Counter(package_of(n) for n in every).items())),
        "drawn": sorted(drawn),
        "tests_sha256": snapshot,
        "snapshots": snapshots,
        "selections": selections,
        "mutants": dict(sorted(entries.items())),
    }
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(record, indent=0) + "\n")
    return verdicts


def _unmet(test: str, old: dict[str, str], files: dict[str, str], met: set[str] | None) -> bool:
    """Whether a survivor judged against the test files ``old`` and the selection ``met``
    (``None``: not recorded, then every test of an unchanged file counts as met) has yet to
    meet ``test``: its file is new or changed in ``files``, or the selection then left it out."""
    path = test.split("::")[0]
    return old.get(path) != files.get(path) or (met is not None and test not in met)


def _restore(out: Path, size: int, seed: int, drawn: list[str]) -> tuple[int, dict[str, list[str]]]:
    """Put the kept verdicts of ``OUT/verdicts.json`` back into ``mutants/``, for mutants whose
    function's source is unchanged: a killed one, and a survivor whose reaching tests (their
    files, and the shared ones) are unchanged too. A survivor whose tests changed since its
    snapshot, with the shared files unchanged, needs to meet only the reaching tests in new or
    changed files, or that the selection of its snapshot left out (``[tool.mutmut]``'s
    ``--ignore`` and ``-k``; it has survived the others): these are returned, and it is
    restored as a survivor if there are none. Any other survivor runs again (also one of
    an older record with no snapshot, unless every test file is unchanged).

    Returns how many verdicts were restored, and the survivors to check again with their tests."""
    path = out / "verdicts.json"
    if not path.is_file():
        return 0, {}
    record = json.loads(path.read_text())
    if (record["size"], record["seed"]) != (size, seed):
        return 0, {}
    files = _test_files()
    snapshots = record.get("snapshots", {})
    entries = {n: e for n, e in record["mutants"].items() if e[1] in _EXIT_CODES}
    stats = _stats()  # one read of mutmut's stats
    hashes, paths = _function_hashes(list(entries), stats), _meta_paths()
    entries = {n: e for n, e in entries.items() if n in paths and hashes[n] and hashes[n] == e[0]}
    survivors = [n for n, e in entries.items() if e[1] not in KILLED]
    reaching = _reaching_tests(survivors, stats)
    digests = _reaching_tests_hashes(survivors, files, reaching)
    same_tests = record["tests_sha256"] == _snapshot_id(files)  # for records without snapshots
    met_by_snapshot = {  # the tests each snapshot's selection ran; none kept by older records
        k: {f"{test_file}::{test}" for test_file, tests in v.items() for test in tests}
        for k, v in record.get("selections", {}).items()
    }
    kept, again = {}, {}
    for name, entry in entries.items():
        met = met_by_snapshot.get(entry[3]) if len(entry) > 3 else None
        if entry[1] in KILLED:
            kept[name] = entry[1]
        elif len(entry) <= 2:
            if same_tests:
                kept[name] = entry[1]
        elif entry[2] == digests[name] and (met is None or met.issuperset(reaching[name])):
            kept[name] = entry[1]
        elif len(entry) > 3 and entry[3] in snapshots:
            old = snapshots[entry[3]]
            if all(old.get(p) == files.get(p) for p in {*old, *files} if _is_shared(p)):
                changed = [t for t in reaching[name] if _unmet(t, old, files, met)]
                if changed:
                    again[name] = changed
                else:
                    kept[name] = entry[1]
    by_meta: dict[Path, dict[str, int]] = {}
    for name, verdict in kept.items():
        by_meta.setdefault(paths[name], {})[name] = _EXIT_CODES[verdict]
    for meta, codes in by_meta.items():
        data = json.loads(meta.read_text())
        data["exit_code_by_key"].update(codes)
        write_text_atomic(meta, json.dumps(data))
    return sum(len(c) for c in by_meta.values()), again


def _only_tests(again: dict[str, list[str]]) -> dict[str, list[str]]:
    """The tests each mutated function's mutants meet when only ``again``'s are run: per
    function (mutmut's mangled name), the union of its mutants' changed tests."""
    from mutmut.utils.format_utils import mangled_name_from_mutant_name

    tests: dict[str, set[str]] = {}
    for name, changed in again.items():
        tests.setdefault(mangled_name_from_mutant_name(name.replace("__init__.", "")), set()).update(changed)
    return {f: sorted(t) for f, t in sorted(tests.items())}


def _run_mutmut(
    names: list[str],
    children: int,
    record_every: float,
    record: Callable[[], dict[str, str]],
    only_tests: dict[str, list[str]] | None = None,
) -> None:
    """``mutmut run NAMES`` (:data:`_RUN`) in a child, calling ``record()`` every
    ``record_every`` s and at the end; with ``only_tests`` ({mangled function: test ids}),
    those functions' mutants meet only these tests."""
    if not names:
        return
    todo = Path("mutants") / "sample_todo.txt"
    todo.write_text("\n".join(names) + "\n")
    only = Path("mutants") / "sample_only_tests.json"
    only.write_text(json.dumps(only_tests or {}))
    child = subprocess.Popen(
        [sys.executable, "-c", _RUN.format(names=str(todo), only=str(only), children=children)], env=_env()
    )
    while True:
        try:
            child.wait(timeout=record_every)
            break
        except subprocess.TimeoutExpired:
            print(f"mutation sample: {len(record())} checked", flush=True)
    record()
    if child.returncode != 0:
        raise SystemExit(f"mutmut run failed (exit {child.returncode}); the verdicts so far are kept")


def _forget_no_tests(drawn: list[str]) -> int:
    """Mark the drawn mutants that mutmut's ``.meta`` files call ``no tests`` as not checked
    again: mutmut keeps that verdict when a new test comes to reach the function, and judging
    it afresh costs nothing when still no test does. Returns how many were marked."""
    wanted, forgotten = set(drawn), 0
    for meta in Path("mutants").glob("**/*.py.meta"):
        data = json.loads(meta.read_text())
        codes = data["exit_code_by_key"]
        stale = [n for n, code in codes.items() if n in wanted and code is not None and _means_no_tests(code)]
        if stale:
            codes.update(dict.fromkeys(stale))
            write_text_atomic(meta, json.dumps(data))
            forgotten += len(stale)
    return forgotten


def _means_no_tests(code: int) -> bool:
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code[code] == "no tests"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=800, help="mutants to draw (default 800)")
    parser.add_argument("--seed", type=int, default=1, help="the draw's seed (default 1, the measured draw)")
    parser.add_argument("--out", type=Path, default=Path("results/mutation"))
    parser.add_argument("--max-children", type=int, default=2, help="mutmut's workers (default 2)")
    parser.add_argument(
        "--record-every",
        type=float,
        default=120.0,
        help="s between writes of OUT/verdicts.json (default 120)",
    )
    parser.add_argument(
        "--status",
        action="store_true",
        help="print where the draw stands from OUT's record (no mutmut run) and exit",
    )
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed: must be >= 0, got {args.seed}")
    if args.status:
        out = args.out / f"sample_{args.size}_seed_{args.seed}"
        try:
            print(status(out), end="")
            if (out / "sample.json").is_file():
                write_summary(out)  # equivalent.json may have changed since the run
        except (FileNotFoundError, ValueError) as error:
            parser.error(str(error))
        return 0
    subprocess.run(
        [sys.executable, "-c", _PREPARE.format(children=args.max_children)], check=True, env=_env()
    )
    verdicts = _verdicts()
    population = Counter(package_of(n) for n in verdicts)
    args.out = args.out / f"sample_{args.size}_seed_{args.seed}"  # one folder per draw
    recorded = _recorded_draw(args.out, args.size, args.seed)
    try:
        drawn = (
            draw(list(verdicts), args.size, args.seed)
            if recorded is None
            else keep_draw(list(verdicts), args.seed, recorded)
        )
    except ValueError as error:
        parser.error(str(error))
    restored, again = _restore(args.out, args.size, args.seed, drawn)
    _forget_no_tests(drawn)
    verdicts = _verdicts()
    todo = [n for n in drawn if verdicts[n] == "not checked" and n not in again]
    print(
        f"mutation sample: {len(drawn)} of {len(verdicts)} mutants drawn, {restored} verdicts kept "
        f"from {args.out / 'verdicts.json'}, {len(todo)} to run, {len(again)} survivors to check "
        "against the tests changed since",
        flush=True,
    )
    record = partial(_record, args.out, args.size, args.seed, drawn)
    # the survivors' checks first: they meet only the changed tests, so they are quick
    _run_mutmut(list(again), args.max_children, args.record_every, record, _only_tests(again))
    _run_mutmut(todo, args.max_children, args.record_every, record)
    _record(args.out, args.size, args.seed, drawn)
    verdicts = _verdicts()
    mine = {n: verdicts[n] for n in drawn}
    result = {
        "size": args.size,
        "seed": args.seed,
        "source_sha256": _source_hash(),
        "score": score(mine, dict(population)),
        "verdicts": mine,
    }
    write_text_atomic(args.out / "sample.json", json.dumps(result, indent=1) + "\n")
    summary = write_summary(args.out)
    survivors = sorted(n for n, v in mine.items() if v not in KILLED)
    write_text_atomic(args.out / "survivors.txt", "".join(f"{n}: {mine[n]}\n" for n in survivors))
    print(summary, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
