"""Optional numba compilation, shared by the compiled kernels of every layer.

numba is an optional dependency (the ``fast`` extra). :data:`AVAILABLE` says whether it is
installed; :func:`maybe_jit` compiles a function with the project's settings (cached on disk,
GIL released, numpy error model) or returns it unchanged, so that callers can keep a pure
numpy fallback beside the compiled path.

Threads: ``maybe_jit(parallel=True)`` functions (loops over :data:`prange`) are cached too.
:func:`resolve_threads` turns a ``threads`` argument into a count (``None``: all cores,
:func:`max_threads`); :func:`run_parallel` calls a parallel function on that many threads;
:func:`fetch_add` (an atomic add in compiled code) lets threads take work from a shared
counter. :class:`ThreadChooser` is what ``threads=None`` means to the kernels' callers: parallel
only where it is measured to win (module docstring of :mod:`formation_env.sensors.lidar`), and
:func:`set_thread_limit` (or the ``FORMATION_ENV_THREADS`` environment variable) caps it for
the whole process, as training workers do. Parallel functions run on numba's ``workqueue``
threading layer unless the user chooses another (:data:`PREFERRED_LAYER`: GNU OpenMP's
spinning threads lose badly on a shared machine). :func:`parallel_usable` is False in a
process forked after its parent ran parallel code on GNU OpenMP, where numba would terminate
the child at its first parallel launch; the callers then take their serial compiled path.
"""

from __future__ import annotations

import math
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
    "ThreadChooser",
    "fetch_add",
    "max_threads",
    "maybe_jit",
    "parallel_usable",
    "prange",
    "resolve_threads",
    "run_parallel",
    "set_thread_limit",
    "thread_limit",
]

#: Whether numba is installed (and compiled kernels are used).
AVAILABLE: bool = njit is not None

#: ``numba.prange`` (a parallel ``range`` in ``parallel=True`` functions), or ``range``.
prange = numba.prange if numba is not None else range

#: numba's threading layer used unless the user picks one (``NUMBA_THREADING_LAYER``, or
#: ``numba.config.THREADING_LAYER`` before the first parallel launch). numba's default picks
#: GNU OpenMP here, whose threads spin-wait around every parallel region: measured on 2 shared
#: cores with other processes running, a two-thread scan of 64 robots then took 30-40 ms
#: against 0.5-0.8 ms on one thread, and the 1000-robot scan 0.57x one thread; on numba's
#: own ``workqueue`` layer (threads that sleep while idle) the same calls ran 1.07x and 1.24x
#: faster than one thread (``benchmarks/threads.py``).
PREFERRED_LAYER = "workqueue"

if (
    numba is not None
    and not os.environ.get("NUMBA_THREADING_LAYER")
    and numba.config.THREADING_LAYER == "default"
):
    numba.config.THREADING_LAYER = PREFERRED_LAYER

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


def _limit_from_environment() -> int | None:
    raw = os.environ.get("FORMATION_ENV_THREADS", "").strip()
    if not raw:
        return None
    value = int(raw) if raw.isdecimal() else 0
    if value < 1:
        raise ValueError(f"FORMATION_ENV_THREADS: must be an integer >= 1, got {raw!r}")
    return value


#: Process-wide cap on what ``threads=None`` gives (:func:`set_thread_limit`); None: no cap.
_THREAD_LIMIT: int | None = _limit_from_environment()


def set_thread_limit(threads: int | None) -> None:
    """Cap what ``threads=None`` resolves to in this process (``None``: no cap, all cores).

    For processes that share the cores with others of their kind, e.g. the env workers of a
    ``SubprocVecEnv`` (one thread each unless asked). Explicit thread counts are not capped.
    Objects built before the call keep the count they resolved.

    Raises:
        ValueError: ``threads`` is not ``None`` or an integer >= 1.
    """
    global _THREAD_LIMIT
    if threads is not None:
        count = operator.index(threads) if not isinstance(threads, bool) else 0
        if count < 1:
            raise ValueError(f"threads: must be an integer >= 1, or None for no cap; got {threads!r}")
        threads = count
    _THREAD_LIMIT = threads


def thread_limit() -> int:
    """What ``threads=None`` resolves to: :func:`max_threads`, capped by :func:`set_thread_limit`."""
    every = max_threads()
    return every if _THREAD_LIMIT is None else max(1, min(every, _THREAD_LIMIT))


