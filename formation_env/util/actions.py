"""The one rule for what an action may hold: real numbers, as every env of the package takes them.

An action (a velocity in m/s, or a normalised one in ``[-1, 1]``) is an array, a tuple or a
list of real numbers: any float or integer dtype (``int64`` counts as the whole numbers it
holds: ``[0, 1]`` is 0 and 1 m/s, then clipped like any action). A ``bool``, complex, string
or object array is refused, naming the dtype: ``True`` is not a speed, a complex velocity
would lose its imaginary part, and ``"0.1"`` is text. Every entry point (the ParallelEnv, the
vector env, the learner's single-agent and vector envs, the slot view, the SB3 adapters
through them) applies :func:`real_array` before anything is stepped.

>>> real_array([1, 2], "action").dtype.kind
'i'
>>> real_array((True, False), "action for 'nexus_1'")
Traceback (most recent call last):
...
ValueError: action for 'nexus_1': expected real numbers (a float or integer dtype), got dtype bool
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["REAL_KINDS", "all_real", "is_real", "non_real_dtype", "real_array"]

#: numpy dtype kinds an action may have: signed and unsigned integers, floats.
REAL_KINDS = "iuf"


def is_real(arr: np.ndarray) -> bool:
    """Whether ``arr``'s dtype is one an action may have (:data:`REAL_KINDS`)."""
    return arr.dtype.kind in REAL_KINDS


def all_real(values: list[Any]) -> bool:
    """Whether none of ``values`` (actions as given) holds a non-real dtype or a Python bool,
    which ``np.array`` of them all would turn into numbers beside float actions."""
    for value in values:
        if isinstance(value, np.ndarray):
            if value.dtype.kind not in REAL_KINDS:
                return False
        elif isinstance(value, (tuple, list)) and any(isinstance(x, (bool, np.bool_)) for x in value):
            return False
    return True


def non_real_dtype(value: Any, arr: np.ndarray) -> str | None:
    """The dtype to name when ``arr`` (``value`` as an array) is not real numbers, else None
    (``"bool"`` for a Python bool that ``np.asarray`` turned into a number beside a float)."""
    if not is_real(arr):
        return str(arr.dtype)
    return None if all_real([value]) else "bool"


def real_array(value: Any, what: str) -> np.ndarray:
    """``value`` as a numpy array of real numbers, its dtype kept (module docstring).

    Args:
        value: an array, tuple or list.
        what: how messages name it (``"actions"``, ``"action for 'nexus_1'"``).

    Raises:
        ValueError: ``value`` is no array of numbers, or its dtype is not real (named).
    """
    try:
        arr = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"{what}: expected real numbers, got {value!r}") from None
    dtype = non_real_dtype(value, arr)
    if dtype is not None:
        raise ValueError(f"{what}: expected real numbers (a float or integer dtype), got dtype {dtype}")
    return arr
