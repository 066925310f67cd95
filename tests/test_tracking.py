"""The compiled episode bookkeeping equals the numpy expressions it replaces."""

import numpy as np
import pytest

from sls_env.dem.units import ZERO_CELSIUS_K
from sls_env.envs.core import THETA_CENTER_C, THETA_HIGH, THETA_LOW, THETA_SCALE_K, theta
from sls_env.envs.tracking import REWARD_TERMS, SETTING_NAMES, STAT_NAMES, summarise, track_window
from sls_env.tasks.reward import SINTERING_WINDOW_C, RewardWeights

LOW_C, HIGH_C = SINTERING_WINDOW_C


def random_state(members, seed, rows=300, patch=9):
    rng = np.random.default_rng(seed)
    temperature_k = ZERO_CELSIUS_K + rng.uniform(100.0, 450.0, (rows, members))
    active = rng.random((rows, members)) < 0.1
    targets = active | (rng.random((rows, members)) < 0.05)
    reached = rng.random((rows, members)) < 0.5
    if members > 1:
        active[:, -1] = targets[:, -1] = False  # a member with no targets at all
    patch_index = rng.integers(0, rows, (members, patch))
    return temperature_k, active, targets, reached, patch_index, rng


def watched_rows(masks):
    """The particles active or a target for some member: all the counts may read."""
    return np.flatnonzero((masks[0] | masks[1]).any(axis=1))


@pytest.mark.parametrize("members", [1, 4])
def test_track_window_marks_reached_and_exceeded_particles(members):
    temperature_k, active, targets, reached, _, _ = random_state(members, 0)
    masks = np.stack([active, targets, reached, np.zeros_like(reached)])
    expected_reached = reached | (temperature_k - ZERO_CELSIUS_K >= LOW_C)
    expected_exceeded = temperature_k - ZERO_CELSIUS_K > HIGH_C
    track_window(temperature_k, masks, LOW_C, HIGH_C)
    np.testing.assert_array_equal(masks[2], expected_reached)
    np.testing.assert_array_equal(masks[3], expected_exceeded)


