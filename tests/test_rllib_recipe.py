"""The SB3 recipe on the rllib backend (``configs/train/formation_dagger_ppo_rllib.yaml``),
each part against an independent truth:

* the training env's rows, commands (action scale, dead zone with memory), scaled rewards and
  robot-life returns equal the SB3 rows' (``EncodedRows`` under ``VecNormalize``) step by
  step on a churn episode, and its commands the deployed ``SB3Policy``'s;
* ``init_from``: the RLlib module at step 0 acts and values as the SB3 model file it starts
  from (its own network and normaliser), the exported ``model.zip`` acts as the module and
  drives robots through ``formation-env run --policy``;
* the critic warm-up leaves the actor and log-std bit for bit, and trains the critic;
* a start whose manifest does not fit the config is refused, naming the file and the field.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("ray")

from stable_baselines3.common.vec_env import VecNormalize

from baselines.learned import load_model
from baselines.learned.envs import EncodedRows
from baselines.learned.model_io import LoadedModel
from baselines.learned.policy import SB3Policy
from baselines.learned.rllib_env import RecipeMultiAgentEnv
from baselines.learned.rllib_start import fold_normalizer
from formation_env import parallel_env
from formation_env.config import ConfigError
from formation_env.integrations.sb3 import SB3VecEnv
from formation_env.wrappers.observation import ObservationHistory, encode_frames

ROOT = Path(__file__).resolve().parents[1]
DAGGER = ROOT / "results" / "train" / "formation_dagger" / "model.zip"
RECIPE = ROOT / "configs" / "train" / "formation_dagger_ppo_rllib.yaml"
OBS = {"encoding": "objects_range", "objects": 6}
#: A 4-second churn episode with joins and leaves (360-ray scans, as the DAgger model's).
SHORT_CHURN = {
    "name": "short_churn",
    "world": {"max_time": 4.0},
    "agents": {"lattice": {"n": 4, "jitter": 0.1}},
    "events": [
        {"type": "random", "join_rate": 2.0, "leave_rate": 1.0, "max_joins": 3, "max_leaves": 2,
         "start": 0.5, "stop": 3.5, "join_mode": "lattice", "leave_mode": "exit"}
    ],
}  # fmt: skip


def _agent(n: int) -> str:
    return f"nexus_{n}"


def test_the_training_env_steps_as_the_sb3_rows() -> None:
    """Rows, commands and scaled rewards of one churn episode, robot by robot, against SB3's
    own ``EncodedRows`` and ``VecNormalize`` fed the same actions (scale 0.25 m/s: a power of
    two, so the float32 and float64 products agree and the comparison is bit for bit)."""
    seed, scale, dead_zone, memory = 7, 0.25, 0.02, 2
    env = RecipeMultiAgentEnv(
        SHORT_CHURN, observation=OBS,
        action={"scale": scale, "dead_zone": dead_zone, "dead_zone_memory": memory},
        reward_scaling={"gamma": 0.99, "clip": 10.0, "epsilon": 1e-8},
    )  # fmt: skip
    venv = SB3VecEnv(SHORT_CHURN, num_worlds=1, num_threads=1)
    venv.seed([seed])  # world 0 gets this very seed, as the ParallelEnv's reset(seed=...)
    cfg = venv.vector.config
    encoder = ObservationHistory(cfg.lidar.rays, 1, False, "objects_range", 6, cfg.lidar.no_return)
    rows = EncodedRows(venv, encoder, scale, dead_zone=dead_zone, dead_zone_memory=memory)
    sent: list[np.ndarray] = []
    step_async = venv.step_async
    venv.step_async = lambda commands: (sent.append(np.array(commands)), step_async(commands))[1]
    normalizer = VecNormalize(rows, norm_obs=False, norm_reward=True, gamma=0.99)
    assert env.observation_spaces["nexus_1"] == rows.observation_space
    assert env.action_spaces["nexus_1"] == rows.action_space

    obs, _ = env.reset(seed=seed)
    ref = normalizer.reset()
    row_of = {_agent(n): r for r, n in enumerate(venv.agent_id) if n}
    assert list(obs) == list(row_of)
    for agent, value in obs.items():
        np.testing.assert_array_equal(value, ref[row_of[agent]])
    rng = np.random.default_rng(seed)
    held = kept = scaled = steps = joins = leaves = 0
    lives: list[float] = []
    while True:
        actions = {a: rng.uniform(-0.15, 0.15, 2).astype(np.float32) for a in env.agents}
        row_actions = np.zeros((venv.num_envs, 2), np.float32)
        for agent, action in actions.items():
            row_actions[row_of[agent]] = action
        obs, rewards, terminateds, truncateds, _ = env.step(actions)
        ref, ref_rewards, dones, infos = normalizer.step(row_actions)
        steps += 1
        if terminateds["__all__"] or truncateds["__all__"]:
            break  # SB3's world has started its next episode: nothing more to compare
        for agent, command in env.commands.items():  # what each robot was sent, m/s
            np.testing.assert_array_equal(command, sent[-1][row_of[agent]])
            raw = actions[agent].astype(np.float64) * scale
            held += int(np.sum((np.abs(raw) >= dead_zone) & (command == 0)))
            kept += int(np.sum((np.abs(raw) < dead_zone) & (command != 0)))  # the memory's doing
        new_rows = {_agent(n): r for r, n in enumerate(venv.agent_id) if n}
        for agent, value in obs.items():
            if terminateds[agent]:  # it left: its row shows its last observation once more
                leaves += 1
                row = row_of[agent]
                assert dones[row] and agent not in new_rows
                np.testing.assert_array_equal(value, infos[row]["terminal_observation"])
                lives.append(infos[row]["episode"]["r"])  # SB3's task return of the row's robot
            else:
                row = new_rows[agent]
                np.testing.assert_array_equal(value, ref[row])
            assert rewards[agent] == pytest.approx(float(ref_rewards[row]), rel=1e-6, abs=1e-9), agent
            scaled += int(rewards[agent] != env.raw_rewards[agent])
        joins += len(set(new_rows) - set(row_of))
        row_of = {**row_of, **new_rows}
    assert steps >= 20 and joins >= 1 and leaves >= 1
    assert sorted(env.life_returns[: len(lives)]) == pytest.approx(sorted(lives), rel=1e-9)
    assert len(env.life_returns) == len(lives) + len(env.raw_rewards)  # and every survivor's at the time-out
    assert held > 0 and kept > 0 and scaled > 0, (held, kept, scaled)


def _with_memory(path: Path, memory: int) -> LoadedModel:
    """The model at ``path`` acting with ``action.dead_zone_memory`` ``memory``."""
    model = load_model(path)
    manifest = model.manifest
    manifest["action"]["dead_zone_memory"] = memory
    return LoadedModel(model.path, manifest, model._network, model.normalizer)


def test_the_training_env_commands_as_the_deployed_model() -> None:
    """The DAgger model acting in the training env (its action in ``[-1, 1]``, the env's
    scale 0.2 m/s and dead zone 0.02 m/s with memory 2) sends, step by step, the commands the
    deployed ``SB3Policy`` of the same model and rule sends on the ParallelEnv."""
    seed = 4
    model = _with_memory(DAGGER, 2)
    env = RecipeMultiAgentEnv(
        SHORT_CHURN, observation=OBS, action={"scale": 0.2, "dead_zone": 0.02, "dead_zone_memory": 2}
    )
    ref = parallel_env(SHORT_CHURN, lean_infos=True, num_threads=1)
    policy = SB3Policy(model, ref)
    obs, _ = env.reset(seed=seed)
    scans, _ = ref.reset(seed=seed)
    policy.reset(seed)
    steps = zeroed = 0
    while env.agents:
        names = list(obs)
        np.testing.assert_array_equal(
            np.stack(list(obs.values())),
            encode_frames(np.stack([scans[a] for a in names]), "objects_range", 6),
        )
        present = list(env.agents)  # the robots that act (those that just left do not)
        actions = dict(zip(names, model.predict(np.stack(list(obs.values()))), strict=True))
        commands = policy.act(scans)
        obs, *_ = env.step(actions)
        scans, *_ = ref.step(commands)
        assert list(env.commands) == present
        for agent in present:
            np.testing.assert_array_equal(env.commands[agent], commands[agent])
            zeroed += int(np.sum(commands[agent] == 0))
        steps += 1
        assert set(env.agents) == set(ref.agents)
    assert steps == 40 and zeroed > 0


# --------------------------------------------------------------------------- init_from on Ray
def _recipe(tmp_path: Path, **changes) -> Path:
    """The shipped recipe, small: one world, 16-step iterations, ``changes`` on top."""
    config = yaml.safe_load(RECIPE.read_text())
    config["init_from"] = str(DAGGER)
    config.update(num_worlds=1, total_timesteps=10**6, critic_warmup=100)
    config["hyperparameters"].update(n_steps=16, batch_size=16, n_epochs=1)
    config["evaluation"].update(churn=SHORT_CHURN, scenarios=[], validation_seeds=[1, 2], test_seeds=[3, 4])
    for key, value in changes.items():
        section, _, name = key.rpartition(".")
        (config[section] if section else config)[name] = value
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def _real_observations() -> np.ndarray:
    """Rows the DAgger policy meets on churn_train: (n, 24) objects_range, m."""
    model = _with_memory(DAGGER, 2)
    env = RecipeMultiAgentEnv(
        ROOT / "configs" / "train" / "scenarios" / "churn_train.yaml", observation=OBS,
        action={"scale": 0.2, "dead_zone": 0.02, "dead_zone_memory": 2},
    )  # fmt: skip
    obs, _ = env.reset(seed=11)
    rows = []
    for _ in range(60):
        batch = np.stack(list(obs.values()))
        rows.append(batch)
        obs, *_ = env.step(dict(zip(obs, model.predict(batch), strict=True)))
    return np.concatenate(rows)


@pytest.fixture(scope="module")
def started(ray_instance, tmp_path_factory):
    """The recipe's RLlib backend started from the DAgger model, with what it did at step 0
    recorded before any learning: predictions, values, the exported model."""
    import torch

    from baselines.learned.pipeline import manifest_of, prepare
    from baselines.learned.rllib_backend import RLlibBackend

    tmp = tmp_path_factory.mktemp("recipe")
    backend = RLlibBackend(num_cpus=2)
    config, target, _ = prepare(_recipe(tmp), tmp / "run", backend)
    backend.start(config, target, None, seed=0)
    try:
        observations = _real_observations()

        def critic(learner):  # the learner's module: the env runners' is inference-only
            with torch.no_grad():
                return learner.module["shared"].compute_values({"obs": torch.as_tensor(observations)}).numpy()

        values = next(iter(backend.algo.learner_group.foreach_learner(critic))).get()
        backend.export(tmp / "model.zip", manifest_of(config, target, 0))
        yield {
            "backend": backend, "config": config, "tmp": tmp, "observations": observations,
            "actions": backend.predict(observations), "values": values, "model": tmp / "model.zip",
            "weights": copy.deepcopy(backend.algo.learner_group.get_weights()["shared"]),
        }  # fmt: skip
    finally:
        backend.close()


def _sb3_policy(path: Path):
    """The whole SB3 ``ActorCriticPolicy`` of a model file (actor and critic), by the
    project's own loader's pieces."""
    import zipfile

    from baselines.learned.model_io import _build_network, _read_weights

    model = load_model(path)
    network = _build_network(model.manifest)
    with zipfile.ZipFile(path) as archive:
        network.load_state_dict(_read_weights(path, archive.read("policy.pth")), strict=True)
    return model, network


def test_init_from_starts_as_the_sb3_model(started) -> None:
    import torch

    model, network = _sb3_policy(DAGGER)
    observations = started["observations"]
    normalised = model.normalizer.normalize(observations)
    z = (observations - model.normalizer.mean) / np.sqrt(model.normalizer.var + model.normalizer.epsilon)
    assert np.abs(z).max() < model.normalizer.clip_obs  # the clip, which folding drops, is idle here
    assert len(observations) >= 250
    want = model.predict(observations)
    np.testing.assert_allclose(started["actions"], want, rtol=0, atol=2e-6)
    with torch.no_grad():
        values = network.predict_values(torch.as_tensor(normalised)).numpy()[:, 0]
    np.testing.assert_allclose(started["values"], values, rtol=1e-5, atol=2e-5)
    log_std = started["weights"]["pi.log_std"]
    np.testing.assert_array_equal(log_std, np.full(2, -1.0, np.float32))  # log_std_init, not the model's


def test_the_export_at_step_0_acts_as_the_start(started, tmp_path) -> None:
    from formation_env.cli import main as cli_main

    exported = load_model(started["model"])
    manifest = exported.manifest
    assert manifest["normalizer"] is False and exported.normalizer is None
    assert manifest["observation_normalizer"].startswith("folded")
    assert manifest["action"] == {
        "size": 2,
        "max_speed": 0.6,
        "scale": 0.2,
        "dead_zone": 0.02,
        "dead_zone_memory": 2,
    }
    assert manifest["observation"]["encoding"] == "objects_range" and manifest["observation"]["objects"] == 6
    np.testing.assert_array_equal(exported.predict(started["observations"]), started["actions"])
    np.testing.assert_allclose(
        exported.predict(started["observations"]),
        load_model(DAGGER).predict(started["observations"]),
        atol=2e-6,
    )
    argv = ["run", "thesis/basic_4", "--policy", str(started["model"]), "--out", str(tmp_path / "ep"),
            "--set", "world.max_time=1.0", "--no-animation", "--quiet"]  # fmt: skip
    assert cli_main(argv) == 0


def test_critic_warmup_trains_the_critic_only(started) -> None:
    from baselines.learned.signals import StopFlag

    backend = started["backend"]
    before = started["weights"]
    assert backend.step == 0 and backend.config.critic_warmup == 100
    backend.learn(1, StopFlag())  # one iteration: 16 env steps x 12 slots = 192 rows, inside the warm-up
    warm = backend.algo.learner_group.get_weights()["shared"]
    actor = [k for k in before if k.startswith(("encoder.actor_encoder.", "pi."))]
    critic = [k for k in before if k.startswith(("encoder.critic_encoder.", "vf.net."))]
    assert "pi.log_std" in actor and len(critic) == 6
    for key in actor:
        np.testing.assert_array_equal(np.asarray(warm[key]), np.asarray(before[key]), err_msg=key)
    assert all(not np.array_equal(np.asarray(warm[k]), np.asarray(before[k])) for k in critic)
    backend.learn(backend.step + 1, StopFlag())  # past the warm-up: PPO moves the actor too
    after = backend.algo.learner_group.get_weights()["shared"]
    assert not np.array_equal(
        np.asarray(after["pi.net.mlp.0.weight"]), np.asarray(warm["pi.net.mlp.0.weight"])
    )
    assert not np.array_equal(np.asarray(after["pi.log_std"]), np.asarray(warm["pi.log_std"]))
    backend.save(started["tmp"])  # the reward scaler's statistics go into the checkpoint
    stats = json.loads((started["tmp"] / "reward_scaling.json").read_text())
    assert list(stats) == ["0/0"] and stats["0/0"]["count"] >= 2 * 12 * 16  # two iterations of 12 rows a step


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"observation.objects": 4}, "observation.objects is 6, but the config's observation.objects is 4"),
        ({"observation.encoding": "objects"}, "observation.encoding is 'objects_range'"),
        ({"network.net_arch": [128, 128]}, "network.net_arch is ([256, 256], [256, 256])"),
        ({"network.activation": "relu"}, "network.activation is 'tanh'"),
        ({"action.scale": 0.3}, "action.scale is 0.2, but the config's action.scale"),
        ({"normalize.observations": False}, "normalizer is True"),
    ],
)
def test_a_start_that_does_not_fit_is_refused(changes, field, tmp_path) -> None:
    from baselines.learned.pipeline import prepare
    from baselines.learned.rllib_backend import RLlibBackend

    with pytest.raises(ConfigError) as caught:
        prepare(_recipe(tmp_path, **changes), tmp_path / "run", RLlibBackend())
    message = str(caught.value)
    assert f"init_from: {DAGGER}: the model's {field}" in message, message
    assert not (tmp_path / "run").exists()


def test_folding_by_hand() -> None:
    """``W (x - m) / sqrt(v) + b`` with ``W = [[2, 3]]``, ``b = 1``, ``m = (1, 2)``,
    ``v = (4, 9)``: ``W' = [[1, 1]]``, ``b' = 1 - (1 + 2) = -2``."""
    weight, bias = fold_normalizer(
        np.array([[2.0, 3.0]]), np.array([1.0]), np.array([1.0, 2.0]), np.array([4.0, 9.0]), 0.0
    )
    np.testing.assert_array_equal(weight, [[1.0, 1.0]])
    np.testing.assert_array_equal(bias, [-2.0])
