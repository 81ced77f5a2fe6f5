"""Every pair of events the schema supports, happening in one control step.

The event kinds of ``formation_env.scenario.events``: a ``spawn`` (under policy control at
once), a spawn with ``approach`` (scripted, joins later), a ``despawn``, an ``exit``
(scripted, removed later), and the ``random`` block's joins (``lattice`` or ``approach``) and
leaves (``exit`` or ``despawn``). For every ordered pair (two items due in the same step,
in both orders, on different robots and on the same robot where that is meaningful) the
ParallelEnv must keep PettingZoo's semantics at every step (the five dicts share their keys;
every agent of the last step is reported; a leaver is ``terminated`` and gone from
``agents`` afterwards; a joiner is in ``agents``; ids are never reused; every scheduled item
ends in exactly one record of the event log), and the vector env must match it bit for bit
(``test_vector._lockstep``). A pair the timeline check refuses (a despawn listed before the
spawn of its robot at the same time, a robot leaving twice) is a ``ConfigError`` naming the
event, never a crash. PettingZoo's own ``parallel_api_test`` runs on a sample of the pairs.
"""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import formation_env
from formation_env import ConfigError

STEP = 1.0  # the control step (s) in which both items are due
SCRIPTED = ("spawn", "approach", "despawn", "exit")
RANDOM = ("join_lattice", "join_approach", "leave_exit", "leave_despawn")
SPOTS = {"nexus_9": [2.5, 2.5], "nexus_10": [-2.5, 2.5]}
BASE = {
    "name": "pair",
    "world": {"max_time": 1.6},
    "agents": {"lattice": {"n": 4}},
}
#: Outcome records: one per scheduled item (module docstring of scenario/events.py).
OUTCOMES = ("spawn", "approach", "despawn", "exit", "spawn_failed", "skipped")


def _scripted(kind: str, time: float, name: str) -> dict:
    if kind in ("spawn", "approach"):
        event = {"type": "spawn", "time": time, "name": name, "position": SPOTS[name]}
        if kind == "approach":
            event["approach"] = {"speed": 0.3}
        return event
    return {"type": kind, "time": time, "name": name}


def _random(kinds: list[str], start: float) -> dict:
    """A random block whose items all fall within 1 ms after ``start`` (rates of 1e5/s)."""
    joins = [k for k in kinds if k.startswith("join")]
    leaves = [k for k in kinds if k.startswith("leave")]
    block = {"type": "random", "start": start, "stop": start + 0.01}
    if joins:
        block.update(join_rate=1e5, max_joins=len(joins), join_mode=joins[0].split("_")[1])
    if leaves:
        block.update(leave_rate=1e5, max_leaves=len(leaves), leave_mode=leaves[0].split("_")[1])
    return block


def _pair(first: str, second: str, same_target: bool, step: float = STEP) -> dict:
    """A scenario whose items ``first`` then ``second`` are carried out in one control step."""
    kinds = (first, second)
    randoms = [k for k in kinds if k in RANDOM]
    events = []
    # a random item is due about 1e-5 s after its block's start (0.05 s before the step): a
    # scripted one is due just before it (scripted first) or 10 ms after it (random first);
    # all fall in the same step
    t_random = step - 0.05
    t_scripted = t_random + 0.01 if first in RANDOM else (t_random if randoms else step)
    spawned = iter(["nexus_9", "nexus_10"])
    leavers = iter(["nexus_2", "nexus_3"])
    new_name = None
    for kind in kinds:
        if kind in RANDOM:
            continue
        if kind in ("spawn", "approach"):
            new_name = next(spawned) if not (same_target and new_name) else new_name
            events.append(_scripted(kind, t_scripted, new_name))
        else:
            others = [k for k in kinds if k in ("spawn", "approach")]
            if same_target and others:
                target = "nexus_9"
            elif same_target:
                target = "nexus_2"
            else:
                target = next(leavers)
            events.append(_scripted(kind, t_scripted, target))
    if randoms:
        events.append(_random(randoms, t_random))
    return {**copy.deepcopy(BASE), "events": events}


