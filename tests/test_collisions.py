"""The collision signal end to end: scripted crashes against pymunk's own contact query.

A robot's ``infos[agent]["collision"]`` says its body touches another body, a wall or an
obstacle after the step. Here robots are driven into each other and into every kind of static
shape, and at every step the flag is compared with what pymunk itself reports for that body
(``Space.shape_query`` of the body circle) and with the centre distances (two bodies touch at
``2 * body_radius``). The same crash is then followed through the recording
(:func:`formation_env.experiments.rollout.run_episode`), the metrics' collision count and the
collision penalty of the reward.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env
from formation_env.analysis.metrics import collision_count, collision_partners, compute_metrics
from formation_env.experiments.rollout import run_episode

BODY = 0.2  # robot.body_radius, m (default)
WEIGHTS = {"error_weight": 0.7, "effort_weight": 0.013, "collision_weight": 3.0}

# nexus_2 and nexus_3 crash head-on; nexus_1 and nexus_4 are bystanders far from everything.
CRASH = {
    "name": "crash",
    "world": {"max_time": 5.0},
    "agents": [
        {"name": "nexus_1", "position": [0.0, 3.0]},
        {"name": "nexus_2", "position": [-0.5, 0.0]},
        {"name": "nexus_3", "position": [0.5, 0.0]},
        {"name": "nexus_4", "position": [-3.0, -3.0]},
    ],
    "task": WEIGHTS,
}


def _crash_plan(step: int) -> dict[str, tuple[float, float]]:
    """Steps 0-14 towards each other, 15-24 apart, 25-49 towards each other again (m/s)."""
    sign = 1.0 if step < 15 or step >= 25 else -1.0
    return {"nexus_2": (0.6 * sign, 0.0), "nexus_3": (-0.6 * sign, 0.0)}


def pymunk_contacts(env) -> dict[str, bool]:
    """pymunk's own answer: does a shape query of each robot's body circle find an overlap?"""
    world = env.world
    out = {}
    for name in world.names:
        hits = world.space.shape_query(world.robot(name).body_shape)
        out[name] = any(p.distance < 0 for hit in hits for p in hit.contact_point_set.points)
    return out


def _assert_touching_matches_distance(touching: bool, clearance: float) -> None:
    """A contact needs the surfaces to meet (``clearance`` m between them, negative overlapping)."""
    if touching:
        assert clearance < 1e-9, clearance
    else:
        assert clearance > -1e-9, clearance


def _contact_spells(flags: list[bool]) -> int:
    return sum(1 for k, flag in enumerate(flags) if flag and (k == 0 or not flags[k - 1]))


def test_head_on_crash_flags_exactly_the_two_robots_in_contact():
    env = formation_env.parallel_env(CRASH)
    _, infos = env.reset(seed=0)
    assert not any(info["collision"] for info in infos.values())
    lean = formation_env.parallel_env(CRASH, lean_infos=True)
    lean.reset(seed=0)
    history = {name: [] for name in env.possible_agents}
    for step in range(50):
        actions = _crash_plan(step)
        _, rewards, _, _, infos = env.step(actions)
        _, _, _, _, lean_infos = lean.step(actions)
        truth = pymunk_contacts(env)
        p = {name: env.world.robot(name).position for name in env.world.names}
        gap = math.dist(p["nexus_2"], p["nexus_3"])
        for name, info in infos.items():
            assert info["collision"] == truth[name], (step, name)
            assert lean_infos[name] == {"collision": truth[name]}
            history[name].append(info["collision"])
        assert truth["nexus_2"] == truth["nexus_3"], step
        _assert_touching_matches_distance(truth["nexus_2"], gap - 2 * BODY)
        for name in ("nexus_2", "nexus_3"):
            # The reward, from pymunk's positions and the commands: e = |p_i - p_j| - 0.05 - 0.8
            # while the reading gap - 0.05 is within 1.2 m, |a|^2 = 0.36, and the penalty.
            e2 = (gap - 0.85) ** 2 if gap - 0.05 <= 1.2 else 0.0
            expected = -(0.7 * e2 + 0.013 * 0.36 + 3.0 * truth[name])
            assert rewards[name] == pytest.approx(expected, abs=1e-9), (step, name)
        assert rewards["nexus_1"] == 0.0 and rewards["nexus_4"] == 0.0
    # The gap of 0.6 m closes in about 0.6 s: no contact at first, then two contact spells.
    assert not any(history["nexus_2"][:5])
    assert _contact_spells(history["nexus_2"]) == _contact_spells(history["nexus_3"]) == 2
    assert history["nexus_2"][14] and not history["nexus_2"][24] and history["nexus_2"][-1]
    assert not any(history["nexus_1"]) and not any(history["nexus_4"])


class _CrashScript:
    """Commands of :func:`_crash_plan`; records pymunk's contacts in the state it acts from."""

    def __init__(self, env) -> None:
        self.env = env
        self.seen: list[dict[str, bool]] = []

    def reset(self, seed=None) -> None:
        self.seen = []

    def act(self, observations):
        self.seen.append(pymunk_contacts(self.env))
        return _crash_plan(len(self.seen) - 1)


