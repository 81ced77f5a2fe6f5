"""Where a training run's wall time goes.

=================  ==========================================================================
part               what it counts (s)
=================  ==========================================================================
``env``            inside the training vector env: ``step_async``, ``step_wait``, ``reset``
                   (the simulation, the incumbents' controller, the workers' round trips)
``policy``         the rest of the rollouts: forward passes, action sampling, buffers,
                   normalisation (rollout time minus ``env`` minus the evaluation and
                   checkpoint work done inside a rollout)
``update``         between the end of a rollout and the start of the next (gradient steps)
``evaluation``     validation and test episodes, the baselines' included
``checkpoint``     checkpoints and the final files
``other``          the remainder of ``wall``: imports, building envs and the model, figures
=================  ==========================================================================

``wall`` runs from :func:`~baselines.learned.pipeline.run_training` being called to its return; a
resumed run adds the time of the sessions before it (kept in each checkpoint).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields

__all__ = ["TimeSplit"]

_PARTS = ("env", "policy", "update", "evaluation", "checkpoint")


@dataclass
class TimeSplit:
    """Seconds per part of a run (module docstring); ``wall`` is the total."""

    env: float = 0.0
    policy: float = 0.0
    update: float = 0.0
    evaluation: float = 0.0
    checkpoint: float = 0.0
    wall: float = 0.0

    @property
    def accounted(self) -> float:
        """The sum of the parts, s."""
        return sum(getattr(self, part) for part in _PARTS)

    @property
    def other(self) -> float:
        """``wall`` not accounted for by the other parts, s."""
        return self.wall - self.accounted

    @contextlib.contextmanager
    def measure(self, part: str) -> Iterator[None]:
        """Add the wall time of the ``with`` block to ``part``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            setattr(self, part, getattr(self, part) + time.perf_counter() - start)

    def plus(self, other: TimeSplit) -> TimeSplit:
        """Part-wise sum."""
        return TimeSplit(**{f.name: getattr(self, f.name) + getattr(other, f.name) for f in fields(self)})

    def to_dict(self) -> dict[str, float]:
        """Every part and ``other``, s."""
        return {**asdict(self), "other": self.other}

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> TimeSplit:
        """Inverse of :meth:`to_dict` (``other`` is derived, so ignored)."""
        return cls(**{f.name: float(data.get(f.name, 0.0)) for f in fields(cls)})

    def summary(self) -> str:
        """``env 12.3 s (41 %), policy ...``: each part with its share of ``wall``.

        >>> TimeSplit(env=3.0, update=1.0, wall=4.0).summary()
        'env 3.0 s (75 %), policy 0.0 s (0 %), update 1.0 s (25 %), evaluation 0.0 s (0 %), checkpoint 0.0 s (0 %), other 0.0 s (0 %)'
        """
        wall = self.wall or 1.0
        parts = [*_PARTS, "other"]
        return ", ".join(
            f"{p} {getattr(self, p):.1f} s ({100 * getattr(self, p) / wall:.0f} %)" for p in parts
        )