def _pairs() -> list[tuple[str, str, bool]]:
    out = []
    for a, b in itertools.product(SCRIPTED + RANDOM, repeat=2):
        if a in RANDOM and b in RANDOM:
            if a.split("_")[0] == b.split("_")[0] and a != b:
                continue  # one block has one join mode and one leave mode
            if RANDOM.index(a) > RANDOM.index(b):
                continue  # two random items: their order is drawn, so one pair per set
        out.append((a, b, False))
        if (
            a in SCRIPTED
            and b in SCRIPTED
            and not (a in ("spawn", "approach") and b in ("spawn", "approach"))
        ):
            out.append((a, b, True))  # the same robot (a spawned one, or nexus_2)
    return out


PAIRS = _pairs()
IDS = [f"{a}+{b}{'-same' if same else ''}" for a, b, same in PAIRS]


def _make(config: dict):
    """The env, or None when the timeline check refuses the pair (the error must name the event)."""
    try:
        return formation_env.parallel_env(config)
    except ConfigError as exc:
        assert "events[" in str(exc) and ".name" in str(exc), str(exc)
        assert "does not exist yet" in str(exc) or "already left" in str(exc), str(exc)
        return None


def _under_policy(env) -> set[str]:
    """The robots in the world that no script drives: exactly the agents."""
    return set(env.world.names) - set(env.events.scripted)


def _run_checked(env, seed: int) -> list[dict]:
    """One episode with zero commands, checking PettingZoo's join/leave semantics each step;
    returns the event log."""
    obs, infos = env.reset(seed=seed)
    assert set(obs) == set(infos) == set(env.agents)
    assert set(env.agents) == _under_policy(env)
    seen, gone = set(env.agents), set()
    rays = env.config.lidar.rays
    while env.agents:
        before = list(env.agents)
        obs, rewards, term, trunc, infos = env.step({a: np.zeros(2) for a in before})
        keys = set(obs)
        assert keys == set(rewards) == set(term) == set(trunc) == set(infos)
        assert set(before) <= keys, "an agent of the last step is missing from the dicts"
        joined = keys - set(before)
        assert not joined & seen, f"ids reused: {joined & seen}"
        seen |= joined
        assert keys <= set(env.possible_agents)
        staying = {a for a in keys if not term[a] and not trunc[a]}
        assert set(env.agents) == staying, (sorted(env.agents), sorted(staying))
        for a in keys:
            assert obs[a].shape == (rays,) and obs[a].dtype == np.float32
            assert isinstance(infos[a]["collision"], bool)
            if term[a]:
                gone.add(a)
                assert a not in env.world.names or a in env.events.scripted
            if a in joined and term[a] and a not in env.world.names:
                assert not obs[a].any()  # joined and removed in one step: one report, no scan
        assert not gone & set(env.agents)
        if env.agents:
            assert set(env.agents) == _under_policy(env)
    return env.event_log


def _scheduled(config: dict) -> int:
    block = next((e for e in config["events"] if e["type"] == "random"), None)
    extra = 0 if block is None else block.get("max_joins", 0) + block.get("max_leaves", 0)
    return sum(e["type"] != "random" for e in config["events"]) + extra


@pytest.mark.parametrize(("first", "second", "same"), PAIRS, ids=IDS)
def test_a_pair_of_events_in_one_step_keeps_the_parallel_api(first, second, same):
    config = _pair(first, second, same)
    env = _make(config)
    if env is None:
        return
    log = _run_checked(env, seed=3)
    outcomes = [r for r in log if r["type"] in OUTCOMES]
    assert len(outcomes) == _scheduled(config), log
    for r in outcomes:  # both were due in the one step (a blocked spawn may be carried out later)
        due = r["due"] if "due" in r else r["time"] - r.get("delay", 0.0)
        assert STEP - 0.1 < due <= STEP + 1e-9, r


@pytest.mark.parametrize(
    ("first", "second", "same"),
    [p for p in PAIRS if p[0] in SCRIPTED and p[1] in SCRIPTED],
    ids=[i for i, p in zip(IDS, PAIRS, strict=True) if p[0] in SCRIPTED and p[1] in SCRIPTED],
)
def test_a_pair_of_events_at_reset_keeps_the_parallel_api(first, second, same):
    env = _make(_pair(first, second, same, step=0.0))
    if env is not None:
        _run_checked(env, seed=0)


#: The pairs also run with same-step autoreset (the mode changes the episode's end, not the
#: events: a sample of the pairs that remove a robot, or add one, in the step).
SAME_STEP_SAMPLE = {
    ("spawn", "despawn", True),
    ("approach", "exit", True),
    ("despawn", "exit", False),
    ("exit", "spawn", False),
    ("spawn", "leave_despawn", False),
    ("leave_exit", "approach", False),
    ("join_lattice", "leave_despawn", False),
    ("join_approach", "despawn", False),
}


