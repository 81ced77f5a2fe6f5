"""Command line of training: ``formation-env train`` (and ``python train.py``, the same).

::

    formation-env train --config configs/train/join_near.yaml [--out runs/join_near]
                        [--total-timesteps N] [--seed S] [--eval-episodes N] [--set KEY=VALUE ...]
                        [--resume | --force] [--quiet]
                        [--backend sb3|rllib] [--address ADDR] [--num-env-runners N] [--num-cpus N]
                        [--resources NAME=AMOUNT[,...]]

``--set KEY=VALUE`` overrides a train config field (``--set hyperparameters.n_steps=1024``);
``--set task.KEY=VALUE`` a field of a learner task (appended to ``task_overrides``).
``--total-timesteps`` and ``--seed`` are shorthands for ``--set total_timesteps=N`` and
``--set seed=S``, ``--eval-episodes N`` for ``--set evaluation.test_seeds=[A,A+N]`` (``A`` the
config's first test seed): the episodes of the final report, where a short run spends most of
its time; a problem with one of their values names the option, not ``--set``. PPO trains in
whole rollouts, so ``total_timesteps`` is rounded up to them, and the run says so first.
``--out`` defaults to ``runs/<config name>``. ``--resume`` continues the run
in ``--out`` from its newest checkpoint; without ``--config`` it takes the run's own
``config.yaml``. ``--force`` replaces the run in ``--out`` (never a folder holding no run).
What is written: :mod:`baselines.learned.pipeline`.

``--backend sb3`` (default) trains every task kind; ``--backend rllib`` (the ``ray`` extra)
trains task ``formation`` with RLlib's PPO on a local Ray instance or, with ``--address``,
a running cluster, sampling on ``--num-env-runners N`` actors (``--num-cpus N`` sizes the
local instance; ``--resources NAME=AMOUNT`` puts the actors on nodes that have that custom Ray
resource)
(:mod:`baselines.learned.rllib_backend`).

Exit status: 0 done (one summary line on stdout); 2 a bad request, found before any env is
built (one line on stderr per problem, nothing written); 130 / 143 stopped by SIGINT /
SIGTERM after writing a checkpoint (stderr says where, and how to resume, with ``--quiet``
too).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import NoReturn

from baselines.learned.checkpoints import CheckpointLoadError
from baselines.learned.config import FORMATION, TrainConfig, load_train_config
from baselines.learned.pipeline import TrainingInterrupted, run_training
from baselines.learned.rundir import RunDirError
from formation_env.config import ConfigError
from formation_env.config.errors import Origin, cli_error_lines
from formation_env.integrations.ray_session import RayUnavailable, parse_resources
from formation_env.util.atomic import WriteError

__all__ = ["build_parser", "main", "split_sets", "train_command"]

BACKENDS = ("sb3", "rllib")


class CliError(Exception):
    """A request the CLI refuses (one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """Errors in one line (no usage dump), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


_EPILOG = """\
time: a run trains --total-timesteps rounded up to whole rollouts (PPO: n_steps x n_envs
steps; the run prints the rounding). It judges the policy on the validation seeds every
evaluation.every steps and, at the end, on --eval-episodes test episodes beside the
comparison controllers (join_near: 50, the longest part of a short run). A quick trial:
  --total-timesteps 4096 --eval-episodes 5 --set evaluation.every=100000
  --set "evaluation.validation_seeds=[10000, 10003]"
"""


def build_parser(prog: str = "train.py") -> argparse.ArgumentParser:
    """The parser of ``formation-env train`` (every option has a help text)."""
    parser = _Parser(
        prog=prog,
        description="Train a policy: a learner task or the shared formation policy.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", help="train config: path or name under configs/train/ (e.g. join_near)")
    parser.add_argument("--out", help="run directory (default: runs/<config name>)")
    parser.add_argument(
        "--total-timesteps", type=int, metavar="N",
        help="steps to train in total (rounded up to whole rollouts)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, metavar="S", help="seed of the run")
    parser.add_argument(
        "--eval-episodes", type=int, metavar="N",
        help="test episodes of the final evaluation (evaluation.test_seeds [A, A+N)); fewer is faster",
    )  # fmt: skip
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a train config field (value as YAML); task.KEY=VALUE overrides the task; repeatable",
    )  # fmt: skip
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
        help="sb3 (default) or rllib (task formation, the ray extra)",
    )
    parser.add_argument(
        "--address", metavar="ADDR", help="rllib: join the Ray cluster at HOST:PORT; default a local instance"
    )
    parser.add_argument(
        "--num-env-runners",
        type=int,
        metavar="N",
        help="rllib: sampling actors (default 0: the driver samples)",
    )
    parser.add_argument(
        "--resources",
        metavar="NAME=AMOUNT[,...]",
        help="rllib: custom Ray resources each env runner needs, so runners start only on nodes "
        "started with them (ray start --resources '{\"sim\": 2}'); needs --num-env-runners >= 1",
    )
    parser.add_argument(
        "--num-cpus",
        type=int,
        metavar="N",
        help="rllib: CPUs of the local Ray instance (default: the core count)",
    )
    return parser


def split_sets(sets: list[str]) -> tuple[list[str], list[str]]:
    """``--set`` values as ``(train config overrides, task overrides)``.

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


def _shorthands(args: argparse.Namespace, first_test_seed: int | None = None) -> dict[str, Origin]:
    """``{override: (option, value)}`` of the options that stand for a ``--set``;
    ``--eval-episodes`` once the config's first test seed is known."""
    pairs = {}
    if args.total_timesteps is not None:
        pairs[f"total_timesteps={args.total_timesteps}"] = ("--total-timesteps", str(args.total_timesteps))
    if args.seed is not None:
        pairs[f"seed={args.seed}"] = ("--seed", str(args.seed))
    if first_test_seed is not None:
        seeds = f"[{first_test_seed}, {first_test_seed + args.eval_episodes}]"
        pairs[f"evaluation.test_seeds={seeds}"] = ("--eval-episodes", str(args.eval_episodes))
    return pairs


def _load(args: argparse.Namespace) -> TrainConfig:
    if args.eval_episodes is not None and args.eval_episodes < 1:
        raise CliError(f"--eval-episodes: expected an integer >= 1, got {args.eval_episodes}")
    shorthands = _shorthands(args)
    try:
        config = _load_sets(args, shorthands)
        if args.eval_episodes is not None:
            shorthands = _shorthands(args, config.evaluation.test_seeds[0])
            config = _load_sets(args, shorthands)
    except ConfigError as exc:
        # a problem of a shorthand's value names the option (--seed -1), not --set seed=-1
        origins = [
            tuple(
                shorthands.get(text, (kind, text)) if kind == "override" else (kind, text) for kind, text in o
            )
            for o in exc.origins
        ]
        raise ConfigError(exc.problems, source=exc.source, origins=origins, kind=exc.kind) from None
    return config


def _load_sets(args: argparse.Namespace, shorthands: dict[str, Origin]) -> TrainConfig:
    train_sets, task_sets = split_sets(args.set)
    train_sets += list(shorthands)
    source = args.config
    if source is None:
        if not (args.resume and args.out):
            raise CliError("--config is required (only --resume --out DIR can take the run's own config)")
        source = Path(args.out) / "config.yaml"
        if not source.is_file():
            raise CliError(f"--resume: {args.out} holds no run to resume (no config.yaml)")
    config = load_train_config(source, train_sets)
    if task_sets:
        if config.kind == FORMATION:
            raise CliError("--set task.KEY=VALUE: task formation has no task file (use scenario_overrides)")
        config = config.model_copy(update={"task_overrides": [*config.task_overrides, *task_sets]})
    return config


def _backend(args: argparse.Namespace):
    if args.backend == "sb3":
        rllib_only = (
            ("--address", args.address),
            ("--num-env-runners", args.num_env_runners),
            ("--num-cpus", args.num_cpus),
            ("--resources", args.resources),
        )
        for option, value in rllib_only:
            if value is not None:
                raise CliError(f"{option} needs --backend rllib")
        from baselines.learned.sb3_backend import SB3Backend

        return SB3Backend(progress=not args.quiet and sys.stderr.isatty())
    from baselines.learned.rllib_backend import RLlibBackend

    if args.num_cpus is not None and (args.num_cpus < 1 or args.address is not None):
        raise CliError("--num-cpus: an integer >= 1, for a local Ray instance only (not with --address)")
    try:
        resources = None if args.resources is None else parse_resources(args.resources)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return RLlibBackend(args.address, args.num_env_runners or 0, args.num_cpus, resources)


def main(argv: list[str] | None = None, prog: str = "train.py") -> int:
    """Entry point; returns the exit status (module docstring)."""
    args = build_parser(prog).parse_args(argv)
    command = shlex.join([*prog.split(), *(sys.argv[1:] if argv is None else argv)])
    try:
        backend = _backend(args)
        config = _load(args)
        out = Path(args.out) if args.out else Path("runs") / config.name
        result = run_training(
            config, out, backend, resume=args.resume, force=args.force, command=command,
            echo=None if args.quiet else print,
        )  # fmt: skip
    except TrainingInterrupted as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return exc.exit_status
    except (CliError, ConfigError, RunDirError, WriteError, CheckpointLoadError, RayUnavailable) as exc:
        first, *rest = cli_error_lines(exc)
        print(f"{prog}: error: {first}", file=sys.stderr)
        for line in rest:
            print(line, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted again; the checkpoints written so far are kept", file=sys.stderr)
        return 130
    print(result.summary_line())
    return 0


def train_command(argv: list[str]) -> int:
    """``formation-env train ARGS`` (the ``formation_env.commands`` entry point)."""
    return main(argv, prog="formation-env train")
