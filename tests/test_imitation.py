"""Starting the shared policy right: ranges in the observation, the action scale, behaviour
cloning with DAgger, warm starts, the critic warm-up, residual policies and the centralised
critic on the world's state (``network.critic: state``, MAPPO-style: its state rows against
the env's own ``state()`` and by hand, an actor that never reads them, the actor alone
exported)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch

from baselines.learned.algorithms import build_model
from baselines.learned.central_critic import CRITIC_WIDTH, CentralCriticPolicy, critic_state
from baselines.learned.config import FormationTrainConfig, LearnerTrainConfig, resolve
from baselines.learned.envs import EncodedRows, make_normalizer, make_rows_env, thesis_controller
from baselines.learned.imitation import (
    Dagger,
    RowsLabeller,
    actor_parameters,
    freeze_actor,
    mean_actions,
    warm_start,
)
from baselines.learned.manifest import ManifestError, check_manifest
from baselines.learned.model_io import ModelLoadError, load_model, save_model
from baselines.learned.pipeline import manifest_of
from baselines.learned.policy import SB3Policy
from baselines.learned.sb3_backend import SB3Backend
from formation_env import parallel_env
from formation_env.config import ConfigError
from formation_env.policies import make_policy
from formation_env.wrappers.observation import (
    ObservationHistory,
    encode_frames,
    encode_objects,
    frame_size,
    observation_space,
)

SCENARIO = {
    "name": "tiny_churn",
    "world": {"max_time": 4.0},
    "agents": {"lattice": {"n": 4, "jitter": 0.1}},
    "events": [{"type": "random", "join_rate": 2.0, "max_joins": 2, "start": 0.5, "stop": 3.0}],
}


def config(**fields) -> FormationTrainConfig:
    base = {
        "task": "formation",
        "scenario": SCENARIO,
        "num_worlds": 2,
        "observation": {"encoding": "objects_range", "objects": 4},
        "action": {"scale": 0.2},
        "hyperparameters": {"n_steps": 16, "batch_size": 64, "n_epochs": 1},
        "network": {"net_arch": [16, 16], "log_std_init": -3.0},
        "total_timesteps": 10_000,
    }
    base.update(fields)
    return FormationTrainConfig.model_validate(base)


def built(cfg: FormationTrainConfig):
    resolved, scenario = resolve(cfg)
    torch.manual_seed(0)
    venv = make_rows_env(resolved, scenario)
    normalizer = make_normalizer(resolved, venv)
    model = build_model(
        resolved.algorithm,
        normalizer or venv,
        resolved.hyperparameters,
        resolved.network,
        resolved.observation,
    )
    return resolved, scenario, venv, normalizer, model


# --------------------------------------------------------------------------- observation


def test_objects_range_rows_are_the_objects_with_their_distance():
    rng = np.random.default_rng(3)
    scans = np.where(rng.random((5, 360)) < 0.1, rng.uniform(0.3, 2.0, (5, 360)), 0.0).astype(np.float32)
    frames = encode_frames(scans, "objects_range", 5)
    assert frames.shape == (5, 20) == (5, frame_size(360, "objects_range", 5))
    for scan, row in zip(scans, frames, strict=True):
        plain = encode_objects(scan, 5).reshape(5, 3)
        rows = row.reshape(5, 4)
        np.testing.assert_array_equal(rows[:, :3], plain)
        np.testing.assert_allclose(rows[:, 3], np.hypot(plain[:, 1], plain[:, 2]), rtol=1e-6)
        np.testing.assert_array_equal(rows[plain[:, 0] == 0, 3], 0.0)
        # the history's per-scan path gives the same frame as the batch
        np.testing.assert_array_equal(ObservationHistory(360, 1, False, "objects_range", 5).reset(scan), row)
    space = observation_space(360, 1, False, 0.0, 2.5, "objects_range", 5)
    assert space.shape == (20,) and all(space.contains(f) for f in frames)


def test_an_unknown_encoding_is_named():
    with pytest.raises(ValueError, match="encoding: 'object'"):
        frame_size(360, "object", 6)


# --------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        (
            {"imitation": {"rounds": 1, "samples_per_round": 100}, "action": {"residual": "thesis"}},
            "imitation",
        ),
        ({"imitation": {"rounds": 3, "samples_per_round": 5000}, "total_timesteps": 10_000}, "imitation"),
        ({"init_from": "x.zip", "action": {"residual": "thesis"}}, "init_from"),
        ({"action": {"scale": 0.0}}, "action.scale"),
        ({"action": {"residual": "pid"}}, "action.residual"),
        ({"imitation": {"rounds": 1, "samples_per_round": 10, "betta": 0.5}}, "imitation.betta"),
    ],
)
def test_bad_phases_are_config_errors_naming_the_field(fields, field):
    with pytest.raises((ConfigError, ValueError)) as info:
        config(**fields)
    assert field in str(info.value)


def test_manifest_checks_scale_and_residual():
    cfg = config(action={"scale": 0.2, "residual": "thesis"})
    resolved, scenario = resolve(cfg)
    manifest = manifest_of(resolved, scenario, 0)
    assert manifest["action"]["scale"] == 0.2 and manifest["action"]["residual"] == "thesis"
    check_manifest(manifest)
    for key, value in (("scale", -1.0), ("residual", "pid")):
        broken = copy.deepcopy(manifest)
        broken["action"][key] = value
        with pytest.raises(ManifestError, match=f"action.{key}"):
            check_manifest(broken)


# --------------------------------------------------------------------------- action scale, residual


def test_actions_are_scaled_by_the_action_scale_not_the_top_speed():
    _resolved, _scenario, venv, _, _ = built(config(action={"scale": 0.05}))
    rows: EncodedRows = venv.venv
    rows.reset()
    sent = {}
    original = rows.venv.step_async
    rows.venv.step_async = lambda a: (sent.setdefault("a", np.array(a)), original(a))
    rows.step_async(np.full((rows.num_envs, 2), 2.0, np.float32))  # clipped to 1
    rows.step_wait()
    np.testing.assert_array_equal(sent["a"], np.float32(0.05))
    venv.close()


def test_a_residual_run_starts_as_the_thesis_controller_exactly(tmp_path):
    """Zero output layer: the env gets the controller's commands, and the exported policy
    acts as the registered ``thesis`` policy on every step of an episode."""
    from baselines.learned.sb3_backend import SB3Backend

    cfg = config(action={"scale": 0.05, "residual": "thesis"})
    resolved, scenario = resolve(cfg)
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=0)
    rows: EncodedRows = backend.venv.venv
    obs = backend.normalizer.reset()
    expert = thesis_controller(scenario)
    for _ in range(30):
        actions, _ = backend.model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(actions, 0.0)
        m, k = rows.venv.num_worlds, rows.venv.num_slots
        want = expert.act_batch(
            rows.scans.reshape(m, k, -1),
            rows.venv.active.reshape(m, k),
            rows.venv.agent_id.reshape(m, k),
            episode_start=rows.venv.world_reset,
        ).reshape(-1, 2)
        sent = {}
        original = rows.venv.step_async
        rows.venv.step_async = lambda a, o=original, s=sent: (s.setdefault("a", np.array(a)), o(a))
        obs, *_ = backend.normalizer.step(actions)
        rows.venv.step_async = original
        np.testing.assert_array_equal(sent["a"], want)
    path = tmp_path / "model.zip"
    backend.export(path, manifest_of(resolved, scenario, 0))
    backend.close()

    env = parallel_env(SCENARIO)
    residual, thesis = SB3Policy(path, env), make_policy("thesis", env)
    observations, _ = env.reset(seed=5)
    residual.reset(5), thesis.reset(5)
    for _ in range(40):
        mine, want = residual.act(observations), thesis.act(observations)
        assert mine.keys() == want.keys()
        for agent in want:
            np.testing.assert_array_equal(mine[agent], want[agent])
        observations, *_ = env.step(want)
        if not env.agents:
            break
    with pytest.raises(ModelLoadError, match="give the env"):
        SB3Policy(path)


# --------------------------------------------------------------------------- DAgger


def test_dagger_round_zero_executes_and_labels_the_controller():
    resolved, scenario, venv, normalizer, model = built(
        config(imitation={"rounds": 2, "samples_per_round": 200, "epochs": 1, "batch_size": 64})
    )
    rows: EncodedRows = venv.venv
    dagger = Dagger(
        model, normalizer, RowsLabeller(rows, thesis_controller(scenario), 0.2), resolved.imitation, seed=0
    )
    twin = thesis_controller(scenario)
    sent = []
    original = rows.venv.step_async
    rows.venv.step_async = lambda a: (sent.append(np.array(a)), original(a))
    seen = dagger.collect()
    rows.venv.step_async = original
    assert seen >= 200 and sum(len(o) for o in dagger.observations) == seen
    # replay: a fresh env of the same seed driven by a twin controller sends the same commands
    again = make_rows_env(resolved, scenario)
    replay: EncodedRows = again.venv
    replay.reset()
    m, k = replay.venv.num_worlds, replay.venv.num_slots
    for commands in sent:
        want = twin.act_batch(
            replay.scans.reshape(m, k, -1),
            replay.venv.active.reshape(m, k),
            replay.venv.agent_id.reshape(m, k),
            episode_start=replay.venv.world_reset,
        ).reshape(-1, 2)
        np.testing.assert_array_equal(commands, np.clip(want / np.float32(0.2), -1, 1) * np.float32(0.2))
        replay.step_async(np.clip(want / np.float32(0.2), -1, 1))
        replay.step_wait()
    # labels are the controller's commands in units of the scale
    labels = np.concatenate(dagger.labels)
    assert np.abs(labels).max() <= 1.0 and np.abs(labels).max() > 0
    venv.close(), again.close()


def test_dagger_fitting_moves_only_the_actor_towards_the_labels():
    resolved, scenario, venv, normalizer, model = built(
        config(
            imitation={
                "rounds": 1,
                "samples_per_round": 2000,
                "epochs": 100,
                "batch_size": 256,
                "learning_rate": 3e-3,
            }
        )
    )
    rows: EncodedRows = venv.venv
    dagger = Dagger(
        model, normalizer, RowsLabeller(rows, thesis_controller(scenario), 0.2), resolved.imitation, seed=0
    )
    dagger.collect()
    critic = {k: v.clone() for k, v in model.policy.state_dict().items() if "value" in k}
    log_std = model.policy.log_std.detach().clone()
    raw, labels = np.concatenate(dagger.observations), np.concatenate(dagger.labels)
    with torch.no_grad():
        before = float(
            (
                (mean_actions(model.policy, torch.as_tensor(normalizer.normalize_obs(raw))).numpy() - labels)
                ** 2
            ).mean()
        )
    dagger.fit()
    assert dagger.losses[-1] < 0.5 * before
    assert dagger.held_out_r2(raw, labels) > 0.7
    for key, value in model.policy.state_dict().items():
        if key in critic:
            torch.testing.assert_close(value, critic[key], rtol=0, atol=0)
    torch.testing.assert_close(model.policy.log_std.detach(), log_std, rtol=0, atol=0)
    venv.close()


def test_freeze_actor_keeps_the_actor_while_the_critic_learns():
    _resolved, _scenario, venv, _normalizer, model = built(config())
    actor = [p.detach().clone() for p in actor_parameters(model.policy)]
    critic = [p.detach().clone() for p in model.policy.value_net.parameters()]
    with freeze_actor(model.policy):
        model.learn(total_timesteps=200)
    for p, q in zip(actor_parameters(model.policy), actor, strict=True):
        torch.testing.assert_close(p.detach(), q, rtol=0, atol=0)
    assert any(
        not torch.equal(p.detach(), q)
        for p, q in zip(model.policy.value_net.parameters(), critic, strict=True)
    )
    assert all(p.requires_grad for p in actor_parameters(model.policy))
    venv.close()


# --------------------------------------------------------------------------- warm start


def test_a_warm_started_model_acts_exactly_as_the_cloned_one_at_step_zero(tmp_path):
    resolved, scenario, venv, normalizer, model = built(
        config(imitation={"rounds": 1, "samples_per_round": 500, "epochs": 2, "batch_size": 128})
    )
    labeller = RowsLabeller(venv.venv, thesis_controller(scenario), 0.2)
    dagger = Dagger(model, normalizer, labeller, resolved.imitation, seed=0)
    dagger.run_round()
    path = save_model(
        model, tmp_path / "bc.zip", manifest_of(resolved, scenario, model.num_timesteps), normalizer
    )
    venv.close()

    from baselines.learned.sb3_backend import SB3Backend

    fresh, scenario = resolve(config(init_from=str(path), seed=7))
    backend = SB3Backend()
    backend.start(fresh, scenario, None, seed=7)  # the trainer's own start: warm_start inside
    cloned = load_model(path)
    rng = np.random.default_rng(0)
    obs = rng.normal(0.0, 1.0, (64, cloned.observation_size)).astype(np.float32)
    np.testing.assert_array_equal(backend.predict(obs), cloned.predict(obs))
    # the critic is the new model's own
    assert not torch.equal(backend.model.policy.value_net.weight, model.policy.value_net.weight)
    backend.close()


def test_warm_start_refuses_a_model_of_another_observation(tmp_path):
    resolved, scenario, venv, normalizer, model = built(config())
    path = save_model(model, tmp_path / "m.zip", manifest_of(resolved, scenario, 0), normalizer)
    venv.close()
    _, _, venv2, normalizer2, model2 = built(config(observation={"encoding": "objects", "objects": 4}))
    with pytest.raises(ModelLoadError, match="init_from: the model observes 16 numbers, this run 12"):
        warm_start(model2, normalizer2, path)
    venv2.close()


def _moved(model, shift: float) -> dict[str, torch.Tensor]:
    """Shift every parameter of ``model``'s policy by ``shift``; returns the new state."""
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(shift)
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def _saved(tmp_path, cfg, shift: float = 0.5, name: str = "start.zip"):
    """A model file of ``cfg`` whose policy differs from a fresh one's by ``shift``."""
    resolved, scenario, venv, normalizer, model = built(cfg)
    state = _moved(model, shift)
    if getattr(normalizer, "norm_obs", False):
        size = normalizer.obs_rms.mean.shape[0]
        normalizer.obs_rms.mean = np.linspace(-1.0, 1.0, size)
        normalizer.obs_rms.var = np.linspace(0.5, 2.0, size)
        normalizer.obs_rms.count = 42.0
    path = save_model(model, tmp_path / name, manifest_of(resolved, scenario, 0), normalizer)
    venv.close()
    return path, state


