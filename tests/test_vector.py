"""FormationVectorEnv: bit-identical to the ParallelEnv world by world, slots, autoreset, bad input.

The reference is the ParallelEnv itself: each world is run beside its own
``parallel_env(config)`` reset with that world's seed, both driven by the same actions (the
thesis controller on the reference's observations, plus seeded noise so that robots also
collide), and every observation, reward, flag, collision and position is compared with ``==``.
"""

from __future__ import annotations

import numpy as np
import pytest

import formation_env
from baselines import ThesisController
from formation_env import ConfigError
from formation_env.vector import FormationVectorEnv

#: (config, overrides, steps): thesis scenarios cut short around their events, and churn.
CASES = [
    ("basic_4", {"world": {"max_time": 6.0}}, 70),
    ("basic_4_lab", {"world": {"max_time": 4.0}}, 45),
    (
        "addition",
        {
            "world": {"max_time": 3.0},
            "events": [{"type": "spawn", "time": 1.0, "name": "nexus_2", "position": [-0.30, 0.86]}],
        },
        40,
    ),
    (
        "addition_lab",
        {
            "world": {"max_time": 3.0},
            "events": [{"type": "spawn", "time": 0.5, "name": "nexus_2", "position": [-0.30, 0.86]}],
        },
        35,
    ),
    (
        "extraction_lab",
        {
            "world": {"max_time": 5.0},
            "events": [{"type": "exit", "time": 0.5, "name": "nexus_2", "speed": 0.4, "timeout": 3.0}],
        },
        60,
    ),
    (
        "exit_despawn",
        {
            "world": {"max_time": 4.0},
            "events": [
                {"type": "exit", "time": 0.5, "name": "nexus_2", "speed": 0.4, "timeout": 2.0},
                {"type": "despawn", "time": 1.0, "name": "nexus_5"},
            ],
        },
        90,
    ),
    (
        "random_churn",
        {
            "world": {"max_time": 8.0},
            "lidar": {"noise_std": 0.01, "dropout": 0.05},
            # every reward term on, so that the vector env's rows carry each of them
            "task": {"error_root_weight": 1.0, "effort_root_weight": 0.5, "isolation_weight": 0.1},
            "events": [
                {
                    "type": "random",
                    "join_rate": 1.0,
                    "leave_rate": 0.6,
                    "max_joins": 4,
                    "max_leaves": 3,
                    "start": 0.5,
                    "stop": 6.0,
                    "leave_mode": "despawn",
                }
            ],
        },
        170,
    ),
]


def _slot_of(agent_id: np.ndarray, name: str) -> int:
    slots = np.flatnonzero(agent_id == int(name.split("_")[1]))
    assert len(slots) == 1, f"{name} is in slots {slots.tolist()}"
    return int(slots[0])


def _compare(ref_obs, ref_rewards, ref_term, ref_trunc, ref_infos, obs, rewards, term, trunc, info, m):
    """World m's rows against the reference's dicts (rewards etc. may be None at reset)."""
    active_ids = sorted(info["agent_id"][m][info["active"][m]].tolist())
    assert active_ids == sorted(int(a.split("_")[1]) for a in ref_obs), "slot set differs"
    for agent, scan in ref_obs.items():
        s = _slot_of(info["agent_id"][m], agent)
        assert np.array_equal(obs[m, s], scan), f"world {m} {agent}: observation differs"
        assert info["collision"][m, s] == ref_infos[agent]["collision"]
        if "position" in ref_infos[agent]:
            assert np.array_equal(info["position"][m, s], ref_infos[agent]["position"])
        if ref_rewards is not None:
            assert rewards[m, s] == ref_rewards[agent], f"world {m} {agent}: reward differs"
            assert term[m, s] == ref_term[agent] and trunc[m, s] == ref_trunc[agent]
    idle = ~info["active"][m]
    assert not obs[m, idle].any() and (info["agent_id"][m, idle] == 0).all()
    if rewards is not None:
        assert not rewards[m, idle].any() and not term[m, idle].any() and not trunc[m, idle].any()


