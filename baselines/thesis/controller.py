"""The thesis controller as a policy: perception + gradient law + optional mismatch estimator.

Per agent and per scan (one env step), :class:`ThesisController` runs

1. :mod:`baselines.thesis.perception` on the agent's own scan -> :class:`~baselines.thesis.perception.Neighbors`
   (Algorithms 1-6, Section 5.2.1; ``perception="thesis"`` or ``"robust"``);
2. :mod:`baselines.thesis.gradient`: ``e_k = distance_k - d``, ``u = c * sum_k unit_k * e_k``
   (Algorithm 7, Section 5.2.2; Section 4.4 ``u = -c1 B D_z D_z~ e``);
3. optionally :mod:`baselines.thesis.estimator`: ``u += -c2 * sum_{k estimated} unit_k * mu_hat_k``
   (Section 4.5, Section 5.2.3, Algorithm 8, appendix 12.3), integrated over ``control_dt``;
   it needs every robot to share one heading, so building it for other scenarios raises
   :class:`formation_env.ConfigError`;
4. saturation at ``v_max`` and the anti-shake dead zone ``v_min`` (appendix 12.2/12.3 lines
   "Saturation to reduce agents shaking"), then a clip to the env's action box.

Parameters and where they come from in the thesis
-------------------------------------------------
=================  =========  ===========================================================
parameter          default    thesis
=================  =========  ===========================================================
``d``              per agent  desired distance, ``env.desired_distance(agent)``; 0.8 m in
                              the controller code (12.2), 0.9 m / 1.0 m (robot 4) in the
                              estimator experiment (12.3, Section 6.3.4)
``perception``     thesis     Section 5.2.1, Algorithms 1-6 (``"robust"``: this project)
``min_range``      0.25 m     Algorithm 1 ``min_range`` (code 12.1)
``max_range``      1.2 m      Algorithm 1 ``max_range``: above ``d``, below the distance of
                              a neighbor's neighbor (Section 5.2.1)
``gap``            10 rays    Algorithm 3, the ``>= -10`` index-difference tests
``mast_radius``    0.05 m     robust perception only (not in the thesis)
``c``              0.5 1/s    ``c1`` of Section 4.4 / Algorithm 7 (``self.c``, code 12.2)
``v_max``          0.2 m/s    saturation, code 12.2 ``v_max``
``v_min``          0.02 m/s   anti-shake dead zone, code 12.2 ``v_min`` (0 = off)
``estimator``      None       Section 4.5 / Algorithm 8: ``"appendix"`` or ``"corrected"``
``c2``             2.9 1/s    estimator gain ``c_2`` (Section 4.5, Section 6.3.4: found by
                              trial), ``2.9`` in code 12.3; with ``"corrected"`` use
                              ``c2 = c`` (see :mod:`baselines.thesis.estimator`)
``rate``           2 1/s      ``mu_hat_dot = 2 (e - mu_hat)``, Algorithm 8 lines 5, 9, 14
``control_dt``     env        Algorithm 8's ``Delta T`` (wall time in the thesis; here the
                              env's simulated control period)
=================  =========  ===========================================================

What each robot perceived in the last :meth:`ThesisController.act` call is kept for recorders:
:attr:`ThesisController.last_perception` (``{agent: Neighbors}``),
:attr:`ThesisController.last_errors` (``{agent: e}``, m, shape ``(n,)``) and
:attr:`ThesisController.last_estimates` (``{agent: EstimatorOutput}``, estimator only).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np

from baselines.base import PerAgentPolicy
from baselines.thesis.batched import BatchedThesis, SlotMemory
from baselines.thesis.estimator import Estimator, EstimatorOutput, check_common_heading, make_estimator
from baselines.thesis.gradient import DeadZoneMemory, GradientLaw, formation_errors
from baselines.thesis.perception import Neighbors, Perception, PerceptionMode

__all__ = [
    "ReferenceThesisController",
    "ThesisAgentState",
    "ThesisController",
    "thesis_estimator_factory",
    "thesis_factory",
]


@dataclass
class ThesisAgentState:
    """One robot's controller state: desired distance ``d`` (m), dead-zone and estimator memory."""

    d: float
    memory: DeadZoneMemory = field(default_factory=DeadZoneMemory)
    estimator: Any = None