ACTOR = ("mlp_extractor.policy_net.", "action_net.", "features_extractor.")


def test_warm_start_takes_the_actor_and_statistics_and_keeps_its_own_critic(tmp_path):
    path, start = _saved(tmp_path, config())
    _, _, venv, normalizer, model = built(config())
    own = {k: v.clone() for k, v in model.policy.state_dict().items()}
    warm_start(model, normalizer, path)
    now = model.policy.state_dict()
    for key in now:
        expected = start[key] if key.startswith(ACTOR) else own[key]
        assert torch.equal(now[key], expected), key
    assert any(k.startswith("mlp_extractor.value_net.") for k in now) and "log_std" in now
    np.testing.assert_allclose(normalizer.obs_rms.mean, np.linspace(-1.0, 1.0, 16), rtol=1e-6)
    np.testing.assert_allclose(normalizer.obs_rms.var, np.linspace(0.5, 2.0, 16), rtol=1e-6)
    assert normalizer.obs_rms.count == 42.0
    venv.close()


def test_warm_start_of_an_object_set_model_takes_its_extractor(tmp_path):
    cfg = config(
        network={"net_arch": [8], "extractor": "object_set", "object_layers": [8, 8]},
        normalize={"observations": False},
    )
    path, start = _saved(tmp_path, cfg)
    _, _, venv, normalizer, model = built(cfg)
    warm_start(model, normalizer, path)
    now = model.policy.state_dict()
    extractor = [k for k in now if k.startswith("features_extractor.")]
    assert extractor
    for key in extractor:
        assert torch.equal(now[key], start[key]), key
    venv.close()


