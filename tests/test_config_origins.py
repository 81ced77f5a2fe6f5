"""Config errors name where a bad value came from: the file, a section keyword or an override."""

from __future__ import annotations

import pytest

from formation_env.config import ConfigError, load_config


def _raised(*args, **kwargs) -> ConfigError:
    """The ConfigError that loading raises (each caller asserts on its message)."""
    with pytest.raises(ConfigError, match=r"^invalid scenario config") as info:
        load_config(*args, **kwargs)
    return info.value


def test_override_problem_names_the_override_not_the_file():
    error = _raised("basic_4", overrides=["lidar.rays=abc"])
    message = str(error)
    assert "override lidar.rays=abc: lidar.rays: Input should be a valid integer" in message
    assert f"({error.source} with overrides)" in message and f"in {error.source}" not in message
    assert error.problems == [("lidar.rays", error.problems[0][1])]
    assert error.origins == [(("override", "lidar.rays=abc"),)]


def test_keyword_problem_names_the_keyword():
    message = str(_raised("basic_4", lidar={"noise": 0.01}))
    assert "keyword lidar: lidar.noise: unknown key (did you mean 'noise_std'?)" in message


def test_cross_field_problem_of_a_section_is_its_keywords():
    message = str(_raised("basic_4", lidar={"range_min": 2.0, "range_max": 1.0}))
    assert "keyword lidar: lidar: range_min (2.0) must be < range_max (1.0)" in message


def test_a_later_override_takes_the_value_over():
    error = _raised("basic_4", world={"max_time": 20}, overrides=["world.max_time=-1"])
    assert error.origins == [(("override", "world.max_time=-1"),)]


def test_override_that_builds_a_mapping_owns_what_it_built():
    # basic_4 lists its robots; agents.lattice.n=... replaces that list by a new lattice mapping.
    message = str(_raised("basic_4", overrides=["agents.lattice.n=seven"]))
    assert "override agents.lattice.n=seven: agents.lattice.n:" in message


def test_negative_index_override_is_matched_by_its_positive_path():
    error = _raised("basic_4", overrides=["agents[-1].position=[0.2, abc]"])
    assert error.problems[0][0] == "agents[3].position[1]"
    assert error.origins == [(("override", "agents[-1].position=[0.2, abc]"),)]


def test_a_problem_of_the_file_still_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "agents:\n  - {name: nexus_1, position: [0, 0]}\n  - {name: nexus_2, position: [0.85, 0]}\n"
        "lidar: {rays: many}\n"
    )
    error = _raised(path, overrides=["lidar.noise_std=abc"])
    lines = str(error).splitlines()
    assert lines[0] == f"invalid scenario config in {path} (2 problems):"
    assert "  lidar.rays: Input should be a valid integer (got 'many')" in lines
    assert any(line.startswith("  override lidar.noise_std=abc: lidar.noise_std:") for line in lines)


def test_a_malformed_override_is_named_without_blaming_the_file():
    error = _raised("basic_4", overrides=["agents[9].distance=1.0"])
    assert str(error).endswith(
        "with overrides): override agents[9].distance=1.0: index 9 out of range (agents has 4 entries)"
    )
