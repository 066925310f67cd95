"""What a vector env's member shares with the single env of its seed, as the README states
it: on the paper's monolayer (StaticSpot, ScanTrack) the same temperatures, bit for bit at
"easy" and to round-off where the physics is randomised; on LayerScan's consolidating bed
within LAYER_SCAN_DRIFT_K over whole episodes, since the batch's members share one
conduction operator whose split depends on the neighbours."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401  (registers the ids)

README = Path(__file__).resolve().parent.parent / "README.md"

LAYER_SCAN_DRIFT_K = 2.0
"""The README's bound on max |T_member − T_single| over a LayerScan episode, K: twice the
worst measured (0.89 K; every difficulty, random and constant power, batches of 2, 3 and
8 of 42 seeds in all), rounded up."""

ROUND_OFF_K = 1e-10
"""How far the monolayer's members may differ at all, K: the README's round-off (measured:
at most 3.3e-12 K, a few dozen ulps of 450 K)."""


def largest_drift_k(env_id, difficulty, seeds, policy="random"):
    """The largest |T_member − T_single| of each member over its first whole episode, K."""
    members = len(seeds)
    vector = gym.make_vec(env_id, num_envs=members, vectorization_mode="vector_entry_point", difficulty=difficulty,
                          autoreset_mode="NextStep")
    vector.reset(seed=list(seeds))
    generators = [np.random.default_rng(1000 + seed) for seed in seeds]
    temperatures = [[row.copy()] for row in vector.unwrapped.physics.temperature_c]
    actions = [[] for _ in seeds]
    ended = np.zeros(members, dtype=bool)
    while not ended.all():
        step = np.array([[generator.uniform(-1, 1) if policy == "random" else 0.0] for generator in generators],
                        np.float32)
        _, _, terminated, truncated, _ = vector.step(step)
        now = vector.unwrapped.physics.temperature_c
        for member in np.flatnonzero(~ended):
            actions[member].append(step[member])
            temperatures[member].append(now[member].copy())
        ended |= terminated | truncated
    drift = []
    for member, seed in enumerate(seeds):
        single = gym.make(env_id, difficulty=difficulty)
        single.reset(seed=seed)
        largest = np.abs(single.unwrapped.physics.temperature_c[0] - temperatures[member][0]).max()
        for action, expected in zip(actions[member], temperatures[member][1:], strict=True):
            single.step(action)
            largest = max(largest, np.abs(single.unwrapped.physics.temperature_c[0] - expected).max())
        drift.append(largest)
    return np.array(drift)


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
def test_a_monolayer_member_is_its_single_env_bit_for_bit_at_easy(env_id):
    np.testing.assert_array_equal(largest_drift_k(env_id, "easy", (3, 4, 5)), 0.0)


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
def test_a_monolayer_member_is_its_single_env_to_round_off_when_randomised(env_id):
    assert largest_drift_k(env_id, "hard", (3, 4, 5)).max() <= ROUND_OFF_K


@pytest.mark.parametrize("difficulty, seeds", [("medium", tuple(range(21, 29))), ("hard", (5, 6, 7))])
def test_a_layer_scan_member_stays_within_the_stated_bound_of_its_single_env(difficulty, seeds):
    assert largest_drift_k("sls_env/LayerScan-v0", difficulty, seeds).max() <= LAYER_SCAN_DRIFT_K


def test_the_readme_states_what_the_tests_hold():
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert f"up to {LAYER_SCAN_DRIFT_K:g} K" in text
    assert f"within {ROUND_OFF_K:g} K" in text
    assert "bit for bit" in text and "test_vector_members.py" in text
