"""RLlib: the MultiAgentEnv against the ParallelEnv over whole churn episodes, RLlib's env
checker, PPO iterations on a real local Ray instance, and ``train.py --backend rllib`` end to
end (fresh run, resume, an unreachable ``--address``, refused tasks)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray")

from formation_env import parallel_env
from formation_env.integrations.rllib import (
    ENV_NAME,
    FormationMultiAgentEnv,
    learner_agents,
    make_env,
    role_policy_mapping,
    shared_policy_mapping,
)
from formation_env.wrappers.observation import encode_objects_batch

ROOT = Path(__file__).resolve().parents[1]
#: A 4-second churn episode with several joins and leaves (the shipped ones last 40-90 s).
SHORT_CHURN = {
    "name": "short_churn",
    "world": {"max_time": 4.0},
    "agents": {"lattice": {"n": 4, "jitter": 0.1}},
    "events": [
        {
            "type": "random",
            "join_rate": 2.0,
            "leave_rate": 1.0,
            "max_joins": 3,
            "max_leaves": 2,
            "start": 0.5,
            "stop": 3.5,
            "join_mode": "lattice",
            "leave_mode": "exit",
        }
    ],
}


def _run_side_by_side(config, seed: int, observation: str = "scan") -> dict[str, int]:
    """Step the MultiAgentEnv and the ParallelEnv with the same seed and random actions over
    a whole episode, checking RLlib's episode semantics step by step; returns counts."""
    env = FormationMultiAgentEnv(config, observation=observation)
    ref = parallel_env(config, lean_infos=True, num_threads=1)
    obs, _ = env.reset(seed=seed)
    ref_obs, _ = ref.reset(seed=seed)
    assert list(obs) == list(ref_obs) == ref.agents == env.agents
    rng = np.random.default_rng(seed)
    alive, gone = set(obs), set()
    counts = {"steps": 0, "joins": 0, "leaves": 0}

    def expect(observations, reference) -> None:
        for agent, value in observations.items():
            assert env.observation_spaces[agent].contains(value), agent
            want = reference[agent]
            if observation == "objects":
                want = encode_objects_batch(want[None], env.objects, env.no_return)[0]
            np.testing.assert_array_equal(value, want)

    expect(obs, ref_obs)
    while True:
        actions = {a: rng.uniform(-0.8, 0.8, 2).astype(np.float32) for a in alive}
        obs, rewards, terminateds, truncateds, _ = env.step(actions)
        ref_obs, ref_rewards, ref_term, ref_trunc, _ = ref.step(actions)
        counts["steps"] += 1
        assert "__all__" in terminateds and "__all__" in truncateds
        assert list(obs) == list(ref_obs)  # joiners included, in the step they spawn
        assert set(rewards) == set(obs) == set(terminateds) - {"__all__"} == set(truncateds) - {"__all__"}
        assert rewards == pytest.approx(ref_rewards)
        expect(obs, ref_obs)
        joined = set(obs) - alive
        assert not joined & gone, "an id came back after it left"
        counts["joins"] += len(joined)
        for agent in joined:  # a joiner is new to the ParallelEnv too: not an agent before
            assert agent in env.possible_agents
        left = {a for a in obs if terminateds[a]}
        assert left == {a for a in ref_obs if ref_term[a]}
        counts["leaves"] += len(left)
        gone |= left
        alive = (alive | joined) - left
        assert set(env.agents) == set(ref.agents) == (set() if truncateds["__all__"] else alive)
        if terminateds["__all__"] or truncateds["__all__"]:
            assert not ref.agents
            assert truncateds["__all__"] == any(ref_trunc.values())
            break
        assert ref.agents
    return counts


