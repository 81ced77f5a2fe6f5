"""The learner's observation vector: its last ``k`` encoded scans and, optionally, its last action.

Layout of one observation (float32)::

    [frame_{t-k+1}, ..., frame_t, last_action (2,)]      # oldest frame first

A **frame** encodes one scan of the robot's own LIDAR (ray ``i`` at bearing
``-pi + i * 2 pi / rays`` in the robot frame, ``no_return`` where nothing was hit):

- ``encoding="scan"``: the readings themselves, m, shape ``(rays,)``;
- ``encoding="objects"``: the ``objects`` nearest objects the scan shows, each
  ``[present, x, y]`` with ``(x, y)`` the mean of its hit points in the robot frame (m),
  nearest first, zero rows when fewer are seen; shape ``(3 * objects,)``. Objects are runs of
  returns (:func:`segment_objects`): neighbouring rays (at most :data:`MAX_GAP` rays apart, so
  a dropped return does not split a mast) whose readings differ by less than
  :data:`MAX_JUMP` m, so that two masts at nearly the same bearing but different ranges stay
  apart (the thesis's index-only clustering would merge them). Computed from the scan alone;
- ``encoding="objects_range"``: the same objects, each ``[present, x, y, range]`` with
  ``range = hypot(x, y)`` (m) spelled out, shape ``(4 * objects,)``. The gradient law acts on
  each neighbour's distance; a network given only ``(x, y)`` must learn the norm itself.

``last_action`` is the normalised command of the previous step in ``[-1, 1]`` (times
``max_speed`` for m/s, body frame), zeros before the first step. At reset the first frame fills
every history slot. :class:`~formation_env.wrappers.single_agent.SingleAgentEnv` builds its
observations with this class and ``baselines.learned.SB3Policy`` keeps one per agent id, so a
trained model sees the same vector in training and in any scenario it runs in.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from formation_env.sensors.scan import ray_bearings
from formation_env.sim.compiled import AVAILABLE, maybe_jit

__all__ = [
    "ENCODINGS",
    "MAX_GAP",
    "MAX_JUMP",
    "OBJECT_WIDTH",
    "ObservationHistory",
    "encode_frames",
    "encode_objects",
    "encode_objects_batch",
    "frame_size",
    "observation_space",
    "segment_objects",
    "with_ranges",
]

#: Frame encodings of a scan.
ENCODINGS = ("scan", "objects", "objects_range")
#: Numbers per object of each object encoding.
OBJECT_WIDTH = {"objects": 3, "objects_range": 4}
#: Largest index step between two rays of one object (1 = adjacent rays).
MAX_GAP = 2
#: Largest reading difference between consecutive rays of one object, m.
MAX_JUMP = 0.2


def segment_objects(scan: np.ndarray, no_return: float = 0.0) -> np.ndarray:
    """Mean hit point (robot frame, m) of each object in ``scan`` (module docstring), shape
    ``(k, 2)``, in scan order; a run crossing index 0 is one object."""
    scan = np.asarray(scan, dtype=np.float64)
    rays = len(scan)
    hits = np.flatnonzero(scan != no_return)
    if len(hits) == 0:
        return np.zeros((0, 2))
    ranges = scan[hits]
    split = (np.diff(hits) > MAX_GAP) | (np.abs(np.diff(ranges)) >= MAX_JUMP)
    starts = np.concatenate([[0], np.flatnonzero(split) + 1])
    groups = np.split(np.arange(len(hits)), starts[1:])
    wraps = (
        len(groups) > 1 and hits[0] + rays - hits[-1] <= MAX_GAP and abs(ranges[0] - ranges[-1]) < MAX_JUMP
    )
    if wraps:
        groups = [np.concatenate([groups[-1], groups[0]]), *groups[1:-1]]
    angles = ray_bearings(rays)[hits]
    points = np.stack([ranges * np.cos(angles), ranges * np.sin(angles)], axis=1)
    return np.array([points[g].mean(axis=0) for g in groups])


def frame_size(rays: int, encoding: str, objects: int) -> int:
    """Numbers in one frame of ``encoding`` (module docstring).

    Raises:
        ValueError: an unknown encoding (named).
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding: {encoding!r} is not one of {', '.join(ENCODINGS)}")
    return rays if encoding == "scan" else OBJECT_WIDTH[encoding] * objects


_frame_size = frame_size


