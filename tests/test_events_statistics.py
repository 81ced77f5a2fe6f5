"""The event timeline against its definition: Poisson rates, caps, windows, exit timeouts, leave picks, ids.

Random schedules are read straight from :class:`EventEngine` after ``reset`` (cheap, so that
thousands of seeds fit in a test); what the env makes of them is checked on short episodes.
Every statistical test states its false-alarm rate and is deterministic given its seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env
from formation_env.config import ConfigError, load_config
from formation_env.scenario.events import EventEngine
from formation_env.sim.world import World

DT = 0.1  # the default control period, s


def _config(random: dict, *, max_time: float = 500.0, agents=None, events=(), **sections):
    """A scenario with one ``random`` block (and optional scripted ``events``)."""
    return load_config(
        {
            "name": "events",
            "world": {"max_time": max_time, **sections.pop("world", {})},
            "agents": agents if agents is not None else {"lattice": {"n": 4}},
            "events": [*events, {"type": "random", **random}],
            **sections,
        }
    )


def _schedules(config, seeds) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per seed, the (join times, leave times) in s that one engine queues at ``reset``."""
    engine = EventEngine(config)
    out = []
    for seed in seeds:
        engine.reset(np.random.default_rng(seed))
        queue = engine._queue  # the schedule itself: what apply_due will carry out
        out.append(
            (
                np.array([p.time for p in queue if p.random_kind == "join"]),
                np.array([p.time for p in queue if p.random_kind == "leave"]),
            )
        )
    return out


def _grid(t: float) -> float:
    """The first control time (s) at or after ``t``: when an event due at ``t`` happens."""
    return math.ceil(t / DT - 1e-9) * DT


# ---------------------------------------------------------------------------------- rates


def test_counts_in_the_window_have_the_poisson_mean_and_variance():
    """Joins at 0.5/s and leaves at 0.3/s in a 40 s window: counts ~ Poisson(20) and Poisson(12).

    Over M = 4000 seeds the sample mean of a Poisson(mu) count has standard deviation
    sqrt(mu / M) and the sample variance sqrt((mu + 2 mu^2) / M) (its fourth central moment is
    mu + 3 mu^2). Each of the four checks allows 5.5 standard deviations: by the normal
    approximation its false-alarm rate is 3.8e-8, so 1.5e-7 for the test. A rate off by 3 %
    (or join and leave rates swapped, or counts not random) fails it.
    """
    config = _config(
        {
            "join_rate": 0.5,
            "leave_rate": 0.3,
            "max_joins": 200,
            "max_leaves": 200,
            "start": 10.0,
            "stop": 50.0,
        },
        max_time=60.0,
    )
    schedules = _schedules(config, range(4000))
    m = len(schedules)
    for kind, mu in ((0, 0.5 * 40.0), (1, 0.3 * 40.0)):
        counts = np.array([len(s[kind]) for s in schedules], dtype=float)
        assert abs(counts.mean() - mu) <= 5.5 * math.sqrt(mu / m), (kind, counts.mean())
        assert abs(counts.var(ddof=1) - mu) <= 5.5 * math.sqrt((mu + 2 * mu * mu) / m), (kind, counts.var())


def _dkw_distance(samples: np.ndarray, rate: float) -> float:
    """Kolmogorov distance between the samples' empirical CDF and Exp(rate)'s CDF."""
    x = np.sort(samples)
    n = len(x)
    cdf = 1.0 - np.exp(-rate * x)
    above = np.arange(1, n + 1) / n - cdf
    below = cdf - np.arange(n) / n
    return float(max(above.max(), below.max()))


