"""A real multi-node Ray cluster on this machine (``ray.cluster_utils.Cluster``): a head with
one CPU and a worker node with its own resource ``worker_node``. Sweep cells and RLlib env
runners asked for that resource (``--resources worker_node=1``) run on the worker node only;
the worker node is killed mid-sweep and replaced, and the driver loses no cell: the sweep's
``cells.csv`` and ``summary.csv`` equal a local run's byte for byte. Every node is started on
this machine and shut down after the module; nothing here reaches beyond it."""

from __future__ import annotations

import gc
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path
from typing import Any
from unittest import mock

import pytest

ray = pytest.importorskip("ray")

from ray.cluster_utils import Cluster  # noqa: E402

from formation_env.experiments.benchmark import SweepPlan, parse_policies, parse_scenarios, run_sweep  # noqa: E402
from formation_env.experiments.benchmark.sweep import CELLS_FOLDER, timed_cell  # noqa: E402
from formation_env.integrations.ray_session import START_ATTEMPTS, start_ray, stop_ray  # noqa: E402
from formation_env.integrations.ray_sweep import RayUnavailable, ray_runner  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: The worker node's custom resource: two cells (or env runners) at a time.
WORKER = {"num_cpus": 2, "resources": {"worker_node": 2}}
NEEDS = {"worker_node": 1}
#: Seconds a node may take to come up, a worker to register, or the test to see progress:
#: hang guards only (a loaded 2-core machine takes far longer than an idle one), never asserted.
PATIENCE = 300.0
#: Ray's settings for the cluster: worker processes that start slowly under load are waited for.
SYSTEM_CONFIG = {"worker_register_timeout_seconds": int(PATIENCE)}


def _add_node(cluster: Cluster, **args: Any) -> Any:
    """``cluster.add_node`` (the head first), tried again when the node's start times out.

    Ray gives a node's raylet a fixed 30 s to register, which a loaded machine can exceed;
    the half-started node of a failed try is killed (it is no cluster member yet) before the
    next one, so no stray raylet joins later.
    """
    from ray._private.node import Node

    for attempt in range(1, START_ATTEMPTS + 1):
        before = {id(n) for n in gc.get_objects() if type(n) is Node}
        try:
            node = cluster.add_node(wait=False, **args)
            ray._private.services.wait_for_node(node.gcs_address, node.plasma_store_socket_name, PATIENCE)
            return node
        except Exception as exc:  # Ray raises a bare Exception for the time-out
            if "timed out during startup" not in str(exc) or attempt == START_ATTEMPTS:
                raise
            for stray in [n for n in gc.get_objects() if type(n) is Node and id(n) not in before]:
                stray.kill_all_processes(check_alive=False, allow_graceful=False, wait=True)
    raise AssertionError("unreachable")


def _address_file_untouched() -> ExitStack:
    """While active, ``Cluster`` neither writes nor deletes Ray's "current cluster" file on this
    machine (which a bare ``ray.init()`` anywhere here would join): it belongs to whoever ran
    ``ray start``, not to this test."""
    stack = ExitStack()
    stack.enter_context(mock.patch.object(ray._private.utils, "write_ray_address", lambda *a, **k: None))
    stack.enter_context(mock.patch.object(ray._common.utils, "reset_ray_address", lambda *a, **k: None))
    return stack


class TwoNodes:
    """The running cluster: ``head`` (driver's node, 1 CPU) and the current ``worker``."""

    def __init__(self) -> None:
        self.cluster = Cluster(shutdown_at_exit=True, enable_token_auth=False)
        try:
            with _address_file_untouched():
                self.head = _add_node(
                    self.cluster, num_cpus=1, include_dashboard=False, _system_config=SYSTEM_CONFIG
                )
            self.worker = _add_node(self.cluster, **WORKER)
        except BaseException:
            self.shutdown()
            raise

    def shutdown(self) -> None:
        with _address_file_untouched():
            self.cluster.shutdown()

    def replace_worker(self) -> tuple[str, str]:
        """Kill the worker node (every process of it) and start a new one; both node ids."""
        old = self.worker
        self.cluster.remove_node(old, allow_graceful=False)
        self.worker = _add_node(self.cluster, **WORKER)
        return old.node_id, self.worker.node_id


@pytest.fixture(scope="module")
def nodes():
    stop_ray()  # this process joins the cluster below, not an instance left running
    two = TwoNodes()
    try:
        assert start_ray(two.cluster.address)  # the driver joins as `--address HOST:PORT` does
        assert ray.get_runtime_context().get_node_id() == two.head.node_id
        yield two
    finally:
        stop_ray()
        two.shutdown()


@pytest.fixture
def scenario(tmp_path) -> str:
    text = (ROOT / "configs" / "thesis" / "basic_4_lab.yaml").read_text()
    path = tmp_path / "short.yaml"
    path.write_text(text.replace("name: basic_4_lab", "name: short") + "\nworld: {max_time: 3.0}\n")
    return str(path)


def _wait_for(condition, what: str, future=None) -> None:
    deadline = time.monotonic() + PATIENCE  # a hang guard only
    while not condition():
        if future is not None and future.done():
            future.result()  # the sweep failed: its error, not a time-out
            raise AssertionError(f"the sweep ended before {what}")
        assert time.monotonic() < deadline, f"no {what} within {PATIENCE:.0f} s"
        time.sleep(0.1)


