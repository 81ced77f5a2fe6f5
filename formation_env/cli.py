"""Command line: ``formation-env`` (also ``python -m formation_env``).

``formation-env run CONFIG [--policy NAME|PATH|PATH@ROLE+NAME] [--seed N] [--set key=value ...] --out DIR``
    one episode: ``metrics.json``, ``recording.npz`` (see :mod:`formation_env.analysis.recording`),
    ``config.yaml`` (the resolved scenario), the figures and an animation in ``DIR``.
``formation-env reproduce [--out runs/thesis] [--only NAME ...] [--jobs N]``
    every scenario of ``configs/thesis/`` plus the estimator ablation, and ``index.md``;
    ``--jobs`` experiments at once (default the core count), each whole in one worker process.
``formation-env benchmark --policies SPEC[,SPEC...] --scenarios PATH|DIR[,...] --seeds 0-19 --out runs/bench [--jobs N] [--force] [--backend local|ray] [--address ADDR] [--resources NAME=AMOUNT]``
    every policy on every scenario with every seed (:mod:`formation_env.experiments.benchmark`):
    ``cells.csv``, ``summary.csv``, ``summary.md`` and ``figures/``; resumes a killed sweep.
    ``--backend ray`` runs the cells as Ray tasks (:mod:`formation_env.integrations.ray_sweep`).
``formation-env evaluate MODEL --task T [--seeds A-B] [--out FILE.json]``
    a model (or any policy spec) as the learner of a learner task beside the task's comparison
    controllers, on the same episodes (:func:`formation_env.experiments.learner_eval.evaluate_policy`).
``formation-env train --config CONFIG [--out DIR] [--resume | --force] [--backend sb3|rllib] ...``
    training (the ``train`` extra): the ``train`` entry of the ``formation_env.commands``
    entry-point group (``baselines.learned.cli``); every option after ``train`` is its own.
``formation-env scan [--robots N] [--out FILE.png]``
    one robot's scan of a small lattice.

``formation-env COMMAND --help`` describes every option. Every result directory is written to
a temporary sibling and renamed into place, so an interrupted run leaves either the complete
old result or none; ``reproduce`` skips experiments whose results are complete and up to date
(resume; an experiment whose config, policy, seed or code changed runs again, with one line on
stderr saying why) unless ``--force``. An existing ``--out`` of ``run`` is never overwritten
without ``--force``; the refusal says whether the result there is up to date.

Problems exit with status 2 and a message on stderr, never a traceback: a bad config, an
unknown policy or a bad policy spec, a model file that is missing, unreadable or made for
another LIDAR (the message names the file), a bad ``--set`` (the message names the ``--set``
it comes from), an ``--out`` that cannot be written. A single problem takes one line; a config
with several takes a header line and one line per problem.
After a run, ``run`` prints one line of results, then one ``not executed: ...`` line per
scheduled event that did not happen (a spawn that gave up waiting for space or was still
waiting at the end, a skipped leave).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import sys
from pathlib import Path

from formation_env.config import ConfigError, ScenarioConfig, load_config
from formation_env.config.errors import cli_error_lines
from formation_env.experiments.benchmark import (
    SweepPlan,
    parse_policies,
    parse_scenarios,
    parse_seeds,
    run_sweep,
)
from formation_env.experiments.learner_eval import evaluate_policy
from formation_env.experiments.reproduce import UnknownExperimentError, reproduce
from formation_env.experiments.runner import ResultExistsError, run_experiment
from formation_env.experiments.scan import write_lattice_scan
from formation_env.integrations.ray_session import parse_resources
from formation_env.util.atomic import make_directories, write_text_atomic

__all__ = ["build_parser", "main"]


class CliError(Exception):
    """A problem to report in one line (exit status 2)."""


def _parse_seed(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        seed = int(text)
    except ValueError:
        raise CliError(f"--seed: expected a non-negative integer, got {text!r}") from None
    if seed < 0:
        raise CliError(f"--seed: expected a non-negative integer, got {seed}")
    return seed


def _robot_count(text: str) -> int:
    """``--robots``: an integer >= 1."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {count}")
    return count