def test_gaps_between_events_are_exponential_with_the_configured_rate():
    """The first four gaps after ``start`` (t1 - start, t2 - t1, ...) are iid Exp(rate).

    Joins at 0.5/s and leaves at 0.2/s, capped at 4 each, from start = 10 s in a 490 s window
    (the 4th event falls outside it with probability < 1e-30, so no gap is censored).
    5000 seeds give n = 20000 gaps per kind. By the Dvoretzky-Kiefer-Wolfowitz inequality
    (Massart's constant, exact for a continuous CDF), P(sup |F_n - F| > eps) <= 2 exp(-2 n eps^2);
    eps is chosen so that this is 5e-8 per kind, 1e-7 for the test (eps = 0.020). A rate off by
    10 %, a mean used as a rate, or a first event not measured from ``start`` fails it.
    """
    config = _config(
        {"join_rate": 0.5, "leave_rate": 0.2, "max_joins": 4, "max_leaves": 4, "start": 10.0}, max_time=500.0
    )
    schedules = _schedules(config, range(5000))
    for kind, rate in ((0, 0.5), (1, 0.2)):
        gaps = np.concatenate([np.diff(np.concatenate([[10.0], s[kind]])) for s in schedules])
        n = len(gaps)
        assert n == 4 * 5000
        eps = math.sqrt(math.log(2 / 5e-8) / (2 * n))
        assert _dkw_distance(gaps, rate) <= eps, kind


# ---------------------------------------------------------------------------------- caps and window


def test_max_joins_and_max_leaves_cap_the_counts():
    """At 5 events/s for 58 s a cap is always reached (P(fewer than 3 events) ~ 1e-120)."""
    config = _config(
        {"join_rate": 5.0, "leave_rate": 5.0, "max_joins": 3, "max_leaves": 2, "start": 1.0}, max_time=60.0
    )
    for joins, leaves in _schedules(config, range(50)):
        assert (len(joins), len(leaves)) == (3, 2)
    assert config.possible_agents() == [f"nexus_{k}" for k in range(1, 8)]  # 4 + 3 join ids
    none = _config({"join_rate": 5.0, "leave_rate": 0.0, "max_joins": 0, "max_leaves": 2}, max_time=60.0)
    for joins, leaves in _schedules(none, range(20)):
        assert len(joins) == 0 and len(leaves) == 0  # no join allowed, no leave rate


@pytest.mark.parametrize(("stop", "last"), [(30.0, 30.0), (100.0, 60.0), (None, 60.0)])
def test_no_event_before_start_or_after_stop(stop, last):
    """Events fill exactly [start, min(stop, max_time)] (s).

    At 2 events/s per kind over 200 seeds, some first event falls within 0.05 s of ``start``
    and some last event within 0.05 s of the end unless the window is narrower than stated:
    each fails to happen with probability exp(-2 * 0.05 * 200 * 2) = 4e-18.
    """
    config = _config(
        {
            "join_rate": 2.0,
            "leave_rate": 2.0,
            "max_joins": 500,
            "max_leaves": 500,
            "start": 20.0,
            "stop": stop,
        },
        max_time=60.0,
    )
    times = [np.concatenate(s) for s in _schedules(config, range(200))]
    assert min(t.min() for t in times) >= 20.0
    assert max(t.max() for t in times) <= last
    assert min(t.min() for t in times) < 20.05
    assert max(t.max() for t in times) > last - 0.05


def test_random_events_happen_on_the_first_control_step_at_or_after_their_time():
    """What the env does matches the schedule: joins spawn and leaves despawn at ceil(t / dt) dt."""
    config = _config(
        {
            "join_rate": 1.0,
            "leave_rate": 0.5,
            "max_joins": 3,
            "max_leaves": 2,
            "start": 1.0,
            "stop": 8.0,
            "leave_mode": "despawn",
        },
        max_time=10.0,
        agents={"lattice": {"n": 5}},
    )
    env = formation_env.parallel_env(config)
    checked = 0
    for seed in range(4):
        env.reset(seed=seed)
        queue = sorted(env.events._queue, key=lambda p: p.time)
        joins = [_grid(p.time) for p in queue if p.random_kind == "join"]
        leaves = [_grid(p.time) for p in queue if p.random_kind == "leave"]
        while env.agents:
            env.step({})
        log = env.event_log
        assert [e["time"] for e in log if e["type"] == "spawn"] == pytest.approx(joins, abs=1e-9)
        assert [e["time"] for e in log if e["type"] == "despawn"] == pytest.approx(leaves, abs=1e-9)
        checked += len(joins) + len(leaves)
    assert checked > 0


# ---------------------------------------------------------------------------------- exits


