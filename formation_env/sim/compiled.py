"""Optional numba compilation, shared by the compiled kernels of every layer.

numba is an optional dependency (the ``fast`` extra). :data:`AVAILABLE` says whether it is
installed; :func:`maybe_jit` compiles a function with the project's settings (cached on disk,
GIL released, numpy error model) or returns it unchanged, so that callers can keep a pure
numpy fallback beside the compiled path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

try:  # numba is optional
    from numba import njit
except ImportError:  # pragma: no cover - exercised only without numba
    njit = None

__all__ = ["AVAILABLE", "maybe_jit"]

#: Whether numba is installed (and compiled kernels are used).
AVAILABLE: bool = njit is not None

F = TypeVar("F", bound=Callable[..., Any])


def maybe_jit(fn: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``fn`` with numba when it is installed; without numba return ``fn`` itself.

    ``inline=True`` asks numba to inline the function into its compiled callers. Usable as
    ``@maybe_jit`` or ``@maybe_jit(inline=True)``.
    """

    def wrap(f: F) -> F:
        if not AVAILABLE:
            return f
        options: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
        if inline:
            options["inline"] = "always"
        return njit(**options)(f)

    return wrap if fn is None else wrap(fn)
