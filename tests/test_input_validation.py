"""What the envs refuse, by name, and that a refusal changes nothing: actions that are not
finite float arrays of the right shape, a step before the first reset, keywords out of
range or that are not real numbers, and settings that would make episodes or control
steps too long to run. What scenes and the simulator refuse is in test_scene_validation."""

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_message_names
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sls_env  # noqa: F401  (registers the ids)
from sls_env.envs.settings import MAX_EPISODE_STEPS, MAX_POWER_W, MAX_SUBSTEPS_PER_STEP

BAD_ACTIONS = [
    ("0.5", "floating-point"),
    (np.array(["0.5"]), "floating-point"),
    (True, "floating-point"),
    (np.array([True]), "floating-point"),
    (np.array([0.5 + 0.0j]), "floating-point"),
    (np.array([255], dtype=np.uint8), "floating-point"),
    (np.array([1]), "floating-point"),
    (0.5, "shape \\(1,\\)"),
    (np.float32(0.5), "shape \\(1,\\)"),
    (np.zeros((1, 1), np.float32), "shape \\(1,\\)"),
    (np.zeros(2, np.float32), "shape \\(1,\\)"),
    (np.zeros(0, np.float32), "shape \\(1,\\)"),
    (None, "floating-point"),
    (np.array([np.nan], np.float32), "finite"),
    (np.array([np.inf], np.float32), "finite"),
    (np.array([-np.inf], np.float32), "finite"),
]


def assert_usable(env, steps_done):
    observation, reward, *_ = env.step(np.array([0.0], np.float32))
    assert np.all(np.isfinite(observation)) and np.isfinite(reward)
    assert observation[50] == pytest.approx(1 - (steps_done + 1) / 50)


@pytest.mark.parametrize("action, message", BAD_ACTIONS)
def test_a_single_env_refuses_anything_but_a_float_array_of_shape_1(action, message):
    env = gym.make("sls_env/StaticSpot-v1", disable_env_checker=True)
    env.reset(seed=0)
    env.step(np.array([0.5], np.float32))
    with pytest.raises(ValueError, match=f"action must be .*{message}"):
        env.step(action)
    assert_usable(env, 1)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_every_float_dtype_is_taken(dtype):
    env = gym.make("sls_env/StaticSpot-v1", max_power_w=3.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5], dtype))
    assert info["laser_power_w"] == pytest.approx(2.25)


def test_huge_finite_actions_are_clipped_not_refused():
    env = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    huge = np.finfo(np.float64).max
    *_, info = env.step(np.array([[huge], [huge]]))
    np.testing.assert_array_equal(info["laser_power_w"], [env.unwrapped.max_power_w] * 2)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_action_in_a_batch_is_refused_and_the_vector_env_stays_usable(bad):
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=3, vectorization_mode="vector_entry_point")
    vector.reset(seed=0)
    with pytest.raises(ValueError) as error:
        vector.step(np.array([[0.5], [bad], [-0.5]], dtype=np.float32))
    assert_message_names(error, "action must be finite", repr(float(bad)))
    observations, rewards, _, _, _ = vector.step(np.zeros((3, 1), dtype=np.float32))
    assert vector.observation_space.contains(observations) and np.all(np.isfinite(rewards))
    # the refused step did not advance anything: all members are one step in
    np.testing.assert_allclose(observations[:, 50], 1.0 - 1.0 / 50)


@pytest.mark.parametrize("actions, message", [
    (np.zeros((1, 4), np.float32), r"shape \(4, 1\) or \(4,\)"),
    (np.zeros((4, 2), np.float32), r"shape \(4, 1\) or \(4,\)"),
    (np.zeros((2, 2), np.float32), r"shape \(4, 1\) or \(4,\)"),
    (np.zeros(3, np.float32), r"shape \(4, 1\) or \(4,\)"),
    (np.zeros((4, 1), np.int64), "floating-point"),
    (np.full((4, 1), 255, np.uint8), "floating-point"),
    (np.ones((4, 1), bool), "floating-point"),
    (np.zeros((4, 1), np.complex64), "floating-point"),
    ([["0.1"]] * 4, "floating-point"),
    ("0.5", "floating-point"),
])
def test_a_vector_env_refuses_a_batch_of_the_wrong_shape_or_kind(actions, message):
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=4, vectorization_mode="vector_entry_point")
    vector.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        vector.step(actions)
    observations, *_ = vector.step(np.zeros(4, np.float32))  # (B,) is a batch too
    np.testing.assert_allclose(observations[:, 50], 1 - 1 / 50, atol=1e-6)