def with_ranges(frames: np.ndarray, objects: int) -> np.ndarray:
    """``(n, 3 * objects)`` ``[present, x, y]`` rows -> ``(n, 4 * objects)`` ``[present, x, y,
    range]`` rows (float32; ``range = hypot(x, y)`` in float64, m; 0 for absent objects)."""
    rows = np.asarray(frames, np.float32).reshape(len(frames), objects, 3)
    ranges = np.hypot(rows[:, :, 1].astype(np.float64), rows[:, :, 2].astype(np.float64))
    out = np.concatenate([rows, ranges.astype(np.float32)[:, :, None]], axis=2)
    return out.reshape(len(frames), 4 * objects)


def encode_frames(scans: np.ndarray, encoding: str, objects: int, no_return: float = 0.0) -> np.ndarray:
    """The frames of ``encoding`` of every row of ``scans`` ((n, rays) m): (n, frame) float32;
    an all-``no_return`` (idle) row encodes to zeros with either object encoding."""
    if encoding == "scan":
        return np.asarray(scans, np.float32)
    frame_size(0, encoding, objects)
    frames = encode_objects_batch(scans, objects, no_return)
    return with_ranges(frames, objects) if encoding == "objects_range" else frames


def encode_objects(scan: np.ndarray, objects: int, no_return: float = 0.0) -> np.ndarray:
    """``[present, x, y]`` rows of the ``objects`` nearest objects in ``scan`` (robot frame, m),
    nearest first, zero rows for absent ones; flattened to ``(3 * objects,)`` float32."""
    offsets = segment_objects(scan, no_return)
    out = np.zeros((objects, 3), dtype=np.float32)
    if len(offsets):
        order = np.argsort(np.hypot(offsets[:, 0], offsets[:, 1]), kind="stable")[:objects]
        out[: len(order), 0] = 1.0
        out[: len(order), 1:] = offsets[order]
    return out.ravel()


def _encode_batch_impl(scans, objects, no_return, cos_b, sin_b, max_gap, max_jump, out):  # pragma: no cover
    # encode_objects row by row in compiled code: segment the hits into objects (index gap and
    # range jump, a run across index 0 merged), mean hit point per object, nearest first.
    n, rays = scans.shape
    hits = np.empty(rays, np.int64)
    group = np.empty(rays, np.int64)
    sx = np.empty(rays)
    sy = np.empty(rays)
    cnt = np.empty(rays, np.int64)
    dist = np.empty(rays)
    for r in range(n):
        k = 0
        for i in range(rays):
            if scans[r, i] != no_return:
                hits[k] = i
                k += 1
        if k == 0:
            continue
        g = 0
        group[0] = 0
        for j in range(1, k):
            a = np.float64(scans[r, hits[j - 1]])
            b = np.float64(scans[r, hits[j]])
            if hits[j] - hits[j - 1] > max_gap or abs(b - a) >= max_jump:
                g += 1
            group[j] = g
        groups = g + 1
        first = np.float64(scans[r, hits[0]])
        last = np.float64(scans[r, hits[k - 1]])
        tail = 0  # summing starts at hits[tail]: the last run's first hit when it joins the first
        if groups > 1 and hits[0] + rays - hits[k - 1] <= max_gap and abs(first - last) < max_jump:
            while group[tail] != groups - 1:
                tail += 1
            for j in range(tail, k):  # the last run joins the first; the others keep their order
                group[j] = 0
            groups -= 1
        for q in range(groups):
            sx[q] = 0.0
            sy[q] = 0.0
            cnt[q] = 0
        for jj in range(k):  # in numpy's order: a joined last run, then the runs from index 0
            j = tail + jj if tail + jj < k else tail + jj - k
            rng = np.float64(scans[r, hits[j]])
            q = group[j]
            sx[q] += rng * cos_b[hits[j]]
            sy[q] += rng * sin_b[hits[j]]
            cnt[q] += 1
        for q in range(groups):
            sx[q] /= cnt[q]
            sy[q] /= cnt[q]
            dist[q] = math.hypot(sx[q], sy[q])
        order = np.argsort(dist[:groups], kind="mergesort")
        for m in range(min(objects, groups)):
            q = order[m]
            out[r, 3 * m] = 1.0
            out[r, 3 * m + 1] = sx[q]
            out[r, 3 * m + 2] = sy[q]


_encode_batch = maybe_jit(_encode_batch_impl) if AVAILABLE else None


