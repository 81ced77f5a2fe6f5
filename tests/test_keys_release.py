"""Which version a result key records for a package (``keys._release``): a policy plugin's
own distribution first, then the package's name, then the installed metadata's map of
packages to distributions, else ``"unknown"``; checked against ``importlib.metadata``."""

from __future__ import annotations

from importlib.metadata import version
from types import SimpleNamespace

import pytest

from formation_env.experiments import keys


def test_the_package_named_as_its_distribution_gives_that_version():
    assert keys._release("numpy") == version("numpy")
    assert keys._release("formation_env") == version("formation-env")


def test_a_package_shipped_under_another_name_is_found_through_the_metadata():
    assert keys._release("yaml") == version("PyYAML")  # imported as yaml, installed as PyYAML


def test_a_package_nothing_installed_ships_is_unknown():
    assert keys._release("no_such_package_here") == "unknown"
    assert keys._version("no-such-distribution-here") == "unknown"


def test_a_policy_plugins_distribution_wins(monkeypatch):
    plugins = {
        "other": SimpleNamespace(module="elsewhere.policies", dist=SimpleNamespace(version="1.0")),
        "unpackaged": SimpleNamespace(module="numpy.fake", dist=None),  # no distribution: skipped
        "mine": SimpleNamespace(module="myplugin.policies", dist=SimpleNamespace(version="9.8.7")),
    }
    monkeypatch.setattr(keys, "registered_policies", lambda: plugins)
    assert keys._release("myplugin") == "9.8.7"
    assert keys._release("numpy") == version("numpy")


def test_an_unknown_policys_package_is_a_value_error_listing_the_known(monkeypatch):
    with pytest.raises(ValueError, match=r"unknown policy 'nope'; known policies: .*thesis"):
        keys._entry_package("nope")
    assert keys._entry_package("thesis") == "baselines"
