"""The multirate preset against the exact path it splits ("fast"), on the 3D scenes."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem.fidelity import MULTIRATE, fidelity_preset
from sls_env.dem.multirate import MULTIRATE_ERROR_BOUND_K

MEMBERS = 3
BALANCE_J = 1e-9
DOSE_RELATIVE = 0.02  # the far particles' dose over the step by the log-mean rule (at their start temperature: 3.5 %)


def _powers(kind, space, rng, steps):
    if kind == "random":
        return [rng.uniform(space.low, space.high).astype(space.dtype) for _ in range(steps)]
    # bang-bang: each member switches between off and max_power_w at random steps
    return [np.where(rng.random(space.shape) < 0.5, space.low, space.high).astype(space.dtype) for _ in range(steps)]


def _episode_pair(env_id, kind, difficulty, seed):
    """The exact and the multirate vector env stepped through one episode of the same
    draws and powers: the largest |ΔT| and |Δpeak| over every step, the multirate's
    largest energy-balance error, the largest relative deviation of the decomposition
    dose where it is above a millionth of the largest (0 where no particle took any),
    and its batch."""
    envs = [gym.make_vec(env_id, num_envs=MEMBERS, vectorization_mode="vector_entry_point", fidelity=fidelity,
                         difficulty=difficulty) for fidelity in ("fast", "multirate")]
    batches = [env.unwrapped._batch for env in envs]
    for env in envs:
        env.reset(seed=seed)
    steps = int(batches[0].episode_steps.min())
    rng = np.random.default_rng(seed)
    worst_k = worst_peak_k = worst_balance_j = 0.0
    for power in _powers(kind, envs[0].action_space, rng, steps):
        for env in envs:
            env.step(power)
        exact, multirate = (batch.simulator.temperatures_k_view() for batch in batches)
        worst_k = max(worst_k, float(np.abs(exact - multirate).max()))
        worst_peak_k = max(worst_peak_k, float(np.abs(batches[0].peak_k - batches[1].peak_k).max()))
        worst_balance_j = max(worst_balance_j, float(np.abs(batches[1].simulator.energy_balance_error_j()).max()))
    exact_dose, dose = batches[0].dose, batches[1].dose
    dosed = exact_dose > 1e-6 * exact_dose.max()
    worst_dose = float(np.max(np.abs(dose - exact_dose)[dosed] / exact_dose[dosed], initial=0.0))
    return worst_k, worst_peak_k, worst_balance_j, worst_dose, batches[1], steps


@pytest.mark.parametrize("env_id, kind, difficulty", [
    ("sls_env/LayerScan-v1", "random", "easy"),
    ("sls_env/LayerScan-v1", "bang-bang", "hard"),
    ("sls_env/LayerScan-v0", "random", "hard"),
    ("sls_env/LayerScan-v0", "bang-bang", "easy"),
])
def test_multirate_stays_within_its_bound_of_the_exact_path_and_closes_its_books(env_id, kind, difficulty):
    worst_k, worst_peak_k, worst_balance_j, worst_dose, batch, steps = _episode_pair(env_id, kind, difficulty, seed=5)
    assert worst_k <= MULTIRATE_ERROR_BOUND_K
    assert worst_peak_k <= MULTIRATE_ERROR_BOUND_K
    assert worst_balance_j <= BALANCE_J
    assert worst_dose <= DOSE_RELATIVE
    # the split ran at every step, on a part of the bed
    split = batch._multirate
    assert split.split_steps == steps
    assert 0 < split.largest_near_count < batch.count
    assert worst_k > 0.0  # the far field was not substepped: the two paths differ


def test_multirate_is_a_preset_by_name_and_on_a_still_beam_or_a_monolayer_is_the_fast_preset():
    assert fidelity_preset("multirate") is MULTIRATE
    assert MULTIRATE.error_bound_k == MULTIRATE_ERROR_BOUND_K
    assert gym.make("sls_env/ScanTrack-v1", fidelity="multirate").unwrapped._batch._multirate is None
    assert gym.make("sls_env/LayerScan-v1", fidelity="multirate").unwrapped._batch._multirate is not None
    envs = [gym.make("sls_env/StaticSpot-v1", fidelity=fidelity) for fidelity in ("fast", "multirate")]
    assert envs[1].unwrapped._batch._multirate is None
    for env in envs:
        env.reset(seed=2)
    for power in (0.3, 1.0, 0.0, 0.7):
        observations = [env.step(np.array([power], dtype=np.float32))[0] for env in envs]
        np.testing.assert_array_equal(observations[0], observations[1])


@pytest.mark.parametrize("members", [MEMBERS, 16])  # the heat pass's unpadded rows, and its padded ones
def test_the_far_field_s_held_rows_advance_the_kept_rows_as_their_compact_system_does(members):
    """The far field's step on the whole bed with the near rows held (held_operator) is,
    row for row and bit for bit, the step of the compact system of the kept rows and their
    held neighbours (compact_operator), from a hot, uneven state."""
    from sls_env.dem import kernels
    from sls_env.dem.multirate import (
        _unpadded,
        compact_operator,
        held_operator,
        interface_heat_j,
    )

    env = gym.make_vec("sls_env/LayerScan-v1", num_envs=members, vectorization_mode="vector_entry_point")
    env.reset(seed=2)
    simulator = env.unwrapped._batch.simulator
    operator = simulator.heat_model.kernel_operator()
    rng = np.random.default_rng(2)
    count = simulator.particles.count
    temperature = simulator.temperatures_k_view() + rng.uniform(0.0, 400.0, (count, members))
    held = np.zeros(count, dtype=bool)
    held[1000:1600] = True  # the bed is in cell order: a compact block, whose inner rows touch no kept one
    kept = np.flatnonzero(~held)
    position = np.full(count, -1, dtype=np.int64)
    position[operator.radiation_index.astype(np.int64)] = np.arange(len(operator.radiation_index))

    def advance(fields, start):
        out, flows = np.empty_like(start), np.zeros((4, members))
        kernels.rkl2_advance_spread(*fields, None, np.empty((2, 0), dtype=np.int64), np.empty(0),
                                    np.zeros(members), start, 1, 1e-4, 0.9, 0, 1.0, out,
                                    np.empty((5, *start.shape)), flows, None)
        return out, flows

    compact_of = np.full(count, -1, dtype=np.int64)
    rows, index, weight, inverse, slot, radiation, rates, wall, convection, to_ghosts = compact_operator(
        kept, compact_of, operator.neighbour_index, operator.neighbour_w_k, operator.inverse_capacity,
        operator.boundary_slot, operator.boundary_coefficient, position, operator.stability_rates)
    scalars = operator.scalars.copy()
    scalars[kernels.WALL_SUM], scalars[kernels.CONVECTION_SUM] = wall, convection
    compact_start = np.ascontiguousarray(temperature[rows])
    compact_end, compact_flows = advance((index, weight, inverse, slot, operator.boundary_coefficient, radiation,
                                          rates, scalars, *_unpadded(index, weight)), compact_start)
    compact_heat = np.zeros(members)
    interface_heat_j(compact_start, compact_end, inverse, np.arange(len(kept)), compact_flows, compact_heat)

    (weight, inverse, slot, radiation, rates, wall, convection, start, column, value, to_held,
     isolated) = held_operator(held, operator.neighbour_index, operator.neighbour_w_k, operator.inverse_capacity,
                               operator.boundary_slot, operator.boundary_coefficient, operator.radiation_index,
                               operator.stability_rates, operator.row_start, operator.row_column, operator.row_w_k)
    scalars = operator.scalars.copy()
    scalars[kernels.WALL_SUM], scalars[kernels.CONVECTION_SUM] = wall, convection
    whole = temperature.copy()
    whole[isolated] = whole[kept[0]]
    end, flows = advance((operator.neighbour_index, weight, inverse, slot, operator.boundary_coefficient, radiation,
                          rates, scalars, start, column, value), whole)
    heat = np.zeros(members)
    interface_heat_j(whole, end, inverse, kept, flows, heat)
    env.close()

    assert 0 < len(isolated) < held.sum()  # some held rows touch the kept ones, some do not
    assert np.array_equal(end[kept], compact_end[:len(kept)])
    assert np.array_equal(flows, compact_flows) and np.array_equal(heat, compact_heat)
    assert np.array_equal(to_held[kept], to_ghosts)
    assert not np.array_equal(end[kept], temperature[kept])  # it did advance
