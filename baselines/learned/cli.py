"""Command line of the trainer: ``python train.py``.

::

    python train.py --config configs/train/join_near.yaml [--out runs/join_near]
                    [--total-timesteps N] [--seed S] [--set KEY=VALUE ...]
                    [--resume | --force] [--quiet]
                    [--backend sb3|rllib] [--address ADDR] [--num-env-runners N]

``--set KEY=VALUE`` overrides a train config field (``--set hyperparameters.n_steps=1024``);
``--set task.KEY=VALUE`` a field of the task (``--set task.max_time=30``), appended to the
config's ``task_overrides``. ``--total-timesteps`` and ``--seed`` are shorthands for
``--set total_timesteps=N`` and ``--set seed=S``. ``--out`` defaults to ``runs/<config name>``.
``--resume`` continues the run in ``--out`` from its newest checkpoint; without ``--config``
it takes the run's own ``config.yaml`` (``--total-timesteps`` may raise the budget).
``--force`` replaces the run in ``--out``. What is written: :mod:`baselines.learned.trainer`.

``--backend rllib`` (the ``ray`` extra) trains task ``formation`` (one shared policy,
``configs/train/formation.yaml``) with RLlib's PPO on Ray instead of SB3
(:mod:`baselines.learned.rllib_trainer`): on a local Ray instance sized to this machine, or,
with ``--address HOST:PORT``, on a running cluster (``ray start --head`` on its head), sampling
on ``--num-env-runners N`` Ray actors (default 0: the driver samples). The learner tasks
(``join_near``, ...) train with ``--backend sb3`` only.

Exit status: 0 done (one summary line on stdout); 2 a bad request (one line on stderr per
problem, nothing written: a bad or unknown config, a bad ``--set``, bad hyperparameters, an
``--out`` that holds another run, ``--resume`` without a checkpoint, an ``--address`` where no
Ray cluster listens, a task or setting ``--backend rllib`` does not take); 130 / 143 stopped by
SIGINT / SIGTERM after writing a checkpoint (stderr says where, and how to resume).
"""

from __future__ import annotations

import argparse
import importlib.util
import shlex
import sys
from pathlib import Path
from typing import Any, NoReturn

from baselines.learned.config import TrainConfig, load_train_config
from baselines.learned.formation import is_formation_config, load_formation_config, train_formation
from baselines.learned.ray_session import RayAddressError
from baselines.learned.rllib_trainer import RLlibRequestError, train_formation_rllib
from baselines.learned.rundir import RunDirError
from baselines.learned.trainer import TrainingInterrupted, train
from formation_env.config import ConfigError
from formation_env.util.atomic import WriteError

__all__ = ["PROG", "build_parser", "main", "split_sets"]

PROG = "train.py"
#: Training backends of ``--backend``.
BACKENDS = ("sb3", "rllib")

#: How config problems name their origins: overrides come from ``--set``.
_ORIGIN_LABELS = {"override": "--set"}


class CliError(Exception):
    """A request the CLI refuses (one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors take one line (no usage dump), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``train.py`` (every option has a help text)."""
    parser = _Parser(prog=PROG, description="Train a learner policy on a learner task (PPO or SAC).")
    parser.add_argument("--config", help="train config: path or name under configs/train/ (e.g. join_near)")
    parser.add_argument("--out", help="run directory (default: runs/<config name>)")
    parser.add_argument("--total-timesteps", type=int, metavar="N", help="env steps to train in total")
    parser.add_argument("--seed", type=int, metavar="S", help="seed of the run")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a train config field (value as YAML); task.KEY=VALUE overrides the task; repeatable",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its newest checkpoint"
    )
    mode.add_argument("--force", action="store_true", help="replace the run in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no per-evaluation lines")
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="sb3",
        help="sb3 (default) or rllib: RLlib's PPO on Ray (task formation, the ray extra)",
    )
    parser.add_argument(
        "--address",
        metavar="ADDR",
        help="rllib: join the Ray cluster at HOST:PORT (ray start --head); default a local instance",
    )
    parser.add_argument(
        "--num-env-runners",
        type=int,
        metavar="N",
        help="rllib: sampling actors (default 0: the driver samples)",
    )
    return parser


def split_sets(sets: list[str]) -> tuple[list[str], list[str]]:
    """``--set`` values as ``(train config overrides, task overrides)``: ``task.KEY=VALUE``
    becomes the task override ``KEY=VALUE``.

    >>> split_sets(["seed=3", "task.max_time=30"])
    (['seed=3'], ['max_time=30'])
    """
    train_sets, task_sets = [], []
    for text in sets:
        key = text.split("=", 1)[0].strip()
        if key.startswith("task.") and "=" in text:
            task_sets.append(text.strip()[len("task.") :])
        else:
            train_sets.append(text)
    return train_sets, task_sets