def _boxed_in(events: list[dict], random: dict | None = None):
    """Three robots in a 2 m x 2 m arena: a wall is always within neighbor_range (1.2 m) of an
    exiting robot, so it can never get out of range and must be removed by the timeout."""
    sections = {
        "name": "boxed_in",
        "world": {"max_time": 6.0, "arena": {"width": 2.0, "height": 2.0}},
        "agents": [
            {"name": "nexus_1", "position": [-0.45, -0.3]},
            {"name": "nexus_2", "position": [0.45, -0.3]},
            {"name": "nexus_3", "position": [0.0, 0.45]},
        ],
        "events": events + ([{"type": "random", **random}] if random else []),
    }
    return formation_env.parallel_env(sections)


def _removal(env, seed: int = 0) -> tuple[str, float, float]:
    """Run with zero commands; returns (exiting robot, exit time, first time it is gone), s."""
    env.reset(seed=seed)
    started, gone = None, None
    while env.agents:
        _, _, terminations, _, _ = env.step({})
        for e in env.event_log:
            if e["type"] == "exit" and started is None:
                started = (e["agent"], env.time)
                assert terminations[e["agent"]]  # handed to the exit script this step
        if started is not None and gone is None and started[0] not in env.world:
            gone = env.time
    assert started is not None and gone is not None
    done = [e for e in env.event_log if e["type"] == "exit_done"]
    assert len(done) == 1 and done[0]["timed_out"] is True and done[0]["time"] == pytest.approx(gone)
    return started[0], started[1], gone


@pytest.mark.parametrize(("timeout", "removed_at"), [(2.3, 3.3), (2.25, 3.3), (1.0, 2.0)])
def test_exit_that_cannot_get_out_of_range_is_removed_at_the_timeout(timeout, removed_at):
    """Exit at 1.0 s: removal on the first control step at or after 1.0 s + timeout."""
    env = _boxed_in([{"type": "exit", "time": 1.0, "name": "nexus_3", "speed": 0.4, "timeout": timeout}])
    name, started, gone = _removal(env)
    assert name == "nexus_3" and started == pytest.approx(1.0)
    assert gone == pytest.approx(removed_at, abs=1e-9)


def _far_exit(exit_time: float):
    """nexus_3 starts 4 m from the other two and exits at ``exit_time`` (s)."""
    return formation_env.parallel_env(
        {
            "name": "far_exit",
            "world": {"max_time": 2.0},
            "agents": [
                {"name": "nexus_1", "position": [0.0, 0.0]},
                {"name": "nexus_2", "position": [0.85, 0.0]},
                {"name": "nexus_3", "position": [0.0, 4.0]},
            ],
            "events": [{"type": "exit", "time": exit_time, "name": "nexus_3", "timeout": 5.0}],
        }
    )


@pytest.mark.parametrize("exit_time", [0.0, 1.0])
def test_exit_out_of_range_is_removed_on_the_next_step_not_the_same_one(exit_time):
    """nexus_3's scan shows nothing within range when its exit starts (at reset, or in a step).
    It is still in the world (and in every scan) then, and removed one step later, not timed out."""
    env = _far_exit(exit_time)
    env.reset(seed=0)
    presence = {0.0: "nexus_3" in env.world}
    while env.agents:
        env.step({})
        presence[round(env.time, 6)] = "nexus_3" in env.world
    assert presence[exit_time] and not presence[round(exit_time + DT, 6)]
    done = [e for e in env.event_log if e["type"] == "exit_done"]
    assert len(done) == 1 and done[0]["time"] == pytest.approx(exit_time + DT)
    assert done[0]["timed_out"] is False


def test_despawned_robot_reports_its_last_scan_in_its_leave_step():
    """A despawn takes the robot out before this step's scan: its observation in the leave step
    (terminated) is the scan it saw the step before, a valid (rays,) float32 array."""
    env = formation_env.parallel_env(
        "basic_4", world={"max_time": 1.0}, events=[{"type": "despawn", "time": 0.5, "name": "nexus_2"}]
    )
    obs, _ = env.reset(seed=0)
    while env.agents:
        previous = obs["nexus_2"].copy() if "nexus_2" in obs else None
        obs, _, terminations, _, _ = env.step({})
        if env.time == pytest.approx(0.5):
            assert terminations["nexus_2"] and obs["nexus_2"].dtype == np.float32
            np.testing.assert_array_equal(obs["nexus_2"], previous)
            assert np.count_nonzero(previous) > 0
            assert env.observation_space("nexus_2").contains(obs["nexus_2"])
    assert "nexus_2" not in obs


