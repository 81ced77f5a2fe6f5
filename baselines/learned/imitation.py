"""Imitation for the learned policies: behaviour cloning with DAgger, and warm starts from a
trained model.

Why a module of our own: the ``imitation`` package (1.0.1) pins gymnasium ~0.29 and
stable-baselines3 ~2.2, older than this project's; what is needed here is small enough to
own, and the labellers are this project's: the thesis controller, which already acts on every
(world, slot) of the training worlds in one compiled call, its gradient law without the
dead-zone memory (:class:`GradientLawLabeller`), and the privileged slot and gap teachers of
the learner tasks (:mod:`formation_env.scenario.tasks.teacher`).

:class:`Dagger` runs the ``imitation`` section of a train config
(:class:`~baselines.learned.config.ImitationConfig`) on the training env itself (task
``formation``: :class:`~baselines.learned.envs.EncodedRows` under ``VecNormalize``, labelled by
:class:`RowsLabeller` or :class:`GradientLawLabeller`; a learner task: its vector env of
:class:`~formation_env.wrappers.SingleAgentEnv`, labelled by :class:`EnvLabeller`):

1. round ``r`` steps the envs until ``samples_per_round`` rows that held a robot were seen;
   every row acts with the expert's action with probability ``beta ** r`` (drawn per row
   and step from the run's generator) and with the current policy's deterministic action
   otherwise, so round 0 is plain behaviour cloning and later rounds visit the states the
   policy itself reaches;
2. every visited active row is labelled with the expert's action in normalised units
   (``command / scale``, clipped to ``[-1, 1]``), and stored with its raw (unnormalised)
   observation; the data set keeps the newest ``max_samples`` rows;
3. the policy's mean action (SB3's actor: ``mlp_extractor.policy_net`` then ``action_net``,
   on observations normalised by the run's current statistics) is fitted to the labels by
   mean squared error, Adam, ``epochs`` passes of shuffled minibatches. The critic and
   ``log_std`` are left as built.

The rows count as training steps (``model.num_timesteps`` grows by them), so the curve, the
checkpoints and the budget see one clock; PPO continues from the cloned actor with the same
normaliser. The data set is not checkpointed: a run resumed inside the imitation phase starts
its remaining rounds with an empty set (the policy it collects with is the checkpoint's).

:func:`warm_start` copies a trained model's actor and observation statistics into a new
model (``init_from``): at step 0 the new model's deterministic actions equal the loaded
model's bit for bit (``tests/test_imitation.py``). :func:`freeze_actor` is the critic warm-up.
"""

from __future__ import annotations

import contextlib
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.learned.manifest import NORMALIZER_MEMBER, WEIGHTS_MEMBER
from baselines.learned.model_io import ModelLoadError, _read_weights, load_model
from baselines.learned.normalizer import ObservationNormalizer
from formation_env.wrappers.observation import encode_frames

__all__ = [
    "Dagger",
    "EnvLabeller",
    "GradientLawLabeller",
    "RowsLabeller",
    "actor_parameters",
    "freeze_actor",
    "gradient_labeller",
    "gradient_law_parameters",
    "mean_actions",
    "objects_gradient_law",
    "scan_gradient_law",
    "warm_start",
]