def _load(args: argparse.Namespace) -> TrainConfig:
    train_sets, task_sets = split_sets(args.set)
    if args.total_timesteps is not None:
        train_sets.append(f"total_timesteps={args.total_timesteps}")
    if args.seed is not None:
        train_sets.append(f"seed={args.seed}")
    source: str | Path | None = args.config
    if source is None:
        if not (args.resume and args.out):
            raise CliError("--config is required (only --resume --out DIR can take the run's own config)")
        source = Path(args.out) / "config.yaml"
        if not source.is_file():
            raise CliError(f"--resume: {args.out} holds no run to resume (no config.yaml)")
    config = load_train_config(source, train_sets)
    if task_sets:
        config = config.model_copy(update={"task_overrides": [*config.task_overrides, *task_sets]})
    return config


def _error_lines(exc: BaseException) -> list[str]:
    if isinstance(exc, ConfigError):
        return exc.format(_ORIGIN_LABELS).splitlines()
    if isinstance(exc, WriteError):
        return [f"--out: {exc}"]
    return [str(exc).replace("\n", "; ")]


def _main_formation(args: argparse.Namespace, source: Any, command: str) -> int:
    """``train.py`` for task ``formation`` (:mod:`baselines.learned.formation`)."""
    sets = list(args.set)
    if args.total_timesteps is not None:
        sets.append(f"total_timesteps={args.total_timesteps}")
    if args.seed is not None:
        sets.append(f"seed={args.seed}")
    config = load_formation_config(source, sets)
    out = Path(args.out) if args.out else Path("runs") / config.name
    if args.backend == "rllib":
        return _main_rllib(args, config, out, command)
    if args.resume and (out / "rllib.json").is_file():
        raise CliError(f"--resume: {out} was trained with --backend rllib; resume it with --backend rllib")
    try:
        report = train_formation(
            config,
            out,
            resume=args.resume,
            force=args.force,
            command=command,
            echo=None if args.quiet else print,
        )
    except FileExistsError as exc:
        raise CliError(str(exc)) from None
    if report.get("interrupted"):
        return 130
    print(f"{PROG}: formation: {report['timesteps']} rows in {report['wall_s']:.0f} s; {out / 'eval.json'}")
    return 0


def _main_rllib(args: argparse.Namespace, config: Any, out: Path, command: str) -> int:
    """``train.py --backend rllib`` (:mod:`baselines.learned.rllib_trainer`)."""
    if importlib.util.find_spec("ray") is None:  # pragma: no cover - the ray extra is missing
        raise CliError("--backend rllib needs the ray extra: pip install -e '.[ray]'")
    report = train_formation_rllib(
        config,
        out,
        resume=args.resume,
        force=args.force,
        address=args.address,
        num_env_runners=args.num_env_runners or 0,
        command=command,
        echo=None if args.quiet else print,
        quiet=args.quiet,
    )
    if report.get("interrupted"):
        return int(report.get("exit_status", 130))
    print(
        f"{PROG}: formation (rllib): {report['timesteps']} rows ({report['env_steps']} env steps, "
        f"{report['agent_steps']} agent steps) in {report['wall_s']:.0f} s; {out / 'eval.json'}"
    )
    return 0


def _check_backend(args: argparse.Namespace, formation: bool) -> None:
    """Refuse rllib-only options without ``--backend rllib`` and tasks rllib does not train."""
    if args.backend != "rllib":
        for option, value in (("--address", args.address), ("--num-env-runners", args.num_env_runners)):
            if value is not None:
                raise CliError(f"{option} needs --backend rllib")
    elif not formation:
        raise CliError(
            "--backend rllib trains task formation only (one shared policy, e.g. "
            "configs/train/formation.yaml); train the learner tasks with --backend sb3"
        )


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (module docstring)."""
    args = build_parser().parse_args(argv)
    command = shlex.join(["python", PROG, *(sys.argv[1:] if argv is None else argv)])
    try:
        source = (
            args.config if args.config is not None else (Path(args.out) / "config.yaml" if args.out else None)
        )
        formation = source is not None and is_formation_config(source)
        _check_backend(args, formation)
        if formation:
            return _main_formation(args, source, command)
        config = _load(args)
        out = Path(args.out) if args.out else Path("runs") / config.name
        result = train(
            config,
            out,
            resume=args.resume,
            force=args.force,
            progress=False if args.quiet else None,
            command=command,
            echo=None if args.quiet else print,
        )
    except TrainingInterrupted as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return exc.exit_status
    except (CliError, ConfigError, RunDirError, WriteError, RayAddressError, RLlibRequestError) as exc:
        first, *rest = _error_lines(exc)
        print(f"{PROG}: error: {first}", file=sys.stderr)
        for line in rest:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted again; the checkpoints written so far are kept", file=sys.stderr)
        return 130
    print(result.summary_line())
    return 0