def test_exit_drives_away_at_its_speed_until_nothing_is_in_range():
    """nexus_2 exits at 1.0 s at 0.35 m/s from its only neighbour 1.0 m away (ideal reading
    0.95 m): it drives straight away from it, commanded at exactly 0.35 m/s, and is removed on
    the first step whose ideal reading exceeds neighbor_range (1.2 m), not before."""
    env = formation_env.parallel_env(
        {
            "name": "lone_exit",
            "world": {"max_time": 4.0},
            "agents": [
                {"name": "nexus_1", "position": [0.0, 0.0]},
                {"name": "nexus_2", "position": [1.0, 0.0]},
            ],
            "events": [{"type": "exit", "time": 1.0, "name": "nexus_2", "speed": 0.35, "timeout": 30.0}],
        }
    )
    env.reset(seed=0)
    readings = {}
    while env.agents:
        env.step({})
        if "nexus_2" in env.world and env.time > 1.0 + 1e-9:
            np.testing.assert_allclose(env.last_commands["nexus_2"], [0.35, 0.0], atol=1e-12)
        if "nexus_2" in env.world:
            p1, p2 = env.world.robot("nexus_1").position, env.world.robot("nexus_2").position
            readings[round(env.time, 6)] = float(np.linalg.norm(p2 - p1)) - 0.05
    (done,) = [e for e in env.event_log if e["type"] == "exit_done"]
    gone = round(done["time"], 6)
    assert done["timed_out"] is False and gone > 1.5  # 0.25 m to go at 0.35 m/s
    before = round(gone - DT, 6)
    assert readings[before] <= 1.2  # still in range at the step before: its scan saw nexus_1
    # It was driven one more step before that scan showed nothing: the reading then is past 1.2 m.
    assert readings[before] + 0.35 * DT > 1.2


def test_approach_heads_for_its_toward_point_not_for_what_it_sees():
    """nexus_3 spawns at (3, 0) approaching (3, 3) at 0.3 m/s while the other two robots are
    behind it (-x): its command is (0, 0.3) m/s until it arrives."""
    env = formation_env.parallel_env(
        {
            "name": "approach_toward",
            "world": {"max_time": 1.0},
            "agents": [
                {"name": "nexus_1", "position": [0.0, 0.0]},
                {"name": "nexus_2", "position": [0.85, 0.0]},
            ],
            "events": [
                {
                    "type": "spawn",
                    "time": 0.0,
                    "name": "nexus_3",
                    "position": [3.0, 0.0],
                    "approach": {"speed": 0.3, "toward": [3.0, 3.0]},
                }
            ],
        }
    )
    env.reset(seed=0)
    for _ in range(5):
        env.step({})
        assert "nexus_3" not in env.agents
        np.testing.assert_allclose(env.last_commands["nexus_3"], [0.0, 0.3], atol=1e-9)


def test_random_exit_uses_the_blocks_exit_timeout():
    """A random leave (``leave_mode: exit``) is removed ``exit_timeout`` after it starts."""
    random = {"leave_rate": 10.0, "max_leaves": 1, "start": 0.5, "exit_timeout": 1.3, "exit_speed": 0.3}
    for seed in range(3):
        _, started, gone = _removal(_boxed_in([], random), seed)
        assert gone == pytest.approx(started + 1.3, abs=1e-9)


# ---------------------------------------------------------------------------------- who leaves


def test_random_leave_picks_uniformly_among_the_robots_under_policy_control():
    """Over 3000 seeds each of three active robots is picked about 1000 times; a fourth robot in
    the world but not under policy control (scripted) never is.

    Pearson's statistic of the three counts is asymptotically chi-square with 2 degrees of
    freedom, whose tail is exactly exp(-x / 2): the bound x = 33 has a false-alarm rate of 7e-8.
    """
    config = _config({"leave_rate": 1.0, "max_leaves": 1, "leave_mode": "exit"}, max_time=100.0)
    world = World(config.robot)
    for k, position in enumerate([(0.0, 0.0), (0.85, 0.0), (0.425, 0.736), (5.0, 5.0)]):
        world.add_robot(f"nexus_{k + 1}", position)
    active = ["nexus_1", "nexus_2", "nexus_3"]
    engine = EventEngine(config)
    picks = []
    for seed in range(3000):
        engine.reset(np.random.default_rng(seed))
        changes = engine.apply_due(world, 100.0, list(active))  # P(no leave by 100 s) = e^-100
        assert len(changes.left) == 1 and set(engine.scripted) == set(changes.left)
        picks.append(changes.left[0])
    counts = np.array([picks.count(name) for name in active])
    assert counts.sum() == 3000  # nexus_4 was never picked
    expected = 1000.0
    assert ((counts - expected) ** 2 / expected).sum() <= 33.0, counts


