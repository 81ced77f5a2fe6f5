"""The ``formation`` reward, term by term, against numbers worked out by hand.

``r_i = -error_weight * sum_j e_ij^2 - effort_weight * |a_i|^2 - collision_weight * collision_i``
(docs/conventions.md, formation_env/scenario/tasks.py). Each test builds a state where the
term under test is the only non-zero one (robots placed where ``e`` is known, a robot alone in
free space for the effort, a robot resting against a wall for the collision), steps once and
compares with the value computed by hand. The weights are distinctive (0.7, 0.013, 3.0) so that
a swapped, dropped or doubled weight changes the number. Zero commands leave a robot at rest
exactly where it was placed, so the hand-worked distances hold after the step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import formation_env

WEIGHTS = {"error_weight": 0.7, "effort_weight": 0.013, "collision_weight": 3.0}


def _robot(name: str, x: float, y: float, **extra) -> dict:
    return {"name": name, "position": [x, y], **extra}


def _env(agents: list[dict], **sections) -> formation_env.FormationParallelEnv:
    """An open-plane scenario of ``agents`` with the distinctive weights (unless ``task`` is given)."""
    config = {"name": "rewards", "agents": agents, "task": WEIGHTS, "world": {"max_time": 5.0}}
    config.update(sections)
    return formation_env.parallel_env(config)


@pytest.fixture(params=["compiled", "grid"])
def graph_path(request, monkeypatch):
    """Run with the compiled sensing-graph loop and with the numpy grid search it falls back to."""
    if request.param == "grid":
        monkeypatch.setattr("formation_env.sim.graph._dense_graph", None)
    return request.param


def test_error_term_sums_each_robots_own_squared_errors(graph_path):
    # d = 0.8 and mast 0.05 (defaults); nexus_2 wants 0.7. Centre distances: 1-2 0.95 m,
    # 1-3 1.0 m, 2-3 sqrt(0.95^2 + 1) = 1.379 m (reading 1.329 m > 1.2 m: no edge).
    env = _env(
        [_robot("nexus_1", 0, 0), _robot("nexus_2", 0.95, 0, distance=0.7), _robot("nexus_3", 0, -1.0)]
    )
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({})
    # e_12 = 0.95 - 0.05 - 0.8 = 0.1, e_13 = 1.0 - 0.05 - 0.8 = 0.15, e_21 = 0.95 - 0.05 - 0.7 = 0.2,
    # e_31 = 0.15.
    assert rewards["nexus_1"] == pytest.approx(-0.7 * (0.1**2 + 0.15**2), abs=1e-12)  # -0.02275
    assert rewards["nexus_2"] == pytest.approx(-0.7 * 0.2**2, abs=1e-12)  # -0.028
    assert rewards["nexus_3"] == pytest.approx(-0.7 * 0.15**2, abs=1e-12)  # -0.01575
    assert set(infos["nexus_1"]["neighbors"]) == {"nexus_2", "nexus_3"}
    assert set(infos["nexus_2"]["neighbors"]) == {"nexus_1"}
    assert set(infos["nexus_3"]["neighbors"]) == {"nexus_1"}
    assert infos["nexus_2"]["neighbors"]["nexus_1"]["error"] == pytest.approx(0.2, abs=1e-12)
    assert infos["nexus_1"]["neighbors"]["nexus_2"]["error"] == pytest.approx(0.1, abs=1e-12)
    assert infos["nexus_1"]["neighbors"]["nexus_3"]["distance"] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("gap", [0.75, 0.95])  # e = -0.1 m (too close) and +0.1 m (too far)
def test_error_term_costs_too_close_and_too_far_alike(gap, graph_path):
    env = _env([_robot("nexus_1", 0, 0), _robot("nexus_2", gap, 0)])
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({})
    assert rewards == pytest.approx({"nexus_1": -0.007, "nexus_2": -0.007}, abs=1e-12)  # -0.7 * 0.1^2


def test_neighbor_range_is_inclusive_and_nothing_beyond_counts(graph_path):
    # Dyadic numbers, so that the boundary is exact in floating point: mast 0.0625 m,
    # neighbor_range 1.5 m, d 0.75 m. A centre distance of 1.5625 m reads exactly 1.5 m.
    sections = {
        "robot": {"mast_radius": 0.0625},
        "formation": {"distance": 0.75, "neighbor_range": 1.5},
    }
    beyond = 1.5625 + 2.0**-20
    env = _env(
        [
            _robot("nexus_1", 0, 0),
            _robot("nexus_2", 1.5625, 0),  # reading 1.5 m: a neighbour of nexus_1
            _robot("nexus_3", 0, 5.0),
            _robot("nexus_4", beyond, 5.0),  # reading 1.5 m + 2^-20 m: not a neighbour
        ],
        **sections,
    )
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({})
    # e = 1.5625 - 0.0625 - 0.75 = 0.75 m for both ends.
    assert rewards["nexus_1"] == pytest.approx(-0.7 * 0.75**2, abs=1e-12)
    assert rewards["nexus_2"] == pytest.approx(-0.7 * 0.75**2, abs=1e-12)
    assert rewards["nexus_3"] == 0.0 and rewards["nexus_4"] == 0.0
    assert infos["nexus_3"]["neighbors"] == {} and infos["nexus_4"]["neighbors"] == {}
    assert list(infos["nexus_1"]["neighbors"]) == ["nexus_2"]


@pytest.mark.parametrize(
    ("action", "squared"),
    [
        ((0.3, -0.4), 0.25),  # inside the box: |a|^2 = 0.09 + 0.16
        ((5.0, -0.4), 0.41),  # clipped to (0.5, -0.4): the config's max_speed, not the raw 5 m/s
        ((-2.0, 3.0), 0.5),  # clipped to (-0.5, 0.5)
    ],
)
def test_effort_term_uses_the_clipped_action(action, squared):
    env = _env([_robot("nexus_1", 0, 0)], robot={"max_speed": 0.5})
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({"nexus_1": np.array(action, dtype=np.float32)})
    assert not infos["nexus_1"]["collision"] and infos["nexus_1"]["neighbors"] == {}
    assert rewards["nexus_1"] == pytest.approx(-0.013 * squared, abs=1e-9)


def test_effort_is_clipped_in_the_robot_frame():
    # Heading 60 deg: the body-frame command (5, 0) clips to (0.5, 0), |a|^2 = 0.25. Clipping
    # after the rotation into the world frame would give (0.5, 0.5), 0.5.
    env = _env([_robot("nexus_1", 0, 0, heading=math.pi / 3)], robot={"max_speed": 0.5})
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({"nexus_1": (5.0, 0.0)})
    assert rewards["nexus_1"] == pytest.approx(-0.013 * 0.25, abs=1e-12)


def test_joining_robot_pays_no_effort_and_leaving_robot_pays_its_last_one():
    env = _env(
        [_robot("nexus_1", 0, 0), _robot("nexus_3", -10.0, 0)],
        events=[
            {"type": "spawn", "time": 0.1, "name": "nexus_2", "position": [10.0, 0.0]},
            {"type": "despawn", "time": 0.1, "name": "nexus_3"},
        ],
    )
    env.reset(seed=0)
    assert env.agents == ["nexus_1", "nexus_3"]
    actions = {"nexus_1": (0.3, 0.4), "nexus_2": (0.6, 0.6), "nexus_3": (0.6, 0.0)}
    _, rewards, terminations, _, _ = env.step(actions)  # nexus_2 was not an agent yet: ignored
    assert set(rewards) == {"nexus_1", "nexus_2", "nexus_3"} and terminations["nexus_3"]
    assert rewards["nexus_1"] == pytest.approx(-0.013 * 0.25, abs=1e-12)
    assert rewards["nexus_2"] == 0.0
    assert rewards["nexus_3"] == pytest.approx(-0.013 * 0.36, abs=1e-12)  # acted, then left
    _, rewards, _, _, _ = env.step(actions)  # now nexus_2 acts
    assert rewards["nexus_2"] == pytest.approx(-0.013 * 0.72, abs=1e-12)
    assert rewards["nexus_1"] == pytest.approx(-0.013 * 0.25, abs=1e-12)


def _press_against_wall(env) -> None:
    """Drive nexus_1 (+x, 0.6 m/s) until its body touches the wall at x = 0.5 m, then stop."""
    for _ in range(20):
        _, _, _, _, infos = env.step({"nexus_1": (0.6, 0.0)})
        if infos["nexus_1"]["collision"]:
            return
    raise AssertionError("nexus_1 never reached the wall")


def test_collision_term_alone_is_minus_the_collision_weight():
    arena = {"width": 8.0, "height": 8.0, "center": [-3.5, 0.0]}  # right wall at x = 0.5 m
    env = _env([_robot("nexus_1", 0, 0), _robot("nexus_2", -3.0, 0)], world={"max_time": 5.0, "arena": arena})
    env.reset(seed=0)
    _press_against_wall(env)
    _, rewards, _, _, infos = env.step({})  # resting against the wall: no effort, no neighbours
    assert infos["nexus_1"]["collision"] and infos["nexus_1"]["neighbors"] == {}
    assert 0.5 - env.world.robot("nexus_1").position[0] <= 0.2  # the body reaches the wall
    assert rewards == {"nexus_1": -3.0, "nexus_2": 0.0}


def test_all_three_terms_add_with_their_own_weights():
    env = _env([_robot("nexus_1", -0.5, 0), _robot("nexus_2", 0.5, 0)])
    env.reset(seed=0)
    for _ in range(10):  # drive the two bodies into each other (the gap closes after ~0.6 s)
        env.step({"nexus_1": (0.6, 0.0), "nexus_2": (-0.6, 0.0)})
    _, rewards, _, _, infos = env.step({"nexus_1": (0.1, 0.0), "nexus_2": (-0.2, 0.1)})
    p = env.world.positions()
    gap = math.dist(p[0], p[1])
    assert gap < 0.4 + 1e-9 and infos["nexus_1"]["collision"] and infos["nexus_2"]["collision"]
    e = gap - 0.05 - 0.8  # about -0.45 m
    assert rewards["nexus_1"] == pytest.approx(-(0.7 * e**2 + 0.013 * 0.01 + 3.0), abs=1e-9)
    assert rewards["nexus_2"] == pytest.approx(-(0.7 * e**2 + 0.013 * 0.05 + 3.0), abs=1e-9)


def test_default_weights_are_the_documented_ones():
    # configs/README.md: error_weight 1.0, effort_weight 0.01, collision_weight 1.0.
    arena = {"width": 8.0, "height": 8.0, "center": [-3.5, 0.0]}
    env = _env(
        [
            _robot("nexus_1", 0, 0),
            _robot("nexus_2", -3.0, 0),
            _robot("nexus_3", -3.95, 0),
            _robot("nexus_4", -3.0, 3.0),
        ],
        world={"max_time": 5.0, "arena": arena},
        task={},
    )
    env.reset(seed=0)
    _press_against_wall(env)
    _, rewards, _, _, _ = env.step({"nexus_4": (0.3, 0.4)})
    assert rewards["nexus_1"] == -1.0  # collision only
    assert rewards["nexus_2"] == pytest.approx(-(0.1**2), abs=1e-12)  # e = 0.95 - 0.85 = 0.1
    assert rewards["nexus_3"] == pytest.approx(-(0.1**2), abs=1e-12)
    assert rewards["nexus_4"] == pytest.approx(-0.01 * 0.25, abs=1e-6)  # moved 0.05 m, still alone


@pytest.mark.parametrize("min_neighbors", [1, 2, 3])
def test_isolation_term_pays_per_missing_neighbor_below_the_minimum(min_neighbors, graph_path):
    """nexus_1-2-3 in a row 0.85 m apart (neighbours: 1, 2, 1 with a 1.0 m range), nexus_4 alone
    far away; every robot at its desired distance so only the isolation term remains."""
    task = {
        "error_weight": 0.7,
        "effort_weight": 0.0,
        "collision_weight": 0.0,
        "isolation_weight": 0.25,
        "min_neighbors": min_neighbors,
    }
    env = _env(
        [
            _robot("nexus_1", 0, 0),
            _robot("nexus_2", 0.85, 0),
            _robot("nexus_3", 1.7, 0),
            _robot("nexus_4", 6.0, 0),
        ],
        task=task,
        formation={"distance": 0.8, "neighbor_range": 1.0},
    )
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({})
    counts = {a: len(infos[a]["neighbors"]) for a in rewards}
    assert counts == {"nexus_1": 1, "nexus_2": 2, "nexus_3": 1, "nexus_4": 0}
    for agent, reward in rewards.items():
        e2 = sum(n["error"] ** 2 for n in infos[agent]["neighbors"].values())
        missing = max(0, min_neighbors - counts[agent])
        assert reward == pytest.approx(-0.7 * e2 - 0.25 * missing, abs=1e-12)
    assert rewards["nexus_4"] == -0.25 * min_neighbors  # nobody in range: the whole minimum is missing


def test_root_term_is_linear_in_each_robots_error():
    # The geometry of the first test: e_12 = 0.1, e_13 = 0.15 (nexus_1), e_21 = 0.2, e_31 = 0.15.
    # With error_root_weight 2 and no other weight: r_i = -2 * sqrt(sum_j e_ij^2).
    task = {"error_weight": 0.0, "error_root_weight": 2.0, "effort_weight": 0.0, "collision_weight": 0.0}
    env = _env(
        [_robot("nexus_1", 0, 0), _robot("nexus_2", 0.95, 0, distance=0.7), _robot("nexus_3", 0, -1.0)],
        task=task,
    )
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({})
    assert rewards["nexus_1"] == pytest.approx(-2.0 * math.sqrt(0.1**2 + 0.15**2), abs=1e-12)  # -0.3606
    assert rewards["nexus_2"] == pytest.approx(-2.0 * 0.2, abs=1e-12)
    assert rewards["nexus_3"] == pytest.approx(-2.0 * 0.15, abs=1e-12)
    # a 1 cm error costs 100x more through the root than through the square (weights 1)
    env = _env([_robot("nexus_1", 0, 0), _robot("nexus_2", 0.86, 0)], task={**task, "error_root_weight": 1.0})
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({})
    assert rewards["nexus_1"] == pytest.approx(-0.01, abs=1e-12)


@pytest.mark.parametrize(
    ("action", "speed"), [((0.3, 0.4), 0.5), ((-0.02, 0.0), 0.02), ((5.0, 0.0), 0.5), ((0, 0), 0)]
)
def test_speed_term_is_linear_in_the_clipped_command(action, speed):
    # With effort_root_weight 3 and no other weight: r = -3 * |a| of the command clipped to 0.5 m/s.
    task = {"error_weight": 0.0, "effort_weight": 0.0, "collision_weight": 0.0, "effort_root_weight": 3.0}
    env = _env([_robot("nexus_1", 0, 0)], task=task, robot={"max_speed": 0.5})
    env.reset(seed=0)
    _, rewards, _, _, _ = env.step({"nexus_1": action})
    assert rewards["nexus_1"] == pytest.approx(-3.0 * speed, abs=1e-12)


def test_speed_term_makes_a_small_steady_drift_cost_what_a_centimetre_error_costs():
    # Two robots 0.01 m too far apart, both drifting along +x at 0.02 m/s: the edge terms cannot
    # see the drift; through the square (effort_weight 1) it costs 4e-4, through |a| 0.02.
    task = {"error_weight": 0.0, "error_root_weight": 1.0, "effort_weight": 1.0, "collision_weight": 0.0}
    agents = [_robot("nexus_1", 0, 0), _robot("nexus_2", 0.86, 0)]
    drift = {"nexus_1": (0.02, 0.0), "nexus_2": (0.02, 0.0)}
    square = _env(agents, task=task)
    square.reset(seed=0)
    _, without, _, _, _ = square.step(drift)
    linear = _env(agents, task={**task, "effort_root_weight": 1.0})
    linear.reset(seed=0)
    _, with_speed, _, _, _ = linear.step(drift)
    assert without["nexus_1"] == pytest.approx(-0.01 - 0.02**2, abs=1e-9)
    assert with_speed["nexus_1"] - without["nexus_1"] == pytest.approx(-0.02, abs=1e-12)
