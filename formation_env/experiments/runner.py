"""Run one scenario with a policy and write its results directory atomically.

:func:`run_experiment` is what ``formation-env run`` and :mod:`formation_env.experiments.reproduce`
call: it builds the env and the policy, records one episode
(:func:`~formation_env.experiments.rollout.run_episode`), computes the metrics and writes
``metrics.json``, ``recording.npz``, ``config.yaml``, the figures and the animation into a
temporary sibling of ``out`` that is renamed into place when everything is written, so an
interrupted run leaves either the complete old result or none.

An ``out`` that cannot be written (part of its path is a regular file, permission denied)
raises :class:`~formation_env.util.atomic.WriteError` before the episode runs. The result
directory and its files get the permissions of the process's umask (``drwxr-xr-x`` and
``rw-r--r--`` under umask 022), like any directory made with ``mkdir``. Progress (the
simulation, then each file) is drawn by :class:`~formation_env.experiments.progress.RunProgress`.

Every result also holds ``key.json``: the :class:`~formation_env.experiments.keys.ResultKey`
of its inputs (resolved config, policy and options, seed, code version). A result is
**complete** when its ``metrics.json`` reads, and **up to date** when its stored key equals
the key of the inputs at hand (:func:`existing_result`); an existing ``out`` is never
overwritten without ``force``, and :class:`ResultExistsError` says whether it is up to date.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

from formation_env.analysis.metrics import compute_metrics
from formation_env.analysis.recording import Recording
from formation_env.config import ScenarioConfig
from formation_env.env import FormationParallelEnv
from formation_env.experiments.keys import KeyStatus, ResultKey, key_status, result_key, write_key
from formation_env.experiments.progress import RunProgress
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy
from formation_env.util.atomic import WriteError, make_directories, new_directory_mode, write_error

__all__ = [
    "ResultExistsError",
    "atomic_directory",
    "existing_result",
    "experiment_key",
    "resolve_policy",
    "run_experiment",
]

#: The reason :func:`existing_result` gives for a directory without a readable metrics.json.
_INCOMPLETE = "no complete result"


class ResultExistsError(FileExistsError):
    """A result directory exists and ``force`` was not given.

    Attributes:
        path: the existing directory.
        status: how its result relates to the inputs of the refused run (None: not checked).
    """

    def __init__(self, path: Path, status: KeyStatus | None = None) -> None:
        self.path = path
        self.status = status
        super().__init__(f"{path} exists{self.state}; pass force=True to overwrite it")

    @property
    def state(self) -> str:
        """``" and is up to date (...)"``, ``" and is out of date: <reason>"`` or ``""``."""
        if self.status is None:
            return ""
        if self.status.up_to_date:
            return " and is up to date (same config, policy, seed and code)"
        if self.status.reason == _INCOMPLETE:
            return f" but holds {_INCOMPLETE}"
        return f" and is out of date: {self.status.reason}"


@contextmanager
def atomic_directory(target: Path, *, force: bool) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``target`` when the block succeeds.

    The new directory's permissions are ``0o777 & ~umask``.

    Raises:
        ResultExistsError: ``target`` exists (and is not empty) and ``force`` is False.
        WriteError: ``target`` is an existing file, or it cannot be created (a part of its
            path is a regular file, permission denied, ...).
    """
    if target.exists() and not target.is_dir():
        raise WriteError(target, "it exists and is not a directory")
    if target.exists() and any(target.iterdir()) and not force:
        raise ResultExistsError(target)
    make_directories(target.parent, target)
    try:
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
    except OSError as exc:
        raise write_error(exc, target, target.parent) from None
    try:
        os.chmod(tmp, new_directory_mode())  # mkdtemp makes it private (0o700)
        yield tmp
        old = None
        if target.exists():
            old = target.parent / f".{target.name}.old-{os.getpid()}"
            os.replace(target, old)
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def resolve_policy(
    config: ScenarioConfig, policy: str | None, policy_options: dict[str, Any] | None
) -> tuple[str, dict[str, Any]]:
    """The policy name and options a run uses (see :func:`run_experiment`'s arguments)."""
    name = policy or config.policy.name
    if policy_options is None:
        policy_options = dict(config.policy.options) if name == config.policy.name else {}
    return name, dict(policy_options)