def test_warm_start_names_every_weight_that_does_not_fit(tmp_path):
    path, _ = _saved(tmp_path, config(network={"net_arch": [16, 16, 16]}))
    _, _, venv, normalizer, model = built(config(network={"net_arch": [16, 8]}))
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    with pytest.raises(ModelLoadError) as caught:
        warm_start(model, normalizer, path)
    wrong = "mlp_extractor.policy_net.2.weight, mlp_extractor.policy_net.2.bias, "
    wrong += "mlp_extractor.policy_net.4.weight, mlp_extractor.policy_net.4.bias, action_net.weight"
    assert caught.value.path == path
    assert str(caught.value) == f"{path}: init_from: weights do not fit this run's network: {wrong}"
    assert all(torch.equal(v, before[k]) for k, v in model.policy.state_dict().items())
    venv.close()


def test_warm_start_refusals_name_the_path_and_the_observation_sizes(tmp_path):
    path, _ = _saved(tmp_path, config())
    _, _, venv, normalizer, model = built(config(observation={"encoding": "objects", "objects": 4}))
    with pytest.raises(ModelLoadError) as caught:
        warm_start(model, normalizer, path)
    assert caught.value.path == path
    assert str(caught.value) == f"{path}: init_from: the model observes 16 numbers, this run 12"
    venv.close()


