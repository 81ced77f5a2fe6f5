"""Optional numba compilation, shared by the compiled kernels of every layer.

numba is an optional dependency (the ``fast`` extra). :data:`AVAILABLE` says whether it is
installed; :func:`maybe_jit` compiles a function with the project's settings (cached on disk,
GIL released, numpy error model) or returns it unchanged, so that callers can keep a pure
numpy fallback beside the compiled path.

Threads: ``maybe_jit(parallel=True)`` functions (loops over :data:`prange`) are cached too.
:func:`resolve_threads` turns a ``threads`` argument into a count (``None``: all cores,
:func:`max_threads`); :func:`run_parallel` calls a parallel function on that many threads;
:func:`fetch_add` (an atomic add in compiled code) lets threads take work from a shared
counter. :func:`parallel_usable` is False in a process forked after its parent ran parallel
code on GNU OpenMP, where numba would terminate the child at its first parallel launch; the
callers then take their serial compiled path.
"""

from __future__ import annotations

import operator
import os
import threading
from collections.abc import Callable
from typing import Any, TypeVar

try:  # numba is optional
    import numba
    from numba import njit
    from numba.core import cgutils, types
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    njit = None

__all__ = [
    "AVAILABLE",
    "fetch_add",
    "max_threads",
    "maybe_jit",
    "parallel_usable",
    "prange",
    "resolve_threads",
    "run_parallel",
]

#: Whether numba is installed (and compiled kernels are used).
AVAILABLE: bool = njit is not None

#: ``numba.prange`` (a parallel ``range`` in ``parallel=True`` functions), or ``range``.
prange = numba.prange if numba is not None else range

#: Serialises launches of parallel functions: numba's ``workqueue`` threading layer aborts the
#: process when two Python threads launch parallel work at once.
_LAUNCH_LOCK = threading.Lock()

#: Set in a process forked after its parent ran parallel code on GNU OpenMP (numba's ``omp``
#: threading layer): numba would terminate such a child at its first parallel launch.
_FORKED_FROM_OPENMP = False


def _after_fork_in_child() -> None:  # pragma: no cover - runs in forked children
    global _FORKED_FROM_OPENMP
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel launch yet: the child may use threads
        return
    if layer == "omp":
        _FORKED_FROM_OPENMP = True


if numba is not None and hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def parallel_usable() -> bool:
    """Whether parallel compiled functions may run here: numba is installed, and this is not a
    process forked after its parent ran parallel code on GNU OpenMP (callers fall back to their
    serial compiled path there, with the same results)."""
    return AVAILABLE and not _FORKED_FROM_OPENMP


F = TypeVar("F", bound=Callable[..., Any])


if numba is not None and not numba.config.DISABLE_JIT:

    @intrinsic
    def fetch_add(typingctx, counter, index, value):
        """In compiled code: atomically add ``value`` to ``counter[index]`` (an int64 array) and
        return the value before, so that threads can take work from a shared counter."""
        if not (
            isinstance(counter, types.Array)
            and counter.dtype == types.int64
            and counter.ndim == 1
            and isinstance(index, types.Integer)
            and value == types.int64
        ):
            return None

        def codegen(context, builder, signature, args):
            array_type = signature.args[0]
            array = context.make_array(array_type)(context, builder, args[0])
            pointer = cgutils.get_item_pointer(context, builder, array_type, array, [args[1]])
            return builder.atomic_rmw("add", pointer, args[2], "monotonic")

        return types.int64(counter, index, value), codegen

else:  # pragma: no cover - exercised only without numba (or with NUMBA_DISABLE_JIT=1)

    def fetch_add(counter, index, value):
        """``counter[index] += value``; returns the value before (no threads run Python code)."""
        before = int(counter[index])
        counter[index] = before + value
        return before


def max_threads() -> int:
    """Threads a compiled parallel function can use: ``numba.config.NUMBA_NUM_THREADS`` (all
    cores unless the ``NUMBA_NUM_THREADS`` environment variable says fewer); 1 without numba."""
    return int(numba.config.NUMBA_NUM_THREADS) if numba is not None else 1


def resolve_threads(threads: int | None) -> int:
    """The thread count ``threads`` asks for: ``None`` is :func:`max_threads` (all cores); an
    integer >= 1 is capped at :func:`max_threads`. Without numba every valid value gives 1.

    Raises:
        ValueError: ``threads`` is not ``None`` or an integer >= 1 (the message names ``threads``).
    """
    if threads is None:
        return max_threads()
    try:
        count = operator.index(threads) if not isinstance(threads, bool) else None
    except TypeError:
        count = None
    if count is None or count < 1:
        raise ValueError(f"threads: must be an integer >= 1, or None for all cores; got {threads!r}")
    return min(count, max_threads())


def run_parallel(fn: Callable[..., Any], threads: int, *args: Any) -> Any:
    """``fn(*args)`` for a compiled ``parallel=True`` ``fn``, on ``threads`` threads (at most
    :func:`max_threads`).

    ``numba.set_num_threads`` is called only when the calling thread's count differs from
    ``threads``, and restored afterwards (a few microseconds each way); launches are serialised
    by a lock (see :data:`_LAUNCH_LOCK`).
    """
    threads = min(threads, max_threads())
    with _LAUNCH_LOCK:
        before = numba.get_num_threads()
        if before == threads:
            return fn(*args)
        numba.set_num_threads(threads)
        try:
            return fn(*args)
        finally:
            numba.set_num_threads(before)


def maybe_jit(fn: F | None = None, *, inline: bool = False, parallel: bool = False) -> Any:
    """Compile ``fn`` with numba when it is installed; without numba return ``fn`` itself.

    ``inline=True`` asks numba to inline the function into its compiled callers;
    ``parallel=True`` compiles ``numba.prange`` loops to run on several threads (without numba
    ``prange`` must fall back to ``range``). Usable as ``@maybe_jit`` or
    ``@maybe_jit(inline=True)``.
    """

    def wrap(f: F) -> F:
        if not AVAILABLE:
            return f
        options: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
        if inline:
            options["inline"] = "always"
        if parallel:
            options["parallel"] = True
        return njit(**options)(f)

    return wrap if fn is None else wrap(fn)