def encode_objects_batch(scans: np.ndarray, objects: int, no_return: float = 0.0) -> np.ndarray:
    """:func:`encode_objects` of every row of ``scans`` ((n, rays), m): (n, 3 * objects) float32.

    Compiled when numba is installed (the vector envs' rows are encoded this way in training);
    equal to the row-by-row function bit for bit (each object's hit points are summed in the
    order numpy's mean sums them, a run across index 0 from its end). Without numba it is that
    function, row by row.
    """
    scans = np.ascontiguousarray(scans, dtype=np.float32)
    out = np.zeros((len(scans), 3 * objects), np.float32)
    if _encode_batch is None:
        for r, scan in enumerate(scans):
            out[r] = encode_objects(scan, objects, no_return)
        return out
    angles = ray_bearings(scans.shape[1])
    _encode_batch(
        scans, int(objects), float(no_return), np.cos(angles), np.sin(angles), MAX_GAP, float(MAX_JUMP), out
    )
    return out


def observation_space(
    rays: int,
    history: int,
    last_action: bool,
    low: float,
    high: float,
    encoding: str = "scan",
    objects: int = 6,
) -> spaces.Box:
    """The Box of :class:`ObservationHistory` vectors: readings in ``[low, high]`` m (object
    coordinates in ``[-high, high]`` m, presence in ``[0, 1]``), the action in ``[-1, 1]``."""
    frame = _frame_size(rays, encoding, objects)
    if encoding == "scan":
        frame_lo, frame_hi = np.full(frame, low), np.full(frame, high)
    elif encoding == "objects":
        frame_lo = np.tile([0.0, -high, -high], objects)
        frame_hi = np.tile([1.0, high, high], objects)
    else:
        frame_lo = np.tile([0.0, -high, -high, 0.0], objects)
        frame_hi = np.tile([1.0, high, high, high], objects)
    lo, hi = np.tile(frame_lo, history), np.tile(frame_hi, history)
    if last_action:
        lo, hi = np.append(lo, [-1.0, -1.0]), np.append(hi, [1.0, 1.0])
    return spaces.Box(lo.astype(np.float32), hi.astype(np.float32), (len(lo),), np.float32)


class ObservationHistory:
    """Rolling buffer of one robot's encoded scans and last action (module docstring).

    Args:
        rays: readings per scan.
        history: number of frames kept, >= 1.
        last_action: append the last normalised action.
        encoding: ``"scan"``, ``"objects"`` or ``"objects_range"``.
        objects: objects per frame (object encodings only).
        no_return: the scan's no-return reading.
    """

    def __init__(
        self,
        rays: int,
        history: int = 1,
        last_action: bool = False,
        encoding: str = "scan",
        objects: int = 6,
        no_return: float = 0.0,
    ) -> None:
        if history < 1:
            raise ValueError(f"history: must be >= 1 frames, got {history}")
        if encoding != "scan" and objects < 1:
            raise ValueError(f"objects: must be >= 1, got {objects}")
        self.rays, self.history, self.last_action = int(rays), int(history), bool(last_action)
        self.encoding, self.objects, self.no_return = encoding, int(objects), float(no_return)
        self.frame = _frame_size(self.rays, encoding, self.objects)
        self._buffer = np.zeros(self.history * self.frame + (2 if self.last_action else 0), np.float32)

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return len(self._buffer)

    def reset(self, scan: np.ndarray) -> np.ndarray:
        """Fill every history slot with the frame of ``scan`` (m, ``(rays,)``), zero the action;
        returns a copy."""
        return self.reset_frame(self._encode(scan))

    def reset_frame(self, frame: np.ndarray) -> np.ndarray:
        """:meth:`reset` from a frame already encoded (``(frame,)`` float32)."""
        self._buffer[: self.history * self.frame] = np.tile(frame, self.history)
        if self.last_action:
            self._buffer[-2:] = 0.0
        return self._buffer.copy()

    def push(self, scan: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
        """Append the frame of ``scan`` (dropping the oldest) and record ``action`` (normalised
        ``(2,)``); returns a copy of the observation."""
        return self.push_frame(self._encode(scan), action)

    def push_frame(self, frame: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
        """:meth:`push` of a frame already encoded (``(frame,)`` float32, e.g. a row of
        :func:`encode_objects_batch`)."""
        n, f = self.history * self.frame, self.frame
        if self.history > 1:
            self._buffer[: n - f] = self._buffer[f:n]
        self._buffer[n - f : n] = frame
        if self.last_action:
            self._buffer[-2:] = 0.0 if action is None else np.asarray(action, np.float32).reshape(2)
        return self._buffer.copy()

    def _encode(self, scan: np.ndarray) -> np.ndarray:
        scan = np.asarray(scan, dtype=np.float32)
        if scan.shape != (self.rays,):
            raise ValueError(f"scan: expected shape ({self.rays},), got {scan.shape}")
        if self.encoding == "scan":
            return scan
        frame = encode_objects(scan, self.objects, self.no_return)
        return with_ranges(frame[None], self.objects)[0] if self.encoding == "objects_range" else frame