@pytest.mark.parametrize(
    ("first", "second", "same", "mode"),
    [(*p, "next-step") for p in PAIRS] + [(*p, "same-step") for p in PAIRS if p in SAME_STEP_SAMPLE],
    ids=[f"{i}-next" for i in IDS]
    + [f"{i}-same-step" for i, p in zip(IDS, PAIRS, strict=True) if p in SAME_STEP_SAMPLE],
)
def test_the_vector_env_matches_the_parallel_env_on_each_pair(first, second, same, mode):
    from test_vector import _lockstep

    config = _pair(first, second, same)
    if _make(config) is None:
        return
    counts = _lockstep(config, {}, 20, mode=mode, num_worlds=2, seed=3)
    assert counts["episodes"] >= 2  # both worlds reached the end of the 1.6 s episode


def test_a_random_leave_can_pick_the_robot_that_spawned_in_the_same_step():
    """Two robots and a spawn; a despawn-mode random leave in the same step picks among the
    three under policy control, the newcomer for some seeds: reported once, terminated."""
    config = {
        "name": "newcomer",
        "world": {"max_time": 1.3},
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.85, 0.0]}],
        "events": [
            _scripted("spawn", 0.95, "nexus_9"),
            {
                "type": "random",
                "start": 0.95,
                "stop": 0.96,
                "leave_rate": 1e5,
                "max_leaves": 1,
                "leave_mode": "despawn",
            },
        ],
    }
    picked = set()
    for seed in range(12):
        log = _run_checked(formation_env.parallel_env(config), seed)
        picked |= {r["agent"] for r in log if r["type"] == "despawn"}
    assert "nexus_9" in picked and len(picked) >= 2


def test_a_random_join_and_a_despawn_leave_of_the_newcomer_in_one_step():
    """The audit's second path: a random join and a random despawn-leave that picks the
    newcomer, in one step, over seeds until it happens (ParallelEnv and vector env)."""
    from test_vector import _lockstep

    config = {
        "name": "join_leave",
        "world": {"max_time": 1.3},
        "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [0.85, 0.0]}],
        "events": [
            {
                "type": "random",
                "start": 0.95,
                "stop": 0.96,
                "join_rate": 1e5,
                "max_joins": 1,
                "leave_rate": 1e5,
                "max_leaves": 1,
                "leave_mode": "despawn",
            }
        ],
    }
    newcomer_left = 0
    for seed in range(12):
        log = _run_checked(formation_env.parallel_env(config), seed)
        joined = {r["agent"] for r in log if r["type"] == "spawn"}
        newcomer_left += bool(joined & {r["agent"] for r in log if r["type"] == "despawn"})
    assert newcomer_left >= 1
    for seed in range(4):
        _lockstep(config, {}, 15, num_worlds=3, seed=seed)


@pytest.mark.parametrize(
    ("first", "second", "same"),
    [
        ("spawn", "despawn", True),
        ("approach", "exit", True),
        ("exit", "despawn", False),
        ("despawn", "spawn", False),
        ("spawn", "leave_despawn", False),
        ("join_lattice", "leave_despawn", False),
        ("join_approach", "leave_exit", False),
    ],
)
def test_pettingzoos_parallel_api_test_on_same_step_pairs(first, second, same):
    env = _make(_pair(first, second, same))
    assert env is not None
    parallel_api_test(env, num_cycles=30)


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_a_robot_that_joins_and_leaves_in_a_slot_vacated_the_step_before_reports_zeros(mode):
    """nexus_2 despawns at 0.9 s (its slot shows its last scan in that step); at 1.0 s
    nexus_9 spawns into that slot and despawns: the vector env reports zeros for it, as the
    ParallelEnv does, not the scan the slot held a step before."""
    from test_vector import _lockstep

    config = {
        **copy.deepcopy(BASE),
        "events": [
            {"type": "despawn", "time": 0.9, "name": "nexus_2"},
            _scripted("spawn", 1.0, "nexus_9"),
            {"type": "despawn", "time": 1.0, "name": "nexus_9"},
        ],
    }
    env = formation_env.parallel_env(config)
    _run_checked(env, seed=0)
    _lockstep(config, {}, 20, mode=mode, num_worlds=2, seed=3)