def test_random_leave_never_picks_an_approaching_robot():
    """nexus_4 approaches (scripted) far away while a random despawn fires at ~0.15 s.

    If the approaching robot were eligible (uniformly among 4), 60 seeds would all miss it with
    probability (3/4)^60 = 3e-8.
    """
    sections = {
        "name": "leave_picks",
        "world": {"max_time": 0.6},
        "lidar": {"rays": 90},
        "agents": [
            {"name": "nexus_1", "position": [0.0, 0.0]},
            {"name": "nexus_2", "position": [0.85, 0.0]},
            {"name": "nexus_3", "position": [0.425, 0.736]},
        ],
        "events": [
            {
                "type": "spawn",
                "time": 0.0,
                "name": "nexus_4",
                "position": [0.0, 5.0],
                "approach": {"speed": 0.1, "toward": [0.0, 9.0]},
            },
            {"type": "random", "leave_rate": 20.0, "max_leaves": 1, "start": 0.05, "leave_mode": "despawn"},
        ],
    }
    env = formation_env.parallel_env(sections)
    picked = set()
    for seed in range(60):
        env.reset(seed=seed)
        assert set(env.events.scripted) == {"nexus_4"} and "nexus_4" not in env.agents
        while env.agents:
            env.step({})
        despawned = [e["agent"] for e in env.event_log if e["type"] == "despawn"]
        assert len(despawned) == 1 and despawned[0] != "nexus_4", despawned
        picked.add(despawned[0])
        assert "nexus_4" in env.events.scripted  # still approaching
    assert picked == {"nexus_1", "nexus_2", "nexus_3"}


@pytest.mark.parametrize("mode", ["lattice", "approach"])
def test_random_join_next_to_two_robots_takes_one_of_the_two_apex_slots(mode):
    """Two robots 0.85 m apart (the lattice spacing d + mast_radius): the free lattice slots
    next to both are the apexes of the two equilateral triangles, (0.425, +-0.736) m. A
    ``lattice`` join appears on one; an ``approach`` join appears ``approach_distance`` (1.5 m)
    further out from the robots' centroid (0.425, 0) and is scripted towards the slot at
    ``approach_speed``. Over 200 seeds each slot is taken (P(one side only) = 2^-199)."""
    random = {"join_rate": 1.0, "max_joins": 1, "join_mode": mode, "approach_distance": 1.5}
    config = _config({**random, "approach_speed": 0.25}, max_time=100.0)
    world = World(config.robot)
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.85, 0.0))
    engine = EventEngine(config)
    height = 0.85 * math.sqrt(3) / 2
    slots = np.array([[0.425, height], [0.425, -height]])
    starts = slots if mode == "lattice" else np.array([[0.425, height + 1.5], [0.425, -height - 1.5]])
    taken = np.zeros(2, dtype=int)
    for seed in range(200):
        engine.reset(np.random.default_rng(seed))
        changes = engine.apply_due(world, 100.0, ["nexus_1", "nexus_2"])  # P(no join) = e^-100
        (record,) = changes.log
        name = record["agent"]
        hit = np.flatnonzero(np.linalg.norm(starts - world.robot(name).position, axis=1) < 1e-9)
        assert len(hit) == 1, world.robot(name).position
        taken[hit[0]] += 1
        if mode == "lattice":
            assert record["type"] == "spawn" and changes.joined == [name] and not engine.scripted
        else:
            assert record["type"] == "approach" and changes.joined == []
            bot = engine.scripted[name]
            assert bot.mode == "approach" and bot.speed == 0.25
            np.testing.assert_allclose(bot.toward, slots[hit[0]], atol=1e-12)
        assert engine.desired[name] == config.formation.distance  # a join wants the formation's d
        world.remove_robot(name)
    assert taken.min() > 0