@pytest.mark.parametrize(
    ("saved_normalises", "run_normalises", "problem"),
    [
        (False, True, "init_from: the model has no observation statistics, this run normalises"),
        (True, False, "init_from: the model normalises observations, this run does not"),
        (True, None, "init_from: the model normalises observations, this run does not"),
        (False, False, None),
        (False, None, None),
    ],
)
def test_warm_start_needs_the_same_observation_normalisation(
    tmp_path, saved_normalises, run_normalises, problem
):
    path, start = _saved(tmp_path, config(normalize={"observations": saved_normalises}))
    _, _, venv, normalizer, model = built(config(normalize={"observations": bool(run_normalises)}))
    if run_normalises is None:
        normalizer = None
    if problem is None:
        warm_start(model, normalizer, path)
        assert torch.equal(model.policy.state_dict()["action_net.weight"], start["action_net.weight"])
    else:
        with pytest.raises(ModelLoadError) as caught:
            warm_start(model, normalizer, path)
        assert str(caught.value) == f"{path}: {problem}" and caught.value.path == path
    venv.close()


# --------------------------------------------------------------------------- object-set extractor


def test_object_set_features_ignore_the_order_of_the_objects():
    from gymnasium import spaces

    from baselines.learned.extractors import ObjectSetExtractor

    torch.manual_seed(0)
    extractor = ObjectSetExtractor(spaces.Box(-5, 5, (24,)), objects=6, width=4, hidden=[8, 8])
    rng = np.random.default_rng(1)
    frames = encode_frames(
        np.where(rng.random((4, 360)) < 0.08, rng.uniform(0.3, 2.0, (4, 360)), 0.0).astype(np.float32),
        "objects_range",
        6,
    )
    rows = frames.reshape(4, 6, 4)
    shuffled = rows[:, rng.permutation(6)].reshape(4, 24)
    with torch.no_grad():
        a, b = extractor(torch.as_tensor(frames)), extractor(torch.as_tensor(shuffled))
    torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-6)
    # an absent object (zero row) adds nothing; a present one does
    with torch.no_grad():
        one = torch.zeros(1, 24)
        assert torch.equal(extractor(one), torch.zeros(1, 8))
        one[0, :4] = torch.tensor([1.0, 0.5, 0.0, 0.5])
        assert extractor(one).abs().sum() > 0
    with pytest.raises(ValueError, match="6 objects x 4 numbers"):
        ObjectSetExtractor(spaces.Box(-5, 5, (18,)), objects=6, width=4)


