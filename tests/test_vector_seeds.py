"""FormationVectorEnv's reset seeds: the documented derivation and the refusals naming the seed
(formation_env/vector.py, "Seeding")."""

from __future__ import annotations

import numpy as np
import pytest

from formation_env.vector import FormationVectorEnv


def test_an_int_seed_gives_the_worlds_the_states_of_one_seed_sequence() -> None:
    env = FormationVectorEnv("basic_4", num_worlds=3)
    env.reset(seed=11)
    expected = np.random.SeedSequence(11).generate_state(3, dtype=np.uint64)
    assert env.world_seeds == [int(s) for s in expected]
    env.reset(seed=[None, 7, np.int64(9)])
    assert env.world_seeds[1:] == [7, 9] and type(env.world_seeds[2]) is int


@pytest.mark.parametrize(
    ("seed", "match"),
    [
        ([1, -2, 3], r"^seed\[1\]: must be a non-negative integer or None, got -2$"),
        ([1, 2, True], r"^seed\[2\]: must be a non-negative integer or None, got True$"),
        ([1, 2.0, 3], r"^seed\[1\]: must be a non-negative integer or None, got 2.0$"),
        (True, r"^seed: must be a non-negative integer, a list of them, or None, got True$"),
        (-1, r"^seed: must be a non-negative integer, a list of them, or None, got -1$"),
        ("7", r"^seed: must be a non-negative integer, a list of them, or None, got '7'$"),
    ],
)
def test_bad_reset_seeds_are_named(seed, match) -> None:
    env = FormationVectorEnv("basic_4", num_worlds=3)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=seed)


@pytest.mark.parametrize("seed", [True, 1.5, "3"])
def test_bad_constructor_seeds_are_named(seed) -> None:
    with pytest.raises(ValueError, match=rf"^seed: must be a non-negative integer or None, got {seed!r}$"):
        FormationVectorEnv("basic_4", seed=seed)
