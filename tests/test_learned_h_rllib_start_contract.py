"""``init_problems`` (the rllib backend's check of ``init_from``) for files that are not usable
models: a missing file, a file that is not a zip archive, an archive without a manifest; each is
one problem of field ``init_from`` whose text names the file.

Truth: ``baselines.learned.rllib_start.init_problems``'s docstring ("a file that does not load
... each problem names the file and the field") and ``model_io.load_model``'s refusals."""

from __future__ import annotations

import zipfile

import pytest

from baselines.learned.config import load_train_config, resolve
from baselines.learned.rllib_start import init_problems


def _problems(path):
    config, scenario = resolve(load_train_config("formation_rllib", [f"init_from={path}"]))
    return init_problems(config, scenario)


@pytest.mark.parametrize("kind", ["missing", "not a zip", "no manifest"])
def test_a_file_that_does_not_load_is_one_init_from_problem_naming_the_file(tmp_path, kind) -> None:
    path = tmp_path / "model.zip"
    if kind == "not a zip":
        path.write_text("not an archive", encoding="utf-8")
    elif kind == "no manifest":
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("policy.pth", b"")
    ((field, problem),) = _problems(path)
    assert field == "init_from"
    assert str(path) in problem