def _cmd_run(args: argparse.Namespace) -> int:
    config = load_config(args.config, overrides=args.set or ())
    for warning in config.sensing_warnings():
        print(f"formation-env: warning: {warning}", file=sys.stderr)
    try:
        metrics = run_experiment(
            config,
            Path(args.out),
            policy=args.policy,
            seed=_parse_seed(args.seed),
            force=args.force,
            animate=not args.no_animation,
            progress=not args.quiet,
        )
    except ResultExistsError as exc:
        raise CliError(f"{exc.path} exists{exc.state}; use --force to overwrite it") from None
    summary = {
        "settling_time": metrics.get("settling_time"),
        "steady_rms_error": metrics.get("steady_state", {}).get("rms_error"),
        "drift_speed": metrics.get("centroid", {}).get("drift_speed"),
        "collisions": metrics.get("collisions", {}).get("total"),
    }
    collided = {a: n for a, n in metrics.get("collisions", {}).get("per_agent", {}).items() if n}
    if collided:
        summary["collisions_per_robot"] = collided
        summary["collided"] = _collision_lines(metrics.get("collision_partners") or [], config)
    executed = [e for e in metrics.get("events", []) if e.get("executed", True) is not False]
    summary["events"] = [
        f"{e['type']} {e.get('agent') or ''} at {e['time']:.1f} s".replace("  ", " ") for e in executed
    ]
    print(f"wrote {args.out}: {json.dumps(summary)}")
    for event in metrics.get("events", []):
        if event.get("executed", True) is False:
            print(_not_executed_line(event))
    return 0


#: Collisions named in the one-line result of ``run`` (the rest are counted).
_SHOWN_COLLISIONS = 5


def _collision_lines(partners: list[dict], config: ScenarioConfig) -> list[str]:
    """``["nexus_1 hit nexus_2 at 1.4 s", "nexus_3 hit world.obstacles[0] (a circle) at
    3.9 s", ...]``: who hit what (a robot pair once, not from both sides), the first few."""
    lines, seen = [], set()
    for entry in partners:
        agent, time = entry["agent"], round(entry["time"], 6)
        others = [o for o in entry["with"] if (time, o, agent) not in seen]
        seen.update((time, agent, o) for o in entry["with"])
        if entry["with"] and not others:
            continue  # the same contact, already listed from the other robot
        named = [_describe_partner(o, config) for o in others] or ["something"]
        lines.append(f"{agent} hit {' and '.join(named)} at {entry['time']:.1f} s")
    if len(lines) > _SHOWN_COLLISIONS:
        lines = [*lines[:_SHOWN_COLLISIONS], f"... and {len(lines) - _SHOWN_COLLISIONS} more (metrics.json)"]
    return lines


def _describe_partner(name: str, config: ScenarioConfig) -> str:
    """A robot id or ``world.arena`` as it is; ``world.obstacles[k]`` with its type."""
    found = re.fullmatch(r"world\.obstacles\[(\d+)\]", name)
    obstacles = config.world.obstacles
    if found and int(found.group(1)) < len(obstacles):
        return f"{name} (a {obstacles[int(found.group(1))].type})"
    return name


def _not_executed_line(event: dict) -> str:
    """``not executed: spawn nexus_5 due at 20.0 s, blocked by nexus_1 until the end ...``."""
    what = " ".join(filter(None, (event.get("event", event["type"]), event.get("agent"))))
    return f"not executed: {what} due at {event['due']:.1f} s, {event['reason']}"


def _cmd_reproduce(args: argparse.Namespace) -> int:
    try:
        workers = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
        index = reproduce(
            Path(args.out), only=args.only, force=args.force, progress=not args.quiet, workers=workers
        )
    except UnknownExperimentError as exc:
        unknown, known = ", ".join(exc.unknown), ", ".join(exc.known)
        raise CliError(f"--only: unknown experiments {unknown}; choose from {known}") from None
    print(f"wrote {index}")
    return 0


def _jobs(text: str) -> int:
    """``--jobs``: an integer >= 1."""
    return _robot_count(text)


def _command_line(argv: list[str] | None) -> str:
    words = sys.argv[1:] if argv is None else argv
    return "formation-env " + " ".join(shlex.quote(w) for w in words)


def _cmd_benchmark(args: argparse.Namespace) -> int:
    plan = SweepPlan(parse_policies(args.policies), parse_scenarios(args.scenarios), parse_seeds(args.seeds))

    def log(line: str) -> None:
        print(f"formation-env: {line}", file=sys.stderr)

    runner = None
    if args.backend == "ray":
        from formation_env.integrations.ray_sweep import ray_runner  # ray: the optional 'ray' extra

        resources = None if args.resources is None else parse_resources(args.resources)
        runner = ray_runner(args.address, num_cpus=args.jobs, resources=resources)
    elif args.address is not None:
        raise CliError("--address: only with --backend ray")
    elif args.resources is not None:
        raise CliError("--resources: only with --backend ray")
    result = run_sweep(
        plan,
        Path(args.out),
        runner=runner,
        jobs=args.jobs,
        force=args.force,
        progress=not args.quiet,
        command=args.command_line,
        log=log,
    )
    print(
        f"wrote {result.out}: {result.total} cells ({result.ran} run, {result.reused} reused) "
        f"in {result.wall_time:.1f} s; see {result.out / 'summary.md'}"
    )
    return 0