def _lockstep(config, overrides, steps, mode="next-step", num_worlds=3, seed=5):
    """Run the vector env beside one reference ParallelEnv per world; returns event counts."""
    vec = FormationVectorEnv(
        config, num_worlds=num_worlds, seed=seed, autoreset_mode=mode, info_positions=True, **overrides
    )
    refs = [formation_env.parallel_env(config, **overrides) for _ in range(num_worlds)]
    policies = [ThesisController.from_env(ref) for ref in refs]
    obs, info = vec.reset()
    ref_obs = []
    for m, ref in enumerate(refs):
        o, infos = ref.reset(seed=vec.world_seeds[m])
        policies[m].reset(m)
        _compare(o, None, None, None, infos, obs, None, None, None, info, m)
        ref_obs.append(o)
    rng = np.random.default_rng(0)
    ended = [False] * num_worlds
    counts = {"events": 0, "episodes": 0, "terminated": 0}
    for _ in range(steps):
        actions = np.full((num_worlds, vec.num_slots, 2), np.nan, np.float32)  # idle rows: ignored
        commands = []
        for m, ref in enumerate(refs):
            act = {}
            if not ended[m] and ref.agents:
                proposed = policies[m].act(ref_obs[m])
                for agent in ref.agents:
                    a = (np.asarray(proposed.get(agent, np.zeros(2))) + rng.normal(0, 0.15, 2)).astype(
                        np.float32
                    )
                    act[agent] = a
                    actions[m, _slot_of(info["agent_id"][m], agent)] = a
            commands.append(act)
        obs, rewards, term, trunc, info = vec.step(actions)
        for m, ref in enumerate(refs):
            if mode == "next-step" and ended[m]:
                assert info["reset"][m]
                o, infos = ref.reset()
                policies[m].reset(m)
                _compare(o, None, None, None, infos, obs, None, None, None, info, m)
                ref_obs[m], ended[m] = o, False
                continue
            o, r, te, tr, infos = ref.step(commands[m])
            counts["events"] += len(infos[next(iter(infos))]["events"]) if infos else 0
            counts["terminated"] += sum(te.values())
            done = not ref.agents
            if mode == "same-step" and done:
                assert info["_final_obs"][m]
                final = dict(info["final_info"], obs=info["final_obs"])
                _compare(o, r, te, tr, infos, final["obs"], rewards, term, trunc, final, m)
                o, infos = ref.reset()
                policies[m].reset(m)
                _compare(o, None, None, None, infos, obs, None, None, None, info, m)
                counts["episodes"] += 1
            else:
                _compare(o, r, te, tr, infos, obs, rewards, term, trunc, info, m)
                if done:
                    ended[m] = True
                    counts["episodes"] += 1
            ref_obs[m] = o
    return counts


@pytest.mark.parametrize(("config", "overrides", "steps"), CASES, ids=[c[0] for c in CASES])
def test_each_world_equals_its_parallel_env_bit_for_bit(config, overrides, steps):
    counts = _lockstep(config, overrides, steps)
    assert counts["episodes"] >= 1  # an autoreset happened inside the run


def test_same_step_autoreset_is_bit_identical_too():
    case = CASES[-1]
    counts = _lockstep(case[0], case[1], case[2], mode="same-step")
    assert counts["episodes"] >= 3 and counts["terminated"] >= 1 and counts["events"] >= 3


def test_churn_case_exercises_joins_and_leaves():
    case = CASES[-1]
    counts = _lockstep(case[0], case[1], case[2], num_worlds=2)
    assert counts["terminated"] >= 2 and counts["events"] >= 4


#: Every robot leaves at t = 0: each episode is over at its first observation.
OVER_AT_START = {
    "name": "over_at_start",
    "lidar": {"rays": 36},
    "agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [1.0, 0.0]}],
    "events": [{"type": "despawn", "time": 0.0, "name": n} for n in ("nexus_1", "nexus_2")],
}


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
def test_an_episode_over_at_its_start_is_restarted_by_every_call_never_stepped(mode):
    """The ParallelEnv has no agent after reset; the vector env restarts such a world at each
    call (info["reset"] True, time 0.0, no slot active), in both autoreset modes."""
    reference = formation_env.parallel_env(OVER_AT_START)
    reference.reset(seed=0)
    assert reference.agents == []
    vec = FormationVectorEnv(OVER_AT_START, num_worlds=2, seed=0, autoreset_mode=mode)
    _, info = vec.reset()
    assert info["reset"].all() and not info["active"].any()
    seen = []
    for _ in range(4):
        _, rewards, terminated, truncated, info = vec.step(np.zeros((2, vec.num_slots, 2)))
        seen.append((info["reset"].tolist(), info["time"].tolist(), info["active"].any()))
        assert not rewards.any() and not terminated.any() and not truncated.any()
    assert seen == [([True, True], [0.0, 0.0], False)] * 4


