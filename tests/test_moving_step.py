"""A moving beam's substeps in one compiled call (sls_env.envs.moving_step) give the
numbers of the same substeps called one by one from Python, to the bit: temperatures,
melt, observations, rewards, peaks and doses, the energy books, the clock and the
counters, over episodes and their resets, a batch of eight (its own tracking pass) and
others, with the melt and the necks and without them, and across the heat model's
rebuilds when consolidation moves the operator's base."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401  (registers the envs)
from sls_env.dem.integrators import NON_FINITE_TEMPERATURE
from sls_env.envs.core import EpisodeBatch
from sls_env.tasks.layer_scan import LayerScanTask
from sls_env.tasks.static_spot import StaticSpotTask


def _trace(env_id, difficulty, num_envs, steps, fused):
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", difficulty=difficulty)
    batch = env.unwrapped._batch
    assert batch.fuses_substeps
    if not fused:
        batch.unfuse_substeps()
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    simulator = batch.simulator
    rows = []
    for step in range(steps):
        if num_envs > 1 and step == 7:  # one member's episode restarts alone, the others go on
            env.reset(options={"reset_mask": np.arange(num_envs) == 1})
        observation, reward, terminated, truncated, info = env.step(
            rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
        melt = simulator.melted_fraction
        rows.append(np.concatenate([np.ravel(observation), reward, info["cost"], terminated, truncated,
                                    simulator.temperatures_k_view().ravel(),
                                    [] if melt is None else melt.ravel(), batch.peak_k.ravel(), batch.dose.ravel(),
                                    batch.severity_k_s.ravel(), simulator.ledger.flow_book_j.ravel(),
                                    simulator.ledger.beam_remainder_j.ravel(), batch.energy_j,
                                    [simulator.time_s, simulator.integrator.stages_taken,
                                     simulator.integrator.steps_taken]]))
    consolidation = simulator._consolidation
    counts = None if consolidation is None else (consolidation.refreshes, consolidation.rebuilds)
    return np.array(rows), counts, batch.fuses_substeps


@pytest.mark.parametrize("env_id, difficulty, num_envs, steps", [
    ("sls_env/LayerScan-v1", "hard", 8, 60),  # the eight-member tracking pass, the melt's own c_p, the necks
    ("sls_env/LayerScan-v0", "easy", 3, 60),  # rebuilds of the heat model within steps
    ("sls_env/LayerScan-v2", "medium", 1, 30),
    ("sls_env/ScanTrack-v1", "hard", 2, 80),  # no melt, no necks, no books of lost light
])
def test_the_substeps_in_one_call_give_the_python_loop_s_numbers_to_the_bit(env_id, difficulty, num_envs, steps):
    fused, fused_counts, still_fused = _trace(env_id, difficulty, num_envs, steps, fused=True)
    looped, looped_counts, _ = _trace(env_id, difficulty, num_envs, steps, fused=False)
    assert still_fused
    assert np.array_equal(fused, looped)
    assert fused_counts == looped_counts
    if env_id == "sls_env/LayerScan-v0":
        assert fused_counts[1] > 0  # the resumed loop was exercised


def test_temperatures_gone_non_finite_stop_the_step_as_the_python_loop_does():
    for fused in (True, False):
        batch = EpisodeBatch.for_task(LayerScanTask(), 2)
        if not fused:
            batch.unfuse_substeps()
        batch.reset(np.ones(2, dtype=bool), [np.random.default_rng(k) for k in range(2)])
        batch.simulator.temperatures_k_view()[10, 1] = np.nan
        with pytest.raises(FloatingPointError, match=NON_FINITE_TEMPERATURE):
            batch.step(np.full(2, 15.0))


def test_moving_beams_fuse_their_substeps_and_still_beams_do_not():
    assert EpisodeBatch.for_task(LayerScanTask(), 2).fuses_substeps
    assert not EpisodeBatch.for_task(StaticSpotTask(), 2).fuses_substeps
    # the multirate preset splits the substeps between the beam's neighbourhood and the rest
    assert not EpisodeBatch.for_task(LayerScanTask(), 2, fidelity="multirate").fuses_substeps