def test_an_object_set_model_saves_and_loads_without_pickles(tmp_path):
    cfg = config(
        network={"net_arch": [8], "extractor": "object_set", "object_layers": [8, 8]},
        normalize={"observations": False},
    )
    resolved, scenario, venv, normalizer, model = built(cfg)
    path = save_model(model, tmp_path / "set.zip", manifest_of(resolved, scenario, 0), normalizer)
    loaded = load_model(path)
    assert loaded.manifest["network"]["extractor"] == {
        "kind": "object_set", "objects": 4, "width": 4, "hidden": [8, 8], "activation": "tanh",
    }  # fmt: skip
    obs = encode_frames(np.full((3, 360), 0.0, np.float32), "objects_range", 4)
    obs[:, :4] = [1.0, 0.4, -0.2, np.hypot(0.4, 0.2)]
    want, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(loaded.predict(obs), np.clip(want, -1, 1))
    venv.close()


def test_object_set_needs_raw_metres_and_objects():
    with pytest.raises(ValueError, match=r"normalize\.observations: false"):
        config(network={"extractor": "object_set"})
    with pytest.raises(ValueError, match=r"object_set needs observation\.encoding"):
        config(
            network={"extractor": "object_set"},
            observation={"encoding": "scan"},
            normalize={"observations": False},
        )


