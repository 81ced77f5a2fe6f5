"""The Ray instance a ``train.py --backend rllib`` run uses: a local one, or a running cluster.

==========================  ====================================================================
``--address``               then
==========================  ====================================================================
not given                   a new local Ray instance sized to this machine
                            (``num_cpus=os.cpu_count()``, no dashboard, worker logs not echoed);
                            never an existing cluster, even one started with ``ray start`` here
``HOST:PORT``               joins the cluster whose head (GCS) listens there
                            (``ray start --head --port PORT`` on the head machine)
``ray://HOST:PORT``         joins through the Ray Client server (default port 10001)
``auto``                    joins the cluster ``ray start`` started on this machine
==========================  ====================================================================

Before ``ray.init`` is called with an address, :func:`check_address` opens a TCP connection to
it with a short timeout (``ray.init`` itself may retry for minutes against a port where nothing
listens): a refused or timed-out connection raises :class:`RayAddressError`, one line naming
the address, which ``train.py`` prints and exits 2 on. Usage statistics are switched off
(``RAY_USAGE_STATS_ENABLED=0``) unless the environment says otherwise.
"""

from __future__ import annotations

import logging
import os
import socket

__all__ = ["PROBE_TIMEOUT_S", "RayAddressError", "check_address", "parse_address", "start_ray", "stop_ray"]

#: Seconds :func:`check_address` waits for the TCP connection.
PROBE_TIMEOUT_S = 5.0


class RayAddressError(ValueError):
    """``--address`` names no reachable Ray cluster (one line)."""


def parse_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``; None for ``auto``.

    >>> parse_address("127.0.0.1:6379"), parse_address("ray://head:10001"), parse_address("auto")
    (('127.0.0.1', 6379), ('head', 10001), None)

    Raises:
        RayAddressError: anything else (no port, a port that is not a number).
    """
    text = address.strip()
    if text == "auto":
        return None
    rest = text.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise RayAddressError(f"--address {address!r}: expected HOST:PORT, ray://HOST:PORT or auto")
    return host.strip("[]"), int(port)


def check_address(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Raise :class:`RayAddressError` unless something accepts TCP connections at
    ``address`` within ``timeout`` s (``auto`` is left to Ray)."""
    target = parse_address(address)
    if target is None:
        return
    host, port = target
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise RayAddressError(
            f"--address {address}: no Ray cluster reachable there ({reason}); "
            "start one with `ray start --head --port PORT` or drop --address for a local instance"
        ) from None


def start_ray(address: str | None = None, *, quiet: bool = False) -> dict[str, float]:
    """Start (no ``address``) or join (``address``) Ray in this process; returns the cluster's
    resources (``{"CPU": n, ...}``).

    Raises:
        RayAddressError: ``address`` is unreachable, or Ray refuses to connect to it.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address is not None:
        check_address(address)
    import ray

    level = logging.WARNING if quiet else logging.INFO
    common = {"include_dashboard": False, "log_to_driver": False, "logging_level": level}
    try:
        if address is None:
            ray.init(address="local", num_cpus=os.cpu_count() or 1, **common)
        else:
            ray.init(address=address, **common)
    except ConnectionError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RayAddressError(f"--address {address}: {first}") from None
    return dict(ray.cluster_resources())


def stop_ray() -> None:
    """Disconnect from (and, when this process started it, stop) Ray."""
    import ray

    if ray.is_initialized():
        ray.shutdown()