def _run_join(config, second_at: float | None) -> tuple[float, list[dict]]:
    """Step an engine of one robot on the 0.1 s grid (adding nexus_2 next to it at
    ``second_at``) until the random join is carried out or given up; returns (time, its records)."""
    world = World(config.robot)
    world.add_robot("nexus_1", (0.0, 0.0))
    engine = EventEngine(config)
    engine.reset(np.random.default_rng(0))
    active = ["nexus_1"]
    for k in range(1, 1000):
        time = round(0.1 * k, 1)
        if second_at is not None and time == second_at:
            world.add_robot("nexus_2", (0.85, 0.0))
            active.append("nexus_2")
        log = engine.apply_due(world, time, active).log
        if log:
            return time, log
    raise AssertionError("the join neither happened nor failed")


def test_random_join_waits_for_a_free_slot():
    """With one robot there is no slot next to two: the join is retried every step for its
    max_wait (5 s) and then given up; a second robot arriving within that wait gets it done
    in that very step, with the delay logged."""
    config = _config({"join_rate": 1.0, "max_joins": 1}, max_time=100.0)
    failed_at, (failure,) = _run_join(config, None)
    assert failed_at == pytest.approx(failure["due"] + 5.0, abs=0.1)
    assert failure["type"] == "spawn_failed" and failure["waited"] == pytest.approx(5.0, abs=0.1)
    due = failure["due"]
    second_at = round(due + 2.0, 1)
    time, log = _run_join(config, second_at)
    (record,) = [r for r in log if r["type"] == "spawn"]
    assert time == second_at and record["agent"] == "nexus_5"  # after the lattice's nexus_1..4
    assert record["delay"] == pytest.approx(second_at - due, abs=1e-9)


def test_approach_join_without_room_outside_the_arena_appears_on_its_slot():
    """Arena 3 m x 2.4 m around the pair: 1.5 m beyond either apex slot is outside the walls,
    so the newcomer appears on the slot itself (still scripted towards it)."""
    random = {"join_rate": 1.0, "max_joins": 1, "join_mode": "approach", "approach_distance": 1.5}
    config = _config(
        random, max_time=100.0, world={"arena": {"width": 3.0, "height": 2.4, "center": [0.425, 0.0]}}
    )
    world = World(config.robot, arena=config.world.arena)
    world.add_robot("nexus_1", (0.0, 0.0))
    world.add_robot("nexus_2", (0.85, 0.0))
    engine = EventEngine(config)
    height = 0.85 * math.sqrt(3) / 2
    for seed in range(10):
        engine.reset(np.random.default_rng(seed))
        (record,) = engine.apply_due(world, 100.0, ["nexus_1", "nexus_2"]).log
        position = world.robot(record["agent"]).position
        assert record["type"] == "approach"
        assert abs(position[0] - 0.425) < 1e-9 and abs(abs(position[1]) - height) < 1e-9, position
        np.testing.assert_allclose(engine.scripted[record["agent"]].toward, position, atol=1e-12)
        world.remove_robot(record["agent"])


# ---------------------------------------------------------------------------------- ids


def test_join_ids_follow_the_largest_explicit_index():
    """Explicit ids nexus_1, nexus_3 and a spawn nexus_7: random joins are nexus_8, 9, 10, in order."""
    sections = {
        "name": "join_ids",
        "world": {"max_time": 4.0},
        "agents": [
            {"name": "nexus_1", "position": [0.0, 0.0]},
            {"name": "nexus_3", "position": [0.85, 0.0]},
        ],
        "events": [
            {"type": "spawn", "time": 0.2, "name": "nexus_7", "position": [0.425, 0.736]},
            {"type": "random", "join_rate": 5.0, "max_joins": 3, "start": 0.5, "join_mode": "lattice"},
        ],
    }
    env = formation_env.parallel_env(sections)
    new = ["nexus_8", "nexus_9", "nexus_10"]
    assert env.possible_agents == ["nexus_1", "nexus_3", "nexus_7", *new]
    env.reset(seed=0)
    seen = set(env.agents)
    while env.agents:
        env.step({})
        seen |= set(env.agents)
    spawned = [e["agent"] for e in env.event_log if e["type"] == "spawn"]
    assert spawned == ["nexus_7", *new]
    assert seen == set(env.possible_agents)


# ---------------------------------------------------------------------------------- timeline checks