@pytest.mark.parametrize("members", [1, 4])
def test_summarise_equals_the_numpy_expressions(members):
    temperature_k, active, targets, reached, patch_index, rng = random_state(members, 1)
    weights = RewardWeights(window=1.0, overheat=2.0, unsintered=0.5, energy=0.05)
    weight_array = np.array([getattr(weights, name) for name in REWARD_TERMS])
    max_power_w, steps_per_episode = 2.0, 50
    power_w = rng.uniform(0, max_power_w, members)
    step_count = rng.integers(0, steps_per_episode + 1, members)
    power_share = power_w / max_power_w
    time_left = 1.0 - step_count / steps_per_episode
    preheat_c = 170.0
    samples = patch_index.shape[1]
    observation = np.zeros((members, samples + 5), dtype=np.float32)
    stats = np.zeros((members, len(STAT_NAMES)))
    terms = np.zeros((members, len(REWARD_TERMS)))
    reward = np.zeros(members)
    settings = dict(window_low_c=LOW_C, window_high_c=HIGH_C, preheat_c=preheat_c, max_power_w=max_power_w,
                    control_dt_s=1e-3, steps_per_episode=steps_per_episode, theta_center_c=THETA_CENTER_C,
                    theta_scale_k=THETA_SCALE_K, theta_low=THETA_LOW, theta_high=THETA_HIGH)
    masks = np.stack([active, targets, reached, np.zeros_like(reached)])
    finite = summarise(temperature_k, masks, watched_rows(masks), patch_index,
                       np.array([settings[name] for name in SETTING_NAMES]),
                       weight_array, power_w, step_count, observation, stats, terms, reward, False)
    assert finite

    celsius = (temperature_k - ZERO_CELSIUS_K).T  # (B, N), the layout the numpy form reads
    active_t, targets_t, reached_t = active.T, targets.T, reached.T
    active_count = np.maximum(active_t.sum(axis=1), 1)
    window = (active_t & (celsius >= LOW_C) & (celsius <= HIGH_C)).sum(axis=1) / active_count
    overheat = (active_t & (celsius > HIGH_C)).sum(axis=1) / active_count
    unsintered = (targets_t & ~reached_t).sum(axis=1) / np.maximum(targets_t.sum(axis=1), 1)
    max_target = np.where(targets_t, celsius, -np.inf).max(axis=1)
    max_target = np.where(np.isfinite(max_target), max_target, preheat_c)
    np.testing.assert_allclose(stats[:, 0], window, rtol=1e-15)
    np.testing.assert_allclose(stats[:, 1], overheat, rtol=1e-15)
    np.testing.assert_allclose(stats[:, 2], unsintered, rtol=1e-15)
    np.testing.assert_allclose(stats[:, 3], max_target, rtol=1e-15)
    np.testing.assert_allclose(stats[:, 4], celsius.max(axis=1), rtol=1e-15)
    np.testing.assert_allclose(stats[:, 5], np.take_along_axis(celsius, patch_index[:, samples // 2:samples // 2 + 1], axis=1)[:, 0])
    expected_terms = np.stack([weights.window * window, -weights.overheat * overheat,
                               -weights.unsintered * unsintered, -weights.energy * power_share], axis=1)
    np.testing.assert_allclose(terms, expected_terms, rtol=1e-15, atol=1e-17)
    np.testing.assert_allclose(reward, expected_terms.sum(axis=1), rtol=1e-14, atol=1e-15)
    patch = theta(np.take_along_axis(celsius, patch_index, axis=1))
    scalars = np.clip(np.stack([power_share, time_left, window, unsintered, theta(max_target)], axis=1), -1.0, THETA_HIGH)
    np.testing.assert_array_equal(observation, np.concatenate([patch, scalars], axis=1).astype(np.float32))
    if members > 1:
        assert stats[-1, 3] == preheat_c and stats[-1, 0] == 0.0 and terms[-1, 0] == 0.0


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v0", "sls_env/ScanTrack-v0"])
def test_a_non_finite_temperature_raises_instead_of_reaching_an_observation(env_id):
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=0)
    simulator = env.unwrapped._batch.simulator
    simulator._temperature_k[7, 0] = np.nan  # what a physics bug would leave behind
    with pytest.raises(FloatingPointError, match="non-finite"):
        env.step(np.zeros(1, np.float32))
    simulator._temperature_k[7, 0] = np.inf
    with pytest.raises(FloatingPointError, match="non-finite"):
        simulator.advance(1e-3)


@pytest.mark.parametrize("members", [1, 3])
def test_summarise_with_tracking_equals_tracking_then_summarising(members):
    temperature_k, active, targets, reached, patch_index, _ = random_state(members, 2)
    settings = np.array([LOW_C, HIGH_C, 170.0, 2.0, 1e-3, 50, THETA_CENTER_C, THETA_SCALE_K, THETA_LOW, THETA_HIGH])
    weights = np.array([1.0, 2.0, 0.5, 0.05])
    results = []
    for fused in (True, False):
        masks = np.stack([active, targets, reached, np.zeros_like(reached)])
        outputs = (np.zeros((members, patch_index.shape[1] + 5), np.float32), np.zeros((members, 6)),
                   np.zeros((members, 4)), np.zeros(members))
        if not fused:
            track_window(temperature_k, masks, LOW_C, HIGH_C)
        summarise(temperature_k, masks, watched_rows(masks), patch_index, settings, weights, np.full(members, 1.0),
                  np.zeros(members, np.int64), *outputs, fused)
        results.append((masks, *outputs))
    for fused, separate in zip(*results):
        np.testing.assert_array_equal(fused, separate)


@pytest.mark.parametrize("members", [1, 5])
def test_summarise_refuses_a_non_finite_temperature_and_fills_nothing(members):
    temperature_k, active, targets, reached, patch_index, _ = random_state(members, 3)
    temperature_k[17, members - 1] = np.nan
    masks = np.stack([active, targets, reached, np.zeros_like(reached)])
    outputs = (np.zeros((members, patch_index.shape[1] + 5), np.float32), np.zeros((members, 6)),
               np.zeros((members, 4)), np.zeros(members))
    settings = np.array([LOW_C, HIGH_C, 170.0, 2.0, 1e-3, 50, THETA_CENTER_C, THETA_SCALE_K, THETA_LOW, THETA_HIGH])
    assert not summarise(temperature_k, masks, watched_rows(masks), patch_index, settings, np.ones(4),
                         np.ones(members), np.zeros(members, np.int64), *outputs, True)
    assert all(not output.any() for output in outputs)


@pytest.mark.parametrize("env_id, num_envs", [("sls_env/StaticSpot-v0", 3), ("sls_env/ScanTrack-v0", 2)])
def test_the_watched_rows_are_every_particle_active_or_a_target(env_id, num_envs):
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    batch = env.unwrapped._batch
    actions = np.full((num_envs, 1), 0.2, np.float32)
    for _ in range(120):  # past an episode's end, so through the autoreset too
        env.step(actions)
        expected = np.flatnonzero((batch.active | batch.targets).any(axis=1))
        np.testing.assert_array_equal(batch._watched_rows, expected)