def experiment_key(
    config: ScenarioConfig,
    *,
    policy: str | None = None,
    policy_options: dict[str, Any] | None = None,
    seed: int | None = None,
) -> ResultKey:
    """The input key of :func:`run_experiment` with these arguments (nothing is run)."""
    name, options = resolve_policy(config, policy, policy_options)
    return result_key(config, name, options, seed)


def existing_result(out: Path, key: ResultKey) -> tuple[dict[str, Any] | None, KeyStatus]:
    """The metrics of the complete result in ``out`` (None: none) and whether it matches ``key``."""
    try:
        metrics = json.loads((out / "metrics.json").read_text())
    except (OSError, ValueError):
        return None, KeyStatus(False, _INCOMPLETE)
    return metrics, key_status(out, key)


def _write_json(path: Path, payload: Any) -> None:
    path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")


def _write_files(
    recording: Recording,
    config: ScenarioConfig,
    metrics: dict[str, Any],
    directory: Path,
    animate: bool,
    bars: RunProgress,
    key: ResultKey,
) -> None:
    """Write the recording, the resolved config, the metrics, the input ``key``, the figures and
    (``animate``) the replays into ``directory``, one file at a time on the progress bar."""
    from formation_env.viz.plots import FIGURE_FILES, plot_all  # matplotlib: the optional 'render' extra

    files: list[tuple[str, Callable[[], Any]]] = [
        ("recording.npz", partial(recording.save, directory / "recording.npz")),
        ("config.yaml", partial((directory / "config.yaml").write_text, config.to_yaml())),
        ("metrics.json", partial(_write_json, directory / "metrics.json", metrics)),
        ("key.json", partial(write_key, directory, key)),
    ]
    files += [
        (name, partial(plot_all, recording, directory, only=[key])) for key, name in FIGURE_FILES.items()
    ]
    if animate:
        from formation_env.viz.animation import write_animation, write_mp4  # pygame, optional

        files.append(("animation.gif", partial(write_animation, recording, directory / "animation.gif")))
        # animation.mp4 is skipped (None) without ffmpeg.
        files.append(("animation.mp4", partial(write_mp4, recording, directory / "animation.mp4")))
    bars.start_files(len(files))
    for name, write in files:
        with bars.writing(name):
            write()


def run_experiment(
    config: ScenarioConfig,
    out: Path,
    *,
    policy: str | None = None,
    policy_options: dict[str, Any] | None = None,
    seed: int | None = None,
    force: bool = False,
    animate: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Run one scenario with a policy and write everything into ``out`` atomically.

    Args:
        config: the scenario.
        out: result directory.
        policy: registered policy name or model path; None = the scenario's own policy.
        policy_options: keyword arguments of the policy; None = the scenario's options when
            the policy is the scenario's, else none.
        seed: episode seed; None = the scenario's seed.
        force: overwrite an existing ``out``.
        animate: also write the replays ``animation.gif`` and (with ffmpeg) ``animation.mp4``.
        progress: show progress bars on stderr (the simulation, then each file; only when
            stderr is a terminal).

    Returns:
        The metrics dict (also in ``out/metrics.json``; the input key is in ``out/key.json``).

    Raises:
        ResultExistsError: ``out`` exists, is not empty and ``force`` is False (its
            ``status`` says whether the result there is up to date with these inputs).
        WriteError: ``out`` cannot be written (raised before the episode runs).
    """
    name, policy_options = resolve_policy(config, policy, policy_options)
    env = FormationParallelEnv(config)
    try:
        agent_policy = make_policy(name, env, **policy_options)
    except TypeError as exc:
        raise ValueError(f"policy {name!r}: bad options {policy_options}: {exc}") from None
    key = result_key(config, name, policy_options, seed)
    if not force and out.exists() and any(out.iterdir()):
        raise ResultExistsError(out, existing_result(out, key)[1])
    with atomic_directory(out, force=force) as tmp:
        bars = RunProgress(config.name, config.world.max_time, enabled=progress)
        try:
            recording = run_episode(
                env,
                agent_policy,
                seed=seed,
                meta={"policy": name, "policy_options": policy_options},
                on_step=bars.simulated,
            )
            metrics = compute_metrics(recording)
            metrics["policy"] = {"name": name, "options": policy_options}
            metrics["config"] = config.name
            metrics["reproduces"] = config.reproduces
            _write_files(recording, config, metrics, tmp, animate, bars, key)
        finally:
            bars.close()
    return metrics
