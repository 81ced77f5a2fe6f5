"""Run one scenario with a policy and write its results directory atomically.

:func:`run_experiment` is what ``formation-env run`` and :mod:`formation_env.experiments.reproduce`
call: it builds the env and the policy, records one episode
(:func:`~formation_env.experiments.rollout.run_episode`), computes the metrics and writes
``metrics.json``, ``recording.npz``, ``config.yaml``, the figures and the animation into a
temporary sibling of ``out`` that is renamed into place when everything is written, so an
interrupted run leaves either the complete old result or none.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from formation_env.analysis.metrics import compute_metrics
from formation_env.config import ScenarioConfig
from formation_env.env import FormationParallelEnv
from formation_env.experiments.rollout import run_episode
from formation_env.policies import make_policy

__all__ = ["ResultExistsError", "atomic_directory", "run_experiment"]


class ResultExistsError(FileExistsError):
    """A result directory exists and ``force`` was not given.

    Attributes:
        path: the existing directory.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(f"{path} exists; pass force=True to overwrite it")


@contextmanager
def atomic_directory(target: Path, *, force: bool) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``target`` when the block succeeds.

    Raises:
        ResultExistsError: ``target`` exists (and is not empty) and ``force`` is False.
    """
    if target.exists() and any(target.iterdir()) and not force:
        raise ResultExistsError(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
    try:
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


def _write_json(path: Path, payload: Any) -> None:
    path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")


def _progress(
    total_time: float, label: str, enabled: bool
) -> tuple[Callable[[float], None], Callable[[], None]]:
    """(update(time), close()) of a progress bar in simulated seconds, if tqdm is there."""
    if not enabled:
        return (lambda _t: None), (lambda: None)
    try:
        from tqdm import tqdm
    except ImportError:
        return (lambda _t: None), (lambda: None)
    # disable=None: no bar when stderr is not a terminal (logs, CI).
    bar = tqdm(
        total=round(total_time, 1), desc=label, unit="sim s", leave=False, file=sys.stderr, disable=None
    )

    def update(t: float) -> None:
        bar.update(round(min(t, total_time), 1) - bar.n)  # redraws at tqdm's own pace

    return update, bar.close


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
        progress: show a progress bar on stderr.

    Returns:
        The metrics dict (also in ``out/metrics.json``).

    Raises:
        ResultExistsError: ``out`` exists, is not empty and ``force`` is False.
    """
    name = policy or config.policy.name
    if policy_options is None:
        policy_options = dict(config.policy.options) if name == config.policy.name else {}
    env = FormationParallelEnv(config)
    try:
        agent_policy = make_policy(name, env, **policy_options)
    except TypeError as exc:
        raise ValueError(f"policy {name!r}: bad options {policy_options}: {exc}") from None
    with atomic_directory(out, force=force) as tmp:
        update, close = _progress(config.world.max_time, config.name, progress)
        try:
            recording = run_episode(
                env,
                agent_policy,
                seed=seed,
                meta={"policy": name, "policy_options": policy_options},
                on_step=update,
            )
        finally:
            close()
        metrics = compute_metrics(recording)
        metrics["policy"] = {"name": name, "options": policy_options}
        metrics["config"] = config.name
        metrics["reproduces"] = config.reproduces
        recording.save(tmp / "recording.npz")
        (tmp / "config.yaml").write_text(config.to_yaml())
        _write_json(tmp / "metrics.json", metrics)
        from formation_env.viz.plots import plot_all  # matplotlib: the optional 'render' extra

        plot_all(recording, tmp)
        if animate:
            from formation_env.viz.animation import write_animation, write_mp4  # pygame, optional

            write_animation(recording, tmp / "animation.gif")
            write_mp4(recording, tmp / "animation.mp4")  # skipped (None) without ffmpeg
    return metrics
