"""Progress of one run on stderr: the simulation in simulated seconds, then every output file.

:class:`RunProgress` draws two `tqdm <https://tqdm.github.io>`_ bars, one after the other:

* ``NAME``: simulated seconds, ``0 .. world.max_time``;
* ``NAME: files``: the outputs written so far (metrics, recording, config, each figure, the
  GIF and the MP4), with the one being written shown after the bar.

Both stay on screen when they end (``leave=True``), so a finished ``reproduce`` shows one pair
of lines per experiment. Nothing is drawn when progress is disabled, when tqdm is not installed
or when stderr is not a terminal (logs, CI): tqdm's ``disable=None``.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["RunProgress"]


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
