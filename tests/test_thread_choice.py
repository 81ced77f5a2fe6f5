"""``threads=None``: one thread or all per call, from measured times, and the process cap.

The chooser is driven with invented timings (no wall clock), so each test states the
machine it pretends to be on and checks the choices that follow from it.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from formation_env.sensors.lidar import AUTO_MIN_ROBOTS, Lidar
from formation_env.sim import compiled
from formation_env.sim.compiled import ThreadChooser
from formation_env.sim.world import lattice_world


def _drive(chooser: ThreadChooser, work: int, seconds_of, calls: int) -> list[int]:
    """``calls`` picks, each recorded with ``seconds_of(threads)``; returns the picks."""
    picks = []
    for _ in range(calls):
        t = chooser.pick(work)
        chooser.record(work, t, seconds_of(t))
        picks.append(t)
    return picks


def test_small_calls_never_use_threads():
    chooser = ThreadChooser(threads=2, min_work=96)
    assert _drive(chooser, 95, lambda t: 1.0 / t, 100) == [1] * 100


def test_quiet_machine_goes_parallel_and_keeps_checking():
    chooser = ThreadChooser(threads=2, min_work=96, explore_every=10)
    picks = _drive(chooser, 1000, lambda t: 1.0 if t == 1 else 0.55, 400)
    assert picks[:4] == [1, 1, 2, 2]  # one thread is measured first, then all (warm-up each)
    retries = [i for i, t in enumerate(picks) if t == 1][2:]
    # serial retries cost 1.0 / 0.55 - 1 = 82 % of a call: the gap between them is at least
    # ceil(0.82 / 0.02) = 41 calls, doubling after each retry that loses
    gaps, gap = [], 41
    while 3 + sum(gaps) + gap < len(picks):
        gaps.append(gap)
        gap = 2 * gap
    expected = [3 + sum(gaps[: k + 1]) for k in range(len(gaps))]
    assert retries == expected
    assert chooser.parallel_share() == {512: "parallel"}


def test_a_slow_first_call_of_each_kind_does_not_count():
    chooser = ThreadChooser(threads=2, min_work=96)
    first = {1: True, 2: True}

    def seconds(t: int) -> float:  # the first call of each kind loads the kernel: 40x slower
        slow, first[t] = first[t], False
        return (40.0 if slow else 1.0) * (1.0 if t == 1 else 0.55)

    picks = _drive(chooser, 1000, seconds, 6)
    assert picks == [1, 1, 2, 2, 2, 2]
    assert chooser.parallel_share() == {512: "parallel"}


def test_estimates_follow_a_faster_sample_at_once():
    chooser = ThreadChooser(threads=2, min_work=96)
    _drive(chooser, 1000, lambda t: 1.0 if t == 1 else 0.55, 4)  # now parallel
    chooser.record(1000, 2, 5.0)  # one call slowed by something else: the estimate rises 30 %
    state = next(iter(chooser._classes.values()))
    assert state.parallel == pytest.approx((0.55 + 0.3 * (5.0 - 0.55)) / 1000)
    chooser.record(1000, 2, 0.5)
    assert state.parallel == pytest.approx(0.5 / 1000)


def test_busy_machine_falls_back_to_one_thread_within_a_few_calls():
    chooser = ThreadChooser(threads=2, min_work=96, explore_every=10)
    busy = {"now": False}

    def seconds(t: int) -> float:
        if t == 1:
            return 1.0
        return 3.0 if busy["now"] else 0.55

    _drive(chooser, 1000, seconds, 50)
    busy["now"] = True  # another process takes the second core: parallel calls cost 3x
    picks = _drive(chooser, 1000, seconds, 1000)
    assert picks[0] == 2 and picks[1:4] == [1, 1, 1]  # one slow call, then one thread
    # retries of the parallel path, each lost one doubling the gap to the next
    tries = [i for i, t in enumerate(picks) if t == 2][1:]
    gaps = np.diff([0, *tries])
    assert 3 <= len(tries) <= 6 and (gaps[1:] >= 2 * gaps[:-1]).all()
    spent = sum(seconds(t) for t in picks[1:]) / (len(picks) - 1)
    assert spent <= 1.0 * (1 + ThreadChooser.BUDGET)  # the tries cost at most the budget


def test_lidar_default_has_a_chooser_and_explicit_counts_do_not():
    assert Lidar(threads=1).chooser is None
    assert Lidar(threads=2).chooser is None
    default = Lidar()
    if compiled.max_threads() > 1 and default.backend == "numba":
        assert default.chooser is not None and default.chooser.min_work == AUTO_MIN_ROBOTS
    else:  # one core, or the numpy kernel (FORMATION_ENV_LIDAR=numpy): nothing to choose
        assert default.chooser is None


def test_default_scans_equal_one_thread_scans_whatever_it_picks():
    geometry = lattice_world(120).geometry()
    auto, one = Lidar(), Lidar(threads=1)
    reference = one.scan(geometry)
    for _ in range(6):  # serial, then parallel, then the faster
        assert np.array_equal(auto.scan(geometry), reference)


def test_thread_limit_caps_the_default(monkeypatch):
    monkeypatch.setattr(compiled, "_THREAD_LIMIT", None)
    compiled.set_thread_limit(1)
    try:
        assert compiled.resolve_threads(None) == 1
        assert Lidar().threads == 1 and Lidar().chooser is None
        assert compiled.resolve_threads(2) == min(2, compiled.max_threads())  # explicit: not capped
    finally:
        compiled.set_thread_limit(None)
    assert compiled.resolve_threads(None) == compiled.max_threads()
    with pytest.raises(ValueError, match="threads"):
        compiled.set_thread_limit(0)


def test_bad_environment_cap_names_the_variable():
    env = dict(os.environ, FORMATION_ENV_THREADS="two")
    done = subprocess.run(
        [sys.executable, "-c", "import formation_env.sim.compiled"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode != 0 and "FORMATION_ENV_THREADS" in done.stderr
