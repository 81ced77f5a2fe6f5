"""The result key's layout as its reference page (the module docstring) shows it."""

from __future__ import annotations

import re

from formation_env.config import load_config
from formation_env.experiments import keys


def test_the_documented_layout_carries_the_current_key_version_and_parts():
    shown = re.search(r'\{"key_version": (\d+),', keys.__doc__)
    assert shown is not None, "the docstring no longer shows the key's layout"
    assert int(shown.group(1)) == keys.KEY_VERSION
    fresh = keys.result_key(load_config("basic_4"), "thesis", {}, None)
    assert fresh.parts["key_version"] == keys.KEY_VERSION
    assert set(fresh.parts) == {"key_version", "scenario", "policy", "seed", "code"}
