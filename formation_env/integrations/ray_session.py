"""The one Ray session helper of training (``--backend rllib``) and sweeps (``--backend ray``).

==========================  ====================================================================
``address``                 then
==========================  ====================================================================
None                        a new local Ray instance (``num_cpus``, default the core count; no
                            dashboard, worker logs not echoed); never an existing cluster, even
                            one started with ``ray start`` on this machine
``HOST:PORT``               joins the cluster whose head listens there (``ray start --head``)
``ray://HOST:PORT``         joins through the Ray Client server
``auto``                    joins the cluster ``ray start`` started on this machine
==========================  ====================================================================

:func:`check_address` opens a TCP connection to the address with a short timeout before Ray
is asked (``ray.init`` itself may retry for minutes where nothing listens) and raises
:class:`RayUnavailable`, one line naming the address. Usage statistics are off
(``RAY_USAGE_STATS_ENABLED=0``) unless the environment says otherwise. Ray is imported only
inside :func:`start_ray`. A local instance whose start times out (Ray gives its raylet a fixed
30 s, which a busy machine can exceed) is tried again, up to :data:`START_ATTEMPTS` times.

**Placement** (``--resources NAME=AMOUNT[,...]``, :func:`parse_resources`): custom Ray resources
that every sweep cell (``formation-env benchmark --backend ray``) or every RLlib env runner
(``train.py --backend rllib --num-env-runners N``) requires, on top of its one CPU. Ray then
schedules that work only on nodes started with the resource (``ray start --address HEAD
--resources '{"sim": 4}'``): with ``--resources sim=1`` a node with ``sim: 4`` runs at most four
cells at once and the head, started without it, runs none. Default: none (any node with a free
CPU).
"""

from __future__ import annotations

import logging
import math
import os
import socket
from collections.abc import Mapping
from typing import Any

__all__ = [
    "PROBE_TIMEOUT_S",
    "START_ATTEMPTS",
    "RayUnavailable",
    "check_address",
    "check_resources",
    "parse_address",
    "parse_resources",
    "require_resources",
    "start_ray",
    "stop_ray",
]

#: Seconds :func:`check_address` waits for the TCP connection.
PROBE_TIMEOUT_S = 3.0


class RayUnavailable(ValueError):
    """Ray is not installed, or no cluster answers at the address (one line)."""


def parse_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``; None for ``auto``.

    >>> parse_address("127.0.0.1:6379"), parse_address("ray://head:10001"), parse_address("auto")
    (('127.0.0.1', 6379), ('head', 10001), None)
    """
    text = address.strip()
    if text == "auto":
        return None
    host, sep, port = text.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise RayUnavailable(
            f"--address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379), ray://HOST:PORT or auto"
        )
    return host.strip("[]"), int(port)


def check_address(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Raise :class:`RayUnavailable` unless something accepts TCP connections at ``address``."""
    target = parse_address(address)
    if target is None:
        return
    try:
        with socket.create_connection(target, timeout=timeout):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise RayUnavailable(
            f"--address {address}: no Ray cluster reachable there ({reason}); start one with "
            "`ray start --head` and pass the address it prints, or drop --address for a local instance"
        ) from None


#: Ray's own resource names, which have their own options (``num_cpus``, ...), not ``resources``.
RESERVED_RESOURCES = ("CPU", "GPU", "memory", "object_store_memory")


def check_resources(resources: Mapping[str, float] | None, option: str = "resources") -> dict[str, float]:
    """``resources`` as a plain ``{name: amount}`` dict (``{}`` for None), checked.

    Raises:
        ValueError: a name that is empty or one of :data:`RESERVED_RESOURCES`, or an amount
            that is not a finite number > 0 (whole above 1, as Ray requires); the message
            names ``option`` and the resource.
    """
    checked: dict[str, float] = {}
    for name, amount in dict(resources or {}).items():
        if not isinstance(name, str) or not name.strip():
            raise ValueError(f"{option}: a resource name must be a non-empty string, got {name!r}")
        if name in RESERVED_RESOURCES:
            raise ValueError(f"{option}: {name} is Ray's own resource, not a custom one")
        if isinstance(amount, bool) or not isinstance(amount, (int, float)):
            raise ValueError(f"{option}: {name}: the amount must be a number, got {amount!r}")
        value = float(amount)
        if not math.isfinite(value) or value <= 0 or (value > 1 and not value.is_integer()):
            raise ValueError(
                f"{option}: {name}: the amount must be > 0, a fraction up to 1 or a whole number, got {amount!r}"
            )
        checked[name] = value
    return checked


