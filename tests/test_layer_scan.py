"""LayerScan-v0: the physical scene as a task, at machine speeds."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem.geometry import depth_below_surface_m
from sls_env.tasks.layer_scan import FRESH_LAYER_M, FRESH_LAYER_SURFACE_REACH_M, MELTED_THROUGH_C

ENV_ID = "sls_env/LayerScan-v0"


def run_episode(env, action, seed):
    env.reset(seed=seed)
    done, steps = False, 0
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([action], np.float32))
        done, steps = terminated or truncated, steps + 1
    return info, steps, terminated


def test_layer_scan_follows_gymnasium_s_contract():
    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (60,) and env.action_space.shape == (1,)


def test_the_beam_moves_one_beam_radius_per_control_step_at_the_nominal_speed():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    physics = env.unwrapped.physics
    assert physics.control_dt == pytest.approx(1e-4)
    centers = physics.beam_centers_m(0)[:, -1]
    travel = np.linalg.norm(np.diff(centers, axis=0), axis=1)
    assert np.max(travel) == pytest.approx(200e-6, rel=0.02)  # 2 m/s × 0.1 ms on the straights


def test_an_episode_ends_terminally_and_its_energy_is_accounted_for():
    env = gym.make(ENV_ID)
    info, steps, terminated = run_episode(env, 0.0, seed=1)
    assert terminated and steps == env.unwrapped.physics.episode_steps[0]
    share = info["energy_absorbed_j"] / info["energy_delivered_j"]
    assert 0.85 <= share <= 0.97  # 5 % reflected; what passes below the bed, the powder substrate absorbs
    assert 0.0 < info["energy_absorbed_substrate_j"] < 0.5 * info["energy_absorbed_j"]
    assert abs(env.unwrapped.physics.energy_balance_error_j[0]) <= 1e-9 * info["energy_delivered_j"]


def test_the_targets_are_the_fresh_layer_under_the_lit_beam():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    physics = env.unwrapped.physics
    targets = np.flatnonzero(physics.targets[0])
    depth = depth_below_surface_m(physics.positions_m, physics.radii_m, FRESH_LAYER_SURFACE_REACH_M)
    assert len(targets) > 500 and depth[targets].max() <= FRESH_LAYER_M
    # the beam reaches deeper powder through the gaps of the top particles; that powder
    # is the earlier layers', not a target
    lit_centers = physics.beam_centers_m(0)[physics.laser_on(0)]
    lit = np.unique(physics.footprint.particles_within(lit_centers, physics.scene.laser.radius_m)[0])
    assert np.any(depth[lit] > 2 * FRESH_LAYER_M)
    np.testing.assert_array_equal(targets, lit[depth[lit] <= FRESH_LAYER_M])


def test_more_power_consolidates_more_and_degrades_more():
    env = gym.make(ENV_ID)
    low, _, _ = run_episode(env, -0.5, seed=2)   # 7.5 W
    high, _, _ = run_episode(env, 0.5, seed=2)   # 22.5 W
    assert low["sintered_without_degradation"] < high["sintered_without_degradation"] or \
        low["degraded_per_target"] < high["degraded_per_target"]
    assert low["max_temperature_c"] < high["max_temperature_c"]
    assert env.unwrapped.physics.peak_temperature_c[0][env.unwrapped.physics.targets[0]].max() > MELTED_THROUGH_C


def test_the_vector_env_gives_each_member_the_single_env_s_numbers():
    single = gym.make(ENV_ID, difficulty="hard")
    alone, _, _ = run_episode(single, 0.2, seed=5)
    vector = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", difficulty="hard")
    vector.reset(seed=[5, 6])
    ended = np.zeros(2, dtype=bool)
    while not ended[0]:
        _, _, terminated, truncated, info = vector.step(np.full((2, 1), 0.2, np.float32))
        if (terminated | truncated)[0] and not ended[0]:
            ended[0] = True
            assert info["final_info"]["sintered_without_degradation"][0] == alone["sintered_without_degradation"]
            assert info["final_info"]["energy_absorbed_j"][0] == pytest.approx(alone["energy_absorbed_j"], rel=1e-12)
            assert info["final_info"]["energy_absorbed_substrate_j"][0] == pytest.approx(
                alone["energy_absorbed_substrate_j"], rel=1e-12)
