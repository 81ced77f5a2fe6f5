"""Result keys (``experiments.keys``) beyond ``test_keys.py``: the digest of a hand-written
canonical JSON, ``__pycache__`` folders skipped whatever they hold, excluded files and
folders, and the reason of a stale key when several parts, or several packages' code,
changed.
"""

from __future__ import annotations

import hashlib

from formation_env.experiments.keys import KeyStatus, ResultKey, key_status_of, source_digest


def test_the_digest_is_sha256_of_the_canonical_json():
    parts = {"seed": 3, "policy": {"name": "thesis", "options": {"v_min": 0.02}}, "key_version": 2}
    canonical = '{"key_version":2,"policy":{"name":"thesis","options":{"v_min":0.02}},"seed":3}'
    key = ResultKey.of(parts)
    assert key.digest == hashlib.sha256(canonical.encode("ascii")).hexdigest()
    assert key.parts == parts
    assert ResultKey.of({"é": 1}).digest == hashlib.sha256(b'{"\\u00e9":1}').hexdigest()


def _package(root):
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("x = 1\n")
    (root / "sub" / "mod.py").write_text("y = 2\n")
    (root / "cli.py").write_text("z = 3\n")
    return root


def test_a_pycache_folder_is_skipped_even_with_python_files_in_it(tmp_path):
    pkg = _package(tmp_path / "pkg")
    base = source_digest(pkg)
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "stray.py").write_text("w = 4\n")
    (pkg / "sub" / "__pycache__").mkdir()
    (pkg / "sub" / "__pycache__" / "mod.py").write_text("y = 5\n")
    assert source_digest(pkg) == base


def test_excluded_files_and_folders_leave_the_digest(tmp_path):
    pkg = _package(tmp_path / "pkg")
    only_init = tmp_path / "only"
    only_init.mkdir()
    (only_init / "__init__.py").write_text("x = 1\n")
    assert source_digest(pkg, ("cli.py", "sub/")) == source_digest(only_init)
    assert source_digest(pkg, ("cli.py",)) != source_digest(pkg)
    assert source_digest(pkg, ("sub/",)) != source_digest(pkg)
    # a folder is excluded only when written with its slash; a prefix of a name is no folder
    assert source_digest(pkg, ("sub",)) == source_digest(pkg)
    assert source_digest(pkg, ("su/", "cl")) == source_digest(pkg)
    # the exclusions edit nothing else: an excluded file's bytes no longer count
    before = source_digest(pkg, ("cli.py",))
    (pkg / "cli.py").write_text("z = 4\n")
    assert source_digest(pkg, ("cli.py",)) == before


def _parts(**changes):
    parts = {
        "key_version": 2,
        "scenario": {"name": "basic_4"},
        "policy": {"name": "thesis", "options": {}},
        "seed": 0,
        "code": {
            "formation_env": {"source_sha256": "a"},
            "baselines": {"source_sha256": "b"},
            "numpy": "2.0",
        },
    }
    parts.update(changes)
    return parts


def test_a_stale_key_names_every_changed_part_in_order():
    fresh = ResultKey.of(_parts())
    code = {"formation_env": {"source_sha256": "x"}, "baselines": {"source_sha256": "y"}, "numpy": "2.0"}
    stored = ResultKey.of(_parts(seed=1, scenario={"name": "other"}, code=code))
    assert key_status_of(stored, fresh) == KeyStatus(
        False, "config, seed and code (baselines, formation_env) changed since the last run"
    )


def test_a_package_only_in_one_key_counts_as_changed_code():
    fresh = ResultKey.of(_parts())
    code = {"formation_env": {"source_sha256": "a"}, "numpy": "2.0", "torch": "2.1"}
    stored = ResultKey.of(_parts(code=code))
    assert key_status_of(stored, fresh) == KeyStatus(
        False, "code (baselines, torch) changed since the last run"
    )


def test_a_hand_edited_key_with_the_same_parts_says_so():
    fresh = ResultKey.of(_parts())
    edited = ResultKey("0" * 64, _parts())
    assert key_status_of(edited, fresh) == KeyStatus(False, "the stored key changed since the last run")
    assert key_status_of(None, fresh) == KeyStatus(False, "no input key (made by an older version)")
    assert key_status_of(ResultKey.of(_parts()), fresh) == KeyStatus(True, "")
