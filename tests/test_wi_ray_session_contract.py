"""The one-line reasons of the Ray session helpers (``formation_env/integrations/ray_session.py``),
without Ray: ``check_address`` names why the TCP probe failed (``timed out`` for a time-out,
the OS's reason otherwise, the exception's type when the OS gives none), and ``import_ray``
without Ray installed names what needs it ("this backend" by default) and the extra to install.
"""

from __future__ import annotations

import sys

import pytest

from formation_env.integrations import ray_session
from formation_env.integrations.ray_session import RayUnavailable, check_address, import_ray

HINT = "; start one with `ray start --head` and pass the address it prints, or drop --address for a local instance"


@pytest.mark.parametrize(
    ("error", "reason"),
    [
        (TimeoutError("timed out after 3 s"), "timed out"),
        (ConnectionRefusedError(111, "Connection refused"), "Connection refused"),
        (OSError(113, "No route to host"), "No route to host"),
        (ConnectionResetError(), "ConnectionResetError"),
    ],
)
def test_check_address_names_why_the_probe_failed(monkeypatch, error, reason) -> None:
    probed = []

    def refuse(target, timeout):
        probed.append((target, timeout))
        raise error

    monkeypatch.setattr(ray_session.socket, "create_connection", refuse)
    with pytest.raises(RayUnavailable) as caught:
        check_address("ray://head:10001", timeout=0.5)
    assert str(caught.value) == f"--address ray://head:10001: no Ray cluster reachable there ({reason}){HINT}"
    assert probed == [(("head", 10001), 0.5)]


def test_import_ray_without_ray_names_the_backend_and_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(
        RayUnavailable, match=r"^this backend needs Ray: install formation-env\[ray\] \(the 'ray' extra\) \("
    ):
        import_ray()
    with pytest.raises(RayUnavailable, match=r"^the sweep needs Ray: install formation-env\[ray\]"):
        import_ray("the sweep")