# --------------------------------------------------------------------------- slots on a timeline
def test_slot_trace_on_a_scripted_timeline(slot_timeline):
    """Despawn at 0.5 s frees slot 1; spawns at 1.0 s take slots 1 then 3; truncation at 2.0 s."""
    vec = FormationVectorEnv(slot_timeline, num_worlds=2, seed=0)
    assert vec.num_slots == 5
    obs, info = vec.reset()
    assert info["agent_id"].tolist() == [[1, 2, 3, 0, 0]] * 2 and info["reset"].all()
    trace = []
    zeros = np.zeros((2, 5, 2), np.float32)
    for step in range(1, 22):
        obs, rewards, term, trunc, info = vec.step(zeros)
        trace.append((step, info["agent_id"][0].tolist(), term[0].tolist(), trunc[0].tolist()))
        assert (info["agent_id"][0] == info["agent_id"][1]).all()
        assert not obs[0, ~info["active"][0]].any() and not rewards[0, ~info["active"][0]].any()
    by_step = {s: (ids, te, tr) for s, ids, te, tr in trace}
    assert by_step[4] == ([1, 2, 3, 0, 0], [False] * 5, [False] * 5)
    assert by_step[5] == ([1, 2, 3, 0, 0], [False, True, False, False, False], [False] * 5)  # leaves
    assert by_step[6][0] == [1, 0, 3, 0, 0]  # slot 1 idle after the leaving step
    assert by_step[10][0] == [1, 4, 3, 5, 0]  # joiners: lowest free slots, active at once
    assert by_step[20] == ([1, 4, 3, 5, 0], [False] * 5, [True, True, True, True, False])
    assert by_step[21][0] == [1, 2, 3, 0, 0]  # next-step autoreset: a fresh episode
    # The despawned robot's final observation is its last scan (as the ParallelEnv reports it).
    assert vec.slot_agents(0) == ["nexus_1", "nexus_2", "nexus_3", None, None]


def test_slots_default_and_explicit():
    assert FormationVectorEnv("random_churn").num_slots == 10  # 6 initial + 4 random joins
    assert FormationVectorEnv("random_churn", slots=12).num_slots == 12
    with pytest.raises(ConfigError, match=r"slots: 8 is too few for scenario 'random_churn'.*up to 10"):
        FormationVectorEnv("random_churn", slots=8)


# --------------------------------------------------------------------------- seeding
def test_int_seed_derives_one_seed_per_world_and_list_seeds_are_used_as_given():
    vec = FormationVectorEnv("basic_4_lab", num_worlds=3)
    obs_a, _ = vec.reset(seed=11)
    seeds = list(vec.world_seeds)
    assert len(set(seeds)) == 3
    assert not np.array_equal(obs_a[0], obs_a[1])  # noisy scans differ between worlds
    obs_b, _ = vec.reset(seed=seeds)
    assert np.array_equal(obs_a, obs_b)
    ref = formation_env.parallel_env("basic_4_lab")
    o, _ = ref.reset(seed=seeds[2])
    assert np.array_equal(obs_a[2, 0], o["nexus_1"])
    obs_c, _ = FormationVectorEnv("basic_4_lab", num_worlds=3, seed=11).reset()
    assert np.array_equal(obs_a, obs_c)  # constructor seed = reset seed


# --------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def vec():
    env = FormationVectorEnv("basic_4", num_worlds=2)
    env.reset(seed=0)
    return env


def _positions(env):
    return [e.world.positions().copy() for e in env.worlds]


@pytest.mark.parametrize(
    ("actions", "match"),
    [
        (np.zeros((2, 4, 3)), r"expected shape \(2, 4, 2\).*got \(2, 4, 3\)"),
        (np.zeros((1, 4, 2)), r"expected shape \(2, 4, 2\)"),
        (np.zeros((2, 4, 2), dtype=object), r"dtype object"),
        (np.zeros((2, 4, 2), dtype=bool), r"dtype bool"),
        (np.zeros((2, 4, 2), dtype=complex), r"dtype complex128"),
        ("fast", r"dtype <U4|expected"),
    ],
)
def test_bad_actions_are_refused_before_any_world_steps(vec, actions, match):
    before = _positions(vec)
    with pytest.raises(ValueError, match=match):
        vec.step(actions)
    assert all(np.array_equal(a, b) for a, b in zip(before, _positions(vec), strict=True))