def test_cells_run_on_the_worker_node_and_none_is_lost_when_it_dies(nodes, scenario, tmp_path):
    plan = SweepPlan(parse_policies("thesis,zero"), parse_scenarios(scenario), (0, 1, 2))
    local = run_sweep(plan, tmp_path / "local", jobs=1, progress=False, figures=False)
    attempts, release = tmp_path / "attempts", tmp_path / "release"
    attempts.mkdir()
    first_worker = nodes.worker.node_id
    stuck = ("thesis", 1)  # its first try blocks on the first worker node, which is then killed

    def recorded_cell(cell):
        """A cell that writes down which node runs each try of it (in the Ray worker)."""
        import ray as ray_in_worker

        node = ray_in_worker.get_runtime_context().get_node_id()
        name = f"{cell.policy}-{cell.seed}-{time.time_ns()}-{os.getpid()}.json"
        (attempts / name).write_text(json.dumps({"cell": [cell.policy, cell.seed], "node": node}))
        if (cell.policy, cell.seed) == stuck and node == first_worker:
            deadline = time.monotonic() + 2 * PATIENCE
            while not release.exists() and time.monotonic() < deadline:  # killed with its node
                time.sleep(0.05)
        return timed_cell(cell)

    def tries() -> list[dict]:
        return [json.loads(p.read_text()) for p in sorted(attempts.iterdir())]

    out = tmp_path / "ray"
    written = lambda: sorted((out / CELLS_FOLDER).rglob("*.json")) if out.exists() else []  # noqa: E731
    runner = ray_runner(nodes.cluster.address, resources=NEEDS, cell_function=recorded_cell)
    pool = ThreadPoolExecutor(1)  # the sweep's driver loop; this thread kills and adds nodes
    try:
        sweep = pool.submit(run_sweep, plan, out, runner=runner, progress=False, figures=False)
        _wait_for(
            lambda: len(written()) >= 2 and any(t["cell"] == list(stuck) for t in tries()), "progress", sweep
        )
        before = {p: p.read_bytes() for p in written()}
        dead, new_worker = nodes.replace_worker()  # mid-sweep: the stuck cell is still running
        result = sweep.result(timeout=3 * PATIENCE)  # a hang guard only
    finally:
        release.touch()  # a stuck cell that was not killed ends (only if the test failed)
        pool.shutdown(wait=False)

    assert (result.total, result.ran, result.reused) == (6, 6, 0)
    assert all(p.read_bytes() == data for p, data in before.items())  # written before the kill, kept
    ran_on = [(tuple(t["cell"]), t["node"]) for t in tries()]
    assert {node for _, node in ran_on} == {dead, new_worker}  # never the head (it has a CPU free)
    assert [node for cell, node in ran_on if cell == stuck] == [dead, new_worker]  # retried
    assert len({cell for cell, _ in ran_on}) == 6
    for name in ("cells.csv", "summary.csv"):
        assert (out / name).read_bytes() == (local.out / name).read_bytes(), name

    again = run_sweep(plan, out, runner=runner, progress=False, figures=False)  # resumes: nothing to run
    assert (again.ran, again.reused) == (0, 6)
    assert (out / "cells.csv").read_bytes() == (local.out / "cells.csv").read_bytes()


def test_rllib_env_runners_run_on_the_worker_node(nodes, rllib_run, time_out):
    from baselines.learned.rllib_backend import RLlibBackend
    from baselines.learned.signals import StopFlag

    def ends(runner) -> list[dict]:
        """How each episode a runner samples ends (``conftest.TIME_OUT_ENDS``), in the runner."""
        episodes = runner.sample(num_episodes=1, random_actions=True, force_reset=True)
        return [
            {"__all__": (e.is_terminated, e.is_truncated)}
            | {a: (s.is_terminated, s.is_truncated) for a, s in e.agent_episodes.items()}
            for e in episodes
        ]

    backend = RLlibBackend(nodes.cluster.address, num_env_runners=2, env_runner_resources=NEEDS)
    config, scenario = rllib_run(backend, num_worlds=2, n_steps=10)
    backend.start(config, scenario, None, seed=0)
    try:
        where = backend.algo.env_runner_group.foreach_env_runner(
            lambda runner: ray.get_runtime_context().get_node_id(), local_env_runner=False
        )
        backend.learn(1, StopFlag())  # one iteration: 20 env steps sampled by the two runners
        counters = backend.counters()
        sampled = backend.algo.env_runner_group.foreach_env_runner(ends, local_env_runner=False)
    finally:
        backend.close()
    assert where == [nodes.worker.node_id] * 2  # both runners on the worker node, none on the head
    assert counters["iterations"] == 1 and counters["env_steps"] >= 20
    assert sampled == [[time_out[1]], [time_out[1]]]  # the time-out callback works in the runners
    assert ray.is_initialized()  # the backend leaves the cluster it joined running


def test_resources_no_node_has_are_refused_before_any_work(nodes, rllib_run):
    from baselines.learned.rllib_backend import RLlibBackend

    message = f"--resources absent=1: no node of the Ray cluster at {nodes.cluster.address} has them"
    with pytest.raises(RayUnavailable, match=message):
        ray_runner(nodes.cluster.address, resources={"absent": 1})([], lambda *args: None)
    with pytest.raises(RayUnavailable, match="worker_node=3"):  # more than any node has
        ray_runner(nodes.cluster.address, resources={"worker_node": 3})([], lambda *args: None)
    backend = RLlibBackend(nodes.cluster.address, num_env_runners=1, env_runner_resources={"absent": 1})
    config, scenario = rllib_run(backend)
    try:
        with pytest.raises(RayUnavailable, match=message):
            backend.start(config, scenario, None, seed=0)
        assert backend.algo is None  # refused before the algorithm (and its runners) is built
    finally:
        backend.close()
    assert ray.is_initialized()
