"""Reset seeds the envs refuse, by name and value, on single and vector envs alike, and
that a refusal leaves the env as it was: a later valid reset gives the same episode as a
fresh env's."""

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_message_names

import sls_env  # noqa: F401  (registers the ids)

ENV_ID = "sls_env/StaticSpot-v1"

BAD_SEEDS = [True, False, np.bool_(True), 1.0, 0.5, -1, np.int64(-3), "0", b"0", [0], {"seed": 0}]


@pytest.fixture(scope="module")
def single():
    return gym.make(ENV_ID, disable_env_checker=True)


@pytest.fixture(scope="module")
def vector():
    return gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("seed", BAD_SEEDS, ids=repr)
def test_a_single_env_refuses_a_seed_that_is_not_a_non_negative_int(single, seed):
    expected, _ = gym.make(ENV_ID, disable_env_checker=True).reset(seed=7)
    with pytest.raises(ValueError) as error:
        single.reset(seed=seed)
    assert_message_names(error, "seed", "non-negative int", repr(seed))
    observation, _ = single.reset(seed=7)
    np.testing.assert_array_equal(observation, expected)


BAD_VECTOR_SEEDS = BAD_SEEDS[:7] + ["0", [0], [0, 1, 2], (0, True), [0, -1], [0.5, 1], [None, "1"]]


@pytest.mark.parametrize("seed", BAD_VECTOR_SEEDS, ids=repr)
def test_a_vector_env_refuses_a_seed_that_is_not_an_int_nor_one_per_env(vector, seed):
    expected, _ = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point").reset(seed=[7, None])
    vector.reset(seed=0)
    with pytest.raises(ValueError) as error:
        vector.reset(seed=seed)
    assert_message_names(error, "seed", "non-negative int", "list of 2", repr(seed))
    observation, _ = vector.reset(seed=[7, None])
    np.testing.assert_array_equal(observation[0], expected[0])


def test_numpy_integers_and_none_entries_are_seeds(single, vector):
    a, _ = single.reset(seed=np.int64(3))
    b, _ = single.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    c, _ = vector.reset(seed=(np.uint8(3), None))
    d, _ = vector.reset(seed=3)
    np.testing.assert_array_equal(c[0], d[0])
    np.testing.assert_array_equal(c[0], a)
