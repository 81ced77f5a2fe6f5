"""Times on the control grid: the world clock, the event log, infos and metrics print as
multiples of ``control_dt`` (``13.4``, never ``13.399999999999968``)."""

from __future__ import annotations

from decimal import Decimal

import pytest

import formation_env
from baselines import ThesisController
from formation_env.analysis.metrics import compute_metrics
from formation_env.experiments.rollout import run_episode
from formation_env.sim.world import World


def _on_grid(time: float, control_dt: float) -> bool:
    """``time`` is a whole multiple of ``control_dt`` exactly as both print."""
    return Decimal(repr(time)) % Decimal(repr(control_dt)) == 0


def _decimals(value: float) -> int:
    return max(0, -Decimal(repr(value)).as_tuple().exponent)


def test_grid_check_can_fail():
    assert _on_grid(13.4, 0.1) and _on_grid(30.0, 0.1)
    assert not _on_grid(13.399999999999968, 0.1) and not _on_grid(30.000000000000156, 0.1)


@pytest.mark.parametrize(
    ("control_dt", "steps", "expected"),
    [(0.1, 134, 13.4), (0.1, 300, 30.0), (0.05, 1000, 50.0), (0.1, 3, 0.3)],
)
def test_world_clock_counts_steps(control_dt, steps, expected):
    world = World(control_dt=control_dt, physics_substeps=1)
    for _ in range(steps):
        world.step()
    assert world.time == expected and repr(world.time) == repr(expected)


def test_world_clock_with_a_period_without_short_decimals():
    world = World(control_dt=1 / 30, physics_substeps=1)
    for _ in range(30):
        world.step()
    assert world.time == 1.0


@pytest.mark.parametrize("name", ["addition", "random_churn", "spawn_approach", "exit_despawn"])
def test_every_logged_time_is_on_the_grid(name):
    env = formation_env.parallel_env(name)
    dt = env.config.world.control_dt
    env.reset(seed=0)
    times = []
    while env.agents:
        _, _, _, _, infos = env.step({})
        assert _on_grid(env.time, dt), env.time
        times += [info["time"] for info in infos.values()]
    assert env.event_log, "the scenario has events"
    for event in env.event_log:
        assert _on_grid(event["time"], dt), event
        for key in ("delay", "waited"):  # durations: at most 1 ns resolution, never -0.0 or -1e-15
            if key in event:
                assert event[key] >= 0 and _decimals(event[key]) <= 9, event
    assert all(_on_grid(t, dt) for t in times)


def test_scripted_spawn_on_the_grid_has_zero_delay_and_metrics_print_on_the_grid():
    env = formation_env.parallel_env("addition")  # nexus_2 spawns at 30 s, on the grid
    recording = run_episode(env, ThesisController.from_env(env), seed=0)
    (spawn,) = [e for e in env.event_log if e["type"] == "spawn"]
    assert repr(spawn["time"]) == "30.0" and repr(spawn["delay"]) == "0.0"
    metrics = compute_metrics(recording)
    dt = env.config.world.control_dt
    assert all(_on_grid(t, dt) for t in recording.times.tolist())
    (event,) = metrics["events"]
    assert repr(event["time"]) == "30.0"
    for value in (metrics["settling_time"], event["resettling_time"]):
        assert _on_grid(value, dt), value
