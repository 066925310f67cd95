"""The melt's settle in vector lanes (sls_env.dem.melt_lanes) against the entry-by-entry
settles it replaces for PA12's melting, with and without PA 2200's melt specific heat:
the same numbers to the bit over every kind of entry, taken where the tables are the
compiled ones and only there."""

import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401  (registers the envs)
from sls_env.dem import melt_lanes
from sls_env.dem.latent_heat import (
    PA12_MELTING,
    MeltState,
    _settle_at_held_fraction,
    settle_melting,
    settle_melting_mixture,
)
from sls_env.dem.material import PA12
from sls_env.dem.melt_lanes import (
    _melting_further,
    _polish_in_lanes,
    _polish_plain_in_lanes,
    lane_scratch,
    lanes_for,
    settle_in_lanes,
    settle_plain_in_lanes,
)
from sls_env.dem.pa2200 import PA2200_MELTING, PA2200_PARTICLES

SOLID_SPECIFIC_HEAT = PA2200_PARTICLES.specific_heat_j_kgk


def melt_state(rows=4000, members=8, seed=0, melting=PA2200_MELTING):
    """A melt state of PA 2200 (``melting``: PA12's, without the melt specific heat) of
    ``rows`` × ``members`` entries with fractions and fronts drawn at random over the
    melting range (fronts on the curve of their fraction), and raw temperatures from well
    below the onset to far past the melt's end."""
    rng = np.random.default_rng(seed)
    masses = rng.uniform(0.5e-10, 2e-10, rows)
    start_k = rng.uniform(PA2200_MELTING.onset_k - 10.0, PA2200_MELTING.end_k + 5.0, (rows, members))
    state = MeltState(melting, masses, SOLID_SPECIFIC_HEAT, start_k, lanes=lanes_for)
    # raw temperatures: cooled, held, warmed a little, and heated through the whole melt in one advance
    change_k = rng.choice([-5.0, 0.0, 0.5, 3.0, 20.0, 120.0], (rows, members))
    raw_k = start_k + change_k * rng.uniform(0, 1, (rows, members))
    return state, raw_k


def settle_both(state, raw_k):
    """(lanes, entry by entry): the temperatures, fractions, fronts and excesses each
    settle leaves, from copies of the same state."""
    mixture = state.excess_k is not None
    lanes, single = (settle_in_lanes, settle_melting_mixture) if mixture else (settle_plain_in_lanes, settle_melting)
    results = []
    for kernel, after in ((lanes, lane_scratch(raw_k.size)), (single, state._table_arguments())):
        arrays = [a.copy() for a in (raw_k, state.fraction, state.front_k) + ((state.excess_k,) if mixture else ())]
        kernel(*arrays, *after)
        results.append(arrays)
    return results


@pytest.mark.parametrize(("melting", "kind", "arrays"),
                         [(PA2200_MELTING, "lanes", 3), (PA12_MELTING, "plain lanes", 2)])
def test_pa12s_melt_states_settle_in_lanes(melting, kind, arrays):
    state, _ = melt_state(rows=10, members=2, melting=melting)
    taken, arguments = state.settle_arguments()
    assert taken == kind
    assert len(arguments) == arrays + 4  # the state's arrays, the three of its scratch and the tables' digest


@pytest.mark.parametrize(("env_id", "kind"), [
    ("sls_env/LayerScan-v0", "plain lanes"), ("sls_env/LayerScan-v1", "lanes"), ("sls_env/LayerScan-v2", "lanes")])
def test_the_layer_scan_envs_settle_in_lanes(env_id, kind):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # v0 and v1 are out of date
        env = gym.make(env_id)
    assert env.unwrapped._batch.simulator._melt.settle_arguments()[0] == kind
    env.close()


@pytest.mark.parametrize("change", [
    dict(melt_specific_heat_j_kgk=2200.0),
    dict(width_k=3.0),
    dict(latent_heat_j_kg=90e3),
])
def test_another_material_settles_entry_by_entry(change):
    state = MeltState(replace(PA2200_MELTING, **change), np.full(3, 1e-10), SOLID_SPECIFIC_HEAT,
                      np.full((3, 2), 450.0), lanes=lanes_for)
    assert state.settle_arguments()[0] == "mixture"


