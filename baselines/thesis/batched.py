"""The thesis controller on arrays: ``M`` worlds x ``K`` slots of scans in, commands out.

:meth:`baselines.ThesisController.act_batch` is the entry point; this module holds what it
runs (:class:`BatchedThesis`) and the per-slot memory (:class:`SlotMemory`).
:meth:`~baselines.ThesisController.act`, the dict API, runs through it too (one world, a slot
per agent id), so run, reproduce, benchmark, the learner tasks and the training evaluation all
take the compiled path without changes of their own.

``act_batch(scans, active, agent_id=None, desired=None) -> commands``
======================  ====================  =====================================================
argument                shape, dtype          meaning
======================  ====================  =====================================================
``scans``               (M, K, rays) float32  each slot's own scan, m; ray ``j`` at bearing
                                              ``-pi + j 2 pi / rays`` rad, robot frame; no-return
                                              value as the sensor's (0 m)
``active``              (M, K) bool           slots holding a robot this step; inactive slots get
                                              a zero command, their scans are not read or validated
``agent_id``            (M, K) int64 or None  the ``n`` of ``nexus_n`` per slot (the vector env's
                                              ``info["agent_id"]``); a slot whose id differs from
                                              the last call starts fresh
``desired``             (M, K) float or None  each slot's desired distance ``d``, m, used as given;
                                              None: ``desired_distance("nexus_{id}")``, read when
                                              a slot gets a new owner
return                  (M, K, 2) float32     commanded velocity ``(vx, vy)``, m/s, robot frame,
                                              after saturation, dead zone and the max-speed clip
======================  ====================  =====================================================

Per (world, slot) memory: desired distance ``d`` (m), the dead zone's last two output
commands (m/s), the appendix estimator's ``mu_hat`` (m) and slot count, the corrected
estimator's tracked bearings (rad) and ``mu_hat`` (m). A slot starts fresh (memory cleared, ``d``
looked up again) when it was inactive in the previous call, when its ``agent_id`` differs from
the previous call's, on the first call, after ``reset()`` and when ``(M, K)`` changes. The
memory of an inactive slot is never read. Errors: ``ValueError`` naming the argument, and for
non-finite readings the world and slot (``scans[m, k]``).

Backends
--------
=========  ============================================================================
backend    what runs
=========  ============================================================================
numba      :mod:`baselines.thesis.kernels`: every slot in compiled code (the ``fast``
           extra); commands equal the reference path's bit for bit (float64 arithmetic in
           numpy's order; tested over whole episodes of the shipped scenarios)
numpy      the reference: :mod:`~baselines.thesis.perception`, :mod:`~.gradient` and
           :mod:`~.estimator` slot by slot, on the same memory arrays
=========  ============================================================================

``backend="auto"`` (the default) picks numba when it is installed, unless the environment
variable ``FORMATION_ENV_CONTROLLER`` names a backend (``numpy``, ``numba``). A perception or
estimator other than the shipped classes (a user's subclass or object) always runs the numpy
path, as do dict observations that are not all float32 or all float64.

Threads: ``threads`` (default 1) numba threads; more than one are used from
:data:`PARALLEL_MIN_ROWS` slots in a call on. Results do not depend on the thread count.
What each robot perceived is not recorded on this path (it would cost the loop): the dict
API's ``last_perception`` / ``last_errors`` / ``last_estimates`` are rebuilt on first access by
the reference perception from the scans of the last ``act``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.thesis import kernels
from baselines.thesis.estimator import (
    AppendixEstimator,
    AppendixState,
    CorrectedEstimator,
    CorrectedState,
    EstimatorOutput,
    estimates_neighbor,
)
from baselines.thesis.gradient import DeadZoneMemory, GradientLaw
from baselines.thesis.perception import Neighbors, Perception
from formation_env.sim.compiled import parallel_usable, resolve_threads, run_parallel

__all__ = ["PARALLEL_MIN_ROWS", "BatchedThesis", "SlotMemory", "resolve_backend"]

#: Slots (active or not) in one call from which more than one thread is used.
PARALLEL_MIN_ROWS = 64
#: Rows per task of the parallel driver.
_CHUNK = 16
_BACKENDS = ("numba", "numpy")
_ENV_VAR = "FORMATION_ENV_CONTROLLER"
_MATVEC_MODES: tuple[int, int] | None = None


def resolve_backend(backend: str = "auto") -> str:
    """``"numba"`` or ``"numpy"``: the path :class:`BatchedThesis` runs for ``backend``.

    ``"auto"`` picks numba when it is installed, unless ``FORMATION_ENV_CONTROLLER`` names a
    backend (``numpy``, ``numba``; ``auto`` or unset: the default choice).

    Raises:
        ValueError: an unknown ``backend`` (or ``FORMATION_ENV_CONTROLLER``), or numba asked
            for while it is not installed.
    """
    origin = "controller backend"
    if backend == "auto":
        forced = os.environ.get(_ENV_VAR, "").strip().lower()
        if forced in ("", "auto"):
            return "numba" if kernels.COMPILED else "numpy"
        origin, backend = _ENV_VAR, forced
    if backend not in _BACKENDS:
        raise ValueError(f"{origin}: {backend!r} is not one of 'auto', 'numba', 'numpy'")
    if backend == "numba" and not kernels.COMPILED:
        raise ValueError(
            f"{origin}: 'numba' requested but numba is not installed (or NUMBA_DISABLE_JIT is set)"
        )
    return backend


def _matvec_modes() -> tuple[int, int]:
    """:func:`kernels.matvec_modes`, found once per process."""
    global _MATVEC_MODES
    if _MATVEC_MODES is None:
        _MATVEC_MODES = kernels.matvec_modes()
    return _MATVEC_MODES


@dataclass
class SlotMemory:
    """Controller memory of ``(M, K)`` slots (module docstring); arrays indexed ``[m, k]``.

    ``d`` (m), ``sf`` (M, K, :data:`kernels.N_SF`) float64 (dead zone u_prev, u_prev2 in
    m/s; appendix mu_hat, m; last compensation, m/s), ``si`` (M, K, 2) int64 (appendix slots,
    corrected tracks in use), ``tbear`` / ``tmu`` (M, K, tracks) float64 (rad, m), ``owner``
    (M, K) int64 and ``active`` (M, K) bool of the last call, ``objects`` (M, K) the states of
    an estimator that is not a shipped class and ``outputs`` (M, K) its last outputs (else None).
    """

    d: np.ndarray
    sf: np.ndarray
    si: np.ndarray
    tbear: np.ndarray
    tmu: np.ndarray
    owner: np.ndarray
    active: np.ndarray
    objects: np.ndarray | None = None
    outputs: np.ndarray | None = None

    @classmethod
    def zeros(cls, worlds: int, slots: int, tracks: int, objects: bool = False) -> SlotMemory:
        """Memory of ``worlds x slots`` fresh slots (none active), ``tracks`` per slot."""
        shape = (worlds, slots)
        return cls(
            d=np.zeros(shape),
            sf=np.zeros((*shape, kernels.N_SF)),
            si=np.zeros((*shape, 2), dtype=np.int64),
            tbear=np.zeros((*shape, tracks)),
            tmu=np.zeros((*shape, tracks)),
            owner=np.zeros(shape, dtype=np.int64),
            active=np.zeros(shape, dtype=bool),
            objects=np.empty(shape, dtype=object) if objects else None,
            outputs=np.empty(shape, dtype=object) if objects else None,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(M, K)``."""
        return self.d.shape  # type: ignore[return-value]

    def grown(self, slots: int) -> SlotMemory:
        """A copy with ``slots`` slots per world (>= the current), old slots' memory kept."""
        worlds, old = self.shape
        new = SlotMemory.zeros(worlds, slots, self.tbear.shape[2], self.objects is not None)
        for name in ("d", "sf", "si", "tbear", "tmu", "owner", "active", "objects", "outputs"):
            source = getattr(self, name)
            if source is not None:
                getattr(new, name)[:, :old] = source
        return new