def _timeline(events: list[dict], **world) -> dict:
    """basic_4-sized scenario dict (60 s) with these events; lattice ids nexus_1..nexus_4."""
    return {
        "name": "timeline",
        "world": {"max_time": 60.0, **world},
        "agents": {"lattice": {"n": 4}},
        "events": events,
    }


def test_events_at_the_bounds_of_the_episode_are_accepted():
    """An event at exactly max_time, a random block starting at max_time, and a window with
    stop == start are all inside the episode."""
    config = load_config(
        _timeline(
            [
                {"type": "despawn", "time": 60.0, "name": "nexus_2"},
                {"type": "random", "start": 60.0, "stop": 60.0, "join_rate": 1.0, "max_joins": 1},
            ]
        )
    )
    assert config.random_events.effective_stop(60.0) == 60.0
    window = load_config(_timeline([{"type": "random", "start": 20.0, "stop": 20.0}]))
    assert window.random_events.effective_stop(60.0) == 20.0


@pytest.mark.parametrize(
    ("events", "world", "problem"),
    [
        (
            [{"type": "despawn", "time": 60.01, "name": "nexus_2"}],
            {},
            r"events\[0\]\.time: 60\.01 s is after",
        ),
        ([{"type": "random", "start": 60.5}], {}, r"events\[0\]\.start: 60\.5 s is after world\.max_time"),
        (
            [{"type": "random", "start": 20.0, "stop": 19.9}],
            {},
            r"events\[0\]\.stop: 19\.9 s is before start",
        ),
        (
            [{"type": "spawn", "time": 1.0, "name": "nexus_5", "position": [2.9, 0.0]}],
            {"arena": {"width": 6.0, "height": 6.0}},
            r"events\[0\]\.position: nexus_5 at \(2\.9, 0\) is not inside world\.arena",
        ),
        (
            [{"type": "spawn", "time": 1.0, "name": "nexus_3", "position": [5.0, 5.0]}],
            {},
            r"events\[0\]\.name: nexus_3 already exists \(agents\.lattice\)",
        ),
    ],
    ids=[
        "time-after-max-time",
        "start-after-max-time",
        "stop-before-start",
        "spawn-outside-arena",
        "lattice-id",
    ],
)
def test_events_outside_the_episode_or_the_arena_name_the_field(events, world, problem):
    with pytest.raises(ConfigError, match=problem):
        load_config(_timeline(events, **world))


def test_a_join_that_found_no_slot_says_so_when_it_gives_up_and_when_it_is_done():
    """A random join that found no free slot is blocked by nobody: its ``spawn_failed`` reason
    names the missing slot and its max_wait, its ``blocked_by`` is empty; carried out later,
    its ``spawn`` record says it was blocked by nobody (``[]``, not absent)."""
    config = _config({"join_rate": 1.0, "max_joins": 1}, max_time=100.0)
    failed_at, (failure,) = _run_join(config, None)
    assert failure["blocked_by"] == [] and failure["event"] == "random join"
    assert failure["reason"] == (
        f"no free lattice slot next to two adjacent robots for 5.0 s (max_wait 5 s); gave up at {failed_at:.1f} s"
    )
    _, log = _run_join(config, round(failure["due"] + 1.0, 1))
    (record,) = [r for r in log if r["type"] == "spawn"]
    assert record["blocked_by"] == []


@pytest.mark.parametrize("mode", ["lattice", "approach"])
def test_a_random_join_gets_the_scenario_s_heading_and_joins_the_active_robots_in_lattice_mode(mode):
    random = {"join_rate": 1.0, "max_joins": 1, "join_mode": mode, "approach_distance": 1.5}
    config = _config(random, max_time=100.0, world={"heading": 0.7})
    world = World(config.robot)
    world.add_robot("nexus_1", (0.0, 0.0), 0.7)
    world.add_robot("nexus_2", (0.85, 0.0), 0.7)
    engine = EventEngine(config)
    engine.reset(np.random.default_rng(3))
    active = ["nexus_1", "nexus_2"]
    changes = engine.apply_due(world, 100.0, active)
    (record,) = changes.log
    name = record["agent"]
    assert world.robot(name).heading == pytest.approx(0.7)
    assert changes.joined == ([name] if mode == "lattice" else [])
    assert (name in engine.scripted) == (mode == "approach")
