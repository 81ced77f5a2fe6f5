"""Result keys (``formation_env.experiments.keys``): versions, options and the stored file.

Pins what the module docstring promises beyond tests/test_keys.py:

* the version of a package's code is its distribution's, looked up first through the policy
  entry points (each knows its distribution), then by the package's own name, ``"unknown"``
  when neither knows it; the policy's package is the top-level package of its entry point;
* options that are not JSON (NaN, infinities, objects) cannot be keyed: a ``ValueError``
  naming the policy and the options, raised by ``result_key`` itself;
* ``key.json`` is ``{"key": digest, "parts": parts}`` (sorted, indented) and reads back;
* a model file's digest is the SHA-256 of its bytes, however large.
"""

from __future__ import annotations

import hashlib
import json
import math
from importlib.metadata import version
from types import SimpleNamespace

import pytest

from formation_env.config import load_config
from formation_env.experiments import keys
from formation_env.experiments.keys import ResultKey, file_digest, read_key, result_key, write_key


@pytest.fixture
def fake_entries(monkeypatch):
    entries = {
        "fake": SimpleNamespace(module="fakepkg.sub.policy", dist=SimpleNamespace(version="9.9.9")),
        "nodist": SimpleNamespace(module="nodistpkg.policy", dist=None),
    }
    monkeypatch.setattr(keys, "registered_policies", lambda: entries)
    monkeypatch.setattr(keys, "policy_names", lambda: sorted(entries))
    return entries


def test_release_comes_from_the_entry_points_distribution_first(fake_entries):
    assert keys._release("fakepkg") == "9.9.9"
    assert keys._release("fakepkg.sub") != "9.9.9"  # only the top-level package is matched


def test_release_falls_back_to_the_packages_own_distribution_or_unknown(fake_entries):
    assert keys._release("numpy") == version("numpy")
    assert keys._release("nodistpkg") == "unknown"  # an entry without a distribution
    assert keys._release("no_such_package_here") == "unknown"


def test_release_of_a_package_installed_under_another_name_is_found_through_the_metadata():
    assert keys._release("yaml") == version("PyYAML")  # imported as yaml, installed as PyYAML


def test_entry_package_is_the_top_level_package_of_the_entry_module(fake_entries):
    assert keys._entry_package("fake") == "fakepkg"
    with pytest.raises(ValueError, match=r"unknown policy 'gone'; known policies: fake, nodist"):
        keys._entry_package("gone")


def test_the_shipped_policies_packages_are_keyed_with_their_versions():
    key = result_key(load_config("basic_4"), "thesis", {}, 0)
    code = key.parts["code"]
    assert set(code) == {"formation_env", "baselines", "numpy", "pymunk"}
    assert code["numpy"] == version("numpy") and code["pymunk"] == version("pymunk")
    for package in ("formation_env", "baselines"):
        assert set(code[package]) == {"version", "source_sha256"}
        assert code[package]["version"] == version("formation_env")
        assert len(code[package]["source_sha256"]) == 64


@pytest.mark.parametrize(
    ("value", "why"),
    [
        (math.nan, "Out of range float"),
        (math.inf, "Out of range float"),
        (-math.inf, "Out of range float"),
        (object(), "Object of type object is not JSON serializable"),
    ],
)
def test_options_that_are_not_json_cannot_be_keyed(value, why):
    with pytest.raises(
        ValueError, match=rf"policy 'thesis': options \{{'v_min': .*\}} cannot be keyed: {why}"
    ):
        result_key(load_config("basic_4"), "thesis", {"v_min": value}, 0)


def test_key_json_is_key_and_parts_and_reads_back(tmp_path):
    key = result_key(load_config("basic_4"), "zero", {}, 3)
    text = key.to_json()
    data = json.loads(text)
    assert set(data) == {"key", "parts"}
    assert data["key"] == key.digest and data["parts"] == key.parts
    assert text == json.dumps(data, indent=2, sort_keys=True) + "\n"
    path = write_key(tmp_path, key)
    assert path == tmp_path / "key.json" and path.read_text() == text
    back = read_key(tmp_path)
    assert back == key and ResultKey.of(back.parts).digest == key.digest


def test_file_digest_is_the_sha256_of_the_bytes_across_blocks(tmp_path):
    data = bytes(range(256)) * (5 * 4096 + 3)  # more than one 1 MiB block, not a multiple
    path = tmp_path / "model.zip"
    path.write_bytes(data)
    assert file_digest(path) == hashlib.sha256(data).hexdigest()
    empty = tmp_path / "empty.zip"
    empty.write_bytes(b"")
    assert file_digest(empty) == hashlib.sha256(b"").hexdigest()
