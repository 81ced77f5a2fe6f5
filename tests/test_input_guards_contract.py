"""What users hand the env, the config loader and the benchmark's plan, when it is wrong or
unusual: the whole message of each refusal, and what an unusual but valid input does.

Pinned here: ``render()`` without a render mode or before ``reset()``; actions for robots not
in the episode (ignored wherever they sit in the dict) and ragged actions; a config that is not
a path, name, mapping or model; empty YAML files; ``agents.0.x`` as a spelling of
``agents[0].x``; one override given as a string; empty ``--scenarios``/``--policies`` items;
the slot view's action check, its reuse of a given vector env and its ``state()``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import formation_env
from formation_env.config import ConfigError, load_config
from formation_env.config.learner import LearnerTaskConfig
from formation_env.config.loader import load_yaml_model
from formation_env.experiments.benchmark.plan import PlanError, parse_policies, parse_scenarios
from formation_env.vector import FormationVectorEnv
from formation_env.wrappers.slots import SlotParallelEnv


def _whole(message: str) -> str:
    return f"^{re.escape(message)}$"


# --------------------------------------------------------------------------- render
def test_render_without_a_mode_warns_and_returns_none_before_and_after_reset(monkeypatch):
    import gymnasium

    warned = []
    monkeypatch.setattr(gymnasium.logger, "warn", lambda message, *a, **k: warned.append(message))
    env = formation_env.parallel_env("basic_4")
    assert env.render() is None
    env.reset(seed=0)
    assert env.render() is None
    assert warned == ["render() called without a render_mode; pass render_mode='rgb_array'"] * 2


def test_render_before_reset_with_a_mode_is_refused():
    env = formation_env.parallel_env("basic_4", render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=_whole("call reset() before render()")):
        env.render()


# --------------------------------------------------------------------------- actions
def _stepped(actions_of):
    env = formation_env.parallel_env("addition")
    env.reset(seed=0)
    return env.step(actions_of(env))


def test_an_action_for_a_robot_not_yet_joined_is_ignored_wherever_it_sits_in_the_dict():
    moving = np.array([0.1, -0.05])
    plain = _stepped(lambda env: {a: moving for a in env.agents})
    first = _stepped(lambda env: {"nexus_2": [0.2, 0.2], **{a: moving for a in env.agents}})
    assert "nexus_2" not in plain[0]  # addition: nexus_2 joins later
    for got, want in zip(first[:4], plain[:4], strict=True):
        assert got.keys() == want.keys()
        for agent in want:
            np.testing.assert_array_equal(got[agent], want[agent])


def test_a_ragged_action_is_not_a_pair_of_numbers():
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=_whole("action for 'nexus_1' is not a pair of numbers: [1, [2, 3]]")
    ):
        env.step({"nexus_1": [1, [2, 3]]})


def test_a_malformed_action_after_one_for_a_robot_not_yet_joined_is_still_named():
    env = formation_env.parallel_env("addition")
    env.reset(seed=0)
    actions = {"nexus_2": [0.0, 0.0], "nexus_1": [0.1, 0.0], "nexus_3": "fast"}
    with pytest.raises(
        ValueError,
        match=_whole("action for 'nexus_3' is not a pair of numbers: 'fast' (dtype <U4, not a real dtype)"),
    ):
        env.step(actions)


# --------------------------------------------------------------------------- config input
@pytest.mark.parametrize(("value", "kind"), [(42, "int"), (3.5, "float"), (["basic_4"], "list")])
def test_a_config_that_is_no_path_name_mapping_or_model_is_refused_naming_its_type(value, kind):
    with pytest.raises(ConfigError) as scenario:
        load_config(value)
    assert str(scenario.value) == (
        f"invalid scenario config: config must be a path, a config name, a dict or a ScenarioConfig, got {kind}"
    )
    with pytest.raises(ConfigError) as task:
        load_yaml_model(LearnerTaskConfig, value, folder="train/tasks", kind="task config")
    assert str(task.value) == (
        f"invalid task config: config must be a path, a name, a dict or a LearnerTaskConfig, got {kind}"
    )


@pytest.mark.parametrize("text", ["", "# nothing but a comment\n", "\n\n"])
def test_an_empty_yaml_file_is_an_empty_mapping_so_its_missing_fields_are_named(tmp_path, text):
    path = tmp_path / "empty.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert str(error.value) == f"invalid scenario config in {path}: agents: missing required field"


def test_a_bare_number_in_an_override_key_is_a_list_index():
    dotted = load_config("basic_4", overrides=["agents.1.position=[0.9, -0.2]"])
    bracket = load_config("basic_4", overrides=["agents[1].position=[0.9, -0.2]"])
    assert dotted == bracket and tuple(dotted.agents[1].position) == (0.9, -0.2)
    assert tuple(dotted.agents[0].position) == tuple(load_config("basic_4").agents[0].position)


def test_one_override_may_be_given_as_a_string():
    text = load_yaml_model(
        LearnerTaskConfig, "join_near", folder="train/tasks", kind="task config", overrides="max_time=7.5"
    )
    listed = load_yaml_model(
        LearnerTaskConfig, "join_near", folder="train/tasks", kind="task config", overrides=["max_time=7.5"]
    )
    assert text == listed and text.max_time == 7.5


# --------------------------------------------------------------------------- the benchmark's plan
@pytest.mark.parametrize("text", ["", " , ", [",", " "]])
def test_no_scenario_and_no_policy_are_refused(text):
    with pytest.raises(PlanError, match=_whole("--scenarios: no scenario given")):
        parse_scenarios(text)
    with pytest.raises(PlanError, match=_whole("--policies: no policy given")):
        parse_policies(text)


def test_empty_scenario_items_are_skipped_not_the_end_of_the_list():
    entries = parse_scenarios("basic_4, ,,addition")
    assert [e.name for e in entries] == ["basic_4", "addition"]


def test_a_folder_without_yaml_scenarios_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("not a scenario")
    (tmp_path / "sub.yaml").mkdir()  # a folder named like a scenario is not one
    with pytest.raises(PlanError, match=_whole(f"--scenarios: folder {tmp_path} holds no .yaml scenario")):
        parse_scenarios(str(tmp_path))


# --------------------------------------------------------------------------- the slot view
def test_the_slot_view_refuses_actions_that_are_not_a_dict():
    env = SlotParallelEnv("basic_4")
    env.reset(seed=0)
    for actions, kind in (([0.0, 0.0], "list"), (np.zeros((4, 2)), "ndarray"), (None, "NoneType")):
        with pytest.raises(
            ValueError, match=_whole(f"actions must be a dict {{slot: (vx, vy)}}, got {kind}")
        ):
            env.step(actions)


def test_the_slot_view_drives_the_vector_env_it_is_given_and_reports_its_world_state():
    vector = FormationVectorEnv("basic_4", num_worlds=1, seed=3)
    env = SlotParallelEnv(vector)
    assert env.vector is vector
    env.reset(seed=3)
    env.step({agent: np.array([0.05, 0.0]) for agent in env.agents})
    reference = formation_env.parallel_env("basic_4")
    reference.reset(seed=3)
    reference.step({agent: np.array([0.05, 0.0]) for agent in reference.agents})
    state = env.state()
    np.testing.assert_array_equal(state, vector.worlds[0].state())
    np.testing.assert_array_equal(state, reference.state())  # [present, x, y, vx, vy] per robot
    assert state.shape == (5 * len(reference.possible_agents),)


def test_a_missing_robot_is_a_key_error_naming_it():
    env = formation_env.parallel_env("basic_4")
    env.reset(seed=0)
    with pytest.raises(KeyError) as error:
        env.world.robot("nexus_42")
    assert error.value.args == ("no robot 'nexus_42' in the world",)