def test_integer_actions_are_the_speeds_they_hold(vec):
    """An int64 array is real numbers (util.actions): the same step as the float array of its
    values, clipped to max_speed (1 m/s -> 0.6), world for world."""
    twin = FormationVectorEnv("basic_4", num_worlds=2)
    twin.reset(seed=0)
    ints = np.zeros((2, 4, 2), np.int64)
    ints[0, 1] = (1, -1)
    ints[1, 3] = (0, 2)
    out_int, out_float = vec.step(ints), twin.step(ints.astype(np.float64))
    for a, b in zip(out_int[:4], out_float[:4], strict=True):
        np.testing.assert_array_equal(a, b)
    assert all(np.array_equal(a, b) for a, b in zip(_positions(vec), _positions(twin), strict=True))
    robot = vec.worlds[0].world.robot(vec.worlds[0].agents[1])
    assert robot.command.tolist() == [0.6, -0.6]


def test_non_finite_action_names_world_slot_and_robot(vec):
    actions = np.zeros((2, 4, 2), np.float32)
    actions[1, 2, 0] = np.inf
    before = _positions(vec)
    with pytest.raises(ValueError, match=r"world 1, slot 2 \(robot 'nexus_3'\) is not finite"):
        vec.step(actions)
    assert all(np.array_equal(a, b) for a, b in zip(before, _positions(vec), strict=True))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_worlds": 0}, r"num_worlds: must be an integer >= 1, got 0"),
        ({"num_worlds": 2.5}, r"num_worlds: must be an integer >= 1"),
        ({"slots": 0}, r"slots: must be an integer >= 1"),
        ({"autoreset_mode": "never"}, r"autoreset_mode: 'never' is not one of 'next-step', 'same-step'"),
        ({"seed": -1}, r"seed: must be a non-negative integer"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FormationVectorEnv("basic_4", **kwargs)


def test_bad_config_and_reset_seeds():
    with pytest.raises(ConfigError, match=r"lidar\.noise: unknown key"):
        FormationVectorEnv("basic_4", lidar={"noise": 0.1})
    env = FormationVectorEnv("basic_4", num_worlds=2)
    with pytest.raises(ValueError, match=r"seed: a list of seeds needs one per world \(2\), got 3"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros((2, 4, 2)))


def test_spaces_and_clipping():
    env = FormationVectorEnv("basic_4", num_worlds=2)
    assert env.observation_space.shape == (2, 4, 360) and env.action_space.shape == (2, 4, 2)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    ref = formation_env.parallel_env("basic_4")
    ref.reset(seed=env.world_seeds[0])
    big = np.full((2, 4, 2), 9.0, np.float32)
    obs, rewards, *_ = env.step(big)
    o, r, *_ = ref.step({a: np.full(2, 9.0, np.float32) for a in ref.agents})
    assert np.array_equal(obs[0, 0], o["nexus_1"]) and rewards[0, 0] == r["nexus_1"]


# --------------------------------------------------------------------------- kernels and threads
@pytest.mark.parametrize("kwargs", [{"num_threads": 1}, {"num_threads": 2}, {"lidar_backend": "numpy"}])
def test_batched_scans_equal_world_by_world_scans_for_any_thread_count_and_kernel(kwargs):
    """8 worlds (batched scans) against 8 ParallelEnvs (one scan each), noisy churn."""
    case = CASES[-1]
    vec = FormationVectorEnv(case[0], num_worlds=8, seed=2, **kwargs, **case[1])
    obs, info = vec.reset()
    refs = [formation_env.parallel_env(case[0], **case[1]) for _ in range(8)]
    ref_obs = [ref.reset(seed=vec.world_seeds[m])[0] for m, ref in enumerate(refs)]
    rng = np.random.default_rng(1)
    for _ in range(25):
        actions = rng.uniform(-0.3, 0.3, vec.action_space.shape).astype(np.float32)
        before = info["agent_id"].copy()
        obs, rewards, *_, info = vec.step(actions)
        for m, ref in enumerate(refs):
            if not ref.agents:
                continue
            act = {a: actions[m, _slot_of(before[m], a)] for a in ref.agents}
            ref_obs[m], r, *_ = ref.step(act)
            for agent, scan in ref_obs[m].items():
                s = _slot_of(info["agent_id"][m], agent)
                assert np.array_equal(obs[m, s], scan) and rewards[m, s] == r[agent]
