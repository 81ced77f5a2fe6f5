"""Per-agent infos of :class:`~formation_env.env.FormationParallelEnv`, built on first read.

``infos[agent]`` of a step is an :class:`AgentInfo`: a ``dict`` whose ground-truth entries
(``position``, ``velocity``, ``neighbors``) are materialised from the step's arrays the first
time anything reads it. Until then it holds only the cheap entries (``collision``, ``time``,
``events``), so a loop that never reads the infos (training, benchmarks) pays one small dict
per agent instead of the neighbour dicts of every edge: at 1000 robots about 6000 of them.

What it looks like from outside is the dict it replaces: the same keys in the same order
(``position``, ``velocity``, ``neighbors``, ``collision``, ``time``, ``events``, and
``spawn_delay`` when set), ``isinstance(info, dict)``, ``==`` with plain dicts, ``repr``,
``json.dumps``, ``copy.copy`` / ``copy.deepcopy`` and ``pickle`` (the last three give plain
dicts). Values are fixed at the step that made them: the arrays are snapshots of that step
(fresh arrays, never views of pymunk's buffers), so reading an info later gives the same
values as reading it at once.

The shared per-step arrays live in one :class:`StepTruth` that every agent's info points to.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["AgentInfo", "StepTruth"]


class StepTruth:
    """The arrays one step's infos are built from (all fresh arrays of that step).

    Args:
        names: robot ids in world row order (``World.names`` of the step).
        positions: (n, 2) robot centres, world frame, m.
        velocities: (n, 2) robot velocities, world frame, m/s.
        bounds: (n + 1,) edges of row i are ``bounds[i]:bounds[i + 1]``.
        target: (E,) target row of each directed edge.
        distance: (E,) centre distance of each edge, m.
        error: (E,) edge error ``e_ij``, m.
    """

    __slots__ = ("_lists", "bounds", "distance", "error", "names", "positions", "target", "velocities")

    def __init__(
        self,
        names: list[str],
        positions: np.ndarray,
        velocities: np.ndarray,
        bounds: np.ndarray,
        target: np.ndarray,
        distance: np.ndarray,
        error: np.ndarray,
    ) -> None:
        self.names = names
        self.positions = positions
        self.velocities = velocities
        self.bounds = bounds
        self.target = target
        self.distance = distance
        self.error = error
        self._lists: tuple[list, list, list, list] | None = None

    def neighbors(self, row: int) -> dict[str, dict[str, float]]:
        """``{id: {"distance": m, "error": m}}`` over the out-edges of world row ``row``."""
        if self._lists is None:  # once per step, shared by every agent that is read
            names = self.names
            self._lists = (
                [names[j] for j in self.target.tolist()],
                self.distance.tolist(),
                self.error.tolist(),
                self.bounds.tolist(),
            )
        who, dist, err, bounds = self._lists
        return {who[m]: {"distance": dist[m], "error": err[m]} for m in range(bounds[row], bounds[row + 1])}


class AgentInfo(dict):
    """One agent's infos of one step; a ``dict`` materialised on first read (module docstring).

    Built as ``info = AgentInfo(collision=..., time=..., events=...)`` (the cheap entries, in
    order, and ``spawn_delay`` when set) followed by :meth:`attach`; dict's own constructor
    does the work, so making one costs little more than making the plain dict.
    """

    __slots__ = ("_src",)

    def attach(self, truth: StepTruth, row: int) -> AgentInfo:
        """Make the ground truth of world row ``row`` of ``truth`` appear on first read."""
        self._src = (truth, row)
        return self

    def _fill(self) -> None:
        # Until filled the dict holds the cheap entries: never empty, so C code that looks at
        # the size first (json's encoder) sees a non-empty mapping and asks for ``items()``.
        try:
            src = self._src
        except AttributeError:  # never attached: a plain dict
            return
        if src is None:
            return
        self._src = None
        truth, row = src
        rest = dict(dict.items(self))
        dict.clear(self)
        dict.update(
            self,
            position=truth.positions[row],
            velocity=truth.velocities[row],
            neighbors=truth.neighbors(row),
        )
        dict.update(self, rest)

    # Reading: fill first, then behave as the dict.
    def __getitem__(self, key: str) -> Any:
        self._fill()
        return dict.__getitem__(self, key)

    def __contains__(self, key: object) -> bool:
        self._fill()
        return dict.__contains__(self, key)

    def __iter__(self) -> Iterator[str]:
        self._fill()
        return dict.__iter__(self)

    def __reversed__(self) -> Iterator[str]:
        self._fill()
        return dict.__reversed__(self)

    def __len__(self) -> int:
        self._fill()
        return dict.__len__(self)

    def __repr__(self) -> str:
        self._fill()
        return dict.__repr__(self)

    def __eq__(self, other: object) -> bool:
        self._fill()
        if isinstance(other, AgentInfo):
            other._fill()
        return dict.__eq__(self, other)

    def __ne__(self, other: object) -> bool:
        result = self.__eq__(other)
        return result if result is NotImplemented else not result

    __hash__ = None  # type: ignore[assignment]  # as dict's

    def get(self, key: str, default: Any = None) -> Any:
        self._fill()
        return dict.get(self, key, default)

    def keys(self):  # type: ignore[override]
        self._fill()
        return dict.keys(self)

    def values(self):  # type: ignore[override]
        self._fill()
        return dict.values(self)

    def items(self):  # type: ignore[override]
        self._fill()
        return dict.items(self)

    def __or__(self, other: Any) -> dict:
        self._fill()
        return dict(dict.items(self)) | other

    def __ror__(self, other: Any) -> dict:
        self._fill()
        return other | dict(dict.items(self))

    # Writing: fill first, so the entries keep their order and nothing is overwritten later.
    def __setitem__(self, key: str, value: Any) -> None:
        self._fill()
        dict.__setitem__(self, key, value)

    def __delitem__(self, key: str) -> None:
        self._fill()
        dict.__delitem__(self, key)

    def __ior__(self, other: Any) -> AgentInfo:
        self._fill()
        dict.update(self, other)
        return self

    def update(self, *args: Any, **kwargs: Any) -> None:
        self._fill()
        dict.update(self, *args, **kwargs)

    def setdefault(self, key: str, default: Any = None) -> Any:
        self._fill()
        return dict.setdefault(self, key, default)

    def pop(self, key: str, *default: Any) -> Any:
        self._fill()
        return dict.pop(self, key, *default)

    def popitem(self) -> tuple[str, Any]:
        self._fill()
        return dict.popitem(self)

    def clear(self) -> None:
        self._src = None
        dict.clear(self)

    # Copies and pickles are plain dicts.
    def copy(self) -> dict:  # type: ignore[override]
        self._fill()
        return dict(dict.items(self))

    def __copy__(self) -> dict:
        return self.copy()

    def __deepcopy__(self, memo: dict) -> dict:
        return copy.deepcopy(self.copy(), memo)

    def __reduce__(self) -> tuple:
        return (dict, (self.copy(),))

    def __reduce_ex__(self, protocol: int) -> tuple:  # type: ignore[override]
        return self.__reduce__()
