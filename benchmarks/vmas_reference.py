"""VMAS (optional reference) beside our ``FormationParallelEnv``, measured in the same run.

VMAS (the Vectorized Multi-Agent Simulator, PyTorch) is installed by the ``bench`` extra only;
without it this benchmark is skipped with a one-line note. The VMAS world has the same shape as
ours: 7 holonomic discs (radius 0.2 m) on the triangular lattice of
:func:`formation_env.sim.lattice.triangular_lattice` (spacing 0.85 m, 15 deg), each with a
360-ray LIDAR of range 12 m that sees the other agents; control period 0.1 s (VMAS's default of
one physics substep per step: the cheaper choice for VMAS, ours runs 5), zero actions, CPU, no
rendering. Every VMAS step computes every agent's LIDAR (its observation), rewards and dones.

Agent-steps/s = ``num_envs x 7 / step time``, at batch sizes 1, 16, 64, 256 and 1024, with
``torch.set_num_threads(1)``; medians of interleaved rounds, our env's 7-robot lattice step
(``lean_infos=True``, :func:`benchmarks.env_step.make_env`) interleaved with them.

Differences that remain: VMAS casts rays against the 0.2 m discs in float32, ours against the
0.05 m LIDAR masts in float64 (the body discs collide but do not reflect rays); the work per ray
is of the same kind (one closed-form ray-circle test per target in reach).
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from benchmarks.env_step import make_env
from benchmarks.timing import interleaved_medians
from formation_env.sim.lattice import triangular_lattice

#: The one-line note of a run without VMAS.
SKIP_NOTE = "vmas not installed: pip install '.[bench]'"

BATCHES = (1, 16, 64, 256, 1024)

ROBOTS = 7
SPACING = 0.85
RADIUS = 0.2
RAYS = 360
RANGE = 12.0
CONTROL_DT = 0.1


def _import_vmas():
    """``(vmas, torch)`` or ``None`` when VMAS (or torch) cannot be imported."""
    try:
        vmas = importlib.import_module("vmas")
        torch = importlib.import_module("torch")
    except ImportError:
        return None
    return vmas, torch


def scenario_class(vmas, torch) -> type:
    """The VMAS scenario of our 7-robot lattice (a class of VMAS's ``BaseScenario``)."""
    from vmas.simulator.core import Agent, Sphere, World
    from vmas.simulator.scenario import BaseScenario
    from vmas.simulator.sensors import Lidar

    class LatticeLidarScenario(BaseScenario):
        """``robots`` discs holding still on a triangular lattice, each scanning the others."""

        def make_world(self, batch_dim, device, **kwargs):
            n = kwargs.get("robots", ROBOTS)
            world = World(batch_dim, device, dt=CONTROL_DT, substeps=1)
            for k in range(n):
                lidar = Lidar(
                    world,
                    n_rays=RAYS,
                    max_range=RANGE,
                    entity_filter=lambda entity: entity.name.startswith("robot_"),
                    render=False,
                )
                world.add_agent(
                    Agent(name=f"robot_{k}", shape=Sphere(radius=RADIUS), collide=True, sensors=[lidar])
                )
            points = triangular_lattice(n, SPACING, rotation=math.radians(15.0))
            self._home = torch.as_tensor(points, dtype=torch.float32, device=device)
            return world

        def reset_world_at(self, env_index=None):
            for k, agent in enumerate(self.world.agents):
                pos = self._home[k]
                if env_index is None:
                    pos = pos.expand(self.world.batch_dim, 2)
                agent.set_pos(pos, batch_index=env_index)

        def observation(self, agent):
            return agent.sensors[0].measure()

        def reward(self, agent):
            return torch.zeros(self.world.batch_dim, device=self.world.device)

    return LatticeLidarScenario


def make_vmas_env(vmas, torch, num_envs: int):
    """A reset VMAS environment of :func:`scenario_class` with ``num_envs`` worlds, and its zero actions."""
    env = vmas.make_env(
        scenario_class(vmas, torch)(), num_envs=num_envs, device="cpu", continuous_actions=True, seed=0
    )
    env.reset()
    actions = [torch.zeros(num_envs, 2) for _ in range(ROBOTS)]
    return env, actions


def run(quick: bool = False) -> dict:
    """``{"skipped": note}`` without VMAS, else ``{"rows": [...], "summary": {...}}``."""
    found = _import_vmas()
    if found is None:
        return {"skipped": SKIP_NOTE}
    vmas, torch = found
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        batches = BATCHES
        cases = {}
        for batch in batches:
            env, actions = make_vmas_env(vmas, torch, batch)
            cases[f"vmas_{batch}"] = lambda env=env, actions=actions: env.step(actions)
        ours = make_env(ROBOTS, lean=True)
        zeros = {a: np.zeros(2, np.float32) for a in ours.agents}
        cases["ours"] = lambda: ours.step(zeros)
        with torch.no_grad():
            med = interleaved_medians(cases, rounds=3 if quick else 5, min_seconds=0.1 if quick else 0.3)
    finally:
        torch.set_num_threads(threads)
    rows = []
    for batch in batches:
        t = med[f"vmas_{batch}"]
        rows.append(
            {
                "simulator": "vmas",
                "batch": batch,
                "step_ms": t * 1e3,
                "agent_steps_per_s": batch * ROBOTS / t,
            }
        )
    ours_rate = ROBOTS / med["ours"]
    rows.append(
        {
            "simulator": "formation_env ParallelEnv (lean infos)",
            "batch": 1,
            "step_ms": med["ours"] * 1e3,
            "agent_steps_per_s": ours_rate,
        }
    )
    best = max(rows[: len(batches)], key=lambda row: row["agent_steps_per_s"])
    summary = {
        "vmas_version": getattr(vmas, "__version__", "?"),
        "torch_version": torch.__version__,
        "torch_threads": 1,
        "device": "cpu",
        "vmas_batch1_agent_steps_per_s": rows[0]["agent_steps_per_s"],
        "vmas_best_batch": best["batch"],
        "vmas_best_agent_steps_per_s": best["agent_steps_per_s"],
        "ours_agent_steps_per_s": ours_rate,
        "ours_vs_vmas_batch1": ours_rate / rows[0]["agent_steps_per_s"],
        "ours_vs_vmas_best": ours_rate / best["agent_steps_per_s"],
    }
    return {"rows": rows, "summary": summary}
