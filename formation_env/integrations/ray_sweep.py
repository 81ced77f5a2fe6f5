"""Benchmark cells as Ray tasks: ``formation-env benchmark --backend ray [--address ADDR]``.

:func:`ray_runner` returns a runner for :func:`formation_env.experiments.benchmark.run_sweep`:
every missing cell becomes one Ray task (``num_cpus=1``), and as each task finishes its row
comes back to the driver, which writes the cell file exactly as the local backend does
(atomically, keyed by its input hash). So a sweep started on one backend resumes on the
other, a mix of local and Ray cells gives the same ``cells.csv``, and an interrupted driver
loses only the cells in flight.

* **Where**: without ``address`` a local Ray instance is started for the sweep, sized to the
  machine (``num_cpus`` = the core count, no dashboard) and shut down after it. With
  ``address`` (``HOST:PORT`` of a head started by ``ray start --head``, or ``auto``) the
  driver joins that cluster and leaves it running; every node must have this project
  installed (the same version: a cell's key names the code).
* **Which nodes**: ``resources`` (``--resources NAME=AMOUNT``) are custom Ray resources every
  cell requires besides its CPU, so cells run only on nodes that have them (a node started
  with ``ray start --resources '{"sim": 2}'`` runs two at a time with ``sim=1``; see
  :mod:`~formation_env.integrations.ray_session`). A cell whose node is lost is retried on
  another node with the resources; while none is up it waits (Ray queues it). When no node
  has them at the start, :class:`RayUnavailable` says so before any cell is submitted.
* **Dead workers**: a task whose worker process dies (killed, out of memory, a lost node) is
  retried by Ray up to ``max_retries`` times, so the cell is not lost; an exception raised by
  the cell itself is not retried and stops the sweep, as it does locally.
* **Bad address**: ``HOST:PORT`` where nothing listens raises :class:`RayUnavailable` after a short
  connection attempt (:mod:`formation_env.integrations.ray_session`), before Ray is asked (Ray itself would keep retrying).

Ray is imported only when a runner is made; ``import formation_env`` never imports it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from formation_env.experiments.benchmark.cells import Cell
from formation_env.experiments.benchmark.sweep import timed_cell
from formation_env.integrations.ray_session import (
    RayUnavailable,
    check_address,
    check_resources,
    import_ray,
    require_resources,
    start_ray,
)

__all__ = ["RayUnavailable", "check_address", "ray_runner"]

#: Retries of a cell whose worker died (Ray's ``max_retries``).
MAX_RETRIES = 3


def ray_runner(
    address: str | None = None,
    *,
    num_cpus: int | None = None,
    max_retries: int = MAX_RETRIES,
    resources: Mapping[str, float] | None = None,
    cell_function: Callable[[Cell], tuple[dict[str, Any], float]] = timed_cell,
) -> Callable[[list[Cell], Callable[[Cell, dict[str, Any], float], None]], None]:
    """A ``run_sweep`` runner that runs cells as Ray tasks (module docstring).

    Args:
        address: a running cluster's head (``HOST:PORT``, ``auto``); None = a local instance
            for the sweep.
        num_cpus: CPUs of the local instance (default: the core count); ignored with
            ``address``.
        max_retries: retries of a cell whose worker died.
        resources: custom Ray resources each cell requires (``{"sim": 1}``); None = none, any
            node with a free CPU runs cells.
        cell_function: what a task runs for a cell (``(row, wall_time)``; tests substitute one).

    Raises:
        RayUnavailable: Ray is not installed, or ``address`` does not answer (raised here,
            before any cell runs).
        ValueError: bad ``resources`` (:func:`~formation_env.integrations.ray_session.check_resources`).
    """
    needs = check_resources(resources, "--resources")
    ray = import_ray("--backend ray")
    if address is not None:
        check_address(address)

    def run(cells: list[Cell], on_done: Callable[[Cell, dict[str, Any], float], None]) -> None:
        started = start_ray(address, num_cpus=num_cpus)
        pending: dict[Any, Cell] = {}
        try:
            require_resources(ray, needs, address)
            task = ray.remote(
                num_cpus=1, resources=needs or None, max_retries=max_retries, retry_exceptions=False
            )(cell_function)
            pending.update({task.remote(cell): cell for cell in cells})
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    cell = pending.pop(ref)
                    row, wall_time = ray.get(ref)
                    on_done(cell, row, wall_time)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            if started:
                ray.shutdown()

    return run