_C = TypeVar("_C", bound="ReferenceThesisController")


class ReferenceThesisController(PerAgentPolicy[ThesisAgentState]):
    """The thesis's distributed gradient controller, agent by agent in numpy (module docstring).

    The reference for :class:`ThesisController` (which runs the same arithmetic batched and
    compiled): :meth:`act` calls :meth:`act_agent` for each agent and records what it perceived.

    Args:
        desired_distance: each agent's own ``d`` (m): a number, a mapping from agent id, or a
            callable ``agent_id -> d``; read when an agent is first seen.
        rays: rays per scan (observations must have shape ``(rays,)``).
        control_dt: control period, s (the estimator's integration step).
        max_speed: action-box bound, m/s (``None``: no extra clip beyond ``v_max``).
        perception: ``"thesis"``, ``"robust"`` or a :class:`Perception`.
        estimator: ``None``, ``"appendix"``, ``"corrected"`` or an estimator object.
        c, v_max, v_min: gradient gain (1/s), saturation and dead zone (m/s).
        c2: estimator gain (1/s), used when ``estimator`` is a name.
        mast_radius: other robots' mast radius, m (robust perception).
        no_return: the sensor's no-return value, m.
        perception_options: extra :class:`Perception` fields (``min_range``, ``max_range``,
            ``gap``, ``min_cluster_size``, ``outlier_tol``).
        estimator_options: extra estimator fields (``rate``, ``reset_each_scan``,
            ``transpose_bug``, ``line19_bug``, ``match_tol``).
        headings: each robot's fixed heading, rad, by id (config facts). With an estimator
            they must all be one heading (:func:`~baselines.thesis.estimator.check_common_heading`);
            ``None`` checks nothing (:meth:`from_env` always passes the env's).

    Raises:
        formation_env.ConfigError: an estimator with ``headings`` that differ.
    """

    def __init__(
        self,
        desired_distance: float | Mapping[str, float] | Callable[[str], float],
        *,
        rays: int = 360,
        control_dt: float = 0.1,
        max_speed: float | None = None,
        perception: PerceptionMode | Perception = "thesis",
        estimator: str | Estimator | None = None,
        c: float = 0.5,
        v_max: float = 0.2,
        v_min: float = 0.02,
        c2: float = 2.9,
        mast_radius: float = 0.05,
        no_return: float = 0.0,
        perception_options: Mapping[str, Any] | None = None,
        estimator_options: Mapping[str, Any] | None = None,
        headings: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__()
        if not control_dt > 0:
            raise ValueError(f"control_dt must be > 0 s, got {control_dt}")
        self.rays = int(rays)
        self.control_dt = float(control_dt)
        self.max_speed = None if max_speed is None else float(max_speed)
        self._desired_distance = _distance_lookup(desired_distance)
        if isinstance(perception, Perception):
            self.perception = perception
        else:
            self.perception = Perception(
                mode=perception,
                mast_radius=mast_radius,
                no_return=no_return,
                **dict(perception_options or {}),
            )
        if isinstance(estimator, str):
            self.estimator: Estimator | None = make_estimator(
                estimator,  # type: ignore[arg-type]
                c2=c2,
                **dict(estimator_options or {}),
            )
        else:
            self.estimator = estimator
        if self.estimator is not None and headings is not None:
            name = estimator if isinstance(estimator, str) else type(estimator).__name__
            check_common_heading(headings, name)
        self.law = GradientLaw(c=c, v_max=v_max, v_min=v_min)
        self._last_perception: dict[str, Neighbors] = {}
        self._last_errors: dict[str, np.ndarray] = {}
        self._last_estimates: dict[str, EstimatorOutput] = {}

    @classmethod
    def from_env(
        cls: type[_C],
        env: Any,
        perception: PerceptionMode | Perception = "thesis",
        estimator: str | Estimator | None = None,
        c: float = 0.5,
        v_max: float = 0.2,
        v_min: float = 0.02,
        c2: float = 2.9,
        **kw: Any,
    ) -> _C:
        """Controller for ``env``; reads only what a robot knows.

        Reads ``env.lidar_spec`` (rays, no-return value), ``env.control_dt``,
        ``env.max_speed``, ``env.desired_distance`` (called per agent id when first seen) and
        ``getattr(env, "mast_radius", 0.05)`` (the other robots' mast radius, a robot
        property). With an estimator it also reads ``env.headings`` (every robot's fixed
        heading, from the config), only to refuse mixed headings, which the estimator cannot
        handle. ``kw`` go to the constructor (e.g. ``perception_options``).

        Raises:
            formation_env.ConfigError: an estimator, and robots that do not all share one
                heading (``policy.options.estimator: ...`` naming them).
        """
        spec = env.lidar_spec
        kw.setdefault("mast_radius", float(getattr(env, "mast_radius", 0.05)))
        return cls(
            env.desired_distance,
            rays=spec.rays,
            control_dt=float(env.control_dt),
            max_speed=float(env.max_speed),
            perception=perception,
            estimator=estimator,
            c=c,
            v_max=v_max,
            v_min=v_min,
            c2=c2,
            no_return=spec.no_return,
            headings=env.headings if estimator is not None else None,
            **kw,
        )

    @property
    def last_perception(self) -> dict[str, Neighbors]:
        """Neighbors each agent perceived in the last :meth:`act` call (a copy)."""
        return dict(self._last_perception)

    @property
    def last_errors(self) -> dict[str, np.ndarray]:
        """Errors ``e_k = distance_k - d`` (m, ``(n,)``, scan order) of the last :meth:`act`."""
        return dict(self._last_errors)

    @property
    def last_estimates(self) -> dict[str, EstimatorOutput]:
        """Estimator output per agent in the last :meth:`act` (empty without estimator)."""
        return dict(self._last_estimates)

    def reset(self, seed: int | None = None) -> None:
        """Forget every agent (dead-zone and estimator memories, last perception)."""
        super().reset(seed)
        self._clear_last()

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Commands (float32 ``(2,)``, m/s) for the agents in ``observations``."""
        self._clear_last()
        return super().act(observations)

    def initial_state(self, agent_id: str) -> ThesisAgentState:
        d = float(self._desired_distance(agent_id))
        est = self.estimator.new_state() if self.estimator is not None else None
        return ThesisAgentState(d=d, estimator=est)

    def act_agent(self, agent_id: str, observation: np.ndarray, state: ThesisAgentState) -> np.ndarray:
        scan = np.asarray(observation)
        if scan.shape != (self.rays,):
            raise ValueError(f"observation of {agent_id!r} has shape {scan.shape}, expected ({self.rays},)")
        neighbors = self.perception(scan)
        u, errors = self.law.raw(neighbors, state.d)
        if self.estimator is not None:
            out = self.estimator(neighbors, errors, self.control_dt, state.estimator)
            u = u + out.compensation
            self._last_estimates[agent_id] = out
        u = self.law.limit(u, state.memory)
        if self.max_speed is not None:
            u = np.clip(u, -self.max_speed, self.max_speed)
        self._last_perception[agent_id] = neighbors
        self._last_errors[agent_id] = errors
        return u

    def _clear_last(self) -> None:
        self._last_perception.clear()
        self._last_errors.clear()
        self._last_estimates.clear()


@dataclass
class _Record:
    """What the last :meth:`ThesisController.act` saw, for the lazily built ``last_*``: each
    agent's scan (its own copy), slot and ``d`` (m); perception filled in on first access."""

    scans: dict[str, np.ndarray]
    slots: dict[str, int]
    memory: SlotMemory
    perception: dict[str, Neighbors] | None = None


class ThesisController(ReferenceThesisController):
    """The thesis's distributed gradient controller, batched and compiled (module docstring).

    The same controller as :class:`ReferenceThesisController` (same arguments, same commands
    bit for bit), run by :mod:`baselines.thesis.batched`: :meth:`act_batch` takes every slot of
    ``M`` worlds at once, and :meth:`act` (the dict API) runs through it with one world and a
    slot per agent id (a new id starts fresh, a vanished id is dropped).

    Args:
        desired_distance: as :class:`ReferenceThesisController`; ``act_batch`` looks agents up
            as ``nexus_{agent_id}``.
        backend: ``"auto"`` (numba when installed, unless ``FORMATION_ENV_CONTROLLER`` says
            otherwise), ``"numba"`` or ``"numpy"`` (the reference code, slot by slot).
        threads: numba threads for large calls (default 1; results do not depend on it).
        **kw: the keyword arguments of :class:`ReferenceThesisController`.
    """

    def __init__(
        self,
        desired_distance: float | Mapping[str, float] | Callable[[str], float],
        *,
        backend: str = "auto",
        threads: int | None = 1,
        **kw: Any,
    ) -> None:
        super().__init__(desired_distance, **kw)
        constant = not callable(desired_distance) and not isinstance(desired_distance, Mapping)
        self._constant_d = float(desired_distance) if constant else None  # type: ignore[arg-type]
        self.batched = BatchedThesis(
            self.perception,
            self.law,
            self.estimator,
            self.control_dt,
            self.max_speed,
            self.rays,
            backend,
            threads,
        )
        self._slot_of: dict[str, int] = {}
        self._dict_memory = self.batched.memory(1, 0)
        self._batch_memory: SlotMemory | None = None
        self._record: _Record | None = None

    @property
    def backend(self) -> str:
        """``"numba"`` or ``"numpy"``: the path calls take."""
        return "numba" if self.batched.compiled else "numpy"

    # ------------------------------------------------------------------ state and records

    def reset(self, seed: int | None = None) -> None:
        """Forget every agent and slot (dead-zone and estimator memories, last perception)."""
        super().reset(seed)
        self._slot_of.clear()
        self._dict_memory = self.batched.memory(1, 0)
        self._batch_memory = None
        self._record = None

    @property
    def states(self) -> Mapping[str, ThesisAgentState]:
        """Each agent's state as :class:`ThesisAgentState` (copies), keyed by agent id."""
        memory, batched = self._dict_memory, self.batched
        return MappingProxyType(
            {
                name: ThesisAgentState(
                    d=float(memory.d[0, slot]),
                    memory=batched.dead_zone(memory, 0, slot),
                    estimator=None if self.estimator is None else batched.estimator_state(memory, 0, slot),
                )
                for name, slot in self._slot_of.items()
            }
        )

    def _perceived(self) -> dict[str, Neighbors]:
        record = self._record
        if record is None:
            return {}
        if record.perception is None:
            record.perception = {name: self.perception(scan) for name, scan in record.scans.items()}
        return record.perception

    @property
    def last_perception(self) -> dict[str, Neighbors]:
        """Neighbors each agent perceived in the last :meth:`act` call (a copy; built by the
        reference perception from that call's scans on first access)."""
        return dict(self._perceived())

    @property
    def last_errors(self) -> dict[str, np.ndarray]:
        """Errors ``e_k = distance_k - d`` (m, ``(n,)``, scan order) of the last :meth:`act`."""
        record = self._record
        if record is None:
            return {}
        d = record.memory.d[0]
        return {name: formation_errors(nb, d[record.slots[name]]) for name, nb in self._perceived().items()}

    @property
    def last_estimates(self) -> dict[str, EstimatorOutput]:
        """Estimator output per agent in the last :meth:`act` (empty without estimator)."""
        record = self._record
        if record is None or self.estimator is None:
            return {}
        return {
            name: self.batched.estimator_output(nb, record.memory, 0, record.slots[name])
            for name, nb in self._perceived().items()
        }

    # ------------------------------------------------------------------ the dict API

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Commands (float32 ``(2,)``, m/s) for the agents in ``observations``.

        Raises:
            ValueError: an observation of another shape than ``(rays,)`` or with a NaN or
                infinite reading (the message names the agent).
        """
        names = list(observations)
        scans = []
        for name in names:
            scan = np.asarray(observations[name])
            if scan.shape != (self.rays,):
                raise ValueError(f"observation of {name!r} has shape {scan.shape}, expected ({self.rays},)")
            if not np.issubdtype(scan.dtype, np.floating):
                scan = scan.astype(np.float64)
            scans.append(scan)
        slots, fresh = self._assign_slots(names)
        memory = self._dict_memory
        dtypes = {scan.dtype for scan in scans}
        dtype = dtypes.pop() if len(dtypes) == 1 else None
        capacity = memory.shape[1]
        if dtype in (np.float32, np.float64):
            buffer = np.zeros((1, capacity, self.rays), dtype=dtype)
            if names:
                buffer[0, slots] = np.stack(scans)
            rows = {name: buffer[0, slot] for name, slot in zip(names, slots, strict=True)}
        else:
            rows = {name: scan.copy() for name, scan in zip(names, scans, strict=True)}
        for name, row in rows.items():
            if not np.isfinite(row).all():
                raise ValueError(f"observation of {name!r} holds a non-finite reading (NaN or inf)")
        self._commit_slots(names, slots, fresh)
        active = np.zeros((1, capacity), dtype=bool)
        active[0, slots] = True
        fresh_mask = np.zeros((1, capacity), dtype=bool)
        fresh_mask[0, [s for s, f in zip(slots, fresh, strict=True) if f]] = True
        if dtype in (np.float32, np.float64):
            out = self.batched.step(buffer, active, fresh_mask, memory)
        else:
            out = np.zeros((1, capacity, 2), dtype=np.float32)
            for name, slot in zip(names, slots, strict=True):
                out[0, slot] = self.batched.reference_slot(
                    rows[name], memory, 0, slot, bool(fresh_mask[0, slot])
                )
        memory.active[...] = active
        self._record = _Record(rows, dict(zip(names, slots, strict=True)), memory)
        return {name: out[0, slot] for name, slot in zip(names, slots, strict=True)}

    def _assign_slots(self, names: list[str]) -> tuple[list[int], list[bool]]:
        """Slots of ``names`` (the kept agents' own, the lowest free ones for new agents) and
        whether each is new; grows the dict memory as needed and looks up new agents' ``d``
        (nothing else changes until :meth:`_commit_slots`)."""
        present = set(names)
        kept = {name: slot for name, slot in self._slot_of.items() if name in present}
        taken = set(kept.values())
        free = (slot for slot in range(len(names) + len(taken)) if slot not in taken)
        slots, fresh, new_d = [], [], {}
        for name in names:
            if name in kept:
                slots.append(kept[name])
                fresh.append(False)
            else:
                new_d[name] = float(self._desired_distance(name))
                slots.append(next(free))
                fresh.append(True)
        needed = max(slots, default=-1) + 1
        if needed > self._dict_memory.shape[1]:
            self._dict_memory = self._dict_memory.grown(max(needed, 2 * self._dict_memory.shape[1]))
        self._pending_d = new_d
        return slots, fresh

    def _commit_slots(self, names: list[str], slots: list[int], fresh: list[bool]) -> None:
        """Adopt the assignment of :meth:`_assign_slots`: vanished agents are dropped."""
        self._slot_of = dict(zip(names, slots, strict=True))
        for name, slot, new in zip(names, slots, fresh, strict=True):
            if new:
                self._dict_memory.d[0, slot] = self._pending_d[name]

    # ------------------------------------------------------------------ the array API

    def act_batch(
        self,
        scans: np.ndarray,
        active: np.ndarray,
        agent_id: np.ndarray | None = None,
        desired: np.ndarray | None = None,
    ) -> np.ndarray:
        """Commands (M, K, 2) float32, m/s, robot frame, for every slot of ``M`` worlds
        (argument table and state rules: :mod:`baselines.thesis.batched`).

        Args:
            scans: (M, K, rays) float32, m.
            active: (M, K) bool; inactive slots get 0 and are not validated.
            agent_id: (M, K) integer ids (``n`` of ``nexus_n``); a changed id resets the slot.
            desired: (M, K) desired distances, m (default: ``desired_distance("nexus_{id}")``
                when a slot gets a new owner).

        Raises:
            ValueError: a wrong type, shape or dtype (naming the argument), a non-finite
                reading or desired distance in an active slot (naming its world and slot), or
                no way to find ``d`` (per-agent distances, and neither ``agent_id`` nor
                ``desired``).
        """
        if not isinstance(scans, np.ndarray) or scans.ndim != 3 or scans.shape[2] != self.rays:
            got = getattr(scans, "shape", type(scans).__name__)
            raise ValueError(f"scans: expected an array of shape (M, K, {self.rays}), got {got}")
        if scans.dtype != np.float32:
            raise ValueError(f"scans: expected dtype float32, got {scans.dtype}")
        shape = scans.shape[:2]
        active = _check_mask("active", active, shape, np.bool_)
        if agent_id is not None:
            agent_id = _check_mask("agent_id", agent_id, shape, np.integer)
        if desired is not None:
            desired = np.asarray(desired, dtype=np.float64)
            if desired.shape != shape:
                raise ValueError(f"desired: expected shape {shape}, got {desired.shape}")
            bad = np.flatnonzero(active & ~np.isfinite(desired))
            if bad.size:
                m, k = divmod(int(bad[0]), shape[1])
                raise ValueError(f"desired[{m}, {k}] (world {m}, slot {k}): {desired[m, k]} is not finite")
        bad_row = self.batched.first_nonfinite(scans, active)
        if bad_row >= 0:
            m, k = divmod(bad_row, shape[1])
            raise ValueError(f"scans[{m}, {k}] (world {m}, slot {k}) holds a non-finite reading (NaN or inf)")
        memory = self._batch_memory
        if memory is None or memory.shape != shape:
            memory = self._batch_memory = self.batched.memory(*shape)
        fresh = active & ~memory.active
        if agent_id is not None:
            fresh |= active & (agent_id != memory.owner)
        if desired is not None:
            memory.d[active] = desired[active]
        elif fresh.any():
            memory.d[fresh] = self._lookup_distances(agent_id, fresh)
        out = self.batched.step(scans, active, fresh, memory)
        memory.active[...] = active
        if agent_id is not None:
            memory.owner[...] = np.where(active, agent_id, 0)
        return out

    def _lookup_distances(self, agent_id: np.ndarray | None, fresh: np.ndarray) -> np.ndarray:
        """``d`` (m) of the fresh slots, in ``np.nonzero`` order."""
        if agent_id is None:
            if self._constant_d is None:
                raise ValueError(
                    "act_batch: the desired distance differs per agent; pass agent_id (or desired)"
                )
            return np.full(int(fresh.sum()), self._constant_d)
        return np.array([float(self._desired_distance(f"nexus_{int(i)}")) for i in agent_id[fresh]])


def _check_mask(name: str, value: Any, shape: tuple[int, ...], kind: type) -> np.ndarray:
    """``value`` as an array of ``shape`` and dtype kind ``kind``, else ``ValueError``."""
    if not isinstance(value, np.ndarray) or value.shape != shape or not np.issubdtype(value.dtype, kind):
        got = f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
        raise ValueError(
            f"{name}: expected a {np.dtype(kind).name if kind is np.bool_ else 'integer'} array of shape {shape}, got {got}"
        )
    return value


def _distance_lookup(
    desired: float | Mapping[str, float] | Callable[[str], float],
) -> Callable[[str], float]:
    """Normalise the ``desired_distance`` argument to a callable ``agent_id -> d`` (m)."""
    if callable(desired):
        return desired
    if isinstance(desired, Mapping):
        table = dict(desired)
        return lambda agent_id: table[agent_id]
    value = float(desired)
    return lambda agent_id: value


def thesis_factory(env: Any, **options: Any) -> ThesisController:
    """Registered as ``thesis``: :meth:`ThesisController.from_env` without estimator by default."""
    return ThesisController.from_env(env, **options)


def thesis_estimator_factory(env: Any, **options: Any) -> ThesisController:
    """Registered as ``thesis-estimator``: the same with the appendix estimator by default
    (``estimator="corrected"`` for the corrected one).

    Raises:
        ValueError: ``estimator=None`` (that is the ``thesis`` policy).
    """
    options.setdefault("estimator", "appendix")
    if options["estimator"] is None:
        raise ValueError("policy 'thesis-estimator' needs an estimator ('appendix' or 'corrected')")
    return ThesisController.from_env(env, **options)
