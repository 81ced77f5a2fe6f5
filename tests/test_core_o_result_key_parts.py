"""The parts :func:`result_key` keys a run by (``experiments.keys``, module docstring).

Pins: exactly the parts ``key_version`` (:data:`KEY_VERSION`), ``scenario`` (the resolved
config without its ``policy`` section), ``policy`` (``name`` and ``options``), ``seed`` (the
given one, else the config's) and ``code`` (the environment package among them); the digest
is :meth:`ResultKey.of` those parts.
"""

from __future__ import annotations

from formation_env.config import load_config
from formation_env.experiments.keys import KEY_VERSION, ResultKey, result_key


def test_a_result_key_has_the_documented_parts_and_their_digest():
    config = load_config("basic_4")
    key = result_key(config, "thesis", {"v_min": 0.02}, 3)
    assert set(key.parts) == {"key_version", "scenario", "policy", "seed", "code"}
    assert key.parts["key_version"] == KEY_VERSION
    assert key.parts["policy"] == {"name": "thesis", "options": {"v_min": 0.02}}
    assert key.parts["seed"] == 3
    assert "policy" not in key.parts["scenario"] and key.parts["scenario"]["name"] == config.name
    assert "formation_env" in key.parts["code"]
    assert key.digest == ResultKey.of(key.parts).digest


def test_a_result_key_without_a_seed_keys_the_configs_seed():
    config = load_config("basic_4")
    assert result_key(config, "thesis", {}, None).parts["seed"] == config.seed
