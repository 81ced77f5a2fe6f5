"""The Ray session helpers without a running Ray (``formation_env.integrations.ray_session``,
``ray_sweep``): address parsing and its boundaries, the TCP probe's one-line refusal, the
placement check against hand-built node lists, and what ``start_ray`` and a sweep runner ask
of Ray, recorded by a stand-in ``ray`` module (the API calls the module docstrings document:
a local instance without dashboard or echoed worker logs, one task of one CPU per cell with
the custom resources, in-flight cells cancelled when the sweep stops).
"""

from __future__ import annotations

import logging
import os
import socket
import sys
import types

import pytest

from formation_env.integrations import ray_session
from formation_env.integrations.ray_session import (
    START_ATTEMPTS,
    RayUnavailable,
    check_address,
    check_resources,
    parse_address,
    parse_resources,
    require_resources,
    start_ray,
    stop_ray,
)

ADDRESS_HELP = "expected HOST:PORT (e.g. 127.0.0.1:6379), ray://HOST:PORT or auto"


# --------------------------------------------------------------------------- addresses
@pytest.mark.parametrize(
    ("text", "parsed"),
    [
        ("127.0.0.1:6379", ("127.0.0.1", 6379)),
        ("ray://head:10001", ("head", 10001)),
        ("ray://10.0.0.7:6379", ("10.0.0.7", 6379)),
        ("  node-3:1  ", ("node-3", 1)),
        ("[::1]:6379", ("::1", 6379)),
        ("host:65535", ("host", 65535)),
        ("auto", None),
        (" auto ", None),
    ],
)
def test_parse_address_gives_host_and_port_or_none_for_auto(text, parsed) -> None:
    assert parse_address(text) == parsed


@pytest.mark.parametrize(
    "text", ["nohost", "host:", ":6379", "host:port", "host:0", "host:65536", "host:-1", "ray://", "AUTO"]
)
def test_parse_address_refuses_anything_else_in_one_line(text) -> None:
    with pytest.raises(RayUnavailable) as caught:
        parse_address(text)
    assert str(caught.value) == f"--address {text!r}: {ADDRESS_HELP}"


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_check_address_of_a_closed_port_says_how_to_start_a_cluster() -> None:
    address = f"127.0.0.1:{_closed_port()}"
    with pytest.raises(RayUnavailable) as caught:
        check_address(address, timeout=2.0)
    message = str(caught.value)
    assert message.startswith(f"--address {address}: no Ray cluster reachable there (")
    assert message.endswith(
        "); start one with `ray start --head` and pass the address it prints, "
        "or drop --address for a local instance"
    )
    assert "\n" not in message


def test_check_address_accepts_a_listening_port_and_auto() -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        check_address(f"127.0.0.1:{server.getsockname()[1]}", timeout=2.0)
    check_address("auto")  # nothing to probe: ray start's own cluster on this machine


# --------------------------------------------------------------------------- resources
def test_parse_resources_names_the_option_and_the_bad_part() -> None:
    assert parse_resources("sim=1") == {"sim": 1.0}
    assert parse_resources(" sim = 0.5 ,gpu_box=2") == {"sim": 0.5, "gpu_box": 2.0}
    for text, bad in [("sim", "sim"), ("=1", "=1"), ("sim=lots", "sim=lots"), ("a=1, ,b=2", "")]:
        with pytest.raises(ValueError) as caught:
            parse_resources(text, "--place")
        assert str(caught.value) == (
            f"--place: expected NAME=AMOUNT[,NAME=AMOUNT...] (e.g. sim=1), got {bad!r}"
        )


@pytest.mark.parametrize(
    ("resources", "message"),
    [
        ({"": 1}, "--r: a resource name must be a non-empty string, got ''"),
        ({"GPU": 1}, "--r: GPU is Ray's own resource, not a custom one"),
        ({"memory": 1}, "--r: memory is Ray's own resource, not a custom one"),
        ({"sim": True}, "--r: sim: the amount must be a number, got True"),
        ({"sim": "1"}, "--r: sim: the amount must be a number, got '1'"),
        (
            {"sim": float("inf")},
            "--r: sim: the amount must be > 0, a fraction up to 1 or a whole number, got inf",
        ),
        ({"sim": 0}, "--r: sim: the amount must be > 0, a fraction up to 1 or a whole number, got 0"),
        ({"sim": 2.5}, "--r: sim: the amount must be > 0, a fraction up to 1 or a whole number, got 2.5"),
    ],
)
def test_check_resources_refusals_name_the_option_and_the_resource(resources, message) -> None:
    with pytest.raises(ValueError) as caught:
        check_resources(resources, "--r")
    assert str(caught.value) == message


def test_check_resources_takes_fractions_up_to_one_and_whole_numbers() -> None:
    assert check_resources(None) == {}
    assert check_resources({"a": 1, "b": 0.25, "c": 3.0}) == {"a": 1.0, "b": 0.25, "c": 3.0}
    assert all(type(v) is float for v in check_resources({"a": 1, "b": 4}).values())


