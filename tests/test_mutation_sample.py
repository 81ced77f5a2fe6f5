"""benchmarks/mutation_sample.py: the draw and the score, checked by hand (mutmut is not run here)."""

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from benchmarks.mutation_sample import (
    KILLED,
    _forget_no_tests,
    _local_imports,
    _only_tests,
    _record,
    _recorded_draw,
    _restore,
    _test_files,
    _tests_hash,
    allocate,
    draw,
    equivalent_mutants,
    keep_draw,
    main,
    package_of,
    score,
    status,
    write_summary,
)
from formation_env.experiments.benchmark.stats import wilson_interval


@pytest.mark.parametrize(
    ("name", "package"),
    [
        ("formation_env.sim.world.x_step__mutmut_3", "sim"),
        ("formation_env.env.x_ParallelEnv__step__mutmut_1", "env.py"),
        ("formation_env.vector.x_reset__mutmut_12", "vector.py"),
        ("formation_env.experiments.benchmark.stats.x_t_interval__mutmut_2", "experiments/benchmark"),
        ("formation_env.experiments.rollout.x_run_episode__mutmut_2", "experiments"),
        ("baselines.thesis.gradient.x_limit__mutmut_7", "baselines/thesis"),
        ("baselines.learned.envs.x_step__mutmut_1", "baselines/learned"),
        ("baselines.registry.x_make__mutmut_1", "baselines"),
    ],
)
def test_a_mutant_belongs_to_the_package_of_make_mutates_table(name, package):
    assert package_of(name) == package


def test_allocation_is_proportional_by_hand():
    assert allocate({"a": 50, "b": 30, "c": 20}, 10) == {"a": 5, "b": 3, "c": 2}
    # 9.97 and 0.03 draws: the small stratum still gets one, taken from the large one
    assert allocate({"a": 1000, "b": 3}, 10) == {"a": 9, "b": 1}
    # largest remainders: 3.5, 3.5, 3.0 of 10 -> the first two remainders win one each
    assert sum(allocate({"a": 35, "b": 35, "c": 30}, 10).values()) == 10


@pytest.mark.parametrize("total", [0, -1, 101])
def test_a_size_outside_the_population_is_refused_by_name(total):
    with pytest.raises(ValueError, match=r"--size: must be in 1\.\.100"):
        allocate({"a": 60, "b": 40}, total)


@given(
    sizes=st.dictionaries(st.sampled_from("abcdefgh"), st.integers(1, 400), min_size=1),
    share=st.floats(0.01, 1.0),
)
def test_allocation_draws_exactly_the_size_within_each_stratum(sizes, share):
    total = max(1, round(share * sum(sizes.values())))
    counts = allocate(sizes, total)
    assert sum(counts.values()) == total
    assert all(0 <= counts[p] <= sizes[p] for p in sizes)
    if total >= len(sizes):
        assert all(counts[p] >= 1 for p in sizes)


def _names() -> list[str]:
    sim = [f"formation_env.sim.world.x_step__mutmut_{i}" for i in range(1, 301)]
    env = [f"formation_env.env.x_step__mutmut_{i}" for i in range(1, 101)]
    return sim + env


def test_the_draw_is_seeded_stratified_and_without_replacement():
    names = _names()
    first = draw(names, 40, seed=3)
    assert first == draw(list(reversed(names)), 40, seed=3)  # the input order does not matter
    assert first != draw(names, 40, seed=4)
    assert len(set(first)) == 40 and set(first) <= set(names)
    assert sum(package_of(n) == "sim" for n in first) == 30  # 300 of 400 mutants -> 30 of 40


def test_a_recorded_draw_is_kept_when_mutants_are_added_anywhere():
    names = _names()
    first = draw(names, 40, seed=3)
    grown = [*names, *(f"formation_env.env.x_new__mutmut_{i}" for i in range(1, 51))]
    assert draw(grown, 40, seed=3) != first  # a fresh draw on the grown population moves
    assert keep_draw(grown, 3, first) == first
    assert keep_draw(list(reversed(grown)), 3, list(reversed(first))) == first


