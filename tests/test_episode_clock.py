"""One episode clock: however the env's own max_episode_steps reaches it (its
constructor's keyword, make_vec's, a spec's kwargs given to gym.make), the env truncates
the episode itself, and ``spec.max_episode_steps`` says how long episodes can be.
gym.make's own max_episode_steps goes to the TimeLimit it wraps around the env, which
the env cannot see: that wrapper truncates the episode, the env's clock runs on."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator
from gymnasium.wrappers import TimeAwareObservation, TimeLimit

import sls_env  # noqa: F401  (registers the ids)
from sls_env.envs.settings import longest_episode
from sls_env.tasks.scan_track import ScanTrackTask

IDS = ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]
SUMMARY = {"sintered_without_degradation", "degraded_per_target", "degraded_fraction", "energy_delivered_j",
           "params"}
ACTION = np.array([0.2], np.float32)


def run_episode(env, seed=0):
    observation, _ = env.reset(seed=seed)
    steps = 0
    while True:
        observation, _, terminated, truncated, info = env.step(ACTION)
        steps += 1
        if terminated or truncated:
            return steps, observation, terminated, truncated, info


def make_limited(env_id, steps, **kwargs):
    """``gym.make`` of a spec whose kwargs hold the env's own ``max_episode_steps``."""
    spec = gym.spec(env_id)
    return gym.make(dataclasses.replace(spec, kwargs={**spec.kwargs, "max_episode_steps": steps}), **kwargs)


@pytest.mark.parametrize("env_id", IDS)
def test_a_spec_s_max_episode_steps_is_the_envs_own_limit(env_id):
    env = make_limited(env_id, 10)
    assert env.spec.max_episode_steps == 10
    assert not any(isinstance(layer, TimeLimit) for layer in _layers(env))  # the env's clock alone
    steps, observation, terminated, truncated, info = run_episode(env)
    assert (steps, terminated, truncated) == (10, False, True)
    assert observation[50] == 0.0  # no share of the episode left
    assert SUMMARY <= set(info)
    assert env.unwrapped.physics.episode_steps[0] == 10
    assert env.unwrapped.spec.max_episode_steps == 10
    # the next episode keeps the limit, and the spec recreates it
    assert run_episode(env, seed=1)[0] == 10
    assert run_episode(gym.make(env.spec))[0] == 10


@pytest.mark.parametrize("env_id", IDS)
def test_the_constructor_s_max_episode_steps_is_the_envs_own_limit(env_id):
    env = load_env_creator(gym.spec(env_id).entry_point)(max_episode_steps=10)
    steps, observation, terminated, truncated, info = run_episode(env)
    assert (steps, terminated, truncated) == (10, False, True)
    assert observation[50] == 0.0 and SUMMARY <= set(info)
    assert env.physics.episode_steps[0] == 10 and env.spec is None  # built by hand: no spec


@pytest.mark.parametrize("env_id", IDS)
def test_gym_makes_max_episode_steps_goes_to_its_time_limit_which_the_env_cannot_see(env_id):
    env = gym.make(env_id, max_episode_steps=10)
    assert env.spec.max_episode_steps == 10
    steps, observation, terminated, truncated, info = run_episode(env)
    assert (steps, terminated, truncated) == (10, False, True)  # truncated by the wrapper
    natural = env.unwrapped.physics.episode_steps[0]
    assert natural > 10 and env.unwrapped.spec.max_episode_steps == natural  # the env's own clock runs on
    assert observation[50] == pytest.approx(1 - 10 / natural) and not SUMMARY & set(info)


@pytest.mark.parametrize("env_id", IDS)
def test_make_vecs_max_episode_steps_truncates_the_same_way(env_id):
    vector = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=10)
    assert vector.spec.max_episode_steps == 10
    vector.reset(seed=0)
    for step in range(10):
        _, _, terminated, truncated, info = vector.step(np.zeros((2, 1), np.float32))
        assert truncated.all() == (step == 9) and not terminated.any()
    np.testing.assert_array_equal(info["final_obs"][:, 50], 0.0)
    assert SUMMARY <= set(info["final_info"])