class _Nodes:
    """A stand-in ``ray`` whose ``nodes()`` is a fixed list (Ray's node dicts)."""

    def __init__(self, *nodes: dict) -> None:
        self._nodes = list(nodes)
        self.asked = 0

    def nodes(self) -> list[dict]:
        self.asked += 1
        return self._nodes


def _node(alive: bool = True, **resources: float) -> dict:
    return {"Alive": alive, "Resources": resources}


def test_require_resources_passes_when_one_live_node_has_a_cpu_and_every_resource() -> None:
    require_resources(_Nodes(_node(CPU=1, sim=1)), {"sim": 1.0}, None)  # exactly enough
    require_resources(_Nodes(_node(CPU=8), _node(CPU=1, sim=4, big=1)), {"sim": 2.0, "big": 1.0}, "h:1")
    nothing = _Nodes()
    require_resources(nothing, {}, None)  # nothing asked: the cluster is not even looked at
    assert nothing.asked == 0


@pytest.mark.parametrize(
    "nodes",
    [
        [],
        [_node(CPU=4)],  # no sim at all
        [_node(CPU=4, sim=0.5)],  # not enough of it
        [_node(CPU=0, sim=1)],  # no CPU to run on
        [_node(sim=1)],
        [_node(alive=False, CPU=4, sim=1)],  # dead
        [_node(CPU=4), _node(CPU=0, sim=2), _node(alive=False, CPU=2, sim=2)],
    ],
)
def test_require_resources_refuses_when_no_live_node_has_them_and_a_cpu(nodes) -> None:
    with pytest.raises(RayUnavailable) as caught:
        require_resources(_Nodes(*nodes), {"sim": 1.0}, "10.0.0.1:6379")
    assert str(caught.value) == (
        "--resources sim=1: no node of the Ray cluster at 10.0.0.1:6379 has them and a CPU; "
        "start one with `ray start --address HEAD:PORT --resources '{\"NAME\": N}'`"
    )


def test_require_resources_message_lists_every_resource_and_names_the_local_instance() -> None:
    with pytest.raises(RayUnavailable) as caught:
        require_resources(_Nodes(_node(CPU=2, sim=1)), {"sim": 1.0, "gpu_box": 0.5}, None)
    assert str(caught.value).startswith(
        "--resources sim=1,gpu_box=0.5: no node of the local Ray instance (give --address) has them"
    )


# --------------------------------------------------------------------------- start_ray
class _FakeRay(types.ModuleType):
    """A stand-in ``ray`` module recording what is asked of it."""

    def __init__(self, initialized: bool = False, failures: list[BaseException] | None = None) -> None:
        super().__init__("ray")
        self.initialized = initialized
        self.failures = list(failures or [])
        self.inits: list[dict] = []
        self.shutdowns = 0

    def is_initialized(self) -> bool:
        return self.initialized

    def init(self, **kwargs) -> None:
        self.inits.append(kwargs)
        if self.failures:
            raise self.failures.pop(0)
        self.initialized = True

    def shutdown(self) -> None:
        self.shutdowns += 1
        self.initialized = False


@pytest.fixture
def fake_ray(monkeypatch):
    def install(**kwargs) -> _FakeRay:
        ray = _FakeRay(**kwargs)
        monkeypatch.setitem(sys.modules, "ray", ray)
        return ray

    monkeypatch.delenv("RAY_USAGE_STATS_ENABLED", raising=False)
    return install


def test_start_ray_starts_a_quiet_local_instance_without_dashboard(fake_ray) -> None:
    ray = fake_ray()
    assert start_ray(num_cpus=3) is True
    assert ray.inits == [
        {
            "address": "local",
            "num_cpus": 3,
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": logging.WARNING,
        }
    ]
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"


def test_start_ray_sizes_a_local_instance_to_the_machine_and_logs_info_unless_quiet(
    fake_ray, monkeypatch
) -> None:
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "1")  # the environment's own choice stays
    monkeypatch.setattr(ray_session.os, "cpu_count", lambda: 5)
    ray = fake_ray()
    assert start_ray(quiet=False) is True
    assert ray.inits[0]["num_cpus"] == 5 and ray.inits[0]["logging_level"] == logging.INFO
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "1"


def test_start_ray_leaves_a_running_instance_alone(fake_ray) -> None:
    ray = fake_ray(initialized=True)
    assert start_ray(num_cpus=2) is False
    assert ray.inits == []


def test_start_ray_joins_a_listening_address_with_the_same_options(fake_ray) -> None:
    ray = fake_ray()
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        address = f"127.0.0.1:{server.getsockname()[1]}"
        assert start_ray(address, num_cpus=7) is True
    assert ray.inits == [
        {
            "address": address,
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": logging.WARNING,
        }
    ]


def test_start_ray_turns_a_refused_connection_into_one_line(fake_ray) -> None:
    fake_ray(failures=[ConnectionError("the head refused us\nand a traceback-ish second line")])
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        address = f"127.0.0.1:{server.getsockname()[1]}"
        with pytest.raises(RayUnavailable) as caught:
            start_ray(address)
    assert str(caught.value) == f"--address {address}: the head refused us"


