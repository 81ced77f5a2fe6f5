"""A config file that exists but cannot be read: a ``ConfigError`` giving the system's reason.

The loader turns an ``OSError`` from reading the file into ``cannot read config file:
REASON``, REASON being the error's ``strerror`` (``Permission denied``), not Python's repr of
the exception (``[Errno 13] Permission denied: '...'``, which would name the file a second
time); the file itself is named once, as the error's source. The read failure is simulated
(the tests may run as root, who can read any file).
"""

from __future__ import annotations

import errno
import pathlib

import pytest

from formation_env.config import ConfigError, load_config


def _refuse_reading(monkeypatch, target: pathlib.Path, exc: OSError) -> None:
    real = pathlib.Path.read_text

    def read_text(self, *args, **kwargs):
        if self == target:
            raise exc
        return real(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "read_text", read_text)


def test_an_unreadable_file_gives_the_systems_reason_once(tmp_path, monkeypatch):
    path = tmp_path / "locked.yaml"
    path.write_text("world: {max_time: 5}\n")
    _refuse_reading(monkeypatch, path, PermissionError(errno.EACCES, "Permission denied", str(path)))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [("", "cannot read config file: Permission denied")]
    assert str(info.value) == f"invalid scenario config in {path}: cannot read config file: Permission denied"
    assert info.value.source == str(path)


def test_an_os_error_without_a_reason_is_shown_as_itself(tmp_path, monkeypatch):
    path = tmp_path / "odd.yaml"
    path.write_text("world: {max_time: 5}\n")
    _refuse_reading(monkeypatch, path, OSError("device went away"))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [("", "cannot read config file: device went away")]