def test_a_drawn_name_that_no_longer_exists_is_replaced_from_its_own_package():
    names = _names()
    first = draw(names, 40, seed=3)
    sim_drawn = sorted(n for n in first if package_of(n) == "sim")
    shrunk = [n for n in names if n not in sim_drawn[:2]]  # two drawn sim mutants are gone
    kept = keep_draw(shrunk, 3, first)
    assert len(kept) == 40 and len(set(kept)) == 40 and set(kept) <= set(shrunk)
    assert set(first) - set(kept) == set(sim_drawn[:2])
    assert all(package_of(n) == "sim" for n in set(kept) - set(first))
    assert sum(package_of(n) == "sim" for n in kept) == 30
    assert kept == keep_draw(shrunk, 3, first) and kept != keep_draw(shrunk, 4, first)
    without_env = [n for n in names if package_of(n) != "env.py"]
    assert keep_draw(without_env, 3, first) == sorted(n for n in first if package_of(n) == "sim")


def test_the_recorded_draw_is_read_only_for_its_own_size_and_seed(tmp_path):
    assert _recorded_draw(tmp_path, 40, 3) is None
    (tmp_path / "verdicts.json").write_text(json.dumps({"size": 40, "seed": 3, "drawn": ["b", "a"]}))
    assert _recorded_draw(tmp_path, 40, 3) == ["b", "a"]
    assert _recorded_draw(tmp_path, 40, 4) is None and _recorded_draw(tmp_path, 41, 3) is None
    (tmp_path / "verdicts.json").write_text(json.dumps({"size": 40, "seed": 3, "mutants": {}}))
    assert _recorded_draw(tmp_path, 40, 3) is None


def test_the_whole_package_score_weights_each_package_by_its_mutants():
    population = {"sim": 300, "env.py": 100}
    verdicts = {
        "formation_env.sim.a.x_f__mutmut_1": "killed",
        "formation_env.sim.a.x_f__mutmut_2": "timeout",
        "formation_env.sim.a.x_f__mutmut_3": "no tests",
        "formation_env.env.x_g__mutmut_1": "killed",
    }
    result = score(verdicts, population)
    assert result["packages"]["sim"]["share"] == pytest.approx(2 / 3)
    assert result["packages"]["sim"]["no_tests"] == 1
    assert result["packages"]["env.py"]["share"] == 1.0
    # 0.75 x 2/3 + 0.25 x 1, not the pooled 3/4 of the draws by coincidence: reweight to check
    assert result["total"]["share"] == pytest.approx(0.75)
    shifted = score(verdicts, {"sim": 100, "env.py": 300})
    assert shifted["total"]["share"] == pytest.approx(0.25 * 2 / 3 + 0.75)
    low, high = result["total"]["interval"]
    assert 0 <= low < 0.75 < high <= 1


def test_one_package_reduces_to_its_wilson_interval():
    verdicts = {f"formation_env.sim.a.x_f__mutmut_{i}": "killed" if i < 45 else "survived" for i in range(50)}
    result = score(verdicts, {"sim": 1000})
    assert result["total"]["share"] == pytest.approx(0.9)
    assert result["total"]["effective_n"] == pytest.approx(50)
    assert result["total"]["interval"] == list(wilson_interval(45, 50))


def test_only_killed_timeout_and_segfault_count_as_killed():
    assert {"killed", "timeout", "segfault"} == KILLED
    verdicts = {
        f"formation_env.sim.a.x_f__mutmut_{i}": v
        for i, v in enumerate(["survived", "no tests", "suspicious", "skipped", "segfault"])
    }
    assert score(verdicts, {"sim": 5})["packages"]["sim"]["killed"] == 1


def _fake_mutants(root, codes):
    """A mutants/ folder as mutmut leaves it: one .meta file and the stats' function hashes."""
    meta = root / "mutants" / "formation_env" / "sim" / "a.py.meta"
    meta.parent.mkdir(parents=True)
    meta.write_text(json.dumps({"exit_code_by_key": codes, "durations_by_key": {}}))
    stats = {
        "function_hashes": {"formation_env.sim.a.x_f": "h1", "formation_env.sim.a.x_g": "h2"},
        "tests_by_mangled_function_name": {"formation_env.sim.a.x_f": ["tests/test_a.py::test_a"]},
    }
    (root / "mutants" / "mutmut-stats.json").write_text(json.dumps(stats))
    (root / "mutants" / "tests").mkdir()  # mutmut's copy of the tests, which it ran
    (root / "mutants" / "tests" / "test_a.py").write_text("def test_a():\n    pass\n")
    (root / "mutants" / "tests" / "test_b.py").write_text("def test_b():\n    pass\n")
    (root / "mutants" / "tests" / "conftest.py").write_text("")
    return meta


