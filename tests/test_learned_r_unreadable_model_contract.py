"""``load_model`` on a model file the operating system refuses to read (here a stand-in that
raises ``PermissionError``, since tests may run as root): a ``ModelLoadError`` whose one-line
message names the file and the system's reason.

Truth: ``load_model``'s docstring (``ModelLoadError``: the file is missing or not usable; "the
one-line message names the file and the problem") and the ``strerror`` of the raised error."""

from __future__ import annotations

import zipfile

import pytest

from baselines.learned import model_io
from baselines.learned.model_io import ModelLoadError, load_model


def test_a_file_the_system_refuses_to_read_is_named_with_the_reason(tmp_path, monkeypatch) -> None:
    path = tmp_path / "locked.zip"
    path.write_bytes(b"PK\x05\x06" + b"\x00" * 18)  # an empty zip archive

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(model_io.zipfile, "ZipFile", refuse)
    with pytest.raises(ModelLoadError, match=r"locked\.zip.*cannot be read \(Permission denied\)") as info:
        load_model(path)
    assert "\n" not in str(info.value)
    assert zipfile.ZipFile is refuse  # the stand-in was the one in use
