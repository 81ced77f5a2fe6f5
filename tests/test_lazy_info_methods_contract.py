"""The rest of the dict interface of the ParallelEnv's lazy infos, each method on an info nothing
has read yet against the same method on a plain dict of the same entries.

tests/test_lazy_infos.py checks reads, copies, json and the common writes; this file covers
``reversed``, ``values``, ``setdefault``, ``del``, ``|=``, ``dict | info``, ``popitem`` and
``clear``: every one must first fill the lazy entries (position, velocity, neighbours), so
that order and content are those of the plain dict.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import formation_env

KEYS = ["position", "velocity", "neighbors", "collision", "time", "events"]


def _cold(agent: str = "nexus_2"):
    """An info nothing has read yet: basic_4, seed 5, after one step of fixed commands."""
    env = formation_env.parallel_env("basic_4", world={"max_time": 3.0})
    env.reset(seed=5)
    commands = {a: np.array([0.05 * k, -0.03]) for k, a in enumerate(env.agents)}
    return env.step(commands)[4][agent]


def _text(mapping) -> str:
    return json.dumps(mapping, default=lambda a: a.tolist())


@pytest.fixture
def plain() -> dict:
    info = _cold()
    return {k: info[k] for k in KEYS}


def test_reversed_and_values_see_every_entry(plain):
    assert list(reversed(_cold())) == KEYS[::-1]
    values = list(_cold().values())
    assert len(values) == len(KEYS)
    assert _text(dict(zip(KEYS, values, strict=True))) == _text(plain)


def test_setdefault_returns_the_filled_entry_or_adds_the_new_one_last(plain):
    info = _cold()
    np.testing.assert_array_equal(info.setdefault("position", "unused"), plain["position"])
    assert list(info) == KEYS
    info = _cold()
    assert info.setdefault("extra", 7) == 7 and list(info) == [*KEYS, "extra"]
    assert _cold().setdefault("extra") is None


def test_del_removes_a_lazy_entry_and_keeps_the_others_in_order(plain):
    info = _cold()
    del info["velocity"]
    assert list(info) == ["position", "neighbors", "collision", "time", "events"]
    info = _cold()
    del info["time"]
    assert list(info) == KEYS[:4] + KEYS[5:]
    with pytest.raises(KeyError):
        del _cold()["nothing"]


def test_in_place_or_fills_first_then_updates(plain):
    info = _cold()
    same = info
    info |= {"time": -1.0, "extra": 1}
    assert info is same and list(info) == [*KEYS, "extra"]
    assert info["time"] == -1.0 and _text(info["neighbors"]) == _text(plain["neighbors"])


def test_a_dict_or_an_info_is_a_plain_dict_with_the_infos_entries_winning(plain):
    merged = {"time": "old", "first": 0} | _cold()
    assert type(merged) is dict and list(merged) == ["time", "first", *[k for k in KEYS if k != "time"]]
    assert merged["time"] == plain["time"] and _text(merged["position"]) == _text(plain["position"])


def test_popitem_takes_the_last_entry_after_filling():
    info = _cold()
    key, value = info.popitem()
    assert key == "events" and value == _cold()["events"]
    assert list(info) == KEYS[:-1]


def test_clear_empties_it_and_nothing_comes_back_on_read():
    info = _cold()
    info.clear()
    assert len(info) == 0 and list(info) == [] and info == {}
    assert "position" not in info and info.get("position") is None