def test_core_imports_no_ray() -> None:
    probe = textwrap.dedent(
        """
        import sys
        import formation_env, formation_env.integrations, formation_env.wrappers
        env = formation_env.parallel_env("examples/random_churn")
        env.reset(seed=0)
        print(",".join(sorted(m for m in sys.modules if m.split(".")[0] == "ray")))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert result.stdout.strip() == ""


def test_whole_churn_episode_matches_the_parallel_env() -> None:
    counts = _run_side_by_side("examples/random_churn", seed=3)
    assert counts["steps"] == 900  # 90 s
    assert counts["joins"] >= 1 and counts["leaves"] >= 1


def test_objects_encoding_as_the_sb3_formation_task() -> None:
    counts = _run_side_by_side(SHORT_CHURN, seed=1, observation="objects")
    assert counts["joins"] >= 1 and counts["leaves"] >= 1
    env = FormationMultiAgentEnv(SHORT_CHURN, observation={"encoding": "objects", "objects": 4})
    assert env.observation_spaces["nexus_1"].shape == (12,)
    assert set(env.observation_spaces) == set(env.action_spaces) == set(env.possible_agents)


def test_everyone_leaving_terminates_the_episode() -> None:
    config = {
        **SHORT_CHURN,
        "world": {"max_time": 30.0},
        "agents": {"lattice": {"n": 2, "jitter": 0.0}},
        "events": [
            {"type": "despawn", "name": "nexus_1", "time": 0.3},
            {"type": "despawn", "name": "nexus_2", "time": 0.5},
        ],
    }
    env = FormationMultiAgentEnv(config)
    env.reset(seed=0)
    steps = 0
    while True:
        obs, _, terminateds, truncateds, _ = env.step({})
        steps += 1
        if terminateds["__all__"] or steps == 10:
            break
    assert steps == 5 and list(obs) == ["nexus_2"] and terminateds["nexus_2"] and not truncateds["__all__"]


def test_a_time_out_is_a_truncation_for_every_robot_still_there(time_out) -> None:
    env = FormationMultiAgentEnv(time_out[0])
    env.reset(seed=0)
    for _ in range(9):  # 1 s at 0.1 s per step: the tenth step is the time-out
        _, _, terminateds, truncateds, _ = env.step({})
        assert not terminateds["__all__"] and not truncateds["__all__"]
    obs, _, terminateds, truncateds, _ = env.step({})
    assert sorted(obs) == ["nexus_1", "nexus_3"] and env.agents == []
    assert terminateds == {"nexus_1": False, "nexus_3": False, "__all__": False}
    assert truncateds == {"nexus_1": True, "nexus_3": True, "__all__": True}


def test_rllib_episodes_of_the_training_backend_end_truncated_at_the_time_out(rllib_run, time_out) -> None:
    """RLlib's own episodes, sampled by an env runner built from the rllib backend's PPO
    config: the time-out is a truncation (bootstrapped), the leave a termination."""
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    from baselines.learned.rllib_backend import RLlibBackend

    backend = RLlibBackend()
    config, scenario = rllib_run(backend)
    runner = MultiAgentEnvRunner(config=backend._ppo_config(config, scenario, seed=0))
    try:
        episodes = runner.sample(num_episodes=2, random_actions=True)
    finally:
        runner.stop()
    assert len(episodes) == 2
    for episode in episodes:
        ends = {a: (e.is_terminated, e.is_truncated) for a, e in episode.agent_episodes.items()}
        assert len(episode) == 10
        assert {"__all__": (episode.is_terminated, episode.is_truncated), **ends} == time_out[1]


def test_rllib_env_checker_passes() -> None:
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    check_multiagent_environments(
        make_env({"config": "train/scenarios/churn_train.yaml", "observation": "objects"})
    )
    check_multiagent_environments(FormationMultiAgentEnv("examples/random_churn"))


def test_bad_observation_option() -> None:
    with pytest.raises(ValueError, match="observation: 'pixels'"):
        FormationMultiAgentEnv("thesis/basic_4", observation="pixels")


def test_policy_mappings() -> None:
    assert shared_policy_mapping("nexus_7", None) == "shared"
    mapping = role_policy_mapping("thesis/addition")  # policy.learner: nexus_2
    assert [mapping(a) for a in ("nexus_1", "nexus_2", "nexus_3")] == ["others", "learner", "others"]
    joiners = learner_agents("examples/random_churn")  # no learner named: the robots that join
    assert joiners == {"nexus_7", "nexus_8", "nexus_9", "nexus_10"}
    import pickle

    assert pickle.loads(pickle.dumps(mapping))("nexus_2") == "learner"


def test_ppo_iterations_with_a_shared_policy(ray_instance) -> None:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    config = (
        PPOConfig()
        .environment(ENV_NAME, env_config={"config": SHORT_CHURN, "observation": "objects"})
        .env_runners(num_env_runners=1, num_envs_per_env_runner=1, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .multi_agent(policies={"shared"}, policy_mapping_fn=shared_policy_mapping)
        .training(train_batch_size_per_learner=120, minibatch_size=64, num_epochs=1, lr=3e-4)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[32, 32]))
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        started = time.perf_counter()
        results = [algo.train() for _ in range(2)]
        elapsed = time.perf_counter() - started
    finally:
        algo.stop()
    runners = results[-1]["env_runners"]
    assert runners["num_env_steps_sampled_lifetime"] >= 240
    sampled = set(runners["num_agent_steps_sampled_lifetime"])
    assert sampled - {"nexus_1", "nexus_2", "nexus_3", "nexus_4"}, "no joiner was sampled"
    assert runners["num_episodes_lifetime"] >= 4  # 40-step episodes
    stats = results[-1]["learners"]["shared"]
    assert np.isfinite(stats["total_loss"])
    print(f"2 PPO iterations: {elapsed:.1f} s, {runners['num_env_steps_sampled_lifetime']:.0f} env steps")


# --------------------------------------------------------------------------- train.py --backend rllib
# A whole run (SIGINT, SIGTERM, --resume, export): tests/test_training_contract.py.


def _train_py(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PYTHONHASHSEED": "0"}
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=env,
    )


def test_unreachable_address_exits_2_with_one_line(tmp_path) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # closed again below: nothing listens there
    result = _train_py(
        "--config", "formation", "--backend", "rllib", "--address", f"127.0.0.1:{port}",
        "--out", str(tmp_path / "run"), timeout=600,  # a hang guard only
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"train.py: error: --address 127.0.0.1:{port}:"), (
        result.stderr
    )
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--config", "join_near", "--backend", "rllib"],
            "task: --backend rllib trains formation tasks, not learner",
        ),
        (
            ["--config", "formation", "--backend", "rllib"],
            "normalize.observations: the rllib backend normalises observations only with init_from",
        ),
        (
            ["--config", "formation_dagger_ppo_rllib", "--backend", "rllib", "--set", "network.critic=state"],
            "network.critic: the rllib backend has no state critic",
        ),
        (["--config", "formation", "--address", "auto"], "--address needs --backend rllib"),
        (
            ["--config", "formation_rllib", "--backend", "rllib", "--set", "hyperparameters.target_kl=0.01"],
            "hyperparameters.target_kl: no counterpart in the rllib backend",
        ),
        (["--config", "formation", "--backend", "rllib", "--address", "nohost"], "expected HOST:PORT"),
        (["--config", "formation", "--resources", "worker_node=1"], "--resources needs --backend rllib"),
        (
            ["--config", "formation_rllib", "--backend", "rllib", "--resources", "worker_node=1"],
            "--resources: places env runners; with --num-env-runners 0 the driver samples",
        ),
        (
            [
                "--config",
                "formation_rllib",
                "--backend",
                "rllib",
                "--num-env-runners",
                "1",
                "--resources",
                "CPU=1",
            ],
            "--resources: CPU is Ray's own resource",
        ),
    ],
)
def test_bad_requests_exit_2(tmp_path, capsys, args, message) -> None:
    from baselines.learned.cli import main

    assert main([*args, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "run").exists()
