"""Robot ids: ``nexus_1``, ``nexus_2``, ... as in the thesis, and the labels figures show.

An id is ``nexus_<k>`` with ``k >= 1`` and no leading zero; it is never reused within an
episode. Every module that parses, sorts or labels ids uses these helpers.
"""

from __future__ import annotations

import re

__all__ = ["AGENT_NAME_PATTERN", "agent_index", "agent_title", "robot_label"]

#: Regular expression every agent id matches.
AGENT_NAME_PATTERN = r"^nexus_[1-9][0-9]*$"
_ID = re.compile(AGENT_NAME_PATTERN)


def agent_index(name: str) -> int:
    """The number ``k`` of an agent id ``nexus_k``.

    >>> agent_index("nexus_12")
    12
    >>> sorted(["nexus_10", "nexus_2", "nexus_1"], key=agent_index)   # numeric, not text order
    ['nexus_1', 'nexus_2', 'nexus_10']
    >>> agent_index("nexus_01")
    Traceback (most recent call last):
    ValueError: not an agent id: 'nexus_01' (expected nexus_1, nexus_2, ...)

    Raises:
        ValueError: ``name`` is not an agent id.
    """
    if not _ID.match(name):
        raise ValueError(f"not an agent id: {name!r} (expected nexus_1, nexus_2, ...)")
    return int(name.split("_", 1)[1])


def robot_label(name: str) -> str:
    """Short label of a robot: ``"3"`` for ``nexus_3``, other names verbatim."""
    return name.split("_", 1)[1] if _ID.match(name) else name


def agent_title(name: str) -> str:
    """Display name of a robot: ``"Nexus 3"`` for ``nexus_3``, other names verbatim."""
    return f"Nexus {robot_label(name)}" if _ID.match(name) else name