def test_recording_and_metrics_count_each_contact_spell_once():
    env = formation_env.parallel_env(CRASH)
    script = _CrashScript(env)
    rec = run_episode(env, script, seed=0)
    truth = [*script.seen, pymunk_contacts(env)]  # row k is the state policy step k acted from
    assert len(rec.times) == len(truth) == 51
    for k, row in enumerate(truth):
        for name, touching in row.items():
            assert rec.collisions[k, rec.agents.index(name)] == touching, (k, name)
    assert rec.collisions[:, rec.agents.index("nexus_2")].sum() > 10  # the crash was recorded
    expected = {"total": 4, "per_agent": {"nexus_1": 0, "nexus_2": 2, "nexus_3": 2, "nexus_4": 0}}
    assert collision_count(rec) == expected
    assert compute_metrics(rec)["collisions"] == expected


STATICS = {
    # Each static shape's surface facing nexus_2 is the line x = 0.5 m near y = 0.
    "arena wall": {"arena": {"width": 8.0, "height": 8.0, "center": [-3.5, 0.0]}},
    "circle": {"obstacles": [{"type": "circle", "center": [0.8, 0.0], "radius": 0.3}]},
    "segment": {"obstacles": [{"type": "segment", "a": [0.5, -1.0], "b": [0.5, 1.0]}]},
    "polygon": {
        "obstacles": [{"type": "polygon", "vertices": [[0.5, -0.5], [1.5, -0.5], [1.5, 0.5], [0.5, 0.5]]}]
    },
}


@pytest.mark.parametrize("static", STATICS.values(), ids=list(STATICS))
def test_crash_into_a_static_shape_flags_only_that_robot(static):
    config = {
        "name": "wall",
        "world": {"max_time": 2.0, **static},
        "agents": [{"name": "nexus_1", "position": [-3.0, 0.0]}, {"name": "nexus_2", "position": [0.0, 0.0]}],
        "task": WEIGHTS,
    }
    env = formation_env.parallel_env(config)
    env.reset(seed=0)
    flags = []
    for step in range(14):
        command = (0.6, 0.0) if step < 10 else (0.0, 0.0)  # then rest against it
        _, rewards, _, _, infos = env.step({"nexus_2": command})
        truth = pymunk_contacts(env)
        x = env.world.robot("nexus_2").position[0]
        assert infos["nexus_2"]["collision"] == truth["nexus_2"], (step, x)
        _assert_touching_matches_distance(truth["nexus_2"], (0.5 - x) - BODY)
        assert not infos["nexus_1"]["collision"] and not truth["nexus_1"]
        effort = 0.013 * 0.36 if step < 10 else 0.0
        assert rewards["nexus_2"] == pytest.approx(-(effort + 3.0 * truth["nexus_2"]), abs=1e-12)
        assert rewards["nexus_1"] == 0.0
        flags.append(infos["nexus_2"]["collision"])
    assert flags[:5] == [False] * 5 and all(flags[7:])  # 0.3 m to go at up to 0.6 m/s
    np.testing.assert_allclose(env.world.robot("nexus_2").position, [0.5 - BODY, 0.0], atol=1e-3)


# --------------------------------------------------------------------------- who hit what


def pymunk_partners(env, name: str) -> set[str]:
    """pymunk's own answer: what the body circle of ``name`` overlaps (robot ids, ``static``)."""
    world = env.world
    owners = {world.robot(n).body_shape: n for n in world.names}
    hits = world.space.shape_query(world.robot(name).body_shape)
    touching = [h.shape for h in hits if any(p.distance < 0 for p in h.contact_point_set.points)]
    return {
        owners.get(shape, "static")
        for shape in touching
        if shape in owners or shape.body.body_type == shape.body.STATIC
    }


def test_collision_partners_name_the_other_robot_once_per_spell():
    env = formation_env.parallel_env(CRASH)
    rec = run_episode(env, _CrashScript(env), seed=0)
    partners = collision_partners(rec)
    assert [(p["agent"], p["with"]) for p in partners] == [
        ("nexus_2", ["nexus_3"]), ("nexus_3", ["nexus_2"]), ("nexus_2", ["nexus_3"]), ("nexus_3", ["nexus_2"]),
    ]  # fmt: skip
    onsets = [k for k in range(1, rec.n_steps) if rec.collisions[k, 1] and not rec.collisions[k - 1, 1]]
    assert [p["time"] for p in partners[::2]] == [float(rec.times[k]) for k in onsets]
    assert compute_metrics(rec)["collision_partners"] == partners


@pytest.mark.parametrize(("static", "expected"), [(STATICS["arena wall"], "world.arena"),
                         (STATICS["circle"], "world.obstacles[0]"), (STATICS["polygon"], "world.obstacles[0]")],
                         ids=["arena", "circle", "polygon"])  # fmt: skip
def test_collision_partners_name_the_obstacle_or_the_arena(static, expected):
    config = {
        "name": "wall",
        "world": {"max_time": 1.4, **static},
        "agents": [{"name": "nexus_1", "position": [-3.0, 0.0]}, {"name": "nexus_2", "position": [0.0, 0.0]}],
        "task": WEIGHTS,
    }
    env = formation_env.parallel_env(config)

    class Drive:
        def __init__(self) -> None:
            self.partners: list[set[str]] = []

        def reset(self, seed=None) -> None:
            self.steps = 0

        def act(self, observations):
            self.partners.append(pymunk_partners(env, "nexus_2"))
            self.steps += 1
            return {"nexus_2": (0.6, 0.0) if self.steps <= 10 else (0.0, 0.0)}

    script = Drive()
    rec = run_episode(env, script, seed=0)
    (hit,) = collision_partners(rec)
    first = next(k for k, seen in enumerate(script.partners) if seen)
    assert script.partners[first] == {"static"}  # pymunk: nexus_2 touches a static shape only
    assert hit == {"time": float(rec.times[first]), "agent": "nexus_2", "with": [expected]}