def parse_resources(text: str, option: str = "--resources") -> dict[str, float]:
    """``NAME=AMOUNT[,NAME=AMOUNT...]`` as ``{name: amount}`` (:func:`check_resources`).

    >>> parse_resources("sim=1"), parse_resources("sim=0.5, gpu_box=2")
    ({'sim': 1.0}, {'sim': 0.5, 'gpu_box': 2.0})

    Raises:
        ValueError: one line naming ``option`` and the bad part.
    """
    resources: dict[str, float] = {}
    for part in text.split(","):
        name, sep, amount = part.strip().partition("=")
        try:
            value = float(amount)
        except ValueError:
            value = None
        if not sep or not name.strip() or value is None:
            raise ValueError(
                f"{option}: expected NAME=AMOUNT[,NAME=AMOUNT...] (e.g. sim=1), got {part.strip()!r}"
            )
        if name.strip() in resources:
            raise ValueError(f"{option}: {name.strip()} given twice")
        resources[name.strip()] = value
    return check_resources(resources, option)


def require_resources(ray: Any, resources: Mapping[str, float], address: str | None) -> None:
    """Raise :class:`RayUnavailable` unless a live node of the cluster this process is
    connected to has a CPU and every one of ``resources`` (at least the amount): work that
    asks for them would wait forever otherwise. A node may leave later (its work then waits
    for another one); only the start is checked.
    """
    if not resources:
        return
    for node in ray.nodes():
        offered = node.get("Resources") or {}
        if node.get("Alive") and offered.get("CPU", 0) >= 1:
            if all(offered.get(name, 0) >= amount for name, amount in resources.items()):
                return
    wanted = ",".join(f"{name}={amount:g}" for name, amount in resources.items())
    where = f"the Ray cluster at {address}" if address else "the local Ray instance (give --address)"
    raise RayUnavailable(
        f"--resources {wanted}: no node of {where} has them and a CPU; start one with "
        f"`ray start --address HEAD:PORT --resources '{{\"NAME\": N}}'`"
    )


def import_ray(what: str = "this backend") -> Any:
    """The ``ray`` module, or :class:`RayUnavailable` naming the extra to install."""
    try:
        import ray
    except ImportError as exc:
        raise RayUnavailable(
            f"{what} needs Ray: install formation-env[ray] (the 'ray' extra) ({exc})"
        ) from None
    return ray


def start_ray(address: str | None = None, *, num_cpus: int | None = None, quiet: bool = True) -> bool:
    """Start (no ``address``) or join (``address``) Ray in this process unless it is up
    already; returns whether this call did (and so should :func:`stop_ray`).

    Raises:
        RayUnavailable: no Ray, ``address`` unreachable, or Ray refuses to connect to it.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address is not None:
        check_address(address)
    ray = import_ray()
    if ray.is_initialized():
        return False
    common: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    common["logging_level"] = logging.WARNING if quiet else logging.INFO
    try:
        if address is None:
            _start_local(ray, num_cpus or os.cpu_count() or 1, common)
        else:
            ray.init(address=address, **common)
    except ConnectionError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RayUnavailable(f"--address {address}: {first}") from None
    return True


#: Tries of a local instance's start (:func:`start_ray` without an address).
START_ATTEMPTS = 3


def _start_local(ray: Any, num_cpus: int, common: dict[str, Any]) -> None:
    """``ray.init`` of a new local instance, tried again after a startup time-out.

    Ray waits a fixed 30 s for its raylet to register; on a machine whose cores are busy with
    other work that can run out although nothing is wrong. Each failed try is shut down
    before the next; the last one's error is raised.
    """
    for attempt in range(1, START_ATTEMPTS + 1):
        try:
            ray.init(address="local", num_cpus=num_cpus, **common)
            return
        except Exception as exc:  # Ray raises a bare Exception for the time-out
            if "timed out during startup" not in str(exc) or attempt == START_ATTEMPTS:
                raise
            ray.shutdown()


def stop_ray() -> None:
    """Disconnect from (and, when this process started it, stop) Ray."""
    import ray

    if ray.is_initialized():
        ray.shutdown()