@pytest.mark.parametrize("change", [dict(width_k=3.0), dict(onset_k=449.0)])
def test_another_curve_without_a_melt_specific_heat_settles_entry_by_entry(change):
    state = MeltState(replace(PA12_MELTING, **change), np.full(3, 1e-10), PA12.specific_heat_j_kgk,
                      np.full((3, 2), 450.0), lanes=lanes_for)
    assert state.settle_arguments()[0] == "plain"


@pytest.mark.parametrize(("melting", "kind"), [(PA2200_MELTING, "mixture"), (PA12_MELTING, "plain")])
def test_another_solid_heat_capacity_settles_entry_by_entry(melting, kind):
    state = MeltState(melting, np.full(3, 1e-10), 1800.0, np.full((3, 2), 450.0), lanes=lanes_for)
    assert state.settle_arguments()[0] == kind


@pytest.mark.parametrize("seed", [0, 1])
def test_the_lanes_settle_every_kind_of_entry_as_entry_by_entry_does_to_the_bit(seed):
    state, raw_k = melt_state(seed=seed)
    lanes, single = settle_both(state, raw_k)
    for got, expected in zip(lanes, single):
        assert np.array_equal(got, expected)
    # every kind of entry is among them: left below the onset, settled at the fraction held,
    # melted further by the polished guess, and melted through in one advance
    temperature, fraction = lanes[0], lanes[1]
    assert np.any((raw_k <= PA2200_MELTING.onset_k) & (temperature == raw_k))
    assert np.any((fraction == state.fraction) & (temperature != raw_k))
    melted_further = fraction > state.fraction
    assert np.any(melted_further & (fraction < 1.0))
    assert np.any(melted_further & (fraction == 1.0))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_plain_lanes_settle_every_kind_of_entry_as_entry_by_entry_does_to_the_bit(seed):
    state, raw_k = melt_state(seed=seed, melting=PA12_MELTING)
    lanes, single = settle_both(state, raw_k)
    for got, expected in zip(lanes, single):
        assert np.array_equal(got, expected)
    temperature, fraction = lanes[0], lanes[1]
    assert np.any((raw_k <= PA12_MELTING.onset_k) & (temperature == raw_k))
    assert np.any((raw_k > PA12_MELTING.onset_k) & (temperature == raw_k))  # below its melt front
    melted_further = fraction > state.fraction
    assert np.any(melted_further & (fraction < 1.0))
    assert np.any(melted_further & (fraction == 1.0))


def test_plain_entries_the_polish_leaves_are_solved_one_by_one_as_there():
    """As below, for the melt at the solid's heat capacity."""
    state, raw_k = melt_state(rows=500, members=8, seed=3, melting=PA12_MELTING)
    state.front_k[:] = np.minimum(state.front_k + 6.0, PA12_MELTING.end_k - 0.5)
    flat = [a.copy().reshape(-1) for a in (raw_k, state.fraction, state.front_k)]
    melting = np.empty(flat[0].size, dtype=np.bool_)
    _melting_further(flat[0], flat[2], melting)
    picked = np.flatnonzero(melting)
    done = np.empty(picked.size)
    _polish_plain_in_lanes(*(a[picked].copy() for a in flat), done)
    assert np.any(done == 0.0) and np.any(done == 1.0)
    for got, expected in zip(*settle_both(state, raw_k)):
        assert np.array_equal(got, expected)


def test_entries_the_polish_leaves_are_solved_one_by_one_as_there():
    """An entry whose level the inverse table does not guess within a Newton step (here a
    front ahead of its own fraction, which a state never holds) goes to the bracketed root."""
    state, raw_k = melt_state(rows=500, members=8, seed=3)
    state.front_k[:] = np.minimum(state.front_k + 6.0, PA2200_MELTING.end_k - 0.5)
    flat = [a.copy().reshape(-1) for a in (raw_k, state.fraction, state.front_k, state.excess_k)]
    melting = np.empty(flat[0].size, dtype=np.bool_)
    _settle_at_held_fraction(*flat, melt_lanes.HELD_LATENT_K, melt_lanes.EXCESS, melt_lanes.ONSET_K,
                             melt_lanes.END_K, melting)
    picked = np.flatnonzero(melting)
    level, old, front = flat[0][picked] + flat[3][picked], flat[1][picked].copy(), flat[2][picked].copy()
    done = np.empty(picked.size)
    _polish_in_lanes(level, old, front, done)
    assert np.any(done == 0.0) and np.any(done == 1.0)
    for got, expected in zip(*settle_both(state, raw_k)):
        assert np.array_equal(got, expected)


