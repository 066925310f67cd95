"""The vector env's autoreset modes against Gymnasium's SyncVectorEnv of the single env,
masked resets, and Gymnasium's vector wrappers on the native vector env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import sls_env  # noqa: F401  (registers the ids)

# short episodes; ScanTrack's hard scans (one short vector of a drawn length and speed
# here) end, terminally, after different numbers of steps
SHORT = {
    "sls_env/StaticSpot-v1": dict(episode_time=6e-3, difficulty="medium"),
    "sls_env/ScanTrack-v1": dict(difficulty="hard", randomize={"line_count": 1, "line_length_m": (0.2e-3, 0.6e-3)}),
}
SUMMARY = ("sintered_without_degradation", "degraded_per_target", "degraded_fraction", "energy_delivered_j")
STEP_KEYS = ("time_s", "laser_power_w", "center_temperature_c", "max_temperature_c", "window_fraction", "cost")
SEEDS = [4, 5, 6]


def pair(env_id, mode, num_envs=3):
    kwargs = SHORT[env_id]
    reference = SyncVectorEnv([lambda: gym.make(env_id, **kwargs) for _ in range(num_envs)], autoreset_mode=mode)
    native = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                          **kwargs)
    return reference, native


def assert_rows_close(expected, actual, rows, atol):
    np.testing.assert_allclose(np.asarray(actual, dtype=float)[rows], np.asarray(expected, dtype=float)[rows],
                               rtol=0, atol=atol)


def assert_same_step(reference_step, native_step, mode):
    (obs_r, rew_r, term_r, trunc_r, info_r), (obs_n, rew_n, term_n, trunc_n, info_n) = reference_step, native_step
    np.testing.assert_allclose(obs_n, obs_r, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rew_n, rew_r, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(term_n, term_r)
    np.testing.assert_array_equal(trunc_n, trunc_r)
    ended = term_r | trunc_r
    if mode is AutoresetMode.SAME_STEP:
        assert ("final_obs" in info_n) == ("final_obs" in info_r) == bool(ended.any())
        # the native env's top-level rows of an ended env describe its last step, which
        # SyncVectorEnv keeps in final_info only
        rows = ~ended
        if ended.any():
            np.testing.assert_array_equal(info_n["_final_obs"], info_r["_final_obs"])
            np.testing.assert_array_equal(info_n["_final_info"], info_r["_final_info"])
            np.testing.assert_allclose(info_n["final_obs"][ended], np.stack(info_r["final_obs"][ended]), rtol=0,
                                       atol=1e-6)
            final_r, final_n = info_r["final_info"], info_n["final_info"]
            for key in SUMMARY + STEP_KEYS:
                assert_rows_close(final_r[key], final_n[key], ended, 1e-9)
            for name, values in final_r["params"].items():
                if not name.startswith("_"):
                    assert_rows_close(values, final_n["params"][name], ended, 0.0)
    else:
        assert "final_obs" not in info_n and "final_info" not in info_n
        rows = slice(None)
        for key in SUMMARY:
            assert (key in info_n) == (key in info_r) == bool(ended.any())
            if ended.any():
                np.testing.assert_array_equal(info_n["_" + key], info_r["_" + key])
                assert_rows_close(info_r[key], info_n[key], ended, 1e-9)
        assert ("params" in info_n) == ("params" in info_r)
        if "params" in info_r:
            np.testing.assert_array_equal(info_n["_params"], info_r["_params"])
            for name, values in info_r["params"].items():
                if not name.startswith("_"):
                    assert_rows_close(values, info_n["params"][name], info_r["_params"], 0.0)
    for key in STEP_KEYS:
        assert_rows_close(info_r[key], info_n[key], rows, 1e-9)
    for term, values in info_r["reward_terms"].items():
        if not term.startswith("_"):  # SyncVectorEnv's masks: a reset's info has no terms, read as 0
            assert_rows_close(values, info_n["reward_terms"][term], rows, 1e-12)
    return ended


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize("env_id", list(SHORT))
def test_each_autoreset_mode_steps_as_gymnasiums_sync_vector_env_of_the_single_env(env_id, mode):
    reference, native = pair(env_id, mode)
    assert native.metadata["autoreset_mode"] is mode
    observations_r, _ = reference.reset(seed=SEEDS)
    observations_n, _ = native.reset(seed=SEEDS)
    np.testing.assert_array_equal(observations_n, observations_r)
    rng = np.random.default_rng(0)
    ends = np.zeros(3, dtype=int)
    end_steps = set()
    reseeds = iter(range(100, 200))
    for step in range(45):
        actions = rng.uniform(-1, 1, size=(3, 1)).astype(np.float32)
        ended = assert_same_step(reference.step(actions), native.step(actions), mode)
        ends += ended
        end_steps.update(step for _ in range(int(ended.any())))
        if mode is AutoresetMode.DISABLED and ended.any():
            # the ended envs restart, one of them on a seed of its own
            seeds = [next(reseeds) if index == int(np.argmax(ended)) else None for index in range(3)]
            observations_r, _ = reference.reset(seed=seeds, options={"reset_mask": ended.copy()})
            observations_n, info = native.reset(seed=seeds, options={"reset_mask": ended.copy()})
            np.testing.assert_allclose(observations_n, observations_r, rtol=0, atol=1e-6)
            np.testing.assert_array_equal(info["_params"], ended)
    assert ends.min() >= 2, ends  # every env went through autoresets
    if env_id.endswith("ScanTrack-v1"):
        assert len(end_steps) > 2  # the episodes had different lengths


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
def test_autoreset_mode_takes_the_enums_string_values(mode):
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point",
                          autoreset_mode=mode)
    assert vector.metadata["autoreset_mode"] is AutoresetMode(mode)
    assert type(vector.unwrapped).metadata["autoreset_mode"] is AutoresetMode.SAME_STEP  # the class default stays


@pytest.mark.parametrize("mode", ["next_step", "NEXT_STEP", 1, None, True])
def test_an_unknown_autoreset_mode_is_refused_with_the_allowed_values(mode):
    with pytest.raises(ValueError, match=r"autoreset_mode must be .*'NextStep', 'SameStep', 'Disabled'"):
        gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode=mode)


def test_same_step_is_the_default():
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point")
    assert vector.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP


def test_disabled_refuses_to_step_an_ended_env_until_it_is_reset_and_stays_usable():
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point",
                          autoreset_mode=AutoresetMode.DISABLED, episode_time=3e-3)
    vector.reset(seed=0)
    for _ in range(3):
        observations, _, _, truncated, info = vector.step(np.zeros((2, 1), np.float32))
    assert truncated.all() and "sintered_without_degradation" in info
    np.testing.assert_allclose(observations[:, 50], 0.0)  # the last observation, not a fresh one
    with pytest.raises(gym.error.ResetNeeded, match=r"envs \[0, 1\].*reset_mask"):
        vector.step(np.zeros((2, 1), np.float32))
    vector.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(gym.error.ResetNeeded, match=r"envs \[1\]"):
        vector.step(np.zeros((2, 1), np.float32))
    observations, _ = vector.reset(options={"reset_mask": np.array([False, True])})
    np.testing.assert_allclose(observations[:, 50], 1.0)
    vector.step(np.zeros((2, 1), np.float32))


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_a_masked_reset_restarts_only_the_masked_envs_with_their_seeds(mode):
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=3, vectorization_mode="vector_entry_point",
                          autoreset_mode=mode, difficulty="hard")
    single = gym.make("sls_env/StaticSpot-v1", difficulty="hard")
    vector.reset(seed=[1, 2, 3])
    for _ in range(4):
        before, *_ = vector.step(np.full((3, 1), 0.3, np.float32))
    mask = np.array([False, True, False])
    observations, info = vector.reset(seed=[None, 42, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(observations[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(observations[1], single.reset(seed=42)[0])
    np.testing.assert_array_equal(info["_params"], mask)
    assert info["params"]["absorption_scale"][1] == single.unwrapped.physics.params["absorption_scale"][0]
    # the others go on where they were: their clock did not restart
    observations, *_ = vector.step(np.full((3, 1), 0.3, np.float32))
    np.testing.assert_allclose(observations[:, 50], [1 - 5 / 50, 1 - 1 / 50, 1 - 5 / 50], atol=1e-6)


@pytest.mark.parametrize("mask, message", [
    ([True, False], "numpy bool array of shape"),
    (np.array([1, 0]), "numpy bool array of shape"),
    (np.array([True]), "numpy bool array of shape"),
    (np.array([False, False]), "at least one env"),
])
def test_a_bad_reset_mask_is_refused_and_nothing_is_reset(mask, message):
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point")
    vector.reset(seed=0)
    stepped, *_ = vector.step(np.zeros((2, 1), np.float32))
    with pytest.raises(ValueError, match=message):
        vector.reset(options={"reset_mask": mask})
    observations, *_ = vector.step(np.zeros((2, 1), np.float32))
    np.testing.assert_allclose(observations[:, 50], 1 - 2 / 50, atol=1e-6)


def test_next_step_ignores_the_action_of_the_env_it_resets():
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point",
                          autoreset_mode="NextStep", episode_time=2e-3)
    vector.reset(seed=0)
    vector.step(np.zeros((2, 1), np.float32))
    _, _, _, truncated, _ = vector.step(np.zeros((2, 1), np.float32))
    assert truncated.all()
    observations, rewards, terminated, truncated, info = vector.step(np.array([[1.0], [-1.0]], np.float32))
    np.testing.assert_array_equal(rewards, 0.0)
    assert not (terminated | truncated).any()
    np.testing.assert_allclose(observations[:, 49], 0.0)  # no power commanded yet in the fresh episodes
    np.testing.assert_allclose(observations[:, 50], 1.0)
    np.testing.assert_array_equal(info["time_s"], 0.0)
    np.testing.assert_array_equal(info["_params"], True)


def test_gymnasiums_vector_observation_wrappers_take_the_native_env():
    """Gymnasium's vector observation wrappers want NEXT_STEP or DISABLED autoresets (they
    refuse SAME_STEP, whose final_obs they would leave untransformed); the statistics
    wrapper takes any mode."""
    from gymnasium.wrappers import TransformObservation as SingleTransformObservation
    from gymnasium.wrappers.vector import (
        NormalizeObservation,
        RecordEpisodeStatistics,
        TransformObservation,
        VectorizeTransformObservation,
    )

    kwargs = dict(num_envs=2, vectorization_mode="vector_entry_point", episode_time=4e-3)
    normalised = NormalizeObservation(gym.make_vec("sls_env/StaticSpot-v1", autoreset_mode="NextStep", **kwargs))
    normalised.reset(seed=0)
    for _ in range(10):
        observations, *_ = normalised.step(np.zeros((2, 1), np.float32))
        assert np.all(np.isfinite(observations))
    assert normalised.obs_rms.count > 10

    unshifted = gym.make_vec("sls_env/ScanTrack-v1", autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs)
    shifted = TransformObservation(unshifted, lambda observations: observations - 1.0,
                                   gym.spaces.Box(-np.inf, np.inf, (2, 60), np.float32),
                                   gym.spaces.Box(-np.inf, np.inf, (60,), np.float32))
    observations, _ = shifted.reset(seed=0)
    raw, _ = unshifted.reset(seed=0)  # the same seed: the same first observations
    np.testing.assert_allclose(observations, raw - 1.0)

    per_observation = VectorizeTransformObservation(
        gym.make_vec("sls_env/StaticSpot-v1", autoreset_mode="Disabled", **kwargs), SingleTransformObservation,
        func=lambda observation: -observation, observation_space=None)
    per_observation.reset(seed=0)
    for _ in range(4):
        observations, _, _, truncated, info = per_observation.step(np.zeros((2, 1), np.float32))
    assert truncated.all()
    np.testing.assert_allclose(observations[:, 50], 0.0)
    observations, _ = per_observation.reset(options={"reset_mask": np.array([True, False])})
    np.testing.assert_allclose(observations[:, 50], [-1.0, 0.0])

    counted = RecordEpisodeStatistics(gym.make_vec("sls_env/StaticSpot-v1", **kwargs))
    counted.reset(seed=0)
    for _ in range(4):
        *_, info = counted.step(np.zeros((2, 1), np.float32))
    np.testing.assert_array_equal(info["episode"]["l"], [4, 4])
