"""One change at a time: the shared policy's recipe, each ingredient taken out alone.

The base recipe is ``configs/train/formation_dagger_ppo_hysteresis.yaml`` (PPO started from the
DAgger model, exploration at the command scale, the root error term, a critic warm-up, the
thesis's anti-shake rule). Every variant is that config with one override (``VARIANTS``),
trained for the same 1.5 M rows with the same seed, then every model, and the thesis
controller, is run on the same **validation** churn episodes (seeds ``VALIDATION``, disjoint
from the training seeds and from the test seeds 20000+) and on ``thesis/basic_4`` (ideal
scans), and on the benchmark scenarios of the success targets and three joins at once
(``SCENARIOS``) at their own validation seeds: what churn of 5-12 robots does not show. Test seeds are
never used here: this table chooses, the test table reports.

Resumable: a variant whose run folder (``--runs``, default ``runs/ablation/<variant>``, not
committed) holds ``model.zip`` is not trained again, and the
per-episode results of each (variant, seed) are kept in ``OUT/episodes.jsonl`` and reused;
``OUT/summary.md`` and ``OUT/ablation.json`` are rewritten atomically at the end.

Run (two variants at a time on two cores; ~10 min per variant on a quiet core)::

    python -m benchmarks.shared_policy_ablation --out results/train/ablation --jobs 2 --write docs/starting-right.md

(``--write`` puts the table into the page's marked section.)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from formation_env.util.atomic import write_text_atomic

__all__ = [
    "BASE",
    "BEGIN",
    "END",
    "ROWS",
    "SCENARIOS",
    "SCENARIO_VALIDATION",
    "START",
    "START_OVERRIDES",
    "START_ROWS",
    "VALIDATION",
    "VARIANTS",
    "main",
    "markdown",
    "read_episodes",
    "summarise",
    "write_into",
]

#: The marked section of a page that ``--write`` replaces with the table.
BEGIN, END = "<!-- ablation: begin -->", "<!-- ablation: end -->"

#: The recipe every variant changes in one place.
BASE = "configs/train/formation_dagger_ppo_hysteresis.yaml"
#: Validation churn seeds of the table, ``[start, stop)`` (the runs' own curve uses 10000-10009).
VALIDATION = (10010, 10040)
#: Validation seeds of the benchmark scenarios, ``[start, stop)``; the benchmark's own seeds are 0-19.
SCENARIO_VALIDATION = (100, 105)
#: The benchmark scenarios of the shared policy's success targets but ``basic_4`` (run above),
#: and three joins at once: what churn of 5-12 robots does not show.
SCENARIOS = (
    "thesis/extended_7",
    "thesis/addition",
    "thesis/extraction",
    "bench/noise_lab",
    "bench/lattice_12",
    "bench/lattice_19",
    "bench/lattice_37",
    "bench/triple_join",
)
#: The base recipe's scenario override, kept by a variant that adds another.
ROOT_ERROR = "task.error_root_weight=1.0"
#: The two helpful changes of the first rows, which the speed-term rows keep.
WIDE_STATE = ("network.log_std_init=-1.0", "network.critic=state")
#: ``{variant: (what it changes, train.py --set overrides)}``; ``base`` changes nothing.
VARIANTS: dict[str, tuple[str, list[str]]] = {
    "base": ("the recipe as shipped", []),
    "exploration_wide": (
        "exploration 7x wider: log std -1 (0.074 m/s per component) instead of -3 (0.010 m/s)",
        ["network.log_std_init=-1.0"],
    ),
    "no_root_error": (
        "no root error term (only the square of each edge error)",
        ["scenario_overrides=[task.error_root_weight=0.0]"],
    ),
    "no_critic_warmup": (
        "no critic warm-up (actor and critic learn from the first row)",
        ["critic_warmup=0"],
    ),
    "state_critic": ("a centralised critic on the world's state (MAPPO-style)", ["network.critic=state"]),
    "memoryless_dead_zone": (
        "the memoryless dead zone instead of the thesis's rule",
        ["action.dead_zone_memory=0"],
    ),
    "from_scratch": (
        "no start: PPO from a fresh network (no init_from, no warm-up)",
        ["init_from=null", "critic_warmup=0"],
    ),
    # single changes of the start itself: each trains its own DAgger start (START_OVERRIDES)
    "action_full_range": (
        "the action range of the robot's top speed, 0.6 m/s, instead of 0.2 m/s (start and PPO; "
        "exploration kept at 0.010 m/s: log std -4.10)",
        ["action.scale=0.6", "network.log_std_init=-4.0986"],
    ),
    "no_ranges": (
        "objects without their ranges: `[present, x, y]` per object instead of `[present, x, y, range]` "
        "(start and PPO)",
        ["observation.encoding=objects"],
    ),
    # not single changes: the spread over training seeds, and the two helpful changes together
    "base_seed_1": ("the recipe as shipped, training seed 1", ["seed=1"]),
    "exploration_wide_seed_1": (
        "exploration 7x wider, training seed 1",
        ["network.log_std_init=-1.0", "seed=1"],
    ),
    "exploration_wide_state_critic": (
        "exploration 7x wider and the centralised critic",
        ["network.log_std_init=-1.0", "network.critic=state"],
    ),
    # the speed term (task.effort_root_weight): common drift is free under the recipe's reward
    "speed_term": (
        "a reward term linear in the command, 0.5 x speed: a steady 0.02 m/s drift costs 0.01 per step",
        [f"scenario_overrides=[{ROOT_ERROR},task.effort_root_weight=0.5]"],
    ),
    **{
        f"exploration_wide_state_critic_speed_term{tag}{suffix}": (
            f"exploration 7x wider, the centralised critic and the speed term {weight} x speed{note}",
            [*WIDE_STATE, f"scenario_overrides=[{ROOT_ERROR},task.effort_root_weight={weight}]", *seed],
        )
        for weight, tag in ((0.5, ""), (1.0, "_1.0"), (0.25, "_0.25"))
        for suffix, note, seed in (("", "", []), ("_seed_1", ", training seed 1", ["seed=1"]))
        if not (suffix and weight == 0.5)
    },
}
#: The DAgger start every PPO variant starts from (``BASE``'s ``init_from`` was trained by it).
START = "configs/train/formation_dagger.yaml"
#: ``{variant: overrides of START}``: a variant that changes what the start sees or puts out
#: trains its own start (``runs/<variant>_start``) and its PPO starts from that.
START_OVERRIDES: dict[str, list[str]] = {
    "action_full_range": ["action.scale=0.6"],
    "no_ranges": ["observation.encoding=objects"],
}
#: ``{row: (what it is, the start's variant or None for BASE's own start)}``: the DAgger starts
#: alone (no PPO step, their own memoryless dead zone), which tell a start's share of a
#: variant's result from PPO's.
START_ROWS: dict[str, tuple[str, str | None]] = {
    "base_start": ("the recipe's DAgger start alone (`learned:formation_dagger`, no PPO step)", None),
    "action_full_range_start": ("action_full_range's DAgger start alone (no PPO step)", "action_full_range"),
    "no_ranges_start": ("no_ranges's DAgger start alone (no PPO step)", "no_ranges"),
}
#: The start BASE names in ``init_from``.
BASE_START = "results/train/formation_dagger/model.zip"
#: The table's rows in order: the controller, the variants, the starts alone.
ROWS = ("thesis", *VARIANTS, *START_ROWS)
#: Test seeds of each run's own final report: two, as that report is not what this table reads.
EVAL_EPISODES = 2


def _run_train(config: str, run: Path, every: int, overrides: list[str]) -> None:
    command = [sys.executable, "train.py", "--config", config, "--out", str(run), "--force", "--quiet"]
    command += ["--eval-episodes", str(EVAL_EPISODES), "--set", f"evaluation.every={every}"]
    command += ["--set", "evaluation.validation_seeds=[10000,10003]"]  # the run's own curve: short
    for override in overrides:
        command += ["--set", override]
    subprocess.run(command, check=True)


def _start(name: str, runs: Path) -> Path:
    """The DAgger start of variant ``name`` (trained if needed): ``runs/<name>_start``."""
    start = runs / f"{name}_start"
    if not (start / "model.zip").is_file():
        _run_train(START, start, 1600000, START_OVERRIDES[name])
    return start / "model.zip"


def _train(name: str, runs: Path) -> Path:
    run = runs / name
    if (run / "model.zip").is_file():
        return run
    overrides = list(VARIANTS[name][1])
    if name in START_OVERRIDES:
        overrides.append(f"init_from={_start(name, runs)}")
    _run_train(BASE, run, 1500000, overrides)
    return run


def episode_row(policy_for: Callable[[Any], Any], scenario: str, seed: int) -> dict[str, Any]:
    """One episode of ``scenario`` (a shipped name, or a path under ``configs/``) driven by
    ``policy_for(env)``: the benchmark's success, steady RMS (m), collision steps, events and
    events re-settled (``formation_env.experiments.benchmark.cells.cell_row``)."""
    from baselines.learned.config import scenario_source
    from formation_env import parallel_env
    from formation_env.analysis.metrics import compute_metrics
    from formation_env.experiments.benchmark.cells import cell_row
    from formation_env.experiments.rollout import run_episode

    env = parallel_env(scenario_source(scenario))  # train/scenarios/... lives under configs/
    try:
        row = cell_row(compute_metrics(run_episode(env, policy_for(env), seed)))
    finally:
        env.close()
    keys = ("success", "steady_rms_error", "collisions", "events", "events_resettled", "drift_speed")
    return {k: row[k] for k in keys}


def _episode(spec: str, scenario: str, seed: int) -> dict[str, Any]:
    from formation_env.policies import make_policy

    return episode_row(lambda env: make_policy(spec, env), scenario, seed)


def _variant(args: tuple[str, str, str]) -> list[dict[str, Any]]:
    """Every episode of ``name`` not yet in ``episodes.jsonl``, training its model first if
    one is missing (a variant whose episodes are all kept trains nothing: a fresh checkout
    rewrites the table from the committed episodes)."""
    name, out_text, runs = args
    out = Path(out_text)
    done = {(r["variant"], r["scenario"], r["seed"]) for r in read_episodes(out)}
    jobs = [("train/scenarios/churn_eval.yaml", s) for s in range(*VALIDATION)] + [("thesis/basic_4", 0)]
    jobs += [(scenario, s) for scenario in SCENARIOS for s in range(*SCENARIO_VALIDATION)]
    todo = [(scenario, seed) for scenario, seed in jobs if (name, scenario, seed) not in done]
    if not todo:
        return []
    if name == "thesis":
        spec = "thesis"
    elif name in START_ROWS:
        variant = START_ROWS[name][1]
        spec = BASE_START if variant is None else str(_start(variant, Path(runs)))
    else:
        spec = str(_train(name, Path(runs)) / "model.zip")
    rows = []
    for scenario, seed in todo:
        row = {"variant": name, "scenario": scenario, "seed": seed, **_episode(spec, scenario, seed)}
        with (out / "episodes.jsonl").open("a") as file:  # one line per episode: a stop loses one at most
            file.write(json.dumps(row) + "\n")
        rows.append(row)
    return rows


def read_episodes(out: Path) -> list[dict[str, Any]]:
    path = out / "episodes.jsonl"
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:  # a line cut short by a stop
            continue
    return rows


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per variant: churn steady RMS mean (m), episodes with a collision, events re-settled,
    the median common drift speed over the churn episodes (m/s), basic_4 success with its
    steady RMS, and the successes on :data:`SCENARIOS` (episodes succeeded, episodes run, and
    ``{scenario: (succeeded, run)}`` of those with a failure)."""
    table: dict[str, dict[str, Any]] = {}
    for name in ROWS:
        churn = [r for r in rows if r["variant"] == name and r["scenario"].startswith("train/")]
        basic = [r for r in rows if r["variant"] == name and r["scenario"] == "thesis/basic_4"]
        if not churn:
            continue
        steady = [r["steady_rms_error"] for r in churn if r["steady_rms_error"] is not None]
        drift = [r["drift_speed"] for r in churn if r.get("drift_speed") is not None]
        larger = [r for r in rows if r["variant"] == name and r["scenario"] in SCENARIOS]
        failing = {
            scenario: (sum(int(r["success"]) for r in runs), len(runs))
            for scenario in SCENARIOS
            if (runs := [r for r in larger if r["scenario"] == scenario])
            and not all(r["success"] for r in runs)
        }
        table[name] = {
            "episodes": len(churn),
            "steady_rms_mean": float(np.mean(steady)) if steady else None,
            "episodes_with_collisions": sum(r["collisions"] > 0 for r in churn),
            "resettled": sum(r["events_resettled"] for r in churn),
            "events": sum(r["events"] for r in churn),
            "basic_4_success": bool(basic[0]["success"]) if basic else None,
            "basic_4_steady_rms": basic[0]["steady_rms_error"] if basic else None,
            "drift_median": float(np.median(drift)) if drift else None,
            "larger_success": sum(int(r["success"]) for r in larger),
            "larger_episodes": len(larger),
            "larger_failing": failing,
        }
    return table