def test_a_step_before_reset_is_gymnasiums_error():
    single = gym.make("sls_env/StaticSpot-v1", disable_env_checker=True).unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        single.step(np.zeros(1, dtype=np.float32))
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(gym.error.ResetNeeded):
        vector.step(np.zeros((2, 1), dtype=np.float32))
    wrapped = gym.make("sls_env/StaticSpot-v1")  # the order-enforcing wrapper answers first
    with pytest.raises(gym.error.ResetNeeded):
        wrapped.step(np.zeros(1, dtype=np.float32))


def test_a_vector_env_of_one_takes_both_batch_shapes():
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=1, vectorization_mode="vector_entry_point")
    vector.reset(seed=0)
    vector.step(np.zeros((1, 1), np.float32))
    vector.step(np.zeros(1, np.float32))
    with pytest.raises(ValueError, match=r"shape \(1, 1\) or \(1,\)"):
        vector.step(np.zeros((1, 1, 1), np.float32))


@pytest.mark.parametrize(
    "keyword, value, allowed",
    [("max_power_w", 0.0, "positive"), ("max_power_w", -1.0, "positive"), ("max_power_w", -2.5, "positive"),
     ("control_dt", 0.0, "positive"), ("control_dt", -1e-3, "positive"), ("control_dt", float("nan"), "finite"),
     ("integration_step_s", 0.0, "positive"), ("episode_time", -1.0, "positive"),
     ("episode_time", float("nan"), "finite"), ("preheat_c", 250.0, "[20.0, 179.0]"),
     ("preheat_c", -300.0, "[20.0, 179.0]"), ("preheat_c", 179.5, "[20.0, 179.0]"),
     ("render_mode", "ansi", "None or one of ('human', 'rgb_array')")],
)
def test_invalid_env_keywords_name_keyword_value_and_what_is_allowed(keyword, value, allowed):
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/StaticSpot-v1", **{keyword: value})
    assert_message_names(error, keyword, repr(value), allowed)


@pytest.mark.parametrize("keyword", ["max_power_w", "control_dt", "episode_time", "preheat_c", "integration_step_s"])
@pytest.mark.parametrize("value", ["2", True, np.bool_(False), 1 + 0j, b"1", [1.0], np.array(1.0)])
def test_numeric_keywords_refuse_strings_bools_and_non_reals(keyword, value):
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/StaticSpot-v1", **{keyword: value})
    assert keyword in str(error.value) and repr(value) in str(error.value) and "real number" in str(error.value)


@pytest.mark.parametrize("keyword, value", [("max_power_w", 2), ("control_dt", np.float32(1e-3)),
                                            ("preheat_c", np.int64(150)), ("episode_time", 0.01)])
def test_ints_and_numpy_numbers_are_real_numbers(keyword, value):
    gym.make("sls_env/StaticSpot-v1", **{keyword: value}).reset(seed=0)


@pytest.mark.parametrize("keyword, value", [("max_episode_steps", True), ("max_episode_steps", "10"),
                                            ("max_episode_steps", 2.5), ("max_episode_steps", 0),
                                            ("max_episode_steps", np.inf), ("num_envs", True), ("num_envs", "2"),
                                            ("num_envs", 1.5), ("num_envs", 0)])
def test_counts_must_be_positive_whole_numbers(keyword, value):
    with pytest.raises(ValueError, match=f"{keyword} must be a positive whole number"):
        gym.make_vec("sls_env/StaticSpot-v1", vectorization_mode="vector_entry_point",
                     **{"num_envs": 2, keyword: value})