def test_a_settle_of_the_first_rows_leaves_the_others():
    """The multirate split settles its near rows alone, through the same state's scratch."""
    state, raw_k = melt_state(rows=300, members=4, seed=5)
    before = [a.copy() for a in (state.fraction, state.front_k, state.excess_k)]
    first = raw_k[:120].copy()
    state.settle(first)
    expected = raw_k[:120].copy()
    fraction, front, excess = (a[:120].copy() for a in before)
    settle_melting_mixture(expected, fraction, front, excess, *state._table_arguments())
    assert np.array_equal(first, expected)
    assert np.array_equal(state.fraction[:120], fraction)
    for now, was in zip((state.fraction, state.front_k, state.excess_k), before):
        assert np.array_equal(now[120:], was[120:])


@pytest.mark.parametrize("melting", [PA2200_MELTING, PA12_MELTING])
def test_entries_that_melt_through_at_the_melts_end_are_solved_as_there(melting):
    """An advance whose whole remaining melt ends within a micro-kelvin above T_end is the
    closed form's, not the polish's: the band where the two differ in their last bits."""
    state, _ = melt_state(rows=400, members=4, seed=7, melting=melting)
    state.front_k[:] = np.clip(state.front_k, melting.onset_k, melting.end_k - 1.0)
    state.fraction[:] = melting.melted_fraction(state.front_k)
    band_k = melting.end_k + np.random.default_rng(8).uniform(0.0, 1e-6, state.fraction.shape)
    latent_k = state.latent_over_specific_heat_k
    if state.excess_k is None:
        raw_k = band_k + latent_k * (1.0 - state.fraction)
    else:
        state.excess_k[:] = state._excess(state.fraction, state.front_k)
        excess, peak_k = state.capacity_excess, melting.peak_k
        raw_k = band_k * (1.0 + excess) + latent_k - excess * peak_k - state.excess_k
    for got, expected in zip(*settle_both(state, raw_k)):
        assert np.array_equal(got, expected)


@pytest.mark.parametrize("melting", [PA2200_MELTING, PA12_MELTING])
@pytest.mark.parametrize(("rows", "members"), [(0, 8), (1, 1), (7, 3), (50, 16)])
def test_non_finite_and_odd_shaped_states_settle_as_entry_by_entry(melting, rows, members):
    state, raw_k = melt_state(rows=rows, members=members, seed=rows + members, melting=melting)
    flat = raw_k.reshape(-1)
    flat[::5] = np.nan
    flat[1::7] = np.inf
    flat[2::11] = -np.inf
    for got, expected in zip(*settle_both(state, raw_k)):
        assert np.array_equal(got, expected, equal_nan=True)


def test_kernels_compiled_with_other_tables_refuse_to_run():
    """The digest a caller passes is this import's; kernels whose frozen tables are another
    material's (a stale on-disk cache) hold another and stop, saying what to clear."""
    state, raw_k = melt_state(rows=20, members=2)
    melting, indices, work, fingerprint = lane_scratch(raw_k.size)
    with pytest.raises(RuntimeError, match="__pycache__"):
        settle_in_lanes(raw_k.copy(), state.fraction, state.front_k, state.excess_k, melting, indices, work,
                        fingerprint + 1.0)


def test_a_scratch_smaller_than_the_temperatures_is_refused():
    state, raw_k = melt_state(rows=20, members=2, melting=PA12_MELTING)
    with pytest.raises(ValueError, match="scratch"):
        settle_plain_in_lanes(raw_k.copy(), state.fraction, state.front_k, *lane_scratch(raw_k.size - 1))


def test_temperatures_in_another_layout_settle_entry_by_entry():
    state, raw_k = melt_state(rows=300, members=4, seed=9, melting=PA12_MELTING)
    lanes = settle_both(state, raw_k)[0]
    strided = np.asfortranarray(raw_k)
    state.settle(strided)
    assert np.array_equal(strided, lanes[0])
    assert np.array_equal(state.fraction, lanes[1])