@pytest.mark.parametrize("env_id", IDS)
def test_spec_max_episode_steps_is_the_longest_episode_however_the_env_is_made(env_id):
    single = gym.make(env_id)
    vector = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    steps = run_episode(single)[0]
    assert single.spec.max_episode_steps == vector.spec.max_episode_steps == steps  # the fixed task: exact
    # gym.make adds no TimeLimit of its own: the env's clock is the only one
    assert not any(isinstance(layer, TimeLimit) for layer in _layers(single))
    longer = gym.make(env_id, control_dt=0.5e-3)
    assert longer.spec.max_episode_steps == run_episode(longer)[0] == pytest.approx(2 * steps, abs=1)
    # a spec recreates the same episode clock (through a TimeLimit of its length)
    again = gym.make(single.spec)
    assert again.spec.max_episode_steps == steps and run_episode(again)[0] == steps


def _layers(env):
    while True:
        yield env
        if not hasattr(env, "env"):
            return
        env = env.env


def test_the_tightest_of_a_time_limit_and_the_envs_own_holds():
    env = TimeLimit(make_limited("sls_env/StaticSpot-v1", 20), max_episode_steps=7)
    assert env.spec.max_episode_steps == 7
    steps, observation, _, truncated, info = run_episode(env)
    assert (steps, truncated) == (7, True)  # the wrapper's, which the env's clock does not see
    assert observation[50] == pytest.approx(1 - 7 / 20) and not SUMMARY & set(info)
    steps, observation, _, truncated, info = run_episode(TimeLimit(make_limited("sls_env/StaticSpot-v1", 5), 30))
    assert (steps, truncated, observation[50]) == (5, True, 0.0) and SUMMARY <= set(info)


def test_a_time_limit_longer_than_the_episode_changes_nothing():
    env = gym.make("sls_env/StaticSpot-v1", max_episode_steps=80)
    assert run_episode(env)[0] == 50
    assert env.unwrapped.spec.max_episode_steps == 50


@pytest.mark.parametrize("env_id", IDS)
def test_time_aware_observation_works(env_id):
    env = TimeAwareObservation(gym.make(env_id))
    horizon = env.unwrapped.spec.max_episode_steps
    observation, _ = env.reset(seed=0)
    assert observation.shape == (env.unwrapped.observation_space.shape[0] + 1,)
    while True:
        observation, _, terminated, truncated, _ = env.step(ACTION)
        assert env.observation_space.contains(observation)
        if terminated or truncated:
            break
    assert observation[-1] <= horizon
    for limited in (gym.make(env_id, max_episode_steps=10), make_limited(env_id, 10)):
        limited = TimeAwareObservation(limited, normalize_time=True)
        limited.reset(seed=0)
        for _ in range(10):
            observation, *_ = limited.step(ACTION)
        assert observation[-1] == pytest.approx(1.0)
    assert observation[50] == 0.0  # the env's own clock: no share of the episode left


@pytest.mark.parametrize("difficulty, split", [("medium", "test"), ("hard", "train"), ("hard", "test")])
def test_no_drawn_scan_runs_longer_than_its_spec_says(difficulty, split):
    vector = gym.make_vec("sls_env/ScanTrack-v1", num_envs=64, vectorization_mode="vector_entry_point",
                          difficulty=difficulty, split=split)
    vector.reset(seed=0)
    lengths = vector.unwrapped.physics.episode_steps
    assert lengths.max() <= vector.spec.max_episode_steps <= 1.5 * lengths.max()
    assert len(set(lengths)) > 10  # the draws do change the length
    # every draw ends on its own, terminally: the bound cuts none short
    assert vector.unwrapped.physics.terminal_end.all()


def test_the_longest_scan_is_found_at_the_corners_of_the_length_parameters():
    task = ScanTrackTask()
    ranges = {**task.ranges("hard", "test"), "line_count": (1, 3)}  # raster matters only with several lines
    longest = longest_episode(task, 1e-3, ranges)
    corner = {**{name: low for name, (low, _) in ranges.items()}, "line_count": 3, "raster": 1,
              "line_length_m": ranges["line_length_m"][1], "top_speed_m_s": ranges["top_speed_m_s"][0]}
    assert longest == task.episode_steps(1e-3, corner)
    assert longest_episode(task, 1e-3, ranges, episode_time=12e-3) == 12  # then the length depends on no draw