def test_kept_verdicts_come_back_only_while_their_function_and_for_survivors_the_tests_are_unchanged(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    names = [
        "formation_env.sim.a.x_f__mutmut_1",
        "formation_env.sim.a.x_f__mutmut_2",
        "formation_env.sim.a.x_g__mutmut_1",
    ]
    meta = _fake_mutants(tmp_path, dict(zip(names, [1, 0, None], strict=True)))
    out = tmp_path / "results"
    kept = _record(out, 3, 0, names)
    assert kept == {names[0]: "killed", names[1]: "survived"}  # the unchecked one is not kept
    record = json.loads((out / "verdicts.json").read_text())
    assert record["mutants"][names[0]] == ["h1", "killed"]
    assert record["mutants"][names[1]][:2] == ["h1", "survived"]  # + its tests' hash and snapshot
    assert set(record["mutants"]) == set(names[:2])
    assert list(record["snapshots"]) == [record["mutants"][names[1]][3]]
    assert set(record["snapshots"][record["tests_sha256"]]) == {
        "tests/test_a.py",
        "tests/test_b.py",
        "tests/conftest.py",
    }

    def fresh():  # a new checkout: mutmut generated the mutants again, nothing checked
        data = json.loads(meta.read_text())
        data["exit_code_by_key"] = dict.fromkeys(names)
        meta.write_text(json.dumps(data))

    def codes():
        return json.loads(meta.read_text())["exit_code_by_key"]

    fresh()
    assert _restore(out, 3, 0, names) == (2, {})
    assert codes() == {names[0]: 1, names[1]: 0, names[2]: None}
    assert _restore(out, 4, 0, names) == (0, {})  # another draw: nothing is restored
    tests = tmp_path / "mutants" / "tests"
    fresh()
    (tests / "test_b.py").write_text("def test_b():\n    assert True\n")
    assert _restore(out, 3, 0, names) == (2, {})  # a test that does not reach x_f changed: kept
    fresh()
    (tests / "test_a.py").write_text("def test_a():\n    assert 1\n")
    # a test that reaches x_f changed: the survivor meets that test only (it survived the rest)
    assert _restore(out, 3, 0, names) == (1, {names[1]: ["tests/test_a.py::test_a"]})
    assert codes()[names[1]] is None
    _record(out, 3, 0, names)  # while it waits, its entry (and its snapshot) stay in the record
    assert json.loads((out / "verdicts.json").read_text())["mutants"][names[1]] == record["mutants"][names[1]]
    assert _restore(out, 3, 0, names)[1] == {names[1]: ["tests/test_a.py::test_a"]}
    stats_path = tmp_path / "mutants" / "mutmut-stats.json"
    stats = json.loads(stats_path.read_text())
    stats["tests_by_mangled_function_name"]["formation_env.sim.a.x_f"] = ["tests/test_b.py::test_b"]
    stats_path.write_text(json.dumps(stats))
    fresh()
    # x_f is reached by test_b alone now, which also changed
    assert _restore(out, 3, 0, names) == (1, {names[1]: ["tests/test_b.py::test_b"]})
    stats["tests_by_mangled_function_name"]["formation_env.sim.a.x_f"] = []
    stats_path.write_text(json.dumps(stats))
    fresh()
    assert _restore(out, 3, 0, names) == (2, {})  # fewer tests reach it: still a survivor
    fresh()
    (tests / "conftest.py").write_text("# edited\n")
    assert _restore(out, 3, 0, names) == (1, {})  # a shared file changed: the survivor runs again, whole
    assert codes()[names[1]] is None
    record = json.loads((out / "verdicts.json").read_text())
    record["mutants"][names[1]] = record["mutants"][names[1]][:2]  # the oldest format: no tests' hash
    record["tests_sha256"] = _tests_hash()
    (out / "verdicts.json").write_text(json.dumps(record))
    fresh()
    assert _restore(out, 3, 0, names) == (2, {})  # ... whose survivors stand while every test file does
    (tests / "test_b.py").write_text("def test_b():\n    pass\n")
    fresh()
    assert _restore(out, 3, 0, names) == (1, {})
    fresh()
    stats["function_hashes"] = {"formation_env.sim.a.x_f": "h1-edited"}
    stats_path.write_text(json.dumps(stats))
    assert _restore(out, 3, 0, names) == (0, {})  # the function changed: its mutants run again


@pytest.mark.parametrize(
    "statement",
    [
        "import helpers",
        "import helpers as h",
        "from helpers import build",
        "from tests.helpers import build",
        "from tests import helpers",
        "from .helpers import build",
        "from . import helpers",
        "def f():\n    from helpers import build",
    ],
)
def test_a_helper_module_is_found_in_every_import_form(tmp_path, monkeypatch, statement):
    monkeypatch.chdir(tmp_path)
    tests = tmp_path / "mutants" / "tests"
    tests.mkdir(parents=True)
    (tests / "test_a.py").write_text(statement + "\n")
    for name in ("helpers.py", "other.py", "conftest.py", "test_b.py"):
        (tests / name).write_text("")
    files = {f"tests/{n}": "h" for n in ("test_a.py", "helpers.py", "other.py", "conftest.py", "test_b.py")}
    assert _local_imports("tests/test_a.py", files) == {"tests/helpers.py"}


def test_a_test_module_whose_builders_are_reused_counts_but_conftest_and_libraries_do_not(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    tests = tmp_path / "mutants" / "tests"
    tests.mkdir(parents=True)
    source = "import numpy\nimport conftest\nfrom test_b import x\nfrom formation_env import helpers\n"
    (tests / "test_a.py").write_text(source)
    files = {f"tests/{n}": "h" for n in ("test_a.py", "helpers.py", "conftest.py", "test_b.py")}
    assert _local_imports("tests/test_a.py", files) == {"tests/test_b.py"}  # formation_env's is not ours
    (tests / "test_a.py").write_text("def broken(:\n")
    assert _local_imports("tests/test_a.py", files) == set()


def test_a_changed_helper_module_changes_the_hash_of_each_file_that_imports_it_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tests = tmp_path / "mutants" / "tests"
    tests.mkdir(parents=True)
    (tests / "test_a.py").write_text("from helpers import build\n")
    (tests / "test_b.py").write_text("x = 1\n")
    (tests / "test_c.py").write_text("import outer\n")  # uses helpers through outer
    (tests / "outer.py").write_text("from helpers import build\n")
    (tests / "helpers.py").write_text("def build():\n    return 1\n")
    before = _test_files()
    (tests / "helpers.py").write_text("def build():\n    return 2\n")
    after = _test_files()
    changed = {name for name in before if before[name] != after[name]}
    assert changed == {"tests/test_a.py", "tests/test_c.py", "tests/outer.py", "tests/helpers.py"}


def test_a_survivor_meets_its_tests_again_when_a_helper_they_import_changes(tmp_path, monkeypatch):
    """A helper module is not shared like ``conftest.py``: changing it reruns only the
    survivors whose reaching tests import it, against those tests."""
    monkeypatch.chdir(tmp_path)
    names = ["formation_env.sim.a.x_f__mutmut_1", "formation_env.sim.a.x_f__mutmut_2"]
    meta = _fake_mutants(tmp_path, dict(zip(names, [1, 0], strict=True)))
    tests = tmp_path / "mutants" / "tests"
    (tests / "helper_a.py").write_text("A = 1\n")
    (tests / "helper_b.py").write_text("B = 1\n")
    (tests / "test_a.py").write_text("from helper_a import A\n\ndef test_a():\n    pass\n")
    (tests / "test_b.py").write_text("from helper_b import B\n\ndef test_b():\n    pass\n")
    out = tmp_path / "results"
    _record(out, 2, 0, names)

    def fresh():
        data = json.loads(meta.read_text())
        data["exit_code_by_key"] = dict.fromkeys(names)
        meta.write_text(json.dumps(data))

    fresh()
    (tests / "helper_b.py").write_text("B = 2\n")  # only test_b uses it; x_f is reached by test_a
    assert _restore(out, 2, 0, names) == (2, {})
    fresh()
    (tests / "helper_a.py").write_text("A = 2\n")
    assert _restore(out, 2, 0, names) == (1, {names[1]: ["tests/test_a.py::test_a"]})


def test_a_survivor_meets_the_tests_a_wider_selection_adds_and_only_those(tmp_path, monkeypatch):
    """Tests that ``[tool.mutmut]``'s selection left out (``--ignore``, ``-k``) sit in files
    that did not change; once selected and reaching a survivor's function, it meets them."""
    monkeypatch.chdir(tmp_path)
    names = ["formation_env.sim.a.x_f__mutmut_1", "formation_env.sim.a.x_f__mutmut_2"]
    meta = _fake_mutants(tmp_path, dict(zip(names, [1, 0], strict=True)))
    out = tmp_path / "results"
    _record(out, 2, 0, names)
    record = json.loads((out / "verdicts.json").read_text())
    snapshot = record["mutants"][names[1]][3]
    assert record["selections"] == {snapshot: {"tests/test_a.py": ["test_a"]}}

    def fresh():
        data = json.loads(meta.read_text())
        data["exit_code_by_key"] = dict.fromkeys(names)
        meta.write_text(json.dumps(data))

    stats_path = tmp_path / "mutants" / "mutmut-stats.json"
    stats = json.loads(stats_path.read_text())
    wider = ["tests/test_a.py::test_a", "tests/test_a.py::test_a2", "tests/test_b.py::test_b"]
    stats["tests_by_mangled_function_name"]["formation_env.sim.a.x_f"] = wider
    stats_path.write_text(json.dumps(stats))
    fresh()
    # test_a2 (a name -k left out, beside test_a) and test_b (a file left out): both unchanged files
    assert _restore(out, 2, 0, names) == (1, {names[1]: wider[1:]})
    _record(out, 2, 0, names)  # while it waits, its entry and its snapshot's selection stay
    assert json.loads((out / "verdicts.json").read_text())["selections"] == record["selections"]
    fresh()
    assert _restore(out, 2, 0, names) == (1, {names[1]: wider[1:]})
    record = json.loads((out / "verdicts.json").read_text())
    del record["selections"]  # a record from before selections were kept: the file rule alone
    (out / "verdicts.json").write_text(json.dumps(record))
    fresh()
    assert _restore(out, 2, 0, names) == (2, {})


def test_only_tests_are_the_union_of_each_functions_changed_tests():
    again = {
        "formation_env.sim.a.x_f__mutmut_1": ["tests/test_a.py::t1"],
        "formation_env.sim.a.x_f__mutmut_2": ["tests/test_a.py::t2", "tests/test_a.py::t1"],
        "formation_env.sim.a.xǁCǁm__mutmut_1": ["tests/test_c.py::t"],
    }
    assert _only_tests(again) == {
        "formation_env.sim.a.x_f": ["tests/test_a.py::t1", "tests/test_a.py::t2"],
        "formation_env.sim.a.xǁCǁm": ["tests/test_c.py::t"],
    }


def test_a_drawn_mutant_judged_no_tests_is_judged_again(tmp_path, monkeypatch):
    """mutmut keeps a 'no tests' verdict after a new test reaches the function: the drawn ones
    are marked not checked so that the run judges them again; other verdicts stay."""
    monkeypatch.chdir(tmp_path)
    names = [f"formation_env.sim.a.x_f__mutmut_{i}" for i in (1, 2, 3)]
    meta = _fake_mutants(tmp_path, dict(zip(names, [33, 33, 1], strict=True)))
    assert _forget_no_tests([names[0], names[2]]) == 1
    assert json.loads(meta.read_text())["exit_code_by_key"] == {names[0]: None, names[1]: 33, names[2]: 1}


def _draw_record(out, mutants, population):
    """A ``verdicts.json`` of a draw of 5: ``mutants`` {name: [function hash, verdict]}."""
    out.mkdir(parents=True)
    record = {
        "size": 5,
        "seed": 1,
        "population": population,
        "drawn": sorted([*mutants, "formation_env.sim.a.x_f__mutmut_9"]),
        "tests_sha256": "t",
        "snapshots": {},
        "mutants": mutants,
    }
    (out / "verdicts.json").write_text(json.dumps(record))
    return record


_FOUR = {
    "formation_env.sim.a.x_f__mutmut_1": ["h1", "killed"],
    "formation_env.sim.a.x_f__mutmut_2": ["h1", "timeout"],
    "formation_env.sim.a.x_f__mutmut_3": ["h1", "survived"],
    "formation_env.sim.a.x_g__mutmut_1": ["h2", "survived"],
}


def test_status_counts_the_judged_the_unjudged_and_the_best_case_by_hand(tmp_path):
    out = tmp_path / "sample_5_seed_1"
    _draw_record(out, _FOUR, {"sim": 40})
    text = status(out)
    # 4 judged, 2 killed (killed + timeout): 50 %; 1 unjudged: at best 3 of 5 = 60 %
    assert "the 4 judged mutants of a random sample of 5 of 40 mutants" in text
    assert "| sim | 40 | 4 | 2 | 0 | 50 % (15-85 %) |" in text
    assert (
        "4 of 5 drawn mutants judged, 2 killed (50.0 %); 1 not yet judged: if every one of them is killed, 60.0 %."
        in text
    )
    assert "equivalent" not in text


def test_equivalent_survivors_leave_the_share_only_while_their_function_is_the_same(tmp_path):
    out = tmp_path / "sample_5_seed_1"
    record = _draw_record(out, _FOUR, {"sim": 40})
    claims = {
        "formation_env.sim.a.x_f__mutmut_3": {"function": "h1", "reason": "a default no caller uses"},
        "formation_env.sim.a.x_g__mutmut_1": {"function": "old", "reason": "the function has changed since"},
        "formation_env.sim.a.x_f__mutmut_1": {"function": "h1", "reason": "killed: not a survivor"},
    }
    (out / "equivalent.json").write_text(json.dumps(claims))
    assert equivalent_mutants(out, record) == {
        "formation_env.sim.a.x_f__mutmut_3": "a default no caller uses"
    }
    # without the one equivalent survivor: 2 of 3 judged killed; at best (2 + 1) of (5 - 1)
    assert "1 survivors are judged equivalent" in status(out)
    assert "2 of 3 judged are killed (66.7 %), at best 75.0 %." in status(out)


@pytest.mark.parametrize(
    ("claim", "message"),
    [
        (
            {"formation_env.sim.a.x_f__mutmut_3": {"function": "h1", "reason": " "}},
            "x_f__mutmut_3: needs a non-empty 'reason'",
        ),
        ({"formation_env.sim.a.x_f__mutmut_3": "h1"}, "x_f__mutmut_3: needs a non-empty 'reason'"),
        (
            {"formation_env.sim.b.x_h__mutmut_1": {"function": "h", "reason": "r"}},
            "x_h__mutmut_1: not a mutant of this draw",
        ),
    ],
)
def test_a_bad_equivalence_claim_is_an_error_naming_the_file_and_mutant(tmp_path, claim, message):
    out = tmp_path / "sample_5_seed_1"
    record = _draw_record(out, _FOUR, {"sim": 40})
    (out / "equivalent.json").write_text(json.dumps(claim))
    with pytest.raises(ValueError, match="equivalent.json: formation_env.sim.*" + message.split(": ", 1)[1]):
        equivalent_mutants(out, record)


def test_status_from_the_command_line_needs_a_record_and_runs_no_mutmut(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--size", "5", "--seed", "1", "--out", str(tmp_path), "--status"])
    assert stop.value.code == 2
    assert "sample_5_seed_1/verdicts.json: no record of this draw" in capsys.readouterr().err
    _draw_record(tmp_path / "sample_5_seed_1", _FOUR, {"sim": 40})
    assert main(["--size", "5", "--seed", "1", "--out", str(tmp_path), "--status"]) == 0
    assert "4 of 5 drawn mutants judged" in capsys.readouterr().out


def test_status_rewrites_a_finished_draws_summary_with_the_equivalence_claims_of_now(tmp_path, capsys):
    out = tmp_path / "sample_5_seed_1"
    record = _draw_record(out, _FOUR, {"sim": 40})
    judged = {n: e[1] for n, e in record["mutants"].items()}
    result = {"size": 5, "seed": 1, "score": score(judged, {"sim": 40}), "verdicts": judged}
    (out / "sample.json").write_text(json.dumps(result))
    first = write_summary(out)
    assert (out / "summary.md").read_text() == first
    assert "equivalent" not in first
    claim = {"formation_env.sim.a.x_g__mutmut_1": {"function": "h2", "reason": "a default never used"}}
    (out / "equivalent.json").write_text(json.dumps(claim))  # claimed after the run
    assert main(["--size", "5", "--seed", "1", "--out", str(tmp_path), "--status"]) == 0
    summary = (out / "summary.md").read_text()
    assert summary.startswith(first.split("\n\n")[0])  # the run's table stays
    assert "1 survivors are judged equivalent" in summary
    assert "2 of 3 judged are killed (66.7 %)" in summary
    assert "1 survivors are judged equivalent" in capsys.readouterr().out
    (out / "sample.json").unlink()  # an unfinished draw has no summary to refresh
    (out / "summary.md").unlink()
    assert main(["--size", "5", "--seed", "1", "--out", str(tmp_path), "--status"]) == 0
    assert not (out / "summary.md").exists()