#: Entry-point group of the subcommands other packages provide (``train``: ``baselines``).
COMMANDS_GROUP = "formation_env.commands"


def _plugin_command(name: str):
    """The ``formation_env.commands`` entry ``name`` (``train``: the train extra)."""
    from importlib.metadata import entry_points

    for entry in entry_points(group=COMMANDS_GROUP):
        if entry.name == name:
            return entry.load()
    raise CliError(
        f"formation-env {name} needs the train extra (stable-baselines3, torch) with the baselines "
        "package: pip install 'formation-env[train]'"
    )


def _cmd_evaluate(args: argparse.Namespace) -> int:
    results = evaluate_policy(args.model, args.task, parse_seeds(args.seeds))
    width = max(len(name) for name in results)
    print(f"{'policy':<{width}}  success (95 % CI)   time to success  peak displacement  collisions")
    for name, entry in results.items():
        s = entry["summary"]
        low, high = s["success_ci95"]
        print(
            f"{name:<{width}}  {s['success_rate']:.2f} ({low:.2f}-{high:.2f})    "
            f"{s['time_to_success_median']:>8.2f} s       {s['peak_displacement_mean']:.3f} m            "
            f"{s['collision_rate']:.2f}"
        )
    if args.out:

        def clean(value):
            if isinstance(value, float) and value != value:
                return None
            if isinstance(value, dict):
                return {k: clean(v) for k, v in value.items()}
            if isinstance(value, list):
                return [clean(v) for v in value]
            return value

        report = {"model": args.model, "task": args.task, "seeds": args.seeds, "results": clean(results)}
        write_text_atomic(Path(args.out), json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0


def _cmd_scan(args: argparse.Namespace) -> int:
    make_directories(Path(args.out).parent, args.out)  # a WriteError before any drawing
    out = write_lattice_scan(args.robots, Path(args.out))
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``formation-env`` (every option has a help text)."""
    parser = argparse.ArgumentParser(prog="formation-env", description="LIDAR-only Nexus robot formations.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run one scenario and write metrics, recording, figures",
        description="Run one scenario and write metrics.json, recording.npz, config.yaml, the "
        "figures and the replays into --out (atomically).",
    )
    run.add_argument("config", help="config path or shipped name (e.g. thesis/basic_4)")
    run.add_argument(
        "--policy",
        help="a registered policy (thesis, thesis-estimator, zero, random, scripted-exit), a model "
        "path (runs/x/model.zip; needs the 'train' extra) or MODEL@ROLE+POLICY, e.g. "
        "model.zip@learner+thesis (ROLE: learner = the config's policy.learner, or an agent id); "
        "default: the config's",
    )
    run.add_argument("--seed", help="episode seed (default: the config's)")
    run.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a config field (value as YAML), e.g. lidar.noise_std=0.01; repeatable",
    )
    run.add_argument("--out", required=True, help="result directory")
    run.add_argument("--force", action="store_true", help="overwrite an existing --out")
    run.add_argument(
        "--no-animation",
        action="store_true",
        help="write no replay (neither animation.gif nor animation.mp4)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bars")
    run.set_defaults(func=_cmd_run)

    rep = sub.add_parser(
        "reproduce",
        help="run every thesis experiment and write an index page",
        description="Run every scenario of configs/thesis/ and the estimator ablation, skipping "
        "complete results, and write index.md.",
    )
    rep.add_argument("--out", default="runs/thesis", help="result directory (default runs/thesis)")
    rep.add_argument(
        "--only", nargs="*", metavar="NAME", help="only these experiments (e.g. basic_4 ablation)"
    )
    rep.add_argument(
        "--force", action="store_true", help="re-run the selected experiments even when up to date"
    )
    rep.add_argument(
        "--jobs",
        type=_jobs,
        default=None,
        help="experiments run at once, one worker process each (default: the core count; "
        "results do not depend on it)",
    )
    rep.add_argument("--quiet", action="store_true", help="no progress bars")
    rep.set_defaults(func=_cmd_reproduce)

    bench = sub.add_parser(
        "benchmark",
        help="run policies side by side on scenarios and seeds; tables, intervals, figures",
        description="Run every (policy, scenario, seed) cell, in parallel and resumably, and write "
        "cells.csv, summary.csv, summary.md and figures/ into --out.",
    )
    bench.add_argument(
        "--policies",
        required=True,
        action="append",
        metavar="SPEC[,SPEC...]",
        help="policy specs, comma-separated (repeatable): a registered name (thesis, "
        "thesis-estimator, zero, random, scripted-exit), a shipped model (learned:join_near, "
        "learned:formation), a model path, MODEL@ROLE+POLICY (e.g. learned:join_near@learner+thesis), "
        "or 'scenario' (each scenario's own policy); options after a colon: thesis:perception=robust,v_min=0",
    )
    bench.add_argument(
        "--scenarios",
        required=True,
        action="append",
        metavar="PATH|DIR[,...]",
        help="scenario files, shipped names (thesis/addition) or folders (configs/bench, or bench), "
        "comma-separated (repeatable)",
    )
    bench.add_argument("--seeds", default="0-19", help="episode seeds: 0-19, 3, 0-4,10 (default 0-19)")
    bench.add_argument("--out", default="runs/bench", help="output folder (default runs/bench)")
    bench.add_argument(
        "--jobs", type=_jobs, default=None, help="worker processes (default: the number of cores)"
    )
    bench.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: worker processes on this machine (default); ray: one Ray task per cell "
        "(needs the 'ray' extra), on a local Ray instance or the cluster at --address",
    )
    bench.add_argument(
        "--address",
        default=None,
        help="with --backend ray: a running Ray head (HOST:PORT from `ray start --head`, or auto); "
        "default: start a local instance with --jobs CPUs",
    )
    bench.add_argument(
        "--resources",
        default=None,
        metavar="NAME=AMOUNT[,...]",
        help="with --backend ray: custom Ray resources every cell needs, so cells run only on "
        "nodes started with them (ray start --resources '{\"sim\": 2}'); default none",
    )
    bench.add_argument("--force", action="store_true", help="run every cell again, even up-to-date ones")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(func=_cmd_benchmark)

    train = sub.add_parser(
        "train",
        help="train a policy (the train extra; formation-env train --help lists its options)",
        description="Train a policy on a learner task or the shared formation policy; the options "
        "are those of train.py (formation-env train --help).",
        add_help=False,
    )
    train.set_defaults(func=None)

    ev = sub.add_parser(
        "evaluate",
        help="a model on a learner task beside its comparison controllers, on chosen seeds",
        description="Run MODEL as the learner of a learner task, and the task's comparison "
        "controllers (thesis; scripted-exit for leave tasks), on the same episode seeds; print "
        "success, time to success, disturbance and collisions.",
    )
    ev.add_argument(
        "model", help="a model file (runs/x/model.zip), a shipped model (learned:join_near) or a policy name"
    )
    ev.add_argument("--task", required=True, help="a learner task: shipped name (join_near), YAML path")
    ev.add_argument("--seeds", default="0-19", help="episode seeds: 0-19, 3, 0-4,10 (default 0-19)")
    ev.add_argument("--out", help="also write the summaries and episodes as JSON to this file")
    ev.set_defaults(func=_cmd_evaluate)

    scan = sub.add_parser(
        "scan",
        help="draw one robot's LIDAR scan of a small lattice to a PNG",
        description="Draw nexus_1's ideal LIDAR scan of a small triangular lattice (0.85 m "
        "spacing) to a PNG.",
    )
    scan.add_argument(
        "--robots", type=_robot_count, default=4, help="robots in the lattice, at least 1 (default 4)"
    )
    scan.add_argument("--out", default="runs/scan.png", help="PNG file to write (default runs/scan.png)")
    scan.set_defaults(func=_cmd_scan)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    words = sys.argv[1:] if argv is None else list(argv)
    if words[:1] == ["train"]:  # every option belongs to the plugin's own parser
        try:
            return int(_plugin_command("train")(words[1:]))
        except CliError as exc:
            print(f"formation-env: error: {exc}", file=sys.stderr)
            return 2
    args = build_parser().parse_args(argv)
    args.command_line = _command_line(argv)
    try:
        return args.func(args)
    except (CliError, ConfigError, ValueError, KeyError, OSError) as exc:
        first, *rest = cli_error_lines(exc)
        print(f"formation-env: error: {first}", file=sys.stderr)
        for line in rest:
            print(line, file=sys.stderr)
    except KeyboardInterrupt:
        print("formation-env: interrupted; completed results are kept", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
