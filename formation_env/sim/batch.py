"""Several :class:`~formation_env.sim.world.World` s at once: commands, steps, positions, contacts.

The vector env steps many small worlds whose robots did not change since the last call. Per
world, the :class:`World` methods each pay a few microseconds of Python around one or two
Chipmunk calls; :class:`WorldBatch` pays them once for all worlds: one Chipmunk call per
world that reads (or writes) every body into one shared buffer, one numpy array for all
positions, one pass over the contacts of all worlds (pymunk body ids are unique across spaces,
so one sorted id table serves every world). Commands are written to every body: the control
bodies get the commands, the dynamic ones their own velocities back (no change). Every value equals the per-world method's bit for bit
(:meth:`World.set_commands`, :meth:`World.step`, :meth:`World.positions`,
:meth:`World.contact_flags`).

A batch is built for fixed robot sets: :meth:`WorldBatch.valid` is False once any world adds
or removes a robot (its row table changes), and the caller builds a new one.

Requires pymunk's Chipmunk bindings (``pymunk._chipmunk``); :data:`AVAILABLE` says whether
they are there (the vector env uses the per-world methods otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk.batch

from formation_env.sim import world as world_module
from formation_env.sim.world import _CONTACT_FIELDS, World

__all__ = ["AVAILABLE", "WorldBatch"]

_chipmunk = world_module._chipmunk

#: Whether the Chipmunk calls are available (pymunk 7 layout).
AVAILABLE: bool = _chipmunk is not None

if AVAILABLE:
    from pymunk._chipmunk import ffi as _ffi

    _ARBITER_ITERATOR = _ffi.addressof(_chipmunk, "pmSpaceArbiterIteratorFuncBatched")
    _GET_BODIES = _ffi.addressof(_chipmunk, "pmSpaceBodyGetIteratorFuncBatched")
    _SET_BODIES = _ffi.addressof(_chipmunk, "pmSpaceBodySetIteratorFuncBatched")


class WorldBatch:
    """Worlds stepped together, each with a fixed set of robots.

    Args:
        worlds: the worlds, in the order of every concatenated array.
        commanded: per world, the robot names whose commands :meth:`set_commands` takes,
            in the order of its rows (every robot of the world, any order).

    Attributes:
        starts: (W + 1,) offsets of each world's robots in :meth:`positions` and
            :meth:`contact_flags` (world row order).
    """

    def __init__(self, worlds: Sequence[World], commanded: Sequence[Sequence[str]]) -> None:
        self.worlds = list(worlds)
        self._rows = [w._rows() for w in self.worlds]
        self._robots = [
            world._robots[n] for world, names in zip(self.worlds, commanded, strict=True) for n in names
        ]
        sizes = [len(rows.names) for rows in self._rows]
        self.starts = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(sizes, out=self.starts[1:])
        ids = np.concatenate([rows.body_ids for rows in self._rows]) if sizes else np.zeros(0, np.int64)
        self._ids = ids
        self._order = np.argsort(ids)
        self._sorted_ids = ids[self._order]
        self._buffer = pymunk.batch.Buffer()
        self._data = _ffi.new("pmBatchedData *")
        self._data.fields = _CONTACT_FIELDS.value
        # Body state is read for all worlds into one buffer (native body order, world after
        # world) and velocities written back per world from slices of one array.
        self._spaces = [w.space._space for w in self.worlds]
        self._read = pymunk.batch.Buffer()
        self._read_data = _ffi.new("pmBatchedData *")
        native = []
        for world in self.worlds:
            self._read.clear()
            self._read_data.fields = pymunk.batch.BodyFields.POSITION.value
            self._bind(self._read_data, self._read)
            _chipmunk.cpSpaceEachBody(world.space._space, _GET_BODIES, self._read_data)
            native.append(self._read._float_arr.num // 2)
        offsets = np.concatenate([[0], np.cumsum(native)]).astype(np.intp)
        self._body_rows = np.concatenate(
            [rows.body + offsets[i] for i, rows in enumerate(self._rows)] or [np.zeros(0, np.intp)]
        )
        control_rows = []
        for i, (rows, names) in enumerate(zip(self._rows, commanded, strict=True)):
            control_rows += [int(rows.control[rows.index[name]]) + int(offsets[i]) for name in names]
        self._control_rows = np.array(control_rows, dtype=np.intp)
        self._velocities = np.zeros((int(offsets[-1]), 2))
        self._writers = []
        for i in range(len(self.worlds)):
            writer = pymunk.batch.Buffer()
            writer.set_float_buf(self._velocities[offsets[i] : offsets[i + 1]].reshape(-1))
            data = _ffi.new("pmBatchedData *")
            data.fields = pymunk.batch.BodyFields.VELOCITY.value
            self._bind(data, writer)
            self._writers.append((writer, data))

    @staticmethod
    def _bind(data, buffer: pymunk.batch.Buffer) -> None:
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr

    def _read_all(self, field: pymunk.batch.BodyFields) -> np.ndarray:
        """``field`` of every body of every world, (B, 2) float64, a view of the read buffer."""
        read, data = self._read, self._read_data
        read.clear()
        data.fields = field.value
        self._bind(data, read)
        each = _chipmunk.cpSpaceEachBody
        for space in self._spaces:
            each(space, _GET_BODIES, data)
        return np.frombuffer(read.float_buf(), dtype=np.float64).reshape(-1, 2)

    def valid(self) -> bool:
        """Whether every world still has the robots the batch was built for."""
        return all(w._batch_rows is rows for w, rows in zip(self.worlds, self._rows, strict=True))

    def set_commands(self, velocities: np.ndarray) -> None:
        """World-frame velocity commands (m/s), (N, 2) finite, rows in the ``commanded``
        order of the worlds concatenated (as :meth:`World.set_commands` of each world)."""
        # Every body's velocity as it is, the control bodies' replaced by the commands, written
        # back world by world (the dynamic bodies get their own velocities again: no change).
        self._velocities[:] = self._read_all(pymunk.batch.BodyFields.VELOCITY)
        self._velocities[self._control_rows] = velocities
        each = _chipmunk.cpSpaceEachBody
        for space, (writer, data) in zip(self._spaces, self._writers, strict=True):
            array = writer._float_arr
            count = array.num
            array.num = 0  # the setter reads from the start, counting up
            each(space, _SET_BODIES, data)
            array.num = count
        for robot, row in zip(self._robots, velocities, strict=True):
            robot.command = row

    def step(self) -> None:
        """One control period of every world (:meth:`World.step`)."""
        for world in self.worlds:
            world.step()

    def positions(self) -> np.ndarray:
        """Robot centres of every world, (N, 2) m, world row order, worlds concatenated (fresh)."""
        return self._read_all(pymunk.batch.BodyFields.POSITION)[self._body_rows]

    def contact_flags(self) -> np.ndarray:
        """Whether each robot's body touches anything now, (N,) bool (:meth:`World.contact_flags`)."""
        touching = np.zeros(len(self._ids), dtype=bool)
        buffer, data = self._buffer, self._data
        buffer.clear()
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        each = _chipmunk.cpSpaceEachCachedArbiter
        for world in self.worlds:  # appended world after world into one buffer
            each(world.space._space, _ARBITER_ITERATOR, data)
        ints = np.frombuffer(buffer.int_buf(), dtype=np.int64).reshape(-1, 3)
        if len(ints) and len(self._ids):
            dist = np.frombuffer(buffer.float_buf(), dtype=np.float64)
            real = (ints[:, 2] > 0) & (dist < 1e-3)
            ids, order = self._sorted_ids, self._order
            for column in (0, 1):
                bodies = ints[real, column]
                pos = np.clip(np.searchsorted(ids, bodies), 0, len(ids) - 1)
                hit = ids[pos] == bodies
                touching[order[pos[hit]]] = True
        return touching
