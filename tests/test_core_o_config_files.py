"""A config file that is not UTF-8 text (``config.loader``): the whole problem text.

Pins: one ConfigError whose single problem (at the top level) names the first byte that is
not UTF-8, in hex, and its offset, and says it may be a binary file; the message leads with
the file.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from formation_env.config import ConfigError, load_config


@pytest.mark.parametrize(("data", "byte", "offset"), [(b"ab\xffcd", "0xff", 2), (b"\x89PNG", "0x89", 0)])
def test_a_file_that_is_not_utf8_is_one_problem_naming_the_byte(tmp_path: Path, data, byte, offset):
    path = tmp_path / "f.yaml"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    text = f"not a YAML text file: byte {byte} at offset {offset} is not UTF-8 (a binary file?)"
    assert info.value.problems == [("", text)]
    assert str(info.value) == f"invalid scenario config in {path}: {text}"
