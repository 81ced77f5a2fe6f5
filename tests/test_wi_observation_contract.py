"""The object encoding's rules on hand-worked scans (``formation_env/wrappers/observation.py``):

* objects are ordered nearest first by the distance of their mean hit point, not by one
  coordinate of it, in the row-by-row encoding and in the batch one alike;
* neighbouring returns at most :data:`MAX_GAP` ray indices apart belong to one object (one
  dropped return does not split a mast), further apart they are two;
* rows for absent objects are zeros, even when far fewer objects are seen than asked for;
* ``encode_frames`` skips the given ``no_return`` reading with both object encodings;
* ``observation_space`` without an encoding is the raw scan's Box (the documented default).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env.wrappers import observation as observation_module
from formation_env.wrappers.observation import (
    MAX_GAP,
    encode_frames,
    encode_objects,
    encode_objects_batch,
    observation_space,
    segment_objects,
)


def _point(i: int, r: float, rays: int) -> list[float]:
    """The hit of reading ``r`` on ray ``i`` (bearing ``-pi + i * 2 pi / rays``), robot frame, m."""
    b = -math.pi + i * 2.0 * math.pi / rays
    return [r * math.cos(b), r * math.sin(b)]


def _two_objects() -> np.ndarray:
    """8 rays (45 deg apart): 3 m straight ahead (ray 4, bearing 0: (3, 0)) and 1 m to the
    left (ray 6, bearing pi/2: (0, 1)). By distance the left one is nearer; by |y| it is not."""
    scan = np.zeros(8, np.float32)
    scan[4], scan[6] = 3.0, 1.0
    return scan


def test_objects_are_ordered_by_the_distance_of_their_mean_point() -> None:
    expected = [1.0, 0.0, 1.0, 1.0, 3.0, 0.0]
    np.testing.assert_allclose(encode_objects(_two_objects(), 2), expected, atol=1e-6)
    np.testing.assert_allclose(encode_objects_batch(_two_objects()[None], 2)[0], expected, atol=1e-6)


def test_objects_seen_in_the_other_order_are_ordered_by_distance_too() -> None:
    """Far to the left (ray 6: (0, 3)), near straight ahead (ray 4: (1, 0)): by distance the
    one ahead is first, although its |x| is the larger of the two."""
    scan = np.zeros(8, np.float32)
    scan[4], scan[6] = 1.0, 3.0
    expected = [1.0, 1.0, 0.0, 1.0, 0.0, 3.0]
    np.testing.assert_allclose(encode_objects(scan, 2), expected, atol=1e-6)
    np.testing.assert_allclose(encode_objects_batch(scan[None], 2)[0], expected, atol=1e-6)


def test_returns_up_to_max_gap_rays_apart_are_one_object_and_further_apart_two() -> None:
    assert MAX_GAP == 2
    rays = 12  # 30 deg per ray; ray 6 looks straight ahead
    one_dropped = np.zeros(rays)
    one_dropped[[6, 8]] = 2.0  # ray 7 gave no return: still one mast
    np.testing.assert_allclose(
        segment_objects(one_dropped), [np.mean([_point(6, 2.0, rays), _point(8, 2.0, rays)], axis=0)]
    )
    two_dropped = np.zeros(rays)
    two_dropped[[6, 9]] = 2.0  # three indices apart: two objects, in scan order
    np.testing.assert_allclose(segment_objects(two_dropped), [_point(6, 2.0, rays), _point(9, 2.0, rays)])
    # the same rule in the encodings, row by row and batched
    for scan, count in ((one_dropped, 1), (two_dropped, 2)):
        assert encode_objects(scan, 3).reshape(3, 3)[:, 0].sum() == count
        assert encode_objects_batch(scan[None], 3).reshape(3, 3)[:, 0].sum() == count


def test_rows_of_absent_objects_are_zeros_when_few_objects_are_seen() -> None:
    scan = np.zeros(8, np.float32)
    scan[4] = 2.0  # one object, (2, 0)
    for frame in (encode_objects(scan, 4), encode_objects_batch(scan[None], 4)[0]):
        assert np.isfinite(frame).all()
        np.testing.assert_allclose(frame, [1.0, 2.0, 0.0] + [0.0] * 9, atol=1e-6)


@pytest.mark.parametrize("encoding", ["objects", "objects_range"])
def test_encode_frames_skips_the_given_no_return_reading(encoding) -> None:
    """With ``no_return=5`` the 5 m readings are nothing seen: one object, the 1 m return."""
    scans = np.full((2, 8), 5.0, np.float32)
    scans[0, 4] = 1.0  # row 0: one return straight ahead; row 1: nothing
    rows = encode_frames(scans, encoding, 2, 5.0)
    width = 3 if encoding == "objects" else 4
    one = [1.0, 1.0, 0.0] + ([1.0] if width == 4 else [])
    np.testing.assert_allclose(rows, [one + [0.0] * width, [0.0] * (2 * width)], atol=1e-6)
    assert rows.dtype == np.float32


def test_encode_frames_of_the_scan_encoding_are_the_readings_as_float32() -> None:
    scans = np.array([[0.5, 0.0, 1.25]], np.float64)
    rows = encode_frames(scans, "scan", 6)
    assert rows.dtype == np.float32 and rows.tolist() == [[0.5, 0.0, 1.25]]


def test_observation_space_defaults_to_the_scan_encoding() -> None:
    box = observation_space(3, 2, True, -1.0, 4.0)
    assert box.shape == (8,) and box.dtype == np.float32
    assert box.low.tolist() == [-1.0] * 6 + [-1.0, -1.0]
    assert box.high.tolist() == [4.0] * 6 + [1.0, 1.0]
    assert observation_space(3, 1, False, 0.0, 4.0) == observation_space(3, 1, False, 0.0, 4.0, "scan", 6)


def test_the_frame_size_of_each_encoding() -> None:
    assert observation_module.frame_size(360, "scan", 6) == 360
    assert observation_module.frame_size(360, "objects", 6) == 18
    assert observation_module.frame_size(360, "objects_range", 5) == 20
    with pytest.raises(ValueError, match=r"encoding: 'rows' is not one of scan, objects, objects_range"):
        observation_module.frame_size(360, "rows", 6)


def test_history_layout_oldest_frame_first_then_the_last_action() -> None:
    """Two frames of 3 readings and the last action: reset fills both slots and zeroes the
    action; each push drops the oldest frame and records the action it was given."""
    history = observation_module.ObservationHistory(3, history=2, last_action=True)
    assert history.size == 8
    assert history.reset([1.0, 2.0, 3.0]).tolist() == [1, 2, 3, 1, 2, 3, 0, 0]
    out = history.push(np.array([4.0, 5.0, 6.0]), np.array([0.5, -0.25]))
    assert out.dtype == np.float32 and out.tolist() == [1, 2, 3, 4, 5, 6, 0.5, -0.25]
    assert history.push([7.0, 8.0, 9.0]).tolist() == [4, 5, 6, 7, 8, 9, 0, 0]  # no action: zeros
    out[0] = 99.0  # a copy: the history is not changed through it
    assert history.push([1.0, 1.0, 1.0], [1.0, 1.0]).tolist() == [7, 8, 9, 1, 1, 1, 1, 1]


def test_history_of_objects_encodes_each_scan_into_its_objects() -> None:
    history = observation_module.ObservationHistory(8, history=2, encoding="objects", objects=2)
    assert history.size == 12
    first = history.reset(_two_objects())
    np.testing.assert_allclose(first, [1, 0, 1, 1, 3, 0] * 2, atol=1e-6)
    scan = np.zeros(8, np.float32)
    scan[4] = 2.0
    np.testing.assert_allclose(history.push(scan), [1, 0, 1, 1, 3, 0, 1, 2, 0, 0, 0, 0], atol=1e-6)
    with pytest.raises(ValueError, match=r"^scan: expected shape \(8,\), got \(7,\)$"):
        history.push(np.zeros(7))


def _scene_scans(seed: int, rows: int, rays: int, no_return: float) -> np.ndarray:
    """Rows of runs of returns: objects of 1-5 rays, gaps of 0-4 dropped rays (around
    MAX_GAP), range steps within one object and jumps between objects of 0.05-0.5 m (around
    MAX_JUMP), runs crossing index 0, equal-distance twins, all-empty rows."""
    rng = np.random.default_rng(seed)
    scans = np.full((rows, rays), no_return, np.float32)
    for r in range(1, rows):  # row 0 sees nothing
        i = int(rng.integers(0, rays))
        base = float(rng.uniform(0.5, 4.0))
        for _ in range(int(rng.integers(1, 8))):
            for _ in range(int(rng.integers(1, 6))):
                scans[r, i % rays] = base
                base += float(rng.choice([0.0, 0.03, -0.03, 0.1]))
                i += 1 + int(rng.choice([0, 0, 0, 1, 2]))  # 1-2 dropped rays keep the object
            i += int(rng.integers(0, 5))
            base = max(0.3, base + float(rng.choice([0.05, 0.15, 0.25, 0.5, -0.25, -0.5])))
    scans[rows - 1] = no_return
    scans[rows - 1, [1, rays - 1 - 1]] = 2.0  # twins at the same distance, either side
    return scans


@pytest.mark.parametrize("no_return", [0.0, -1.0])
@pytest.mark.parametrize("objects", [1, 3, 8])
def test_the_batch_encoding_equals_the_row_by_row_one_bit_for_bit(objects, no_return) -> None:
    """``encode_objects_batch`` is documented equal to :func:`encode_objects` row by row bit for
    bit, with or without numba (float64 input is read as float32 first)."""
    for seed, rays in ((0, 24), (1, 36), (2, 13)):
        scans = _scene_scans(seed, 40, rays, no_return)
        expected = np.stack([encode_objects(row, objects, no_return) for row in scans])
        got = encode_objects_batch(scans.astype(np.float64), objects, no_return)
        assert got.dtype == np.float32 and got.shape == (40, 3 * objects)
        np.testing.assert_array_equal(got, expected)
        assert (expected[:, 0] == 1.0).sum() >= 30 and not expected[0].any()
        if objects > 1:  # several objects are seen in many rows
            assert (expected[:, 3] == 1.0).sum() >= 15
