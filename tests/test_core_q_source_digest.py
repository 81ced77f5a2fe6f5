"""The value of ``experiments.keys.source_digest``, recomputed from its documented format.

The docstring promises: SHA-256 of the ``*.py`` files under the folder, in order of their POSIX
paths relative to it, each hashed as ``path NUL bytes NUL``; a single file is hashed under its
own name. These tests rebuild that byte stream by hand with ``hashlib`` (other tests only
compare digests with each other, which any consistent scheme would pass).
"""

from __future__ import annotations

import hashlib

from formation_env.experiments.keys import source_digest


def _expected(entries: list[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for rel, data in entries:
        h.update(rel.encode("utf-8") + b"\0" + data + b"\0")
    return h.hexdigest()


def test_a_folder_digest_is_path_nul_bytes_nul_of_each_python_file_in_path_order(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "zeta.py").write_bytes(b"z = 3\n")
    (pkg / "__init__.py").write_bytes(b"x = 1\n")
    (pkg / "sub" / "mod.py").write_bytes(b"y = 2\n")
    (pkg / "notes.txt").write_bytes(b"not python\n")  # only *.py files count
    # POSIX relative paths in sorted order: "__init__.py" < "sub/mod.py" < "zeta.py"
    expected = _expected([("__init__.py", b"x = 1\n"), ("sub/mod.py", b"y = 2\n"), ("zeta.py", b"z = 3\n")])
    assert source_digest(pkg) == expected


def test_a_single_file_is_hashed_under_its_own_name(tmp_path):
    path = tmp_path / "policy.py"
    path.write_bytes(b"def act():\n    return 0\n")
    assert source_digest(path) == _expected([("policy.py", b"def act():\n    return 0\n")])


def test_an_empty_file_still_contributes_its_path_and_both_separators(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_bytes(b"")
    assert source_digest(pkg) == hashlib.sha256(b"__init__.py\0\0").hexdigest()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert source_digest(empty) == hashlib.sha256(b"").hexdigest()