# --------------------------------------------------------------------------- residual joiner


def test_an_untrained_residual_joiner_is_the_thesis_controller(tmp_path):
    from baselines.learned.config import LearnerTrainConfig
    from baselines.learned.residual import ResidualDriver
    from baselines.learned.sb3_backend import SB3Backend
    from formation_env.experiments.learner_eval import ScanPolicyDriver, evaluate
    from formation_env.wrappers import SingleAgentEnv

    cfg = LearnerTrainConfig.model_validate(
        {
            "task": "join_near",
            "task_overrides": ["observation.encoding=objects_range", "max_time=6"],
            "action": {"residual": "thesis", "scale": 0.1},
            "hyperparameters": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
            "network": {"net_arch": [16]},
            "total_timesteps": 64,
        }
    )
    resolved, task = resolve(cfg)
    backend = SB3Backend()
    backend.start(resolved, task, None, seed=0)
    env = SingleAgentEnv(task)
    mine = evaluate(env, ResidualDriver(backend.predict, 0.1), range(3))
    want = evaluate(env, ScanPolicyDriver("thesis"), range(3))
    assert [r.to_dict() for r in mine] == [r.to_dict() for r in want]
    # the exported model acts for the learner as the controller does, in any env
    path = tmp_path / "joiner.zip"
    backend.export(path, manifest_of(resolved, task, 0))
    backend.close()
    scenario = parallel_env("thesis/addition")
    learned = make_policy(f"{path}@learner+thesis", scenario)
    thesis = make_policy("thesis", scenario)
    observations, _ = scenario.reset(seed=1)
    learned.reset(1), thesis.reset(1)
    for _ in range(80):
        a, b = learned.act(observations), thesis.act(observations)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in b)
        observations, *_ = scenario.step(b)


def test_a_residual_learner_needs_one_world_per_env():
    from baselines.learned.config import LearnerTrainConfig

    with pytest.raises(ValueError, match=r"action\.residual"):
        LearnerTrainConfig.model_validate(
            {"task": "join_near", "num_worlds": 4, "action": {"residual": "thesis"}}
        )