def actor_parameters(policy: Any) -> list[torch.nn.Parameter]:
    """The parameters of SB3's ``ActorCriticPolicy`` that shape the mean action (not ``log_std``)."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def mean_actions(policy: Any, observations: torch.Tensor) -> torch.Tensor:
    """The actor's mean action (normalised units, before any clip) of normalised observations."""
    features = policy.extract_features(observations, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


@contextlib.contextmanager
def freeze_actor(policy: Any) -> Iterator[None]:
    """Within the block the actor's parameters and ``log_std`` get no gradient (PPO's update
    then trains the critic only); Adam skips parameters without a gradient."""
    frozen = [*actor_parameters(policy), policy.log_std]
    before = [p.requires_grad for p in frozen]
    for p in frozen:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in zip(frozen, before, strict=True):
            p.requires_grad_(flag)


def warm_start(model: Any, normalizer: Any, path: str | Path) -> None:
    """Load the actor (and the observation statistics) of the model file at ``path`` into
    ``model`` (and ``normalizer``), read without unpickling (as :func:`~baselines.learned.model_io.load_model`).
    With a state critic (``network.critic: state``) the model file's observation is the
    actor's share of each row, and the statistics of the critic's share stay as they start.

    Raises:
        ModelLoadError: the file is not a usable model, or its observation size differs.
    """
    loaded = load_model(path)  # every check of a model file, and the manifest
    size = int(
        getattr(model.policy, "actor_size", model.observation_space.shape[0])
    )  # a state critic's actor
    if loaded.observation_size != size:
        raise ModelLoadError(
            loaded.path, f"init_from: the model observes {loaded.observation_size} numbers, this run {size}"
        )
    with zipfile.ZipFile(loaded.path) as archive:
        state = _read_weights(loaded.path, archive.read(WEIGHTS_MEMBER))
        stats = archive.read(NORMALIZER_MEMBER) if NORMALIZER_MEMBER in archive.namelist() else None
    prefixes = ("mlp_extractor.policy_net.", "action_net.", "pi_features_extractor.", "features_extractor.")
    actor = {k: v for k, v in state.items() if k.startswith(prefixes)}
    own = model.policy.state_dict()
    wrong = [k for k, v in actor.items() if k not in own or own[k].shape != v.shape]
    if wrong:
        raise ModelLoadError(
            loaded.path, f"init_from: weights do not fit this run's network: {', '.join(wrong)}"
        )
    model.policy.load_state_dict({**own, **actor})
    if normalizer is not None and getattr(normalizer, "norm_obs", False):
        if stats is None:
            raise ModelLoadError(
                loaded.path, "init_from: the model has no observation statistics, this run normalises"
            )
        restored = ObservationNormalizer.from_bytes(stats, size)
        mean, var = (
            np.array(normalizer.obs_rms.mean, np.float64),
            np.array(normalizer.obs_rms.var, np.float64),
        )
        mean[:size], var[:size] = (
            restored.mean,
            restored.var,
        )  # a state critic's part keeps its fresh statistics
        normalizer.obs_rms.mean, normalizer.obs_rms.var = mean, var
        normalizer.obs_rms.count = restored.count
    elif stats is not None:
        raise ModelLoadError(loaded.path, "init_from: the model normalises observations, this run does not")


class RowsLabeller:
    """Labels of task ``formation``: the thesis controller's command on every row's scan (one
    compiled call over the rows), in normalised units (``command / scale``, clipped to
    ``[-1, 1]``); the active mask is the rows that hold a robot.

    Args:
        rows: the :class:`~baselines.learned.envs.EncodedRows` of the training env.
        expert: a thesis controller with ``act_batch`` (its own instance).
        scale: m/s of a normalised action of 1.
    """

    def __init__(self, rows: Any, expert: Any, scale: float) -> None:
        self.rows, self.expert, self.scale = rows, expert, float(scale)

    def __call__(self) -> tuple[np.ndarray, np.ndarray]:
        """``(labels (B, 2) float32, active (B,) bool)`` of the rows as they stand."""
        commands = self.rows.commands_of(self.expert)
        labels = np.clip(commands / np.float32(self.scale), -1.0, 1.0).astype(np.float32)
        return labels, self.rows.venv.active.copy()


def objects_gradient_law(
    objects: np.ndarray, distance: float, gain: float, cutoff: float, v_max: float
) -> np.ndarray:
    """The thesis's gradient law on encoded objects, memoryless (no dead zone).

    ``u = gain * sum_k (r_k - distance) * (x_k, y_k) / r_k`` over the present objects with
    ``r_k < cutoff``, then saturated to a norm of at most ``v_max``.

    Args:
        objects: ``(B, K, 4)`` rows of the ``objects_range`` encoding: ``present`` (0/1),
            ``x``, ``y`` (robot frame, m) and ``r`` (range, m) of each object.
        distance: the desired reading ``d``, m.
        gain: ``c``, 1/s.
        cutoff: objects at or beyond this range are not neighbours, m.
        v_max: saturation, m/s.

    Returns:
        ``(B, 2)`` float32 commands, m/s, robot frame.
    """
    present, x, y, r = (objects[..., i].astype(np.float64) for i in range(4))
    weight = present * (r < cutoff)
    unit = 1.0 / np.maximum(r, 1e-9)
    error = weight * (r - distance) * unit
    u = gain * np.stack([(error * x).sum(-1), (error * y).sum(-1)], -1)
    norm = np.hypot(u[:, 0], u[:, 1])[:, None]
    u = np.where(norm > v_max, u * (v_max / np.maximum(norm, 1e-12)), u)
    return u.astype(np.float32)


def scan_gradient_law(
    scans: np.ndarray,
    objects: int,
    no_return: float,
    distance: float,
    gain: float,
    cutoff: float,
    v_max: float,
) -> np.ndarray:
    """:func:`objects_gradient_law` on ``(n, rays)`` scans (m), each encoded as
    ``objects_range`` with its ``objects`` nearest objects: ``(n, 2)`` float32 commands, m/s,
    robot frame (zeros for an all-no-return scan)."""
    frames = encode_frames(scans, "objects_range", objects, no_return)
    return objects_gradient_law(
        frames.reshape(len(scans), objects, 4), distance=distance, gain=gain, cutoff=cutoff, v_max=v_max
    )


class GradientLawLabeller:
    """Labels of task ``formation`` from :func:`objects_gradient_law` on every row's scan,
    encoded as ``objects_range`` (``objects`` nearest), in normalised units (``u / scale``,
    clipped to ``[-1, 1]``); the active mask is the rows that hold a robot.

    Unlike the thesis controller's commands, these are a function of what the robot observes:
    the controller's anti-shake rule also reads the robot's last two commands, which the shared
    policy does not observe (``docs/starting-right.md``). Pair it with ``action.dead_zone``
    for the dead zone itself.

    Args:
        rows: the :class:`~baselines.learned.envs.EncodedRows` of the training env.
        scale: m/s of a normalised action of 1.
        distance, gain, cutoff, v_max: the law's ``d`` (m), ``c`` (1/s), range cutoff (m) and
            saturation (m/s).
        objects: nearest objects the law sees.
    """

    def __init__(
        self, rows: Any, scale: float, distance: float, gain: float, cutoff: float, v_max: float, objects: int
    ) -> None:
        self.rows, self.scale = rows, float(scale)
        self.law = {
            "distance": float(distance),
            "gain": float(gain),
            "cutoff": float(cutoff),
            "v_max": float(v_max),
        }
        self.objects = int(objects)

    def commands(self, scans: np.ndarray) -> np.ndarray:
        """``(n, rays)`` scans (m) -> ``(n, 2)`` float32 commands, m/s (zeros for idle rows)."""
        return scan_gradient_law(scans, self.objects, self.rows.encoder.no_return, **self.law)

    def __call__(self) -> tuple[np.ndarray, np.ndarray]:
        """``(labels (B, 2) float32, active (B,) bool)`` of the rows as they stand."""
        labels = np.clip(self.commands(self.rows.scans) / np.float32(self.scale), -1.0, 1.0)
        return labels.astype(np.float32), self.rows.venv.active.copy()


#: The thesis controller's gain (1/s) and saturation (m/s), the gradient teacher's defaults.
GRADIENT_GAIN, GRADIENT_V_MAX = 0.5, 0.2


def gradient_law_parameters(config: Any, scenario: Any) -> dict[str, float]:
    """The law of ``config``'s gradient teacher on ``scenario``: ``distance`` (the formation's
    ``d``, m), ``gain`` (``imitation.gain`` or 0.5 1/s), ``cutoff`` (``neighbor_range``, m),
    ``v_max`` (0.2 m/s)."""
    gain = config.imitation.gain if config.imitation is not None and config.imitation.gain else GRADIENT_GAIN
    return {
        "distance": float(scenario.formation.distance),
        "gain": float(gain),
        "cutoff": float(scenario.formation.neighbor_range),
        "v_max": GRADIENT_V_MAX,
    }


def gradient_labeller(rows: Any, config: Any, scenario: Any) -> GradientLawLabeller:
    """The :class:`GradientLawLabeller` of a formation config (:func:`gradient_law_parameters`,
    ``observation.objects`` nearest objects)."""
    return GradientLawLabeller(
        rows, config.action_scale(scenario), **gradient_law_parameters(config, scenario),
        objects=config.observation.objects,
    )  # fmt: skip


class EnvLabeller:
    """Labels of a learner task: each env's
    :meth:`~formation_env.wrappers.SingleAgentEnv.teacher_action` (the thesis controller on the
    learner's scan, or a privileged slot / gap teacher), asked through SB3's ``env_method`` so
    that subprocess envs answer too; every env is active.

    Args:
        venv: the SB3 ``VecEnv`` of :class:`~formation_env.wrappers.SingleAgentEnv` envs.
        teacher: ``thesis``, ``slot`` or ``gap``.
        gain: the teacher's gain, 1/s (None: its default).
        speed: the gap teacher's speed, m/s (None: its default).
    """

    def __init__(
        self, venv: Any, teacher: str, gain: float | None = None, speed: float | None = None
    ) -> None:
        self.venv, self.teacher, self.gain, self.speed = venv, teacher, gain, speed

    def __call__(self) -> tuple[np.ndarray, np.ndarray]:
        """``(labels (B, 2) float32, active (B,) bool)`` of the envs as they stand."""
        labels = np.stack(self.venv.env_method("teacher_action", self.teacher, self.gain, self.speed))
        return labels.astype(np.float32), np.ones(len(labels), dtype=bool)


class Dagger:
    """The imitation phase of one run (module docstring).

    Args:
        model: the SB3 PPO/MaskedPPO model (its ``policy`` is fitted).
        venv: the training env as the model sees it (``VecNormalize`` or the timed env).
        labeller: ``() -> (labels, active)`` of the rows as they stand (:class:`RowsLabeller`,
            :class:`EnvLabeller`): normalised expert actions ``(B, 2)`` and which rows count.
        spec: the config's ``imitation`` section.
        seed: seeds the mixing draws and the minibatch order.
        round_index: rounds already done (a resumed run).
    """

    def __init__(
        self,
        model: Any,
        venv: Any,
        labeller: Any,
        spec: Any,
        seed: int,
        round_index: int = 0,
    ) -> None:
        self.model, self.venv, self.labeller, self.spec = model, venv, labeller, spec
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x64616767, round_index]))
        self.round = int(round_index)
        self.observations: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []
        self.losses: list[float] = []
        self._obs: np.ndarray | None = None
        self.optimizer = torch.optim.Adam(actor_parameters(model.policy), lr=spec.learning_rate)

    @property
    def done(self) -> bool:
        """All rounds run."""
        return self.round >= self.spec.rounds

    # ------------------------------------------------------------------ collection
    def _normalise(self, raw: np.ndarray) -> np.ndarray:
        normalizer = getattr(self.venv, "normalize_obs", None)
        return raw if normalizer is None else normalizer(raw)

    def _raw(self, returned: np.ndarray) -> np.ndarray:
        original = getattr(self.venv, "get_original_obs", None)
        return returned if original is None else original()

    def collect(self) -> int:
        """One round's rows (module docstring, step 1-2); returns the rows collected."""
        beta = float(self.spec.beta) ** self.round
        if self._obs is None:
            self._obs = self._raw(self.venv.reset())
        wanted, seen = int(self.spec.samples_per_round), 0
        while seen < wanted:
            raw = self._obs
            labels, active = self.labeller()
            actions = labels
            if beta < 1.0:
                own, _ = self.model.predict(self._normalise(raw), deterministic=True)
                expert = self.rng.random(len(labels)) < beta
                actions = np.where(expert[:, None], labels, np.clip(own, -1.0, 1.0)).astype(np.float32)
            self.observations.append(raw[active].astype(np.float32))
            self.labels.append(labels[active])
            seen += int(active.sum())
            returned, _rewards, _dones, _infos = self.venv.step(actions)
            self._obs = self._raw(returned)
        self._trim()
        return seen

    def _trim(self) -> None:
        total = sum(len(o) for o in self.observations)
        while total > self.spec.max_samples and len(self.observations) > 1:
            total -= len(self.observations.pop(0))
            self.labels.pop(0)

    # ------------------------------------------------------------------ regression
    def fit(self) -> float:
        """Fit the actor to the data set (module docstring, step 3); returns the last epoch's
        mean squared error (normalised units)."""
        obs = self._normalise(np.concatenate(self.observations))
        target = torch.as_tensor(np.concatenate(self.labels))
        inputs = torch.as_tensor(np.asarray(obs, np.float32))
        policy = self.model.policy
        policy.set_training_mode(True)
        batch = int(self.spec.batch_size)
        loss_sum = 0.0
        for _ in range(int(self.spec.epochs)):
            order = torch.as_tensor(self.rng.permutation(len(inputs)))
            loss_sum, count = 0.0, 0
            for start in range(0, len(order), batch):
                index = order[start : start + batch]
                loss = torch.nn.functional.mse_loss(mean_actions(policy, inputs[index]), target[index])
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
                loss_sum += float(loss.detach()) * len(index)
                count += len(index)
            loss_sum /= max(count, 1)
        policy.set_training_mode(False)
        self.losses.append(loss_sum)
        return loss_sum

    def run_round(self) -> int:
        """Collect, fit, count the rows as trained; returns the rows."""
        rows = self.collect()
        self.fit()
        self.model.num_timesteps += rows
        self.round += 1
        return rows

    def held_out_r2(self, raw: np.ndarray, labels: np.ndarray) -> float:
        """R^2 of the actor's mean action against ``labels`` on ``raw`` observations (diagnostic)."""
        with torch.no_grad():
            pred = mean_actions(self.model.policy, torch.as_tensor(self._normalise(raw))).numpy()
        residual = float(((pred - labels) ** 2).sum())
        spread = float(((labels - labels.mean(axis=0)) ** 2).sum())
        return 1.0 - residual / spread if spread > 0 else float("nan")
