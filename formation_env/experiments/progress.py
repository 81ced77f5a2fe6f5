"""Progress on stderr: bars for one run on a terminal, plain lines for logs.

:class:`RunProgress` draws two `tqdm <https://tqdm.github.io>`_ bars, one after the other:

* ``NAME``: simulated seconds, ``0 .. world.max_time``;
* ``NAME: files``: the outputs written so far (metrics, recording, config, each figure, the
  GIF and the MP4), with the one being written shown after the bar.

Both stay on screen when they end (``leave=True``), so a finished ``reproduce`` shows one pair
of lines per experiment. Nothing is drawn when progress is disabled, when tqdm is not installed
or when stderr is not a terminal (logs, CI): tqdm's ``disable=None``.

Where no bar is drawn (:func:`bars_shown` is False: ``make demo > log``, CI), :class:`Milestones`
writes plain lines instead, one per finished item with the count and the wall time so far::

    basic_4: done (1 of 8, 14 s)
    benchmark: 12 of 40 cells (31 s)
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TextIO

__all__ = ["Milestones", "RunProgress", "bars_shown"]


def bars_shown(stream: TextIO | None = None) -> bool:
    """Whether progress bars are drawn on ``stream`` (default: stderr): it is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Milestones:
    """Plain progress lines for a log: ``LABEL: done (k of n, T s)`` per finished item, or,
    with ``unit``, ``WHAT: k of n UNIT (T s)`` at each tenth of the way and at the end.

    Args:
        total: items to finish.
        log: where the lines go.
        unit: count in tenths of ``total`` (``"cells"``) under the name ``what``; None: a
            line per item, named by :meth:`done`'s label.
        what: the name of the lines with a ``unit``.
        clock: seconds (wall time, for the elapsed figure only).
    """

    def __init__(
        self,
        total: int,
        log: Callable[[str], None],
        *,
        unit: str | None = None,
        what: str = "",
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.total, self.log, self.unit, self.what, self.clock = int(total), log, unit, what, clock
        self.count, self.started = 0, clock()

    def elapsed(self) -> float:
        """Wall seconds since the milestones began."""
        return self.clock() - self.started

    def done(self, label: str = "") -> None:
        """One more item is finished (``label`` names it when there is no ``unit``)."""
        self.count += 1
        k, n, seconds = self.count, self.total, self.elapsed()
        if self.unit is None:
            self.log(f"{label}: done ({k} of {n}, {seconds:.0f} s)")
        elif k == n or (10 * k) // max(n, 1) > (10 * (k - 1)) // max(n, 1):
            self.log(f"{self.what}: {k} of {n} {self.unit} ({seconds:.0f} s)")


class _NoBar:
    """Stands in for a tqdm bar when no bar is drawn."""

    n = 0.0
    total = 0

    def update(self, _amount: float = 1) -> None:
        pass

    def set_postfix_str(self, _text: str) -> None:
        pass

    def close(self) -> None:
        pass


class RunProgress:
    """The simulation bar, then the output bar, of one run.

    Args:
        label: the bars' description (the scenario name).
        total_time: simulated seconds the episode will last, s.
        enabled: draw bars at all (False: every method does nothing).
    """

    def __init__(self, label: str, total_time: float, *, enabled: bool = True) -> None:
        self.label = label
        self.total_time = float(total_time)
        self._tqdm: Any = None
        if enabled:
            try:
                from tqdm import tqdm as bar_class
            except ImportError:  # tqdm is optional: no bars
                bar_class = None
            self._tqdm = bar_class
        self._simulation = self._bar(total=round(self.total_time, 1), desc=label, unit="sim s")
        self._files: Any = None

    def _bar(self, **options: Any) -> Any:
        if self._tqdm is None:
            return _NoBar()
        # disable=None: no bar when stderr is not a terminal; leave=True: the bar stays.
        return self._tqdm(file=sys.stderr, disable=None, leave=True, **options)

    def simulated(self, time: float) -> None:
        """The episode has reached simulated ``time`` (s)."""
        bar = self._simulation
        bar.update(round(min(time, self.total_time), 1) - bar.n)  # redraws at tqdm's own pace

    def start_files(self, count: int) -> None:
        """The simulation is over; ``count`` output files follow (closes the first bar)."""
        self._simulation.close()
        self._files = self._bar(total=count, desc=f"{self.label}: files", unit="file")

    @contextmanager
    def writing(self, name: str) -> Iterator[None]:
        """Show ``name`` as the file being written; count it as written when the block ends."""
        bar = self._files if self._files is not None else _NoBar()
        bar.set_postfix_str(name)
        yield
        bar.update(1)

    def close(self) -> None:
        """Close whichever bars are open (also after an error)."""
        self._simulation.close()
        if self._files is not None:
            if self._files.n == self._files.total:
                self._files.set_postfix_str("")  # done: the last file's name would mislead
            self._files.close()