def test_the_committed_residual_run_acts_as_controller_plus_its_correction():
    """results/train/formation_residual/model.zip: every command is the thesis
    controller's plus the network's correction times the manifest's 0.05 m/s scale."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "results/train/formation_residual/model.zip"
    env = parallel_env("thesis/basic_4")
    policy, thesis = SB3Policy(path, env), make_policy("thesis", env)
    assert policy.residual == "thesis" and policy.max_speed == 0.05
    observations, _ = env.reset(seed=0)
    policy.reset(0), thesis.reset(0)
    frames = encode_frames(np.stack(list(observations.values())), "objects_range", 6)
    correction = policy.model.predict(frames).astype(np.float64) * 0.05
    mine, base = policy.act(observations), thesis.act(observations)
    for k, agent in enumerate(observations):
        np.testing.assert_allclose(mine[agent], base[agent] + correction[k], rtol=0, atol=1e-6)
    assert np.abs(correction).max() > 0  # trained: not the controller alone


# --------------------------------------------------------------------------- a state critic (MAPPO-style)

#: A network with the centralised critic (``network.critic: state``).
STATE_NET = {"net_arch": [16, 16], "log_std_init": -3.0, "critic": "state"}


def test_the_state_of_each_slot_is_seen_from_the_rows_robot_in_its_body_frame():
    # slot 0 at the origin facing +x; slot 1 at (1, 0) facing +y, moving at (0.1, 0) m/s;
    # slot 2 idle. From slot 1 (facing +y), slot 0 lies 1 m to its left: body (0, +1); its own
    # velocity (0.1, 0) world is (0, -0.1) in its body frame (to its right).
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    velocities = np.array([[0.0, 0.0], [0.1, 0.0], [9.0, 9.0]])
    headings = np.array([0.0, math.pi / 2, 0.0])
    rows = critic_state(positions, velocities, headings, np.array([True, True, False])).reshape(3, 3, 5)
    np.testing.assert_allclose(rows[0, 1], [1, 1.0, 0.0, 0.1, 0.0], atol=1e-7)  # slot 1 seen from 0
    np.testing.assert_allclose(rows[1, 0], [1, 0.0, 1.0, 0.0, 0.0], atol=1e-7)  # slot 0 seen from 1
    np.testing.assert_allclose(rows[1, 1], [1, 0.0, 0.0, 0.0, -0.1], atol=1e-7)  # itself
    np.testing.assert_array_equal(rows[2], 0.0)  # an idle slot's row
    np.testing.assert_array_equal(rows[:, 2], 0.0)  # and its column


def test_the_training_rows_carry_the_envs_own_state_of_their_world():
    resolved, scenario = resolve(config(network=STATE_NET))
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=0)
    rows_env = backend.venv.venv
    vector = rows_env.venv.vector
    k = rows_env.venv.num_slots
    local = rows_env.observation_space.shape[0] - CRITIC_WIDTH * k
    obs = rows_env.reset()
    checked = 0
    for _ in range(30):
        for w, env in enumerate(vector.worlds):
            state = env.state().reshape(-1, 5)  # [present, x, y, vx, vy] per possible agent, world frame
            index = {a: i for i, a in enumerate(env.possible_agents)}
            slots = vector.slot_agents(w)
            for s, name in enumerate(slots):
                row = obs[w * k + s, local:].reshape(k, 5)
                if name is None:
                    np.testing.assert_array_equal(row, 0.0)
                    continue
                me = state[index[name]]
                for j, other in enumerate(slots):
                    if other is None:
                        np.testing.assert_array_equal(row[j], 0.0)
                        continue
                    them = state[index[other]]
                    # the tiny churn's robots face +x: body frame = world frame
                    want = [1.0, them[1] - me[1], them[2] - me[2], them[3], them[4]]
                    np.testing.assert_allclose(row[j], want, atol=1e-5)
                    checked += 1
        obs = rows_env.step(np.zeros((rows_env.num_envs, 2), np.float32))[0]
    backend.close()
    assert checked > 100


def test_the_actor_never_reads_the_state_and_the_critic_does():
    resolved, scenario = resolve(config(network=STATE_NET))
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=0)
    policy = backend.model.policy
    assert isinstance(policy, CentralCriticPolicy)
    size = policy.observation_space.shape[0]
    rng = np.random.default_rng(1)
    obs = torch.as_tensor(rng.normal(0, 1, (32, size)).astype(np.float32))
    other = obs.clone()
    other[:, policy.actor_size :] = torch.as_tensor(
        rng.normal(0, 1, (32, size - policy.actor_size)).astype(np.float32)
    )
    with torch.no_grad():
        torch.testing.assert_close(
            policy.get_distribution(obs).distribution.mean, policy.get_distribution(other).distribution.mean
        )
        assert not torch.allclose(policy.predict_values(obs), policy.predict_values(other))
    backend.close()


def test_a_warm_started_state_critic_acts_as_its_start_and_exports_the_actor_alone(tmp_path):
    from baselines.pretrained import MODELS

    start = MODELS["formation_dagger"]
    resolved, scenario = resolve(
        config(
            init_from=str(start),
            observation={"encoding": "objects_range", "objects": 6},
            network={"net_arch": [256, 256], "critic": "state"},
            normalize={"observations": True, "rewards": False},
        )
    )
    backend = SB3Backend()
    backend.start(resolved, scenario, None, seed=3)
    cloned = load_model(start)
    rng = np.random.default_rng(0)
    obs = rng.normal(0.0, 1.0, (64, cloned.observation_size)).astype(np.float32)
    np.testing.assert_array_equal(backend.predict(obs), cloned.predict(obs))
    path = tmp_path / "model.zip"
    backend.export(path, manifest_of(resolved, scenario, 0))
    exported = load_model(path)
    assert exported.observation_size == cloned.observation_size  # the actor's observation only
    np.testing.assert_array_equal(exported.predict(obs), cloned.predict(obs))
    backend.close()


@pytest.mark.parametrize(
    ("model", "fields"),
    [
        (LearnerTrainConfig, {"task": "join_near", "network": {"critic": "state"}}),
        (
            FormationTrainConfig,
            {
                "task": "formation",
                "observation": {"encoding": "objects_range"},
                "normalize": {"observations": False},
                "network": {"critic": "state", "extractor": "object_set"},
            },
        ),
    ],
)
def test_a_state_critic_where_it_cannot_go_names_the_field(model, fields):
    with pytest.raises((ConfigError, ValueError), match=r"network\.critic"):
        model.model_validate(fields)