class BatchedThesis:
    """The controller's constants and both paths over :class:`SlotMemory` (module docstring).

    Args:
        perception: scan -> neighbors (a :class:`Perception`; other objects: numpy path only).
        law: gradient gain and limits.
        estimator: None, an :class:`AppendixEstimator`, a :class:`CorrectedEstimator` or any
            estimator object (numpy path only).
        control_dt: the estimator's integration step, s.
        max_speed: action-box bound, m/s (None: no clip beyond ``v_max``).
        rays: rays per scan.
        backend: ``"auto"``, ``"numba"`` or ``"numpy"`` (:func:`resolve_backend`).
        threads: numba threads for calls of at least :data:`PARALLEL_MIN_ROWS` slots.
    """

    def __init__(
        self,
        perception: Any,
        law: GradientLaw,
        estimator: Any,
        control_dt: float,
        max_speed: float | None,
        rays: int,
        backend: str = "auto",
        threads: int | None = 1,
    ) -> None:
        self.perception = perception
        self.law = law
        self.estimator = estimator
        self.control_dt = float(control_dt)
        self.max_speed = max_speed
        self.rays = int(rays)
        self.backend = resolve_backend(backend)
        self.threads = resolve_threads(threads)
        shipped_perception = type(perception) is Perception
        self.estimator_kind = {
            type(None): kernels.EST_NONE,
            AppendixEstimator: kernels.EST_APPENDIX,
            CorrectedEstimator: kernels.EST_CORRECTED,
        }.get(type(estimator), -1)
        #: Whether calls run the compiled kernels (numba backend, shipped components).
        self.compiled = (
            self.backend == "numba"
            and shipped_perception
            and type(law) is GradientLaw
            and self.estimator_kind >= 0
        )
        gap = int(perception.gap) if shipped_perception else 0
        corrected = self.estimator_kind == kernels.EST_CORRECTED or self.estimator_kind < 0
        #: Tracks per slot of the corrected estimator: at most one neighbor per gap + 1 rays.
        self.tracks = -(-self.rays // (gap + 1)) if corrected else 0
        if self.compiled:
            self._fp, self._ip = self._pack()
            self._tables = kernels.tables(self.rays)
            self._lim = {
                dtype: np.array(
                    [perception.min_range, perception.max_range, perception.no_return], dtype=dtype
                )
                for dtype in (np.float32, np.float64)
            }

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' ``fp`` and ``ip`` parameter vectors."""
        k, p, est = kernels, self.perception, self.estimator
        fp = np.zeros(k.N_FP)
        ip = np.zeros(k.N_IP, dtype=np.int64)
        fp[k.F_C], fp[k.F_VMAX], fp[k.F_VMIN] = self.law.c, self.law.v_max, self.law.v_min
        fp[k.F_DT] = self.control_dt
        fp[k.F_MAX_SPEED] = 0.0 if self.max_speed is None else self.max_speed
        fp[k.F_RADIUS], fp[k.F_OUTLIER_TOL] = p.mast_radius, p.outlier_tol
        minimum = p.min_cluster_size
        if minimum is None:
            minimum = 1 if p.mode == "thesis" else 2
        ip[k.I_GAP], ip[k.I_MIN_CLUSTER], ip[k.I_ROBUST] = p.gap, minimum, p.mode == "robust"
        ip[k.I_ESTIMATOR] = self.estimator_kind
        ip[k.I_HAS_MAX_SPEED] = self.max_speed is not None
        ip[k.I_MATVEC_ROWS], ip[k.I_MATVEC_COLS] = _matvec_modes()
        ip[k.I_TRACKS] = self.tracks
        if est is not None:
            fp[k.F_C2], fp[k.F_RATE] = est.c2, est.rate
        if isinstance(est, AppendixEstimator):
            ip[k.I_RESET_EACH_SCAN] = est.reset_each_scan
            ip[k.I_TRANSPOSE_BUG] = est.transpose_bug
            ip[k.I_LINE19_BUG] = est.line19_bug
        if isinstance(est, CorrectedEstimator):
            fp[k.F_MATCH_TOL] = est.match_tol
        return fp, ip

    def memory(self, worlds: int, slots: int) -> SlotMemory:
        """Fresh memory for ``worlds x slots`` slots."""
        return SlotMemory.zeros(worlds, slots, self.tracks, objects=self.estimator_kind < 0)

    def step(
        self, scans: np.ndarray, active: np.ndarray, fresh: np.ndarray, memory: SlotMemory
    ) -> np.ndarray:
        """Commands (M, K, 2) float32 for validated ``scans`` (M, K, rays) float32 or float64
        and masks ``active``, ``fresh`` (M, K) bool, with ``memory.d`` already set; updates
        ``memory`` (but not its ``owner`` / ``active`` bookkeeping)."""
        if self.compiled and scans.dtype in (np.float32, np.float64):
            return self._step_compiled(scans, active, fresh, memory)
        out = np.zeros((*active.shape, 2), dtype=np.float32)
        for m, k in zip(*np.nonzero(active), strict=True):
            out[m, k] = self.reference_slot(scans[m, k], memory, m, k, bool(fresh[m, k]))
        return out

    def _step_compiled(
        self, scans: np.ndarray, active: np.ndarray, fresh: np.ndarray, memory: SlotMemory
    ) -> np.ndarray:
        worlds, slots = active.shape
        rows = worlds * slots
        out = np.zeros((rows, 2), dtype=np.float32)
        args = (
            np.ascontiguousarray(scans).reshape(rows, self.rays),
            active.reshape(rows),
            fresh.reshape(rows),
            memory.d.reshape(rows),
            self._lim[scans.dtype.type],
            self._fp,
            self._ip,
            self._tables,
            memory.sf.reshape(rows, kernels.N_SF),
            memory.si.reshape(rows, 2),
            memory.tbear.reshape(rows, self.tracks),
            memory.tmu.reshape(rows, self.tracks),
            out,
        )
        if self.threads > 1 and rows >= PARALLEL_MIN_ROWS and parallel_usable():
            run_parallel(kernels.act_rows_parallel, self.threads, *args, _CHUNK)
        else:
            kernels.act_rows(*args)
        return out.reshape(worlds, slots, 2)

    def first_nonfinite(self, scans: np.ndarray, active: np.ndarray) -> int:
        """Flat index of the first active slot whose scan holds a NaN or inf, or -1."""
        rows = active.size
        flat = np.ascontiguousarray(scans).reshape(rows, -1)
        if self.backend == "numba" and flat.dtype in (np.float32, np.float64):
            return int(kernels.first_nonfinite(flat, active.reshape(rows)))
        bad = active.reshape(rows) & ~np.isfinite(flat).all(axis=1)
        return int(np.argmax(bad)) if bad.any() else -1

    # ------------------------------------------------------------------ the reference path

    def reference_slot(self, scan: np.ndarray, memory: SlotMemory, m: int, k: int, fresh: bool) -> np.ndarray:
        """Command (2,) float64, m/s, of slot ``(m, k)`` by the reference per-agent code
        (:meth:`ReferenceThesisController.act_agent`'s steps), on ``memory``."""
        sf, si = memory.sf[m, k], memory.si[m, k]
        if fresh:
            sf[:] = 0.0
            si[:] = 0
            if memory.objects is not None:
                memory.objects[m, k] = self.estimator.new_state()
        neighbors = self.perception(scan)
        u, errors = self.law.raw(neighbors, memory.d[m, k])
        if self.estimator is not None:
            state = self.estimator_state(memory, m, k)
            result = self.estimator(neighbors, errors, self.control_dt, state)
            self._store_estimator_state(state, memory, m, k)
            if memory.outputs is not None:
                memory.outputs[m, k] = result
            sf[kernels.S_COMP : kernels.S_COMP + 2] = result.compensation
            u = u + result.compensation
        dead_zone = DeadZoneMemory(
            sf[kernels.S_PREV : kernels.S_PREV + 2].copy(), sf[kernels.S_PREV2 : kernels.S_PREV2 + 2].copy()
        )
        u = self.law.limit(u, dead_zone)
        sf[kernels.S_PREV : kernels.S_PREV + 2] = dead_zone.u_prev
        sf[kernels.S_PREV2 : kernels.S_PREV2 + 2] = dead_zone.u_prev2
        if self.max_speed is not None:
            u = np.clip(u, -self.max_speed, self.max_speed)
        return u

    def estimator_state(self, memory: SlotMemory, m: int, k: int) -> Any:
        """The estimator state object of slot ``(m, k)`` (a copy for the shipped classes)."""
        if memory.objects is not None:
            return memory.objects[m, k]
        if self.estimator_kind == kernels.EST_APPENDIX:
            mu = memory.sf[m, k, kernels.S_MU0 : kernels.S_MU0 + 2].copy()
            return AppendixState(mu_hat=mu, slots=int(memory.si[m, k, kernels.L_SLOTS]))
        count = int(memory.si[m, k, kernels.L_TRACKS])
        return CorrectedState(
            bearing=memory.tbear[m, k, :count].copy(), mu_hat=memory.tmu[m, k, :count].copy()
        )

    def _store_estimator_state(self, state: Any, memory: SlotMemory, m: int, k: int) -> None:
        if memory.objects is not None:
            return
        if isinstance(state, AppendixState):
            memory.sf[m, k, kernels.S_MU0 : kernels.S_MU0 + 2] = state.mu_hat
            memory.si[m, k, kernels.L_SLOTS] = state.slots
            return
        count = state.bearing.shape[0]
        if count > self.tracks:
            raise ValueError(f"scans[{m}, {k}]: {count} estimated neighbors, more than {self.tracks} tracks")
        memory.tbear[m, k, :count] = state.bearing
        memory.tmu[m, k, :count] = state.mu_hat
        memory.si[m, k, kernels.L_TRACKS] = count

    def estimator_output(self, neighbors: Neighbors, memory: SlotMemory, m: int, k: int) -> EstimatorOutput:
        """The last estimator step of slot ``(m, k)``, whose perception was ``neighbors``, as
        the estimator returned it (rebuilt from the memory for the shipped classes)."""
        if memory.outputs is not None:
            return memory.outputs[m, k]
        compensation = memory.sf[m, k, kernels.S_COMP : kernels.S_COMP + 2].copy()
        if self.estimator_kind == kernels.EST_APPENDIX:
            chosen = np.array(AppendixEstimator.select(neighbors), dtype=np.int64)
            mu_hat = memory.sf[m, k, kernels.S_MU0 : kernels.S_MU0 + chosen.size]
        else:
            chosen = np.flatnonzero(estimates_neighbor(neighbors.x, neighbors.y))
            mu_hat = memory.tmu[m, k, : chosen.size]
        if chosen.size == 0:
            return EstimatorOutput.none()
        return EstimatorOutput(compensation, chosen, mu_hat.copy())

    def dead_zone(self, memory: SlotMemory, m: int, k: int) -> DeadZoneMemory:
        """The dead-zone memory of slot ``(m, k)`` (a copy)."""
        sf = memory.sf[m, k]
        return DeadZoneMemory(
            sf[kernels.S_PREV : kernels.S_PREV + 2].copy(), sf[kernels.S_PREV2 : kernels.S_PREV2 + 2].copy()
        )
