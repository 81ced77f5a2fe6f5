"""Events whose ``time`` is not a finite number are left to the field validation.

``check_identities_raw`` runs on the raw data before (or despite) field errors; its docstring
says entries with a time that is not a number are skipped there, so that the config error
names only the field (``events[k].time``), not also a timeline problem computed from a
nonsense time, and never escapes as a ``TypeError``. A bool is not a number here (as in the
field validation), though ``True`` is an ``int`` to Python.
"""

from __future__ import annotations

import math

import pytest

from formation_env.config import ConfigError, load_config
from formation_env.config.validation import check_identities_raw

_AGENTS = [{"name": "nexus_1", "position": [0.0, 0.0]}, {"name": "nexus_2", "position": [1.0, 0.0]}]
_BAD_TIMES = [True, False, "soon", None, math.nan, math.inf, -math.inf, [1.0]]


def _despawn_unknown(time):
    return {"agents": _AGENTS, "events": [{"type": "despawn", "time": time, "name": "nexus_9"}]}


def test_a_numeric_time_puts_the_event_on_the_timeline():
    # the control case: with a real time the unknown id is reported
    for time in (1, 1.5):
        assert check_identities_raw(_despawn_unknown(time)) == [
            (
                "events[0].name",
                "unknown robot nexus_9: neither an initial agent nor spawned by an earlier event",
            )
        ]


@pytest.mark.parametrize("time", _BAD_TIMES, ids=repr)
def test_an_event_whose_time_is_not_a_finite_number_is_skipped(time):
    assert check_identities_raw(_despawn_unknown(time)) == []


@pytest.mark.parametrize("time", [True, "soon", None, math.nan], ids=repr)
def test_the_config_error_names_only_the_time_field(time):
    with pytest.raises(ConfigError) as info:
        load_config("basic_4", events=[{"type": "despawn", "time": time, "name": "nexus_9"}])
    paths = [path for path, _ in info.value.problems]
    assert paths == ["events[0].time"]
    assert "number" in info.value.problems[0][1]
