"""The melt's settle in vector lanes, for the PA 2200 powder of the physical scene.

:func:`~.latent_heat.settle_melting_mixture` settles most entries of a bed in a first
pass of plain selects, then solves the few thousand a substep that melt further one by
one, each a look-up of two tables and a Newton step: about 30 ns an entry, 6,000–8,000
entries a LayerScan substep at eight members. The solve itself is the same arithmetic
for every entry, so it could run in eight-lane vectors but for one thing: its table
look-ups are gathers at computed indices, and LLVM's loop vectorizer packs a loop only
where it can rule out that a store of the loop writes into the arrays it gathers from.
Tables passed as arguments might be any array, so it keeps the loop scalar ("cannot
identify array bounds"); tables that are constants of the compiled code cannot be
written, and the same loop then runs in eight lanes (measured: 5.4 ns an entry).

This module therefore compiles the tables of one material in: the physical scene's PA
2200 (:data:`~.pa2200.PA2200_MELTING` on the solid heat capacity of
:data:`~.pa2200.PA2200_PARTICLES`), the material of every LayerScan-v1 and v2 task.
:func:`takes_lanes` tells whether a melt state's tables are these, to the bit, and
:class:`~.latent_heat.MeltState` settles through :func:`settle_in_lanes` where they are.
The settle is :func:`~.latent_heat.settle_melting_mixture`'s, in the same order of the
same operations, so its results are the same to the bit (tests/test_melt_lanes.py):
its first pass settles the entries that stay at the melted fraction they hold, the
entries that melt further are gathered into contiguous rows, polished in lanes from the
inverse table's guess, and scattered back; the few whose Newton step is not small, or
that melt through in one advance, are solved one by one as there.
"""

import numpy as np
from numba import njit

from .latent_heat import (
    POLISH_LIMIT_K,
    _melted_fraction,
    _mixture_root,
    _settle_at_held_fraction,
    mixture_inverse_table,
)
from .pa2200 import PA2200_MELTING, PA2200_PARTICLES


def _compiled_material():
    latent_k = PA2200_MELTING.latent_heat_j_kg / PA2200_PARTICLES.specific_heat_j_kgk
    excess = PA2200_MELTING.melt_specific_heat_j_kgk / PA2200_PARTICLES.specific_heat_j_kgk - 1.0
    curve = PA2200_MELTING.curve
    inverse = mixture_inverse_table(latent_k, excess, PA2200_MELTING.peak_k, *curve)
    return (float(latent_k), float(excess), float(PA2200_MELTING.peak_k)), curve, inverse


_SCALARS, _CURVE, _INVERSE = _compiled_material()
LATENT_K, EXCESS, REFERENCE_K = _SCALARS
"""λ = L/c_s (K), κ = c_m/c_s − 1 and T_p (K) of the compiled material."""
ONSET_K, END_K, PER_K, VALUES, SLOPES = _CURVE
"""Its melting curve's table (:attr:`~.latent_heat.LatentHeat.curve`)."""
LEVEL_LOW_K, LEVEL_PER_K, LEVEL_TEMPERATURE_K, LEVEL_SLOPES = _INVERSE
"""Its inverse table (:func:`~.latent_heat.mixture_inverse_table`)."""
INTERVALS = VALUES.shape[0] - 1
LEVEL_INTERVALS = LEVEL_TEMPERATURE_K.shape[0] - 1
HELD_LATENT_K = LATENT_K - EXCESS * REFERENCE_K


def takes_lanes(mixture_arguments) -> bool:
    """Whether the arguments that :func:`~.latent_heat.settle_melting_mixture` takes after
    the four state arrays (``latent_k, excess, reference_k`` and the two tables' parts)
    are the compiled material's, every number and table entry equal."""
    scalars, curve, inverse = mixture_arguments[:3], mixture_arguments[3:8], mixture_arguments[8:]
    return (tuple(scalars) == _SCALARS and tuple(curve[:3]) == _CURVE[:3] and tuple(inverse[:2]) == _INVERSE[:2]
            and all(np.array_equal(given, compiled) for given, compiled in
                    zip(curve[3:] + inverse[2:], _CURVE[3:] + _INVERSE[2:])))


def lane_scratch(entries: int):
    """The work arrays :func:`settle_in_lanes` takes for up to ``entries`` entries: a flag
    and an index per entry, and four rows of gathered values."""
    return np.empty(entries, dtype=np.bool_), np.empty(entries, dtype=np.int64), np.empty((4, entries))


