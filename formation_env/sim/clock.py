"""Simulated time on the control grid: step counts to seconds, without float drift.

Adding ``control_dt`` (0.1 s) to a float clock step by step drifts off the grid: after 134
steps such a clock reads ``13.399999999999968``, and a spawn due at 30 s is logged with
``delay: -1.78e-15``. Here a time is computed from its step count, ``steps * control_dt``,
and rounded to the decimals of ``control_dt`` (:func:`grid_decimals`), so it is the float
nearest to the decimal time: ``repr`` of the time after 134 steps of 0.1 s is ``13.4``, a
multiple of ``control_dt`` exactly as printed. A control period without a short decimal form
(1/30 s) is rounded to :data:`TIME_DECIMALS` decimals.

Durations between two times (delays, waits, settling times) go through :func:`elapsed`, which
rounds to :data:`TIME_DECIMALS`, far below any control period, so that ``30.1 - 30.0`` is
``0.1``, not ``0.10000000000000142``.

>>> grid_decimals(0.1), grid_decimals(0.25), grid_decimals(1.0)
(1, 2, 0)
>>> grid_time(134, 0.1)
13.4
>>> elapsed(30.1, 30.0)
0.1
"""

from __future__ import annotations

__all__ = ["TIME_DECIMALS", "elapsed", "grid_decimals", "grid_time"]

#: Decimals (s) to which times and durations are resolved: 1 ns.
TIME_DECIMALS = 9


def grid_decimals(control_dt: float) -> int:
    """The fewest decimals that write ``control_dt`` (s) exactly, at most :data:`TIME_DECIMALS`."""
    for decimals in range(TIME_DECIMALS):
        if round(control_dt, decimals) == control_dt:
            return decimals
    return TIME_DECIMALS


def grid_time(steps: int, control_dt: float, decimals: int | None = None) -> float:
    """Simulated time (s) after ``steps`` control periods of ``control_dt`` s.

    ``decimals`` defaults to :func:`grid_decimals` of ``control_dt`` (pass it to save the
    search in a loop).
    """
    if decimals is None:
        decimals = grid_decimals(control_dt)
    return round(steps * control_dt, decimals) + 0.0  # + 0.0: never -0.0


def elapsed(later: float, earlier: float) -> float:
    """``later - earlier`` (s), rounded to :data:`TIME_DECIMALS` (``0.0``, never ``-0.0``)."""
    return round(later - earlier, TIME_DECIMALS) + 0.0
