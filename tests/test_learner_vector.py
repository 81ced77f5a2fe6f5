"""LearnerVectorEnv and its SB3 adapter against SingleAgentEnv, world by world, bit for bit;
FormationParallelEnv.reconfigure against a fresh env (formation_env/wrappers/learner_vector.py,
formation_env/integrations/sb3_learner.py, formation_env/env.py)."""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.env import FormationParallelEnv
from formation_env.wrappers import SingleAgentEnv
from formation_env.wrappers.learner_vector import LearnerVectorEnv

TASKS = ["join_near", "join_far", "leave", "leave_interior"]
#: Short episodes so that several autoresets happen in a few dozen steps.
SHORT = ["max_time=1.5"]


def _same(a: object, b: object) -> bool:
    """Deep equality of infos, arrays compared bit for bit."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(p, q) for p, q in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return type(a) is type(b) and a == b


def _compare(vector: LearnerVectorEnv, singles: list[SingleAgentEnv], seeds: list[int], steps: int) -> int:
    """Step ``vector`` and ``singles`` (seeded ``seeds``) with the same random actions (some out
    of the box); assert every output equal; returns the number of episode ends seen."""
    obs, infos = vector.reset()
    for m, (env, seed) in enumerate(zip(singles, seeds, strict=True)):
        ref_obs, ref_info = env.reset(seed=seed)
        assert np.array_equal(obs[m], ref_obs), f"world {m}: reset observation"
        assert _same(infos[m], ref_info), f"world {m}: reset info"
    rng = np.random.default_rng(5)
    ends = 0
    for t in range(steps):
        actions = rng.uniform(-1.3, 1.3, (len(singles), 2)).astype(np.float32)
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        assert obs.dtype == np.float32 and rewards.dtype == np.float64
        for m, env in enumerate(singles):
            ref_obs, ref_reward, ref_term, ref_trunc, ref_info = env.step(actions[m])
            info = dict(infos[m])
            final, reset_info = info.pop("final_observation", None), info.pop("reset_info", None)
            where = f"world {m}, step {t}"
            assert rewards[m] == ref_reward, where
            assert (terminated[m], truncated[m]) == (ref_term, ref_trunc), where
            assert _same(info, ref_info), where
            if ref_term or ref_trunc:
                ends += 1
                assert np.array_equal(final, ref_obs), where
                ref_obs, ref_reset_info = env.reset()
                assert _same(reset_info, ref_reset_info), where
            else:
                assert final is None and reset_info is None, where
            assert np.array_equal(obs[m], ref_obs), where
    return ends


@pytest.mark.parametrize("task", TASKS)
def test_each_world_is_a_single_agent_env_over_episodes(task: str) -> None:
    overrides = [*SHORT, "end_on_collision=true"] if task == "join_near" else SHORT
    seeds = [3, 11, 2024]
    vector = LearnerVectorEnv(task, num_worlds=3, seed=seeds, overrides=overrides)
    singles = [SingleAgentEnv(task, overrides=overrides) for _ in seeds]
    ends = _compare(vector, singles, seeds, steps=40)
    assert ends >= 6  # every world ended at least two episodes (autoresets covered)
    assert vector.world_seeds == seeds
    assert vector.batched_incumbents  # the thesis controller: one act_batch call for all worlds


@pytest.mark.parametrize("end_on_collision", [False, True])
def test_a_learner_driven_into_its_neighbours_collides_as_in_the_single_agent_env(end_on_collision) -> None:
    """Random actions rarely touch anything: here each interior learner drives at full speed
    into the hexagon around it, so contacts certainly happen, and their flag, count, reward
    term and (with ``end_on_collision``) the episode's end equal the single-agent env's."""
    overrides = ["max_time=3.0", f"end_on_collision={str(end_on_collision).lower()}"]
    seeds = [4, 9]
    vector = LearnerVectorEnv("leave_interior", num_worlds=2, seed=seeds, overrides=overrides)
    singles = [SingleAgentEnv("leave_interior", overrides=overrides) for _ in seeds]
    for env, seed in zip(singles, seeds, strict=True):
        env.reset(seed=seed)
    vector.reset()
    headings = np.array([[1.0, 0.0], [0.0, -1.0]], np.float32)  # each world's own direction
    contacts = ends = 0
    for t in range(30):
        _, rewards, terminated, _, infos = vector.step(headings)
        for m, env in enumerate(singles):
            _, ref_reward, ref_term, ref_trunc, ref_info = env.step(headings[m])
            where = f"world {m}, step {t}"
            assert infos[m]["collision"] is ref_info["collision"], where
            assert infos[m]["reward_terms"] == ref_info["reward_terms"], where
            assert (rewards[m], terminated[m]) == (ref_reward, ref_term), where
            contacts += ref_info["collision"]
            if ref_info["collision"]:
                assert ref_info["reward_terms"]["collision"] < 0, where
            if ref_term or ref_trunc:
                ends += 1
                env.reset()
    assert contacts >= 2  # both worlds touched a neighbour
    if end_on_collision:
        assert ends >= 2  # each contact ended its episode there and then


def test_objects_encoding_and_history_are_the_single_agent_envs() -> None:
    overrides = [*SHORT, "observation.encoding=objects", "observation.history=3"]
    seeds = [8, 9]
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=seeds, overrides=overrides)
    singles = [SingleAgentEnv("join_near", overrides=overrides) for _ in seeds]
    assert vector.observation_space.shape == (3 * 18 + 2,)
    assert _compare(vector, singles, seeds, steps=20) >= 2


def test_int_seed_gives_each_world_its_own_seed() -> None:
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=7, overrides=SHORT)
    vector.reset()
    seeds = vector.world_seeds
    assert len(set(seeds)) == 2 and all(isinstance(s, int) for s in seeds)
    expected = [int(s) for s in np.random.SeedSequence(7).generate_state(2, dtype=np.uint64)]
    assert seeds == expected
    vector2 = LearnerVectorEnv("join_near", num_worlds=2, seed=7, overrides=SHORT)
    singles = [SingleAgentEnv("join_near", overrides=SHORT) for _ in seeds]
    _compare(vector2, singles, seeds, steps=20)


def test_reset_without_seed_continues_and_seed_none_entries_continue() -> None:
    vector = LearnerVectorEnv("leave", num_worlds=2, seed=[1, 2], overrides=SHORT)
    single = SingleAgentEnv("leave", overrides=SHORT)
    vector.reset()
    obs, _ = vector.reset()  # continues both generators
    single.reset(seed=2)
    assert np.array_equal(obs[1], single.reset()[0])
    obs, _ = vector.reset(seed=[None, 9])
    assert np.array_equal(obs[1], single.reset(seed=9)[0])


def test_fallback_policy_without_act_batch_zero() -> None:
    overrides = [*SHORT, "others.name=zero"]
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=[4, 5], overrides=overrides)
    singles = [SingleAgentEnv("join_near", overrides=overrides) for _ in range(2)]
    _compare(vector, singles, [4, 5], steps=20)
    assert not vector.batched_incumbents
    for env in vector.parallel_envs:  # the zero policy: every incumbent commanded zero
        commands = env.last_commands
        assert all(not np.any(commands[n]) for n in env.agents if n != vector.learner)


def test_batched_policy_is_called_once_per_step_for_all_worlds() -> None:
    calls = []

    class Batched:
        """A policy with ``act_batch`` only commanding zero; records what it is given."""

        def reset(self, seed=None) -> None:
            pass

        def act(self, observations):
            raise AssertionError("act_batch should be used")

        def act_batch(self, scans, active, agent_id=None):
            calls.append((scans.copy(), active.copy(), agent_id.copy()))
            return np.zeros((*active.shape, 2), np.float32)

    vector = LearnerVectorEnv("join_near", num_worlds=3, seed=[1, 2, 3], others=Batched(), overrides=SHORT)
    vector.reset()
    for _ in range(16):  # past the first episode's end (15 steps)
        vector.step(np.zeros((3, 2)))
    assert vector.batched_incumbents and len(calls) == 16
    scans, active, ids = calls[0]
    assert scans.shape == (3, 7, 360) and scans.dtype == np.float32 and active.dtype == bool
    for m in range(3):  # each world's incumbents fill its first slots, ids nexus_2.. nexus_8
        n = int(active[m].sum())
        assert 3 <= n <= 7
        assert active[m, :n].all() and not active[m, n:].any()
        env_ids = ids[m, :n] % (1 << 20)
        assert set(env_ids.tolist()) <= set(range(2, 9))
    assert not set(calls[-1][2][0].tolist()) & set(ids[0][active[0]].tolist())  # new episode: new ids


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((3, 3)), "shape"),
        (np.zeros(2), "shape"),
        (np.zeros((2, 2), dtype=bool), "dtype bool"),
        (np.zeros((2, 2), dtype=complex), "dtype complex128"),
        (np.array([["a", "b"], ["c", "d"]]), "dtype"),
        (np.array([[0.0, 0.0], [np.nan, 0.0]]), "world 1"),
        (np.array([[np.inf, 0.0], [0.0, 0.0]]), "world 0"),
    ],
)
def test_bad_actions_raise_naming_the_problem(actions: np.ndarray, message: str) -> None:
    vector = LearnerVectorEnv("join_near", num_worlds=2, seed=0, overrides=SHORT)
    vector.reset()
    with pytest.raises(ValueError, match=message):
        vector.step(actions)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="num_worlds"):
        LearnerVectorEnv("join_near", num_worlds=0)
    with pytest.raises(ValueError, match="one per world"):
        LearnerVectorEnv("join_near", num_worlds=2, seed=[1])
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        LearnerVectorEnv("join_near", num_worlds=2, seed=[1, -1])
    with pytest.raises(RuntimeError, match="reset"):
        LearnerVectorEnv("join_near").step(np.zeros((1, 2)))


def _episode(env: FormationParallelEnv, seed: int, steps: int) -> list:
    obs, infos = env.reset(seed=seed)
    trace = [obs, infos, [env.action_space(a).sample() for a in env.possible_agents]]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        trace.append(env.step(actions))
        if not env.agents:
            break
    trace.append(env.state())
    return trace


@pytest.mark.parametrize(("first", "second"), [("basic_4", "random_churn"), ("random_churn", "basic_4_lab")])
def test_reconfigure_equals_a_fresh_env(first: str, second: str) -> None:
    env = FormationParallelEnv(first)
    _episode(env, 1, 30)
    fresh = FormationParallelEnv(second)
    env.reconfigure(fresh.config)
    assert env.possible_agents == fresh.possible_agents and env.config is fresh.config
    assert all(env.observation_space(a) == fresh.observation_space(a) for a in env.possible_agents)
    assert _same(_episode(env, 5, 80), _episode(fresh, 5, 80))


def test_reconfigure_errors_and_reuses_what_it_can() -> None:
    env = FormationParallelEnv("basic_4", render_rays_of="nexus_4")
    box = env.observation_space("nexus_1")
    env.reconfigure(FormationParallelEnv("basic_4", lidar={"noise_std": 0.01}).config)
    assert env.observation_space("nexus_1") is box  # same bounds: kept (reseeded at reset)
    with pytest.raises(ValueError, match="render_rays_of"):
        env.reconfigure(
            FormationParallelEnv("basic_4", agents=[{"name": "nexus_1", "position": [0, 0]}]).config
        )


# ---------------------------------------------------------------------- SB3 adapter
def test_sb3_adapter_equals_the_training_stack_of_single_agent_envs() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.learned.envs import FirstResetSeed
    from formation_env.integrations.sb3_learner import make_learner_vec_env

    seeds = [21, 22, 23]
    venv = make_learner_vec_env("join_near", 3, seeds, overrides=SHORT)
    ref = DummyVecEnv(
        [
            (
                lambda s=s: Monitor(
                    FirstResetSeed(SingleAgentEnv("join_near", overrides=SHORT), s),
                    info_keywords=("is_success",),
                )
            )
            for s in seeds
        ]
    )
    assert venv.num_envs == 3 and venv.observation_space == ref.observation_space
    assert venv.action_space == ref.action_space
    obs, ref_obs = venv.reset(), ref.reset()
    assert np.array_equal(obs, ref_obs) and _same(venv.reset_infos, ref.reset_infos)
    rng = np.random.default_rng(2)
    episodes = 0
    for _ in range(35):
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        venv.step_async(actions)
        ref.step_async(actions)
        (obs, rew, dones, infos), (ref_obs, ref_rew, ref_dones, ref_infos) = venv.step_wait(), ref.step_wait()
        assert np.array_equal(obs, ref_obs) and obs.dtype == ref_obs.dtype
        assert np.array_equal(rew, ref_rew) and rew.dtype == ref_rew.dtype
        assert np.array_equal(dones, ref_dones) and dones.dtype == ref_dones.dtype
        for info, ref_info in zip(infos, ref_infos, strict=True):
            if "episode" in ref_info:
                episodes += 1
                info, ref_info = dict(info), dict(ref_info)
                assert info.pop("episode").keys() == (e := ref_info.pop("episode")).keys()
                assert e["l"] > 0
            assert _same(info, ref_info)
        assert _same(venv.reset_infos, ref.reset_infos)
    assert episodes >= 6


def test_sb3_adapter_api_and_normalization() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecNormalize

    from formation_env.integrations.sb3_learner import LearnerSB3VecEnv

    venv = LearnerSB3VecEnv("leave", num_worlds=2, seed=0, overrides=SHORT)
    assert venv.env_is_wrapped(Monitor) == [True, True]
    assert venv.get_attr("num_worlds") == [2, 2]
    assert venv.env_method("observation_layout", indices=[0])[0]["rays"] == 360
    venv.seed(100)
    norm = VecNormalize(venv, gamma=0.99)
    obs = norm.reset()
    assert venv.vector.world_seeds == [100, 101]
    assert obs.shape == (2, venv.observation_space.shape[0])
    for _ in range(20):
        obs, rew, _dones, infos = norm.step(np.zeros((2, 2), np.float32))
        assert np.isfinite(obs).all() and rew.shape == (2,) and len(infos) == 2
        assert all("TimeLimit.truncated" in i for i in infos)
    raw = venv.vector.observation_space
    assert raw.contains(norm.get_original_obs()[0])
    norm.close()


def test_train_config_num_worlds_builds_the_vector_env() -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.learned.config import load_train_config, training_seed
    from baselines.learned.envs import make_vec_env
    from formation_env.config import ConfigError
    from formation_env.integrations.sb3_learner import LearnerSB3VecEnv
    from formation_env.wrappers import load_task

    with pytest.raises(ConfigError, match="num_worlds"):
        load_train_config("join_near", overrides=["num_worlds=4", "n_envs=2"])
    config = load_train_config("join_near", overrides=["num_worlds=2"])
    task = load_task(config.task, [*config.task_overrides, *SHORT])
    venv = make_vec_env(config, task)
    assert isinstance(venv.venv, LearnerSB3VecEnv) and venv.num_envs == 2
    venv.reset()
    assert venv.venv.vector.world_seeds == [training_seed(config.seed, rank) for rank in range(2)]
    venv.close()


def test_sb3_adapters_take_integer_actions_and_refuse_bool_ones_naming_the_dtype() -> None:
    """util.actions through both SB3 adapters: an int64 batch steps as its float twin; a bool
    batch is refused at step_async, before anything steps, with the adapter's own shape."""
    pytest.importorskip("stable_baselines3")
    from formation_env.integrations.sb3 import SB3VecEnv
    from formation_env.integrations.sb3_learner import LearnerSB3VecEnv

    learner = [LearnerSB3VecEnv("leave", num_worlds=2, seed=0, overrides=SHORT) for _ in range(2)]
    rows = [SB3VecEnv("basic_4", num_worlds=1, seed=0, world={"max_time": 1.0}) for _ in range(2)]
    for a, b in (learner, rows):
        a.reset(), b.reset()
        ints = np.zeros((a.num_envs, 2), np.int64)
        ints[0] = (1, -1)
        out_int = a.step(ints)
        out_float = b.step(ints.astype(np.float32))
        for x, y in zip(out_int[:3], out_float[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        with pytest.raises(ValueError, match=rf"actions \(shape \({a.num_envs}, 2\).*got dtype bool"):
            a.step_async(np.zeros((a.num_envs, 2), bool))
        a.close(), b.close()
