"""Stopping a training run cleanly on SIGINT (Ctrl-C) or SIGTERM.

Inside :func:`stop_on_signals` the first SIGINT or SIGTERM only sets a :class:`StopFlag`;
the backend ends ``learn`` at the next env step and the pipeline writes a checkpoint and raises
:class:`~baselines.learned.pipeline.TrainingInterrupted` (exit status ``128 + signal``: 130 for
SIGINT, 143 for SIGTERM). A second signal while the flag is set is not waited on: SIGINT raises
``KeyboardInterrupt``, SIGTERM ``SystemExit(143)``. The previous handlers come back when the
block ends. Outside the main thread (where Python cannot install handlers) the block installs
nothing and the flag is never set.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["StopFlag", "stop_on_signals"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """Set by the first handled signal; ``signum`` says which."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def is_set(self) -> bool:
        """Whether a signal asked the run to stop."""
        return self.signum is not None

    def set(self, signum: int) -> None:
        """Record ``signum`` (the first one wins)."""
        if self.signum is None:
            self.signum = int(signum)

    @property
    def name(self) -> str:
        """``SIGINT``, ``SIGTERM`` (``""`` while unset)."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_status(self) -> int:
        """``128 + signum`` (130, 143), the shell's status of a process ended by that signal."""
        return 128 + (self.signum or 0)


@contextlib.contextmanager
def stop_on_signals(flag: StopFlag) -> Iterator[StopFlag]:
    """Handle SIGINT and SIGTERM by setting ``flag`` within the block (module docstring)."""
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        if flag.is_set():
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise SystemExit(128 + signum)
        flag.set(signum)

    previous = {sig: signal.signal(sig, handler) for sig in SIGNALS}
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
