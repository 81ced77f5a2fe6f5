"""SingleAgentEnv: Gymnasium's and SB3's checkers, registration, determinism, what the learner
observes, who drives the incumbents, termination, bad actions; the scripted exit and the
learner-task evaluation (formation_env/wrappers/, formation_env/experiments/learner_eval.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import formation_env
from baselines.scripted import ScriptedExitPolicy
from baselines.trivial import ZeroPolicy
from formation_env.experiments.learner_eval import ScanPolicyDriver, evaluate, summarize, wilson_interval
from formation_env.wrappers import ObservationHistory, SingleAgentEnv

TASKS = ["join_near", "join_far", "leave", "leave_interior"]


@pytest.mark.parametrize("task", TASKS)
def test_gymnasium_checker(task: str) -> None:
    check_env(SingleAgentEnv(task), skip_render_check=True)


@pytest.mark.parametrize("task", TASKS)
def test_sb3_checker(task: str) -> None:
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(SingleAgentEnv(task), warn=True)


def test_ids_resolve_without_importing_the_package_first() -> None:
    code = (
        "import gymnasium, sys\n"
        "env = gymnasium.make('formation_env:formation_env/JoinFar-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert obs.shape == (362,), obs.shape\n"
        "assert 'formation_env' in sys.modules\n"
    )
    env = dict(os.environ, SDL_VIDEODRIVER="dummy")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=120)


def test_every_id_is_registered() -> None:
    for env_id, task in formation_env.GYM_IDS.items():
        env = gymnasium.make(env_id)
        assert env.unwrapped.task.name == task


def _rollout(env: SingleAgentEnv, seed: int, steps: int) -> list[tuple]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    trace = [(obs.copy(),)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2))
        trace.append((obs.copy(), reward, terminated, truncated, info["peak_displacement"]))
        if terminated or truncated:
            break
    return trace


def _same(a: list[tuple], b: list[tuple]) -> bool:
    return len(a) == len(b) and all(
        all(np.array_equal(x, y) for x, y in zip(ra, rb, strict=True)) for ra, rb in zip(a, b, strict=True)
    )


def test_same_seed_same_episode_bit_for_bit() -> None:
    env = SingleAgentEnv("join_near")
    first = _rollout(env, 3, 60)
    assert _same(first, _rollout(SingleAgentEnv("join_near"), 3, 60))
    assert not _same(first, _rollout(env, 4, 60))


def test_observation_is_the_learners_scan_and_last_action() -> None:
    env = SingleAgentEnv("join_near", overrides=["observation.history=2"])
    obs, _ = env.reset(seed=0)
    scan0 = env.parallel_env._scans[env.learner].copy()
    assert obs.shape == (2 * 360 + 2,)
    assert np.array_equal(obs[:360], scan0) and np.array_equal(obs[360:720], scan0)
    assert np.array_equal(obs[720:], [0, 0])
    action = np.array([0.25, -0.5], np.float32)
    obs, *_ = env.step(action)
    scan1 = env.parallel_env._scans[env.learner]
    assert np.array_equal(obs[:360], scan0) and np.array_equal(obs[360:720], scan1)
    assert np.array_equal(obs[720:], action)
    # the command reached the learner in m/s: after one step it moves at up to that velocity
    assert env.parallel_env.last_commands[env.learner] == pytest.approx(action * env.max_speed)


def test_observation_history_layout() -> None:
    history = ObservationHistory(rays=3, history=3, last_action=True)
    assert history.reset(np.array([1, 2, 3])).tolist() == [1, 2, 3, 1, 2, 3, 1, 2, 3, 0, 0]
    out = history.push(np.array([4, 5, 6]), np.array([0.5, -1.0]))
    assert out.tolist() == [1, 2, 3, 1, 2, 3, 4, 5, 6, 0.5, -1.0]
    with pytest.raises(ValueError, match="scan"):
        history.push(np.zeros(4))


def test_incumbents_are_run_by_others() -> None:
    still = SingleAgentEnv("leave", others=ZeroPolicy())
    still.reset(seed=0)
    for _ in range(10):
        *_, info = still.step(np.zeros(2))
    assert info["peak_displacement"] == 0.0  # nobody moved
    env = SingleAgentEnv("join_near")  # the thesis controller reacts to the newcomer
    env.reset(seed=0)
    for _ in range(10):
        *_, info = env.step(np.zeros(2))
    assert info["peak_displacement"] > 0.005


def test_others_factory_is_called_per_episode() -> None:
    built = []

    def factory(parallel_env):
        built.append(parallel_env)
        return ZeroPolicy()

    env = SingleAgentEnv("leave", others=factory)
    env.reset(seed=0)
    env.reset(seed=1)
    assert len(built) == 2 and built[0] is not built[1]


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(3), "shape"),
        ([np.nan, 0.0], "finite"),
        ("fast", "pair of numbers"),
        (None, "pair of numbers"),
        ((True, False), "dtype bool"),
    ],
)
def test_bad_actions_raise(action, match: str) -> None:
    env = SingleAgentEnv("join_near")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_box_actions_are_clipped() -> None:
    env = SingleAgentEnv("join_far", others=ZeroPolicy())
    env.reset(seed=0)
    env.step(np.array([5.0, -5.0]))
    assert env.parallel_env.last_commands[env.learner] == pytest.approx([env.max_speed, -env.max_speed])


def test_scripted_exit_leaves_then_settles() -> None:
    env = SingleAgentEnv("leave")
    result = evaluate(env, ScanPolicyDriver("scripted-exit"), [0])[0]
    assert result.success and result.collision_steps == 0
    # terminated settle (2 s) after success; steps are 0.1 s
    assert result.steps * 0.1 == pytest.approx(result.time_to_success + 2.0)


def test_thesis_controller_does_not_leave_or_find_a_far_formation() -> None:
    for task in ("leave", "join_far"):
        results = evaluate(SingleAgentEnv(task), ScanPolicyDriver("thesis"), [0, 1])
        assert not any(r.success for r in results)


def test_end_on_collision_terminates() -> None:
    env = SingleAgentEnv("leave_interior", others=ZeroPolicy())
    env.reset(seed=0)
    world = env.parallel_env.world
    me = world.robot(env.learner).position
    neighbour = world.robot(env.plan.incumbents[0]).position  # the lattice centre's first ring
    toward = (neighbour - me) / np.linalg.norm(neighbour - me)
    for _ in range(30):
        _, _, terminated, truncated, info = env.step(toward)
        if terminated or truncated:
            break
    assert terminated and info["collision"] and not info["is_success"]
    assert info["collision_steps"] == 1 and info["time"] < 3.0


def test_scripted_exit_policy_drives_away_from_what_it_sees() -> None:
    env = formation_env.parallel_env(
        {"agents": [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [1.0, 0.0]}]}
    )
    obs, _ = env.reset(seed=0)
    policy = ScriptedExitPolicy.from_env(env, speed=0.3)
    actions = policy.act(obs)
    assert actions["nexus_1"] == pytest.approx([-0.3, 0.0], abs=1e-3)
    assert actions["nexus_2"] == pytest.approx([0.3, 0.0], abs=1e-3)
    with pytest.raises(ValueError, match="speed"):
        ScriptedExitPolicy(speed=0.0)


def test_wilson_interval_and_summary() -> None:
    low, high = wilson_interval(10, 10)
    assert low == pytest.approx(0.7225, abs=1e-4) and high == pytest.approx(1.0)
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    results = evaluate(SingleAgentEnv("leave"), ScanPolicyDriver("scripted-exit"), [0, 1])
    summary = summarize(results)
    assert summary["episodes"] == 2 and summary["success_rate"] == 1.0
    assert summary["peak_displacement_mean"] == pytest.approx(np.mean([r.peak_displacement for r in results]))


def test_objects_encoding_lists_the_nearest_objects_in_the_robot_frame() -> None:
    overrides = ["observation.encoding=objects", "observation.objects=3", "noise_level=[0, 0]"]
    env = SingleAgentEnv("join_near", overrides=overrides)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3 * 3 + 2,) and env.observation_space.contains(obs)
    world = env.parallel_env.world
    me = world.robot(env.learner).position
    others = sorted(
        (world.robot(a).position - me for a in world.names if a != env.learner), key=np.linalg.norm
    )
    rows = obs[:9].reshape(3, 3)
    assert rows[:, 0].tolist() == [1.0, 1.0, 1.0]
    for row, offset in zip(rows, others, strict=False):
        # the mean hit point lies on the mast's near side: within a mast radius of its centre
        assert np.linalg.norm(row[1:] - offset) < 0.05 + 0.01


def test_segment_objects_splits_by_gap_and_range_jump() -> None:
    from formation_env.wrappers.observation import segment_objects

    scan = np.zeros(360)
    scan[10:16] = 1.0
    scan[16:21] = 2.0  # same bearing run, 1 m further: another object
    scan[100:104] = 1.5
    scan[105:108] = 1.5  # one dropped ray (104): still one object
    scan[358:] = 3.0
    scan[:2] = 3.0  # straight behind, across index 0: one object
    points = segment_objects(scan)
    assert len(points) == 4
    ranges = sorted(np.round(np.hypot(points[:, 0], points[:, 1]), 2))
    assert ranges[0] == pytest.approx(1.0, abs=0.01) and ranges[-1] == pytest.approx(3.0, abs=0.01)
    behind = points[np.argmax(np.hypot(points[:, 0], points[:, 1]))]
    bearings = -np.pi + np.radians([358, 359, 0, 1])  # rays 358, 359, 0, 1
    assert behind == pytest.approx([3 * np.cos(bearings).mean(), 3 * np.sin(bearings).mean()])
    assert len(segment_objects(np.zeros(360))) == 0


def test_batched_objects_encoding_equals_the_row_by_row_one():
    """The compiled batch encoder (used to train the shared policy) against encode_objects."""
    from formation_env.vector import FormationVectorEnv
    from formation_env.wrappers.observation import encode_objects, encode_objects_batch

    vec = FormationVectorEnv("random_churn", num_worlds=4, seed=0, lidar={"noise_std": 0.01, "dropout": 0.1})
    obs, _ = vec.reset()
    rng = np.random.default_rng(0)
    for _ in range(15):
        obs, *_ = vec.step(rng.uniform(-0.4, 0.4, vec.action_space.shape).astype(np.float32))
        flat = obs.reshape(-1, obs.shape[-1])
        for objects in (1, 6):
            expected = np.stack([encode_objects(scan, objects) for scan in flat])
            assert np.array_equal(encode_objects_batch(flat, objects), expected)
    wrap = np.zeros((1, 360), np.float32)
    wrap[0, [0, 1, 358, 359]] = 1.0  # one object across index 0, and an empty scan
    both = np.vstack([wrap, np.zeros((1, 360), np.float32)])
    encoded = encode_objects_batch(both, 2)
    assert encoded[0, 0] == 1.0 and encoded[0, 3] == 0.0 and not encoded[1].any()  # one object, merged
    assert np.array_equal(encoded, np.stack([encode_objects(scan, 2) for scan in both]))
