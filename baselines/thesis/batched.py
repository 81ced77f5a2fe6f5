"""The thesis controller on arrays: ``M`` worlds x ``K`` slots of scans in, commands out.

:meth:`baselines.ThesisController.act_batch` is the entry point; this module holds what it
runs (:class:`BatchedThesis`) and the per-slot memory (:class:`SlotMemory`).
:meth:`~baselines.ThesisController.act`, the dict API, runs through it too (one world, a slot
per agent id), so run, reproduce, benchmark, the learner tasks and the training evaluation all
take the compiled path without changes of their own.

``act_batch(scans, active, agent_id=None, desired=None, episode_start=None) -> commands``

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
``episode_start``       (M,) bool or None     worlds starting a new episode with these scans: all
                                              their slots start fresh (the vector env's
                                              ``info["reset"]``; a new episode reuses ids)
return                  (M, K, 2) float32     commanded velocity ``(vx, vy)``, m/s, robot frame,
                                              after saturation, dead zone and the max-speed clip
======================  ====================  =====================================================

Two worlds of three slots, one neighbor 1 m to the left of world 0's first robot (``d`` 0.8 m,
so ``u = 0.5 * 0.2`` m/s towards it):

>>> import numpy as np
>>> from baselines import ThesisController
>>> controller = ThesisController(0.8, max_speed=0.6)
>>> scans = np.zeros((2, 3, 360), dtype=np.float32)
>>> scans[0, 0, 269:272] = 1.0
>>> active = np.array([[True, True, False], [True, False, False]])
>>> commands = controller.act_batch(scans, active, agent_id=np.array([[1, 2, 0], [3, 0, 0]]))
>>> commands.shape, commands.dtype
((2, 3, 2), dtype('float32'))
>>> np.round(commands[0, 0].astype(float), 6).tolist()
[0.0, 0.1]

Per (world, slot) memory: desired distance ``d`` (m), the dead zone's last two output
commands (m/s), the appendix estimator's ``mu_hat`` (m) and slot count, the corrected
estimator's tracked bearings (rad) and ``mu_hat`` (m). A slot starts fresh (memory cleared,
``d`` looked up again) when it was inactive in the previous call, when its ``agent_id``
differs from the previous call's, when its world's ``episode_start`` is set, on the first
call, after ``reset()`` and when ``(M, K)`` changes. An inactive slot's memory is never read. Errors: ``ValueError`` naming the argument, and for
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
:data:`PARALLEL_MIN_ROWS` slots in a call on. Results do not depend on the thread count. One
thread is the default because a robot costs about 2-3 us: on a shared 2-core machine the
launch of a second thread (waiting for a busy core) cost more than the 1000-robot call itself.
What each robot perceived is not recorded on this path (it would cost the loop): the dict
API's ``last_perception`` / ``last_errors`` / ``last_estimates`` are rebuilt on first access by
the reference perception from the scans of the last ``act``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

import baselines.thesis.kernels as kernels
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
    """Controller memory of ``worlds x slots`` slots (module docstring), flat: slot ``k`` of
    world ``m`` is row ``m * slots + k`` of every array.

    ``d`` (rows,) m; ``sf`` (rows, :data:`kernels.N_SF`) float64: dead zone u_prev, u_prev2
    (m/s), appendix mu_hat (m), last compensation (m/s); ``si`` (rows, 2) int64: appendix
    slots, corrected tracks in use; ``tbear`` / ``tmu`` (rows, tracks) float64 (rad, m);
    ``owner`` (rows,) int64 and ``active`` (rows,) bool of the last call; ``objects`` the
    states and ``outputs`` the last outputs of an estimator that is not a shipped class (else
    None).
    """

    worlds: int
    slots: int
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
        rows = worlds * slots
        return cls(
            worlds=worlds,
            slots=slots,
            d=np.zeros(rows),
            sf=np.zeros((rows, kernels.N_SF)),
            si=np.zeros((rows, 2), dtype=np.int64),
            tbear=np.zeros((rows, tracks)),
            tmu=np.zeros((rows, tracks)),
            owner=np.zeros(rows, dtype=np.int64),
            active=np.zeros(rows, dtype=bool),
            objects=np.empty(rows, dtype=object) if objects else None,
            outputs=np.empty(rows, dtype=object) if objects else None,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(worlds, slots)``."""
        return self.worlds, self.slots

    def grown(self, slots: int) -> SlotMemory:
        """One world's memory with ``slots`` slots (>= the current), old slots' memory kept."""
        if self.worlds != 1:
            raise ValueError("only one world's memory grows")
        new = SlotMemory.zeros(1, slots, self.tbear.shape[1], self.objects is not None)
        for name in ("d", "sf", "si", "tbear", "tmu", "owner", "active", "objects", "outputs"):
            source = getattr(self, name)
            if source is not None:
                getattr(new, name)[: self.slots] = source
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
        threads: numba threads for calls of at least :data:`PARALLEL_MIN_ROWS` scans.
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
        if self.compiled:  # pragma: no mutate block (numba path only)
            self._fp, self._ip = self._pack()
            self._tables = kernels.tables(self.rays)
            self._lim = {
                np.dtype(dtype): np.array(
                    [perception.min_range, perception.max_range, perception.no_return], dtype=dtype
                )
                for dtype in (np.float32, np.float64)
            }

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no mutate block (numba path only)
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

    def run(
        self, scans: np.ndarray, slot: np.ndarray, fresh: np.ndarray, memory: SlotMemory
    ) -> tuple[np.ndarray, int]:
        """Commands for ``scans`` (n, rays) float32 or float64, m, on memory rows ``slot`` (n,)
        int64 (-1: inactive, command 0) whose memory is cleared first where ``fresh`` (n,) bool;
        ``memory.d`` must be set. Returns the commands (n, 2) float32 (m/s, robot frame) and -1,
        or (zeros, i) with nothing changed when active row ``i`` holds a NaN or inf."""
        out = np.zeros((scans.shape[0], 2), dtype=np.float32)
        if self.compiled and scans.dtype in self._lim:  # pragma: no mutate block (numba path only)
            args = (scans, slot, fresh, memory.d, self._lim[scans.dtype], self._fp, self._ip, self._tables)
            args += (memory.sf, memory.si, memory.tbear, memory.tmu, out)
            if self.threads > 1 and scans.shape[0] >= PARALLEL_MIN_ROWS and parallel_usable():
                bad = run_parallel(kernels.act_rows_parallel, self.threads, *args, _CHUNK)
            else:
                bad = kernels.act_rows(*args)
            return out, int(bad)
        on = slot >= 0
        broken = on & ~np.isfinite(scans).all(axis=1)
        if broken.any():
            return out, int(np.argmax(broken))
        for i in np.flatnonzero(on):
            out[i] = self.reference_slot(scans[i], memory, int(slot[i]), bool(fresh[i]))
        return out, -1

    def bookkeeping(
        self,
        active: np.ndarray,
        memory: SlotMemory,
        ids: np.ndarray,
        episode: np.ndarray,
        slots: int,
        slot: np.ndarray,
        fresh: np.ndarray,
    ) -> int:
        """``act_batch``'s slot rules over flat rows (module docstring): fills ``slot`` (row
        index, -1 inactive) and ``fresh``; ``ids`` (rows,) int64 or empty, ``episode`` (M,)
        bool or empty. Returns how many rows are fresh. Changes nothing in ``memory``."""
        if self.backend == "numba":  # pragma: no mutate block (numba path only)
            return int(
                kernels.batch_rows(active, memory.active, ids, memory.owner, episode, slots, slot, fresh)
            )
        slot[:] = np.where(active, np.arange(active.shape[0]), -1)
        new = ~memory.active
        if ids.shape[0]:
            new |= ids != memory.owner
        if episode.shape[0]:
            new |= np.repeat(episode, slots)
        fresh[:] = active & new
        return int(fresh.sum())

    def commit(self, active: np.ndarray, memory: SlotMemory, ids: np.ndarray) -> None:
        """Remember the rows' activity and (``ids`` non-empty) owners after a call."""
        if self.backend == "numba":  # pragma: no mutate block (numba path only)
            kernels.batch_commit(active, ids, memory.active, memory.owner)
            return
        memory.active[:] = active
        if ids.shape[0]:
            memory.owner[:] = np.where(active, ids, 0)

    # ------------------------------------------------------------------ the reference path

    def reference_slot(self, scan: np.ndarray, memory: SlotMemory, s: int, fresh: bool) -> np.ndarray:
        """Command (2,) float64, m/s, of memory row ``s`` by the reference per-agent code
        (:meth:`ReferenceThesisController.act_agent`'s steps), on ``memory``."""
        sf, si = memory.sf[s], memory.si[s]
        if fresh:
            sf[:] = 0.0
            si[:] = 0
            if memory.objects is not None:
                memory.objects[s] = self.estimator.new_state()
        neighbors = self.perception(scan)
        u, errors = self.law.raw(neighbors, memory.d[s])
        if self.estimator is not None:
            state = self.estimator_state(memory, s)
            result = self.estimator(neighbors, errors, self.control_dt, state)
            self._store_estimator_state(state, memory, s)
            if memory.outputs is not None:
                memory.outputs[s] = result
            sf[kernels.S_COMP : kernels.S_COMP + 2] = result.compensation
            u = u + result.compensation
        dead_zone = self.dead_zone(memory, s)
        u = self.law.limit(u, dead_zone)
        sf[kernels.S_PREV : kernels.S_PREV + 2] = dead_zone.u_prev
        sf[kernels.S_PREV2 : kernels.S_PREV2 + 2] = dead_zone.u_prev2
        if self.max_speed is not None:
            u = np.clip(u, -self.max_speed, self.max_speed)
        return u

    def estimator_state(self, memory: SlotMemory, s: int) -> Any:
        """The estimator state object of memory row ``s`` (a copy for the shipped classes)."""
        if memory.objects is not None:
            return memory.objects[s]
        if self.estimator_kind == kernels.EST_APPENDIX:
            mu = memory.sf[s, kernels.S_MU0 : kernels.S_MU0 + 2].copy()
            return AppendixState(mu_hat=mu, slots=int(memory.si[s, kernels.L_SLOTS]))
        count = int(memory.si[s, kernels.L_TRACKS])
        return CorrectedState(bearing=memory.tbear[s, :count].copy(), mu_hat=memory.tmu[s, :count].copy())

    def _store_estimator_state(self, state: Any, memory: SlotMemory, s: int) -> None:
        if memory.objects is not None:
            return
        if isinstance(state, AppendixState):
            memory.sf[s, kernels.S_MU0 : kernels.S_MU0 + 2] = state.mu_hat
            memory.si[s, kernels.L_SLOTS] = state.slots
            return
        count = state.bearing.shape[0]
        if count > self.tracks:
            raise ValueError(f"memory row {s}: {count} estimated neighbors, more than {self.tracks} tracks")
        memory.tbear[s, :count] = state.bearing
        memory.tmu[s, :count] = state.mu_hat
        memory.si[s, kernels.L_TRACKS] = count

    def estimator_output(self, neighbors: Neighbors, memory: SlotMemory, s: int) -> EstimatorOutput:
        """The last estimator step of memory row ``s``, whose perception was ``neighbors``, as
        the estimator returned it (rebuilt from the memory for the shipped classes)."""
        if memory.outputs is not None:
            return memory.outputs[s]
        compensation = memory.sf[s, kernels.S_COMP : kernels.S_COMP + 2].copy()
        if self.estimator_kind == kernels.EST_APPENDIX:
            chosen = np.array(AppendixEstimator.select(neighbors), dtype=np.int64)
            mu_hat = memory.sf[s, kernels.S_MU0 : kernels.S_MU0 + chosen.size]
        else:
            chosen = np.flatnonzero(estimates_neighbor(neighbors.x, neighbors.y))
            mu_hat = memory.tmu[s, : chosen.size]
        if chosen.size == 0:
            return EstimatorOutput.none()
        return EstimatorOutput(compensation, chosen, mu_hat.copy())

    def dead_zone(self, memory: SlotMemory, s: int) -> DeadZoneMemory:
        """The dead-zone memory of memory row ``s`` (a copy)."""
        sf = memory.sf[s]
        return DeadZoneMemory(
            sf[kernels.S_PREV : kernels.S_PREV + 2].copy(), sf[kernels.S_PREV2 : kernels.S_PREV2 + 2].copy()
        )
