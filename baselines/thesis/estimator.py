"""Distance-mismatch estimator (thesis Section 4.5, Section 5.2.3, Algorithm 8, appendix 12.3).

When two neighbors disagree on the desired distance of their edge, plain gradient control
settles at a compromise distance while the pair drifts. The estimator adds, for the neighbors
``k`` a robot *estimates*,

    u = c * sum_k unit_k * e_k  -  c2 * sum_{k estimated} unit_k * mu_hat_k
    mu_hat_dot_k = rate * (e_k - mu_hat_k)             (rate = 2, c2 = 2.9)

integrated by forward Euler with the control period ``dt`` (simulated seconds, passed in by the
caller; never wall time). The estimate is updated first and the updated value is used in the
same step, as in the appendix code. ``unit_k`` is the unit vector towards neighbor ``k`` and
``e_k`` its error (m), see :mod:`baselines.thesis.gradient`.

Sign convention. Section 4.5 writes ``u = -c1 B D_z D_z~ e - c2 S1 D_z (mu - mu_hat)`` with
``z_k = p_tail - p_head`` (pointing from the neighbor to the estimating robot), so the
``mu_hat`` term is ``+c2 z_k mu_hat_k = -c2 |z_k| unit_k mu_hat_k``. The appendix code
(``U = c*BbDz.Dzt.Ed - 2.9*S1bDz.mu_hat`` with ``S1bDz`` the rows ``(x_k, y_k)/distance_k``)
has the same sign but normalised by the distance. We follow the appendix, as ``docs/thesis.md``
does: the compensation is ``-c2 * unit_k * mu_hat_k``, pushing a robot *away* from a
neighbor it keeps finding too far (``mu_hat_k > 0``), which cancels the attraction the
mismatch causes.

Variants
--------
:class:`AppendixEstimator` (``variant="appendix"``) is faithful to Algorithm 8 and the appendix.
Which neighbors it estimates depends only on the number ``n`` of neighbors and on the signs of
the first (``x0, y0``), last (``xL, yL``) and penultimate (``xP``) neighbors' coordinates:

* ``n == 2``: one neighbor; the last one if ``x0 < 0 and y0 < 0 and xL < 0 and yL > 0``,
  otherwise the first one.
* ``n >= 3``: two slots; the last and the penultimate if additionally ``xP > 0``, otherwise
  only the first one (the second slot then has no neighbor).
* ``n <= 1``: nothing is estimated. The thesis defines ``mu_hat`` only for ``n = 2`` (a
  scalar) and ``n >= 3`` (a 2-vector); its code would reuse a stale estimate or crash.

Its quirks, each a flag (``True`` reproduces the appendix):

* ``reset_each_scan``: the appendix re-creates ``mu_hat = 0`` in the callback that receives
  ``n``, which fires on every scan, so the estimate never integrates beyond one step:
  ``mu_hat = rate * e * dt``. With ``False``, ``mu_hat`` persists while the number of slots
  stays the same (it is reset when it changes, as re-creating it would).
* ``transpose_bug``: with two slots the appendix multiplies the 2x2 matrix whose rows are the
  estimated unit vectors by ``mu_hat`` (``M @ mu_hat``) instead of ``M.T @ mu_hat``, mixing x
  and y. With one estimated neighbor in two slots (second row zero) it drops the y part.
* ``line19_bug``: Algorithm 8 line 19 (appendix line 134) updates the unused second slot with
  ``mu_hat_dot[1] = 2 * mu_hat[1]`` (the intended ``E[-1] - mu_hat[1]`` is commented out): it
  grows instead of decaying. With ``False`` the unused slot is held at zero. It only matters
  when ``reset_each_scan=False``.

The thesis notes that this rule fails to pick exactly one end per edge for many shapes.

:class:`CorrectedEstimator` (``variant="corrected"``) follows the equations: ``mu_hat`` persists
per neighbor across scans (neighbors are associated between scans by nearest bearing, greedily,
within ``match_tol`` rad; an unmatched neighbor starts at 0) and each robot estimates the
neighbors whose bearing lies in ``[0, pi)`` (world frame = robot frame under the common
heading), tested on the components as ``y > 0 or (y == 0 and x > 0)``. The two ends of an edge
see exactly opposite vectors, so for any shape exactly one end estimates each edge (with exact
bearings; perception noise can flip an almost horizontal edge at one end).

One common heading (both variants)
----------------------------------
Both rules read neighbor coordinates in the robot's own frame, so they pick one end per edge
only when every robot has the same heading: with headings ``0`` and ``pi`` the two ends see
the *same* vector and both estimate the edge, or neither does. No rule a robot can evaluate
from its own scan and its own state can replace the common frame: two robots alone, with
the same ``d``, headings ``pi`` apart, see identical scans (the other robot at the same
bearing and distance), so any such rule makes the same choice at both ends, and the
symmetry persists in closed loop. (A compass would give each robot the shared frame; these
robots carry only a LIDAR.) Measured on the ``mismatch_4`` geometry, corrected variant,
``c2 = c = 0.5``, no dead zone, 90 s: steady centroid drift 3.6e-12 m/s with headings
``0, 0, 0, 0``, but 0.022 m/s with ``0, pi, 0, pi`` and 0.024 m/s with
``pi/2, -pi/2, pi/2, -pi/2`` (steady RMS error 0.16 m, against 0.045 m). So the estimator
is refused instead of degrading silently: :func:`check_common_heading` raises
:class:`formation_env.ConfigError` when a scenario's robots (initial, spawned, joining) do
not all share one heading (equal modulo ``2 pi`` within :data:`HEADING_TOL`), and
:meth:`baselines.ThesisController.from_env` calls it with ``env.headings`` (config facts)
whenever an estimator is requested.

Closed-loop note (what the gains do)
------------------------------------
``mu_hat_dot = rate (e - mu_hat)`` makes ``mu_hat`` a low-pass copy of the robot's own error,
so in steady state the estimating end pulls on an estimated edge with ``(c - c2) e`` instead of
``c e``. Only ``c2 = c`` removes that end's pull (the other end's ``d`` then sets the edge:
no disagreement, no drift); ``c2 > c`` makes it push, and ``c2 > 2c`` gives the edge negative
total stiffness. With ``reset_each_scan`` the appendix has ``mu_hat = rate * dt * e``, a pull of
``(c - c2 * rate * dt) e = (0.5 - 0.58) e`` at ``dt = 0.1 s``: the thesis's ``c2 = 2.9``,
"found by trial", nearly cancels the estimating end's pull, which is why it had to be re-tuned
whenever the mismatch (or the loop's ``Delta T``) changed. Measured in an ideal kinematic loop
(exact scans, ``p += u dt``, ``dt = 0.1 s``, the 4-robot shape, robot 4 ``d = 1.0 m``, the
others 0.9 m, 90 s): no estimator drifts about 2 m; ``"appendix"`` with ``c2 = 2.9`` stops;
``"corrected"`` stops with ``c2 = 0.5`` (``= c``), still drifts with ``c2 = 0.8`` and tears the
formation apart with ``c2 >= 1.5``, including the thesis's 2.9. Use ``c2 = c`` with the
corrected variant.

The gain-independent estimator that the thesis recommends (de Marina) is not implemented: its
equations are not in the thesis (``docs/thesis.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from baselines.thesis.perception import Neighbors
from formation_env.config import ConfigError

__all__ = [
    "HEADING_TOL",
    "AppendixEstimator",
    "AppendixState",
    "CorrectedEstimator",
    "CorrectedState",
    "Estimator",
    "EstimatorOutput",
    "EstimatorVariant",
    "check_common_heading",
    "estimates_neighbor",
    "make_estimator",
]

EstimatorVariant = Literal["appendix", "corrected"]

#: Headings closer than this (rad, modulo 2 pi) count as one heading.
HEADING_TOL = 1e-9


@dataclass(frozen=True)
class EstimatorOutput:
    """One estimator step of one robot.

    ``compensation`` (m/s, shape ``(2,)``) is the term added to the raw gradient command,
    ``-c2 * sum unit_k * mu_hat_k`` (or the appendix's transposed version). ``estimated``
    (int, ``(m,)``) indexes the estimated neighbors in the :class:`Neighbors` of the step and
    ``mu_hat`` (m, ``(m,)``) holds their estimates after the update.
    """

    compensation: np.ndarray
    estimated: np.ndarray
    mu_hat: np.ndarray

    @classmethod
    def none(cls) -> EstimatorOutput:
        """No neighbor estimated."""
        return cls(np.zeros(2), np.zeros(0, dtype=np.int64), np.zeros(0))


class Estimator(Protocol):
    """A mismatch estimator: stateless constants, per-robot state from :meth:`new_state`."""

    c2: float

    def new_state(self) -> Any:
        """Fresh per-robot estimator state."""
        ...

    def __call__(self, neighbors: Neighbors, errors: np.ndarray, dt: float, state: Any) -> EstimatorOutput:
        """Update ``state`` with one scan's neighbors and errors (m) over ``dt`` (s)."""
        ...


# --------------------------------------------------------------------------- appendix


@dataclass
class AppendixState:
    """Appendix estimator memory: ``mu_hat`` slots (m, shape ``(2,)``) and slots in use."""

    mu_hat: np.ndarray = field(default_factory=lambda: np.zeros(2))
    slots: int = 0


@dataclass(frozen=True)
class AppendixEstimator:
    """Algorithm 8 / appendix 12.3 estimator with its quirks behind flags (module docstring).

    Args:
        c2: compensation gain (the thesis's 2.9, found by trial), 1/s.
        rate: estimator rate in ``mu_hat_dot = rate * (e - mu_hat)``, 1/s (thesis: 2).
        reset_each_scan, transpose_bug, line19_bug: appendix quirks, see the module docstring.
    """

    c2: float = 2.9
    rate: float = 2.0
    reset_each_scan: bool = True
    transpose_bug: bool = True
    line19_bug: bool = True

    def new_state(self) -> AppendixState:
        """Fresh state: no slot, zero estimates."""
        return AppendixState()

    @staticmethod
    def select(neighbors: Neighbors) -> list[int]:
        """Indices of the neighbors Algorithm 8 estimates, slot order (last before penultimate)."""
        n = len(neighbors)
        if n < 2:
            return []
        x, y = neighbors.x, neighbors.y
        base = x[0] < 0 and y[0] < 0 and x[-1] < 0 and y[-1] > 0
        if n == 2:
            return [n - 1] if base else [0]
        return [n - 1, n - 2] if base and x[-2] > 0 else [0]

    def __call__(
        self, neighbors: Neighbors, errors: np.ndarray, dt: float, state: AppendixState
    ) -> EstimatorOutput:
        """One appendix estimator step; updates ``state``."""
        n = len(neighbors)
        slots = 0 if n < 2 else (1 if n == 2 else 2)
        if self.reset_each_scan or slots != state.slots:
            state.mu_hat = np.zeros(2)
        state.slots = slots
        if slots == 0:
            return EstimatorOutput.none()
        chosen = self.select(neighbors)
        errors = np.asarray(errors, dtype=np.float64)
        unit = neighbors.unit
        mu = state.mu_hat.copy()
        if slots == 1:
            k = chosen[0]
            mu[0] += self.rate * (errors[k] - mu[0]) * dt
            state.mu_hat = mu
            return EstimatorOutput(-self.c2 * unit[k] * mu[0], np.array(chosen), mu[:1].copy())
        rows = np.zeros((2, 2))
        mu[0] += self.rate * (errors[chosen[0]] - mu[0]) * dt
        rows[0] = unit[chosen[0]]
        if len(chosen) == 2:
            mu[1] += self.rate * (errors[chosen[1]] - mu[1]) * dt
            rows[1] = unit[chosen[1]]
        elif self.line19_bug:
            mu[1] += self.rate * mu[1] * dt  # Algorithm 8 line 19: 2 * mu_hat[1]
        else:
            mu[1] = 0.0
        state.mu_hat = mu
        product = rows @ mu if self.transpose_bug else rows.T @ mu
        return EstimatorOutput(-self.c2 * product, np.array(chosen), mu[: len(chosen)].copy())


# --------------------------------------------------------------------------- corrected


def estimates_neighbor(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """True where the bearing of ``(x, y)`` lies in ``[0, pi)``: ``y > 0 or (y == 0 and x > 0)``.

    Exactly one of ``(x, y)`` and ``(-x, -y)`` passes (for a non-zero vector), so with a common
    heading exactly one end of every edge estimates it.
    """
    x, y = np.asarray(x), np.asarray(y)
    return (y > 0) | ((y == 0) & (x > 0))


@dataclass
class CorrectedState:
    """Tracked estimates: bearing (rad) and ``mu_hat`` (m) per estimated neighbor, ``(m,)``."""

    bearing: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mu_hat: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _associate(previous: np.ndarray, current: np.ndarray, tol: float) -> np.ndarray:
    """For each current bearing, the index of its previous track or -1 (greedy, one-to-one)."""
    match = np.full(current.shape[0], -1, dtype=np.int64)
    if previous.size == 0 or current.size == 0:
        return match
    diff = np.abs(np.remainder(current[:, None] - previous[None, :] + np.pi, 2 * np.pi) - np.pi)
    used_prev = np.zeros(previous.shape[0], dtype=bool)
    for flat in np.argsort(diff, axis=None, kind="stable"):
        i, j = divmod(int(flat), previous.shape[0])
        if diff[i, j] > tol:
            break
        if match[i] < 0 and not used_prev[j]:
            match[i] = j
            used_prev[j] = True
    return match


@dataclass(frozen=True)
class CorrectedEstimator:
    """Section 4.5 estimator with persistent per-neighbor estimates and a one-end-per-edge rule.

    Args:
        c2: compensation gain, 1/s (default the thesis's 2.9; drift-free only for ``c2 = c``,
            see the closed-loop note in the module docstring).
        rate: estimator rate in ``mu_hat_dot = rate * (e - mu_hat)``, 1/s (thesis: 2).
        match_tol: largest bearing change (rad) for which a neighbor keeps its estimate.
    """

    c2: float = 2.9
    rate: float = 2.0
    match_tol: float = 0.35

    def new_state(self) -> CorrectedState:
        """Fresh state: no tracked neighbor."""
        return CorrectedState()

    def __call__(
        self, neighbors: Neighbors, errors: np.ndarray, dt: float, state: CorrectedState
    ) -> EstimatorOutput:
        """One corrected estimator step; updates ``state``."""
        chosen = np.flatnonzero(estimates_neighbor(neighbors.x, neighbors.y))
        bearing = np.asarray(neighbors.bearing, dtype=np.float64)[chosen]
        match = _associate(state.bearing, bearing, self.match_tol)
        mu = np.zeros(chosen.size)
        tracked = match >= 0
        mu[tracked] = state.mu_hat[match[tracked]]
        e = np.asarray(errors, dtype=np.float64)[chosen]
        mu = mu + self.rate * (e - mu) * dt
        state.bearing, state.mu_hat = bearing, mu
        if chosen.size == 0:
            return EstimatorOutput.none()
        compensation = -self.c2 * (neighbors.unit[chosen] * mu[:, None]).sum(axis=0)
        return EstimatorOutput(compensation, chosen, mu.copy())


def check_common_heading(headings: Mapping[str, float], estimator: str = "") -> None:
    """Refuse a scenario whose robots do not all share one heading (module docstring).

    Args:
        headings: each robot's fixed heading, rad, by id; the first entry is the reference.
        estimator: the variant's name, for the message.

    Raises:
        formation_env.ConfigError: at ``policy.options.estimator``, naming every robot whose
            heading differs from the first one's by more than :data:`HEADING_TOL` (mod 2 pi).
    """
    if not headings:
        return
    (first, reference), *rest = headings.items()
    differ = [
        (name, h)
        for name, h in rest
        if abs(math.remainder(float(h) - float(reference), 2 * math.pi)) > HEADING_TOL
    ]
    if not differ:
        return
    listed = [f"{name} ({h:.3g} rad)" for name, h in differ]
    who = listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + f" and {listed[-1]}"
    verb = "differs" if len(listed) == 1 else "differ"
    label = f" ({estimator!r})" if estimator else ""
    raise ConfigError(
        [
            (
                "policy.options.estimator",
                f"the mismatch estimator{label} needs every robot to share one heading; "
                f"{who} {verb} from {first} ({float(reference):.3g} rad)",
            )
        ]
    )


def make_estimator(variant: EstimatorVariant, **kw: Any) -> AppendixEstimator | CorrectedEstimator:
    """The estimator of a variant name (``"appendix"`` or ``"corrected"``) with ``kw`` fields."""
    if variant == "appendix":
        return AppendixEstimator(**kw)
    if variant == "corrected":
        return CorrectedEstimator(**kw)
    raise ValueError(f"unknown estimator variant {variant!r}; expected 'appendix' or 'corrected'")