def markdown(table: dict[str, dict[str, Any]]) -> str:
    """The ablation table (steady RMS also as a multiple of the controller's)."""
    ref = table.get("thesis", {}).get("steady_rms_mean")
    lines = [
        f"Validation churn seeds {VALIDATION[0]}-{VALIDATION[1] - 1} (60 s each), `thesis/basic_4`, and "
        f"{', '.join(f'`{n}`' for n in SCENARIOS)} at seeds {SCENARIO_VALIDATION[0]}-{SCENARIO_VALIDATION[1] - 1}; "
        f"`python -m benchmarks.shared_policy_ablation --out results/train/ablation --jobs 2`; "
        f"each variant is `train.py --config {BASE}` with the overrides shown, 1.5 M rows, seed 0.",
        "",
        "| variant | change | steady RMS, m (x controller) | episodes with collisions | events re-settled "
        "| drift, m/s | basic_4 | benchmark scenarios succeeded |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in table.items():
        change = (
            "the thesis controller"
            if name == "thesis"
            else START_ROWS[name][0]
            if name in START_ROWS
            else VARIANTS[name][0]
        )
        overrides = " ".join(f"`{o}`" for o in VARIANTS.get(name, ("", []))[1])
        steady = row["steady_rms_mean"]
        ratio = f" ({steady / ref:.2f}x)" if steady is not None and ref else ""
        basic = "–" if row["basic_4_success"] is None else ("success" if row["basic_4_success"] else "fails")
        if row["basic_4_steady_rms"] is not None:
            basic += f", {row['basic_4_steady_rms']:.4f} m"
        complete = row["larger_episodes"] == len(SCENARIOS) * (
            SCENARIO_VALIDATION[1] - SCENARIO_VALIDATION[0]
        )
        larger = f"{row['larger_success']}/{row['larger_episodes']}" if complete else "–"  # not (all) run
        if complete and row["larger_failing"]:
            larger += (
                " ("
                + ", ".join(f"{n.split('/')[1]} {k}/{m}" for n, (k, m) in row["larger_failing"].items())
                + ")"
            )
        drift = "–" if row["drift_median"] is None else f"{row['drift_median']:.3f}"
        lines.append(
            f"| {name} | {change}{' ' + overrides if overrides else ''} | "
            f"{'–' if steady is None else f'{steady:.4f}'}{ratio} | "
            f"{row['episodes_with_collisions']}/{row['episodes']} | {row['resettled']}/{row['events']} | "
            f"{drift} | {basic} | {larger} |"
        )
    return "\n".join(lines) + "\n"


def write_into(page: Path, table: str) -> None:
    """Replace the marked section of ``page`` (:data:`BEGIN` ... :data:`END`) with ``table``."""
    text = page.read_text(encoding="utf-8")
    start, stop = text.index(BEGIN) + len(BEGIN), text.index(END)
    write_text_atomic(page, text[:start] + "\n" + table + text[stop:])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/train/ablation"))
    parser.add_argument(
        "--runs", type=Path, default=Path("runs/ablation"), help="run folders (not committed)"
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--variants", default=",".join(ROWS), help="comma-separated subset")
    parser.add_argument("--write", type=Path, help="a page whose marked section gets the table")
    args = parser.parse_args(argv)
    names = [n for n in args.variants.split(",") if n]
    unknown = [n for n in names if n not in ROWS]
    if unknown:
        parser.error(f"--variants: unknown {', '.join(unknown)} (known: {', '.join(ROWS)})")
    args.out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        list(pool.map(_variant, [(n, str(args.out), str(args.runs)) for n in names]))
    table = summarise(read_episodes(args.out))
    write_text_atomic(args.out / "ablation.json", json.dumps(table, indent=2) + "\n")
    write_text_atomic(args.out / "summary.md", markdown(table))
    if args.write is not None:
        write_into(args.write, markdown(table))
    print(markdown(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
