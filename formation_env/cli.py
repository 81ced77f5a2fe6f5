"""Command line: ``formation-env`` (also ``python -m formation_env``).

``formation-env run CONFIG [--policy NAME|PATH] [--seed N] [--set key=value ...] --out DIR``
    one episode: ``metrics.json``, ``recording.npz`` (see :mod:`formation_env.analysis.recording`),
    ``config.yaml`` (the resolved scenario), the figures and an animation in ``DIR``.
``formation-env reproduce [--out runs/thesis] [--only NAME ...]``
    every scenario of ``configs/thesis/`` plus the estimator ablation, and ``index.md``.
``formation-env scan [--robots N] --out FILE.png``
    one robot's scan of a small lattice.

Every result directory is written to a temporary sibling and renamed into place, so an
interrupted run leaves either the complete old result or none; ``reproduce`` skips
experiments whose results are complete and up to date (resume; an experiment whose config,
policy, seed or code changed runs again, with one line on stderr saying why) unless
``--force``. An existing ``--out`` of ``run`` is never overwritten without ``--force``; the
refusal says whether the result there is up to date. Problems (bad config, unknown policy, bad
``--set``) exit with status 2 and one line naming them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from formation_env.config import ConfigError, load_config
from formation_env.experiments.reproduce import UnknownExperimentError, reproduce
from formation_env.experiments.runner import ResultExistsError, run_experiment
from formation_env.experiments.scan import write_lattice_scan

__all__ = ["build_parser", "main"]


class CliError(Exception):
    """A problem to report in one line (exit status 2)."""


def _parse_seed(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise CliError(f"--seed: expected an integer, got {text!r}") from None


def _cmd_run(args: argparse.Namespace) -> int:
    config = load_config(args.config, overrides=args.set or ())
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
    print(f"wrote {args.out}: {json.dumps(summary)}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    try:
        index = reproduce(Path(args.out), only=args.only, force=args.force, progress=not args.quiet)
    except UnknownExperimentError as exc:
        unknown, known = ", ".join(exc.unknown), ", ".join(exc.known)
        raise CliError(f"--only: unknown experiments {unknown}; choose from {known}") from None
    print(f"wrote {index}")
    return 0


def _cmd_scan(args: argparse.Namespace) -> int:
    out = write_lattice_scan(args.robots, Path(args.out))
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``formation-env``."""
    parser = argparse.ArgumentParser(prog="formation-env", description="LIDAR-only Nexus robot formations.")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one scenario and write metrics, recording, figures")
    run.add_argument("config", help="config path or shipped name (e.g. thesis/basic_4)")
    run.add_argument("--policy", help="thesis | thesis-estimator | zero | random | model path")
    run.add_argument("--seed", help="episode seed (default: the config's)")
    run.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override, e.g. lidar.noise_std=0.01"
    )
    run.add_argument("--out", required=True, help="result directory")
    run.add_argument("--force", action="store_true", help="overwrite an existing --out")
    run.add_argument(
        "--no-animation",
        action="store_true",
        help="write no replay (neither animation.gif nor animation.mp4)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)

    rep = sub.add_parser("reproduce", help="run every thesis experiment and write an index page")
    rep.add_argument("--out", default="runs/thesis", help="result directory (default runs/thesis)")
    rep.add_argument("--only", nargs="*", help="only these experiments")
    rep.add_argument(
        "--force", action="store_true", help="re-run the selected experiments even when up to date"
    )
    rep.add_argument("--quiet", action="store_true", help="no progress bars")
    rep.set_defaults(func=_cmd_reproduce)

    scan = sub.add_parser("scan", help="draw one robot's LIDAR scan of a small lattice to a PNG")
    scan.add_argument("--robots", type=int, default=4)
    scan.add_argument("--out", default="runs/scan.png")
    scan.set_defaults(func=_cmd_scan)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        message = str(exc).replace("\n", "; ")
        print(f"formation-env: error: {message}", file=sys.stderr)
    except (CliError, ResultExistsError, ValueError, FileNotFoundError, KeyError) as exc:
        message = str(exc).strip("'\"").replace("\n", "; ")
        print(f"formation-env: error: {message}", file=sys.stderr)
    except KeyboardInterrupt:
        print("formation-env: interrupted; completed results are kept", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
