"""What ``SlotParallelEnv.step`` says about a bad action (``formation_env/wrappers/slots.py``):
an unknown agent's message lists the slot range ``slot_0 .. slot_{K-1}`` for the env's K
slots, and an action of a non-real dtype is refused by the package's one action rule
(``formation_env.util.actions``) with the message naming the slot it was meant for.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.wrappers import SlotParallelEnv


@pytest.fixture(scope="module")
def env() -> SlotParallelEnv:
    env = SlotParallelEnv("basic_4")
    env.reset(seed=0)
    return env


def test_an_unknown_agents_message_lists_the_last_slot_of_the_env(env) -> None:
    assert env.possible_agents == ["slot_0", "slot_1", "slot_2", "slot_3"]
    with pytest.raises(ValueError, match=r"unknown agent 'slot_9' \(agents: slot_0 \.\. slot_3\)$"):
        env.step({"slot_9": np.zeros(2, np.float32)})


@pytest.mark.parametrize(
    ("action", "dtype"),
    [((True, False), "bool"), (np.array(["a", "b"]), "<U1"), (np.array([1j, 0j]), "complex128")],
)
def test_a_non_real_action_is_refused_naming_its_slot_and_dtype(env, action, dtype) -> None:
    with pytest.raises(
        ValueError,
        match=rf"^action for 'slot_1': expected real numbers \(a float or integer dtype\), got dtype {dtype}$",
    ):
        env.step({"slot_1": action})
    assert env.agents  # a refused step leaves the episode running