def test_a_local_start_that_times_out_is_tried_again(fake_ray) -> None:
    timeout = Exception("The current node timed out during startup.")
    ray = fake_ray(failures=[timeout] * (START_ATTEMPTS - 1))
    assert start_ray(num_cpus=1) is True
    assert len(ray.inits) == START_ATTEMPTS and ray.shutdowns == START_ATTEMPTS - 1
    ray = fake_ray(failures=[timeout] * START_ATTEMPTS)
    with pytest.raises(Exception, match="timed out during startup"):
        start_ray(num_cpus=1)
    assert len(ray.inits) == START_ATTEMPTS
    ray = fake_ray(failures=[RuntimeError("something else")])
    with pytest.raises(RuntimeError, match="something else"):
        start_ray(num_cpus=1)
    assert len(ray.inits) == 1  # only the start-up time-out is retried


def test_stop_ray_shuts_down_only_a_running_instance(fake_ray) -> None:
    ray = fake_ray(initialized=True)
    stop_ray()
    assert ray.shutdowns == 1
    stop_ray()
    assert ray.shutdowns == 1


# --------------------------------------------------------------------------- sweep runner
class _SweepRay(_FakeRay):
    """A stand-in ``ray`` that runs each task at ``.remote`` and hands results back in order."""

    def __init__(self, nodes: list[dict], **kwargs) -> None:
        super().__init__(**kwargs)
        self._nodes = nodes
        self.options: list[dict] = []
        self.cancelled: list[tuple[int, bool]] = []
        self.waits: list[int] = []
        self._results: dict[int, object] = {}

    def nodes(self) -> list[dict]:
        return self._nodes

    def remote(self, **options):
        self.options.append(options)

        def wrap(function):
            ray = self

            class Task:
                @staticmethod
                def remote(cell):
                    ref = len(ray._results)
                    ray._results[ref] = function(cell)
                    return ref

            return Task

        return wrap

    def wait(self, refs, num_returns=1):  # Ray's default num_returns is 1
        self.waits.append(num_returns)
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        return self._results[ref]

    def cancel(self, ref, *, force=False):
        self.cancelled.append((ref, force))


def _cell_function(cell):
    return {"cell": cell, "value": cell * 10}, 0.5 + cell


def test_a_sweep_runner_runs_each_cell_as_one_task_of_one_cpu_and_its_resources(monkeypatch) -> None:
    from formation_env.integrations.ray_sweep import ray_runner

    ray = _SweepRay([_node(CPU=2, sim=2)])
    monkeypatch.setitem(sys.modules, "ray", ray)
    done = []
    run = ray_runner(resources={"sim": 1}, max_retries=5, cell_function=_cell_function)
    run([1, 2, 3], lambda cell, row, wall: done.append((cell, row, wall)))
    assert ray.options == [
        {"num_cpus": 1, "resources": {"sim": 1.0}, "max_retries": 5, "retry_exceptions": False}
    ]
    assert done == [(c, {"cell": c, "value": 10 * c}, 0.5 + c) for c in (1, 2, 3)]
    assert ray.waits == [1, 1, 1]  # each row is written as soon as its cell is back
    assert ray.shutdowns == 1  # the runner started this instance: it stops it
    assert ray.inits[0]["address"] == "local"


def test_a_sweep_runner_without_resources_asks_for_none_and_leaves_a_running_instance(monkeypatch) -> None:
    from formation_env.integrations.ray_sweep import MAX_RETRIES, ray_runner

    ray = _SweepRay([], initialized=True)
    monkeypatch.setitem(sys.modules, "ray", ray)
    done = []
    ray_runner(cell_function=_cell_function)([4], lambda cell, row, wall: done.append(cell))
    assert ray.options == [
        {"num_cpus": 1, "resources": None, "max_retries": MAX_RETRIES, "retry_exceptions": False}
    ]
    assert done == [4] and ray.shutdowns == 0 and ray.inits == []


def test_a_sweep_runner_checks_placement_before_submitting_any_cell(monkeypatch) -> None:
    from formation_env.integrations.ray_sweep import ray_runner

    ray = _SweepRay([_node(CPU=4)])  # no node has sim
    monkeypatch.setitem(sys.modules, "ray", ray)
    run = ray_runner(resources={"sim": 1}, cell_function=_cell_function)
    with pytest.raises(RayUnavailable, match="--resources sim=1: no node of the local Ray instance"):
        run([1, 2], lambda *a: None)
    assert ray.options == [] and ray.shutdowns == 1


def test_a_sweep_that_stops_cancels_the_cells_in_flight(monkeypatch) -> None:
    from formation_env.integrations.ray_sweep import ray_runner

    ray = _SweepRay([])
    monkeypatch.setitem(sys.modules, "ray", ray)

    def on_done(cell, row, wall):
        raise KeyboardInterrupt  # the driver is interrupted while the first row is written

    with pytest.raises(KeyboardInterrupt):
        ray_runner(cell_function=_cell_function)([1, 2, 3], on_done)
    assert ray.cancelled == [(1, True), (2, True)] and ray.shutdowns == 1
