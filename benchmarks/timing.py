"""Small timing helpers: medians over interleaved rounds, so that ratios compare runs made
side by side in one process on a shared, noisy machine."""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable, Mapping
from pathlib import Path

from formation_env.util.atomic import write_text_atomic


def time_per_call(fn: Callable[[], object], *, min_seconds: float = 0.2) -> float:
    """Seconds per call of ``fn``, from one round of at least ``min_seconds``."""
    fn()  # warm caches
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_seconds:
            return elapsed / calls


def interleaved_medians(
    cases: Mapping[str, Callable[[], object]], *, rounds: int = 5, min_seconds: float = 0.2
) -> dict[str, float]:
    """Median seconds per call of each case, rounds interleaved case by case."""
    samples: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(rounds):
        for name, fn in cases.items():
            samples[name].append(time_per_call(fn, min_seconds=min_seconds))
    return {name: statistics.median(values) for name, values in samples.items()}


def write_json_atomic(path: Path, payload: object) -> None:
    """Write ``payload`` as JSON to ``path`` atomically (temp file + rename)."""
    write_text_atomic(path, json.dumps(payload, indent=2) + "\n")