class ThreadChooser:
    """One thread or ``threads`` for each call of a parallel kernel, from measured times.

    What ``threads=None`` means: a call with less than ``min_work`` units of work (robots per
    scan call) runs on one thread; above it, the chooser times calls on one thread and on
    ``threads`` threads (the first call of each is a warm-up, not a sample), keeps a running
    estimate of seconds per unit of work for each (per size class: powers of two of the work;
    it follows a faster sample at once and a slower one by :attr:`ALPHA` of the difference)
    and runs the faster. It tries the slower choice again
    now and then, so that a machine that gets busy (another process on the other core) falls
    back to one thread and one that gets quiet goes parallel again, but never so often that
    the tries cost more than :attr:`BUDGET` of the time: the gap between tries is at least
    ``explore_every`` calls and at least ``(slow / fast - 1) / BUDGET`` calls (a parallel
    call that waits out a busy core's time slice costs 30-60x a serial one), and it doubles
    after every try that loses, up to :attr:`MAX_GAP`. Results never depend on the choice
    (the kernels are identical bit for bit for any thread count); only wall time does.

    Args:
        threads: the most threads a call may use (>= 1; 1 makes every call serial).
        min_work: below this much work per call, always one thread.
        explore_every: fewest calls of a class between two tries of the slower choice.
    """

    #: Weight of a slower newest sample in the running estimates.
    ALPHA = 0.3
    #: Largest share of the time the tries of the slower choice may cost.
    BUDGET = 0.02
    #: Most calls between two tries.
    MAX_GAP = 1 << 14

    def __init__(self, threads: int, min_work: int, explore_every: int = 32) -> None:
        self.threads = int(threads)
        self.min_work = int(min_work)
        self.explore_every = int(explore_every)
        self._classes: dict[int, _Class] = {}

    def _class(self, work: int) -> _Class:
        key = int(work).bit_length()
        state = self._classes.get(key)
        if state is None:
            state = self._classes[key] = _Class(self.explore_every)
        return state

    def pick(self, work: int) -> int:
        """Threads to run a call of ``work`` units on."""
        if self.threads <= 1 or work < self.min_work:
            return 1
        state = self._class(work)
        if state.serial is None:
            return 1
        if state.parallel is None:
            return self.threads
        parallel_best = state.parallel < state.serial
        if parallel_best != state.best:  # the choice flipped: its gap starts afresh
            state.best, state.since = parallel_best, 0
        state.since += 1
        if state.since >= state.gap:  # try the other one
            state.since = 0
            state.trying = True
            return 1 if parallel_best else self.threads
        return self.threads if parallel_best else 1

    def record(self, work: int, threads: int, seconds: float) -> None:
        """Note that a call of ``work`` units on ``threads`` threads took ``seconds``."""
        if self.threads <= 1 or work < self.min_work or work <= 0:
            return
        state = self._class(work)
        parallel = threads > 1
        kind = 1 if parallel else 0
        state.samples[kind] += 1
        if state.samples[kind] == 1:  # a first call loads the kernel (and starts the pool)
            return
        rate = seconds / work
        old = state.parallel if parallel else state.serial
        # Down at once, up gradually: a call is slowed by what else runs, never sped up, so a
        # fast sample is the truer one; a slow one moves the estimate by ALPHA of its excess.
        new = rate if old is None or rate < old else old + self.ALPHA * (rate - old)
        if parallel:
            state.parallel = new
        else:
            state.serial = new
        if state.serial is None or state.parallel is None:
            return
        fast, slow = sorted((state.serial, state.parallel))
        floor = max(self.explore_every, math.ceil((slow / fast - 1.0) / self.BUDGET))
        if state.trying:  # a try of the slower choice: did it win?
            state.trying = False
            won = (state.parallel < state.serial) == parallel
            state.gap = floor if won else min(self.MAX_GAP, max(floor, 2 * state.gap))
        elif not state.sized:  # both known for the first time
            state.sized, state.gap = True, floor

    def parallel_share(self) -> dict[int, str]:
        """For reports: the current choice per size class (``"serial"``, ``"parallel"``, ``"?"``)."""
        out = {}
        for key, state in sorted(self._classes.items()):
            if state.serial is None or state.parallel is None:
                out[1 << (key - 1)] = "?"
            else:
                out[1 << (key - 1)] = "parallel" if state.parallel < state.serial else "serial"
        return out


class _Class:
    """The running means of one size class of :class:`ThreadChooser`."""

    __slots__ = ("best", "gap", "parallel", "samples", "serial", "since", "sized", "trying")

    def __init__(self, gap: int) -> None:
        self.serial: float | None = None  # s per unit of work on one thread
        self.parallel: float | None = None  # ... on all
        self.gap = gap  # calls between tries of the slower choice
        self.since = 0
        self.trying = False
        self.best = False  # parallel the faster, last we looked
        self.samples = [0, 0]  # calls seen on one thread, on all
        self.sized = False  # gap set from the first estimates of both


def resolve_threads(threads: int | None) -> int:
    """The thread count ``threads`` asks for: ``None`` is :func:`thread_limit` (all cores unless
    capped); an integer >= 1 is capped at :func:`max_threads`. Without numba every valid value gives 1.

    Raises:
        ValueError: ``threads`` is not ``None`` or an integer >= 1 (the message names ``threads``).
    """
    if threads is None:
        return thread_limit()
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
