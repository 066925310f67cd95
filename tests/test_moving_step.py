"""A moving beam's substeps in one compiled call (sls_env.envs.moving_step) give the
numbers of the same substeps called one by one from Python, to the bit: temperatures,
melt, observations, rewards, peaks and doses, the energy books, the clock and the
counters, over episodes and their resets, a batch of eight (its own tracking pass) and
others, with the melt and the necks and without them, and across the heat model's
rebuilds when consolidation moves the operator's base."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401  (registers the envs)
from sls_env.dem.integrators import NON_FINITE_TEMPERATURE
from sls_env.envs.core import EpisodeBatch
from sls_env.tasks.layer_scan import LayerScanTask, MachineLayerScanTask
from sls_env.tasks.static_spot import StaticSpotTask


def _state(batch):
    simulator = batch.simulator
    melt = simulator.melted_fraction
    return np.concatenate([simulator.temperatures_k_view().ravel(), [] if melt is None else melt.ravel(),
                           batch.peak_k.ravel(), batch.dose.ravel(), batch.severity_k_s.ravel(),
                           simulator.ledger.flow_book_j.ravel(), simulator.ledger.beam_remainder_j.ravel(),
                           batch.energy_j, [simulator.time_s, simulator.integrator.stages_taken,
                                            simulator.integrator.steps_taken]])


def _counts(batch):
    consolidation = batch.simulator._consolidation
    return None if consolidation is None else (consolidation.refreshes, consolidation.rebuilds)


def _count_step_rebuilds(batch):
    """Counts, into the list it returns, the heat model's rebuilds made within steps."""
    simulator, rebuilds, stepping = batch.simulator, [0], [False]
    build = simulator._build_heat_model

    def counted(*args, **kwargs):
        rebuilds[0] += stepping[0]
        return build(*args, **kwargs)

    step = batch.step

    def counted_step(power_w):
        stepping[0] = True
        try:
            return step(power_w)
        finally:
            stepping[0] = False

    simulator._build_heat_model, batch.step = counted, counted_step
    return rebuilds


def _trace(env_id, difficulty, num_envs, steps, fused):
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", difficulty=difficulty)
    batch = env.unwrapped._batch
    assert batch.fuses_substeps
    if not fused:
        batch.unfuse_substeps()
    rebuilds = _count_step_rebuilds(batch)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    rows = []
    for step in range(steps):
        if num_envs > 1 and step == 7:  # one member's episode restarts alone, the others go on
            env.reset(options={"reset_mask": np.arange(num_envs) == 1})
        observation, reward, terminated, truncated, info = env.step(
            rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
        rows.append(np.concatenate([np.ravel(observation), reward, info["cost"], terminated, truncated,
                                    _state(batch)]))
    return np.array(rows), _counts(batch), rebuilds[0], batch.fuses_substeps


@pytest.mark.parametrize("env_id, difficulty, num_envs, steps", [
    ("sls_env/LayerScan-v1", "hard", 8, 60),  # the eight-member tracking pass, the melt's own c_p, the necks
    ("sls_env/LayerScan-v0", "easy", 3, 60),  # rebuilds of the heat model within steps
    ("sls_env/LayerScan-v2", "medium", 1, 30),
    ("sls_env/ScanTrack-v1", "hard", 2, 80),  # no melt, no necks, no books of lost light
])
def test_the_substeps_in_one_call_give_the_python_loop_s_numbers_to_the_bit(env_id, difficulty, num_envs, steps):
    fused, fused_counts, fused_rebuilds, still_fused = _trace(env_id, difficulty, num_envs, steps, fused=True)
    looped, looped_counts, looped_rebuilds, _ = _trace(env_id, difficulty, num_envs, steps, fused=False)
    assert still_fused
    assert np.array_equal(fused, looped)
    assert fused_counts == looped_counts and fused_rebuilds == looped_rebuilds
    if env_id == "sls_env/LayerScan-v0":
        assert fused_rebuilds > 0  # the loop was taken up again after rebuilds within steps


class _FineRefreshTask(MachineLayerScanTask):
    """LayerScan-v1 with the necks refreshed three times a 14 µs substep: an advance of
    several pieces, each followed by consolidation."""

    def build_scene(self, preheat_c):
        scene = super().build_scene(preheat_c)
        return replace(scene, consolidation=replace(scene.consolidation, refresh_interval_s=5e-6))


def _batch_trace(batch, steps, power_w):
    rebuilds = _count_step_rebuilds(batch)
    batch.reset(np.ones(batch.size, dtype=bool), [np.random.default_rng(k) for k in range(batch.size)])
    rows = []
    for _ in range(steps):
        reward, cost, terminated, truncated = batch.step(power_w)
        rows.append(np.concatenate([reward, cost, terminated, truncated, _state(batch)]))
    return np.array(rows), _counts(batch), rebuilds[0]


def test_an_advance_of_several_refresh_pieces_gives_the_python_loop_s_numbers_to_the_bit():
    traces = []
    for fused in (True, False):
        batch = EpisodeBatch.for_task(_FineRefreshTask(), 2)
        assert batch.simulator.substep_arguments(batch._substep_s)[0] == 3  # pieces a substep
        if not fused:
            batch.unfuse_substeps()
        traces.append(_batch_trace(batch, 25, np.array([16.0, 22.0])))
    (fused, fused_counts, fused_rebuilds), (looped, looped_counts, looped_rebuilds) = traces
    assert np.array_equal(fused, looped)
    assert fused_counts == looped_counts and fused_rebuilds == looped_rebuilds


def test_temperatures_gone_non_finite_stop_the_step_as_the_python_loop_does():
    states = []
    for fused in (True, False):
        batch = EpisodeBatch.for_task(LayerScanTask(), 2)
        if not fused:
            batch.unfuse_substeps()
        batch.reset(np.ones(2, dtype=bool), [np.random.default_rng(k) for k in range(2)])
        batch.step(np.full(2, 15.0))
        batch.simulator.temperatures_k_view()[10, 1] = np.nan
        with pytest.raises(FloatingPointError, match=NON_FINITE_TEMPERATURE):
            batch.step(np.full(2, 15.0))
        simulator = batch.simulator
        states.append((simulator.time_s, simulator.integrator.stages_taken, _counts(batch),
                       simulator.heat_model.kernel_operator().row_w_k.copy()))
    (time_a, stages_a, counts_a, operator_a), (time_b, stages_b, counts_b, operator_b) = states
    assert (time_a, stages_a, counts_a) == (time_b, stages_b, counts_b)
    assert np.array_equal(operator_a, operator_b)


def test_moving_beams_fuse_their_substeps_and_still_beams_do_not():
    assert EpisodeBatch.for_task(LayerScanTask(), 2).fuses_substeps
    assert not EpisodeBatch.for_task(StaticSpotTask(), 2).fuses_substeps
    # the multirate preset splits the substeps between the beam's neighbourhood and the rest
    assert not EpisodeBatch.for_task(LayerScanTask(), 2, fidelity="multirate").fuses_substeps