def test_reward_weights_are_keywords_and_unknown_terms_are_refused():
    env = gym.make("sls_env/StaticSpot-v1", reward_weights={"energy": 0.0})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["reward_terms"]["energy"] == 0.0
    with pytest.raises(ValueError, match="unknown term 'bogus'.*sintered, degraded, energy"):
        gym.make("sls_env/StaticSpot-v1", reward_weights={"bogus": 1.0})
    with pytest.raises(ValueError, match="reward weight degraded"):
        gym.make("sls_env/StaticSpot-v1", reward_weights={"degraded": -1.0})


@pytest.mark.parametrize("reward_weights, randomize, name", [
    ({"energy": "0.1"}, None, "reward weight energy"),
    ({"degraded": True}, None, "reward weight degraded"),
    (None, {"power_gain": ("0.9", 1.1)}, "randomize['power_gain']"),
    (None, {"power_gain": True}, "randomize['power_gain']"),
])
def test_reward_weights_and_ranges_must_be_real_numbers(reward_weights, randomize, name):
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/StaticSpot-v1", reward_weights=reward_weights, randomize=randomize)
    assert name in str(error.value)


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
@pytest.mark.parametrize("keywords", [dict(control_dt=1e-300), dict(control_dt=1e-8),
                                      dict(episode_time=1e4), dict(episode_time=1e300, control_dt=1e-300)])
def test_settings_giving_episodes_longer_than_the_maximum_are_refused(env_id, keywords):
    with pytest.raises(ValueError) as error:
        gym.make(env_id, **keywords)
    message = str(error.value)
    assert "control_dt" in message and f"at most {MAX_EPISODE_STEPS} steps" in message


def test_the_keyword_max_episode_steps_bounds_the_episode_of_a_tiny_control_step():
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=1, vectorization_mode="vector_entry_point",
                          control_dt=1e-300, max_episode_steps=3)
    assert vector.spec.max_episode_steps == 3
    vector.reset(seed=0)
    for _ in range(3):
        observations, _, _, truncated, info = vector.step(np.zeros((1, 1), np.float32))
        assert np.all(np.isfinite(observations))
    assert truncated.all() and np.all(np.isfinite(info["final_obs"]))


@pytest.mark.parametrize("env_id, keywords", [
    ("sls_env/StaticSpot-v1", dict(fidelity="legacy-euler", integration_step_s=1e-300)),
    ("sls_env/StaticSpot-v1", dict(fidelity="balanced", integration_step_s=1e-9)),
    ("sls_env/ScanTrack-v1", dict(control_dt=10.0)),
    ("sls_env/ScanTrack-v1", dict(control_dt=1e300)),
])
def test_settings_needing_too_many_substeps_per_control_step_are_refused(env_id, keywords):
    with pytest.raises(ValueError) as error:
        gym.make(env_id, **keywords)
    assert "control_dt" in str(error.value) and f"at most {MAX_SUBSTEPS_PER_STEP}" in str(error.value)


def test_max_power_w_has_a_ceiling():
    with pytest.raises(ValueError, match=f"max_power_w must be at most {MAX_POWER_W:g} W, got 1e\\+300"):
        gym.make("sls_env/StaticSpot-v1", max_power_w=1e300)
    gym.make("sls_env/StaticSpot-v1", max_power_w=MAX_POWER_W)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(max_power_w=st.floats(1e-6, MAX_POWER_W), control_dt=st.floats(1e-5, 5e-3),
       episode_time=st.none() | st.floats(1e-6, 0.05), preheat_c=st.floats(20.0, 179.0),
       action=st.floats(-1e6, 1e6), env_id=st.sampled_from(["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]))
def test_no_accepted_setting_gives_a_non_finite_observation(max_power_w, control_dt, episode_time, preheat_c, action,
                                                            env_id):
    env = gym.make(env_id, max_power_w=max_power_w, control_dt=control_dt, episode_time=episode_time,
                   preheat_c=preheat_c, max_episode_steps=12, difficulty="hard")
    observation, _ = env.reset(seed=0)
    observations = [observation]
    for _ in range(12):
        observation, reward, terminated, truncated, _ = env.step(np.array([action], np.float32))
        observations.append(observation)
        assert np.isfinite(reward)
        if terminated or truncated:
            break
    assert np.all(np.isfinite(observations))
    assert all(env.observation_space.contains(observation) for observation in observations)