@njit(cache=True, nogil=True)
def settle_in_lanes(temperature_k, fraction, front_k, excess_k, melting, indices, work):
    """:func:`~.latent_heat.settle_melting_mixture` for the compiled material, in place on
    the state's arrays (any shape, C order), through the work arrays of
    :func:`lane_scratch` (at least as many entries as the temperatures)."""
    temperature, held_fraction = temperature_k.reshape(-1), fraction.reshape(-1)
    fronts, excesses = front_k.reshape(-1), excess_k.reshape(-1)
    entries = temperature.shape[0]
    melting = melting[:entries]
    _settle_at_held_fraction(temperature, held_fraction, fronts, excesses, HELD_LATENT_K, EXCESS, ONSET_K, END_K,
                             melting)
    count = 0
    for k in range(entries):
        # no branch: the flag decides whether the next index overwrites this one
        indices[count] = k
        count += melting[k]
    level_of, old_of, front_of, done_of = work[0, :count], work[1, :count], work[2, :count], work[3, :count]
    for c in range(count):
        k = indices[c]
        level_of[c] = temperature[k] + excesses[k]
        old_of[c] = held_fraction[k]
        front_of[c] = fronts[k]
    _polish_in_lanes(level_of, old_of, front_of, done_of)
    for c in range(count):
        k = indices[c]
        level = temperature[k] + excesses[k]
        if done_of[c] != 0.0:
            temperature[k] = level_of[c]
            excesses[k] = level - level_of[c]
            held_fraction[k] = old_of[c]
            fronts[k] = front_of[c]
            continue
        old = held_fraction[k]
        held = (level - old * HELD_LATENT_K) / (1.0 + EXCESS * old)
        all_melted = (level - LATENT_K + EXCESS * REFERENCE_K) / (1.0 + EXCESS)
        if all_melted >= END_K:
            temperature[k] = all_melted
            held_fraction[k] = 1.0
            fronts[k] = END_K
            excesses[k] = level - all_melted
            continue
        current = _mixture_root(level, fronts[k], min(held, END_K), LATENT_K, EXCESS, REFERENCE_K, ONSET_K, END_K,
                                PER_K, VALUES, SLOPES)
        melted = min(_melted_fraction(current, ONSET_K, END_K, PER_K, VALUES, SLOPES), 1.0)
        if not melted > old:
            temperature[k] = held
            excesses[k] = level - held
            continue
        temperature[k] = current
        held_fraction[k] = melted
        fronts[k] = current
        excesses[k] = level - current


@njit(cache=True, nogil=True, error_model="numpy")
def _polish_in_lanes(level_of, old_of, front_of, done_of):
    """The entries that melt further, gathered: each level (T_raw + e_old, K), held
    fraction and melt front becomes, where it settles here, the temperature, fraction and
    front it settles at, and ``done_of`` 1; 0 where the Newton step from the inverse
    table's guess is not small or the whole melt fits below T_end (the caller solves
    those). The table look-ups and the Newton step of
    :func:`~.latent_heat.settle_melting_mixture`, written out as selects."""
    for c in range(level_of.shape[0]):
        level, old, front = level_of[c], old_of[c], front_of[c]
        held = (level - old * HELD_LATENT_K) / (1.0 + EXCESS * old)
        all_melted = (level - LATENT_K + EXCESS * REFERENCE_K) / (1.0 + EXCESS)
        position = (level - LEVEL_LOW_K) * LEVEL_PER_K
        node = min(max(int(position), 0), LEVEL_INTERVALS - 1)
        t = position - node
        t2 = t * t
        t3 = t2 * t
        guess = ((2.0 * t3 - 3.0 * t2 + 1.0) * LEVEL_TEMPERATURE_K[node] + (t3 - 2.0 * t2 + t) * LEVEL_SLOPES[node]
                 + (3.0 * t2 - 2.0 * t3) * LEVEL_TEMPERATURE_K[node + 1] + (t3 - t2) * LEVEL_SLOPES[node + 1])
        current = min(max(guess, front), min(held, END_K))
        position = (current - ONSET_K) * PER_K
        node = min(max(int(position), 0), INTERVALS - 1)
        t = position - node
        t2 = t * t
        t3 = t2 * t
        on_curve = ((2.0 * t3 - 3.0 * t2 + 1.0) * VALUES[node] + (t3 - 2.0 * t2 + t) * SLOPES[node]
                    + (3.0 * t2 - 2.0 * t3) * VALUES[node + 1] + (t3 - t2) * SLOPES[node + 1])
        slope_on_curve = PER_K * ((6.0 * t2 - 6.0 * t) * (VALUES[node] - VALUES[node + 1])
                                  + (3.0 * t2 - 4.0 * t + 1.0) * SLOPES[node] + (3.0 * t2 - 2.0 * t) * SLOPES[node + 1])
        below, above = current <= ONSET_K, current >= END_K
        melted = 0.0 if below else (1.0 if above else on_curve)
        rate = 0.0 if below | above else slope_on_curve
        latent = LATENT_K + EXCESS * (current - REFERENCE_K)
        step = (current + melted * latent - level) / (1.0 + rate * latent + EXCESS * melted)
        polished = current - step
        melted = min(melted - rate * step, 1.0)
        further = melted > old
        level_of[c] = polished if further else held
        old_of[c] = melted if further else old
        front_of[c] = polished if further else front
        done_of[c] = 1.0 if (abs(step) <= POLISH_LIMIT_K) & (all_melted < END_K) else 0.0
