"""The melt's settle in vector lanes, for PA12 powder on its 1.7 kJ/(kg·K) solid.

:func:`~.latent_heat.settle_melting` and :func:`~.latent_heat.settle_melting_mixture`
solve the entries of a bed that melt further one by one, each a look-up of two tables
and a Newton step: 20–36 ns an entry, 6,000–8,000 entries a LayerScan substep at
eight members. The solve is the same arithmetic for every entry, so it could run in
eight-lane vectors but for one thing: its table look-ups are gathers at computed
indices, and LLVM's loop vectorizer packs a loop only where it can rule out that a store
of the loop writes into the arrays it gathers from. Tables passed as arguments might be
any array, so it keeps the loop scalar ("cannot identify array bounds"); tables that are
constants of the compiled code cannot be written, and the same loop then runs in eight
lanes (measured: 5.4–5.9 ns an entry).

This module therefore compiles in the tables of the one melting curve the tasks use,
PA12's (:data:`~.latent_heat.PA12_MELTING`), on the solid heat capacity of
:data:`~.material.PA12` and :data:`~.pa2200.PA2200_PARTICLES` (both 1.7 kJ/(kg·K)):
the melt at the solid's heat capacity (LayerScan-v0's) and with PA 2200's own
(:data:`~.pa2200.PA2200_MELTING`, LayerScan-v1's and v2's). :func:`lanes_for` tells
whether a melt state's tables are these, to the bit, and gives the kernel that settles
it: :func:`settle_plain_in_lanes` or :func:`settle_in_lanes`. Each is its model's
settle in the same order of the same operations, so its results are the same to the bit
(tests/test_melt_lanes.py): a first pass of selects marks the entries that melt further
(and, with a melt specific heat, settles the rest at the fraction they hold), those are
gathered into contiguous rows, polished in lanes from the inverse table's guess, and
scattered back; the few whose Newton step is not small, or that melt through in one
advance, are solved one by one as there.
"""

import hashlib

import numpy as np
from numba import njit

from .latent_heat import (
    PA12_MELTING,
    POLISH_LIMIT_K,
    _enthalpy_root,
    _fraction_and_rate,
    _hermite,
    _interval,
    _melted_fraction,
    _mixture_root,
    _settle_at_held_fraction,
    enthalpy_inverse_table,
    melted_through_outcome,
    mixture_all_melted_k,
    mixture_inverse_table,
    mixture_outcome,
)
from .material import PA12
from .pa2200 import PA2200_MELTING, PA2200_PARTICLES


def _compiled_tables():
    # one curve for both: PA 2200's melting is PA12's with the melt's specific heat added (a
    # state on another curve differs from these tables and settles entry by entry)
    curve = PA12_MELTING.curve
    plain_latent_k = float(PA12_MELTING.latent_heat_j_kg / PA12.specific_heat_j_kgk)
    latent_k = float(PA2200_MELTING.latent_heat_j_kg / PA2200_PARTICLES.specific_heat_j_kgk)
    excess = float(PA2200_MELTING.melt_specific_heat_j_kgk / PA2200_PARTICLES.specific_heat_j_kgk - 1.0)
    reference_k = float(PA2200_MELTING.peak_k)
    plain = (plain_latent_k, *curve, *enthalpy_inverse_table(plain_latent_k, *curve))
    mixture = (latent_k, excess, reference_k, *curve, *mixture_inverse_table(latent_k, excess, reference_k, *curve))
    return plain, mixture


PLAIN_TABLES, MIXTURE_TABLES = _compiled_tables()
"""What :func:`~.latent_heat.settle_melting` and :func:`~.latent_heat.settle_melting_mixture`
take after the state's arrays, for the compiled material: λ = L/c_s (K), then (with a
melt specific heat) κ = c_m/c_s − 1 and T_p (K), the melting curve's table
(:attr:`~.latent_heat.LatentHeat.curve`) and the inverse table."""
ONSET_K, END_K, PER_K, VALUES, SLOPES = PLAIN_TABLES[1:6]
PLAIN_LATENT_K = PLAIN_TABLES[0]
PLAIN_LEVEL_LOW_K, PLAIN_LEVEL_PER_K, PLAIN_LEVEL_TEMPERATURE_K, PLAIN_LEVEL_SLOPES = PLAIN_TABLES[6:]
LATENT_K, EXCESS, REFERENCE_K = MIXTURE_TABLES[:3]
LEVEL_LOW_K, LEVEL_PER_K, LEVEL_TEMPERATURE_K, LEVEL_SLOPES = MIXTURE_TABLES[8:]
INTERVALS = VALUES.shape[0] - 1
PLAIN_LEVEL_INTERVALS = PLAIN_LEVEL_TEMPERATURE_K.shape[0] - 1
LEVEL_INTERVALS = LEVEL_TEMPERATURE_K.shape[0] - 1
HELD_LATENT_K = LATENT_K - EXCESS * REFERENCE_K


def _fingerprint(tables):
    digest = hashlib.sha256()
    for part in tables:
        digest.update(np.ascontiguousarray(part, dtype=float).tobytes())
    return float(int.from_bytes(digest.digest()[:6], "big"))  # 48 bits: exact in a float


TABLES_FINGERPRINT = _fingerprint(PLAIN_TABLES + MIXTURE_TABLES)
"""A digest of every compiled number and table entry. numba caches these kernels on disk
with the tables frozen in, and renews the cache only when this file changes (or, for a
kernel that calls them from another file, that file), not when the material records the
tables come from do: the kernels compare the digest frozen with them against the one a
caller passes, this import's, and refuse to run on tables of another material."""

STALE_TABLES = ("the melt settle's compiled PA12 tables are not those of this import's material records (numba's "
                "on-disk cache holds kernels compiled before they changed): delete the __pycache__ folders of "
                "sls_env/dem and sls_env/envs")


def _same(given, compiled):
    return len(given) == len(compiled) and all(
        np.array_equal(a, b) if isinstance(b, np.ndarray) else (not isinstance(a, np.ndarray) and a == b)
        for a, b in zip(given, compiled))


def lanes_for(mixture: bool, table_arguments, entries: int):
    """``(kernel, arguments after the state's arrays)`` that settle a melt state of
    ``entries`` entries in lanes, :func:`settle_in_lanes` (``mixture``: a melt specific
    heat) or :func:`settle_plain_in_lanes`, where ``table_arguments``, what its
    entry-by-entry kernel takes after the state's arrays, are the compiled material's,
    every number and table entry equal; else None. The ``lanes`` of
    :class:`~.latent_heat.MeltState`."""
    kernel, compiled = (settle_in_lanes, MIXTURE_TABLES) if mixture else (settle_plain_in_lanes, PLAIN_TABLES)
    return (kernel, lane_scratch(entries)) if _same(table_arguments, compiled) else None


def lane_scratch(entries: int):
    """What the lanes' kernels take after the state's arrays, for up to ``entries``
    entries: a flag and an index per entry, four rows of gathered values, and
    :data:`TABLES_FINGERPRINT`."""
    return (np.empty(entries, dtype=np.bool_), np.empty(entries, dtype=np.int64), np.empty((4, entries)),
            TABLES_FINGERPRINT)


@njit(cache=True, nogil=True)
def _check_call(entries, melting, fingerprint):
    if fingerprint != TABLES_FINGERPRINT:
        raise RuntimeError(STALE_TABLES)
    if melting.shape[0] < entries:
        raise ValueError("the melt settle's scratch holds fewer entries than the temperatures it is given")


@njit(cache=True, nogil=True)
def _listed(melting, indices):
    """The flagged entries' indices into ``indices``, in order; returns how many."""
    count = 0
    for k in range(melting.shape[0]):
        # no branch: the flag decides whether the next index overwrites this one
        indices[count] = k
        count += melting[k]
    return count


@njit(cache=True, nogil=True, error_model="numpy")
def _melting_further(temperature, front_k, melting):
    """The plain settle's first pass: marks the entries above the onset and their melt
    front whose front is short of the melt's end; every other entry stays as it is. A
    NaN is never marked."""
    for k in range(temperature.shape[0]):
        raw, front = temperature[k], front_k[k]
        melting[k] = (raw > ONSET_K) & (raw > front) & (front < END_K)


@njit(cache=True, nogil=True)
def settle_plain_in_lanes(temperature_k, fraction, front_k, melting, indices, work, fingerprint):
    """:func:`~.latent_heat.settle_melting` for the compiled material, in place on the
    state's arrays (any shape, C order), through the work arrays of :func:`lane_scratch`
    (at least as many entries as the temperatures)."""
    temperature, held_fraction, fronts = temperature_k.reshape(-1), fraction.reshape(-1), front_k.reshape(-1)
    entries = temperature.shape[0]
    _check_call(entries, melting, fingerprint)
    melting = melting[:entries]
    _melting_further(temperature, fronts, melting)
    count = _listed(melting, indices)
    raw_of, old_of, front_of, done_of = work[0, :count], work[1, :count], work[2, :count], work[3, :count]
    for c in range(count):
        k = indices[c]
        raw_of[c] = temperature[k]
        old_of[c] = held_fraction[k]
        front_of[c] = fronts[k]
    _polish_plain_in_lanes(raw_of, old_of, front_of, done_of)
    latent_k = PLAIN_LATENT_K
    for c in range(count):
        k = indices[c]
        if done_of[c] != 0.0:
            temperature[k] = raw_of[c]
            held_fraction[k] = old_of[c]
            fronts[k] = front_of[c]
            continue
        raw, old = temperature[k], held_fraction[k]
        all_melted = raw - latent_k * (1.0 - old)
        if all_melted >= END_K:
            temperature[k] = all_melted
            held_fraction[k] = 1.0
            fronts[k] = END_K
            continue
        level = raw + latent_k * old
        low = max(fronts[k], all_melted)
        guess = _hermite(*_interval(level, PLAIN_LEVEL_LOW_K, PLAIN_LEVEL_PER_K, PLAIN_LEVEL_INTERVALS),
                         PLAIN_LEVEL_TEMPERATURE_K, PLAIN_LEVEL_SLOPES)
        current = _enthalpy_root(level, low, raw, min(max(guess, low), raw), latent_k, ONSET_K, END_K, PER_K, VALUES,
                                 SLOPES)
        melted = _melted_fraction(current, ONSET_K, END_K, PER_K, VALUES, SLOPES)
        if not melted > old:
            continue
        melted = min(melted, 1.0)
        temperature[k] = raw - latent_k * (melted - old)
        held_fraction[k] = melted
        fronts[k] = current


@njit(cache=True, nogil=True, error_model="numpy")
def _polish_plain_in_lanes(raw_of, old_of, front_of, done_of):
    """The plain settle's entries that melt further, gathered: each raw temperature (K),
    held fraction and melt front becomes, where it settles here, the temperature,
    fraction and front it settles at, and ``done_of`` 1; 0 where the Newton step from the
    inverse table's guess is not small or the whole melt fits below T_end (the caller
    solves those). The look-ups and the Newton step of :func:`~.latent_heat.settle_melting`,
    written out as selects (``done_of``, a row of the float work array, holds 1.0 or 0.0)."""
    latent_k = PLAIN_LATENT_K
    for c in range(raw_of.shape[0]):
        raw, old, front = raw_of[c], old_of[c], front_of[c]
        all_melted = raw - latent_k * (1.0 - old)
        level = raw + latent_k * old
        low = max(front, all_melted)
        guess = _hermite(*_interval(level, PLAIN_LEVEL_LOW_K, PLAIN_LEVEL_PER_K, PLAIN_LEVEL_INTERVALS),
                         PLAIN_LEVEL_TEMPERATURE_K, PLAIN_LEVEL_SLOPES)
        current = min(max(guess, low), raw)
        melted, rate = _fraction_and_rate(current, ONSET_K, END_K, PER_K, VALUES, SLOPES)
        step = (current + latent_k * melted - level) / (1.0 + latent_k * rate)
        polished = current - step
        melted -= rate * step
        further = melted > old
        melted = min(melted, 1.0)
        raw_of[c] = raw - latent_k * (melted - old) if further else raw
        old_of[c] = melted if further else old
        front_of[c] = polished if further else front
        done_of[c] = 1.0 if (abs(step) <= POLISH_LIMIT_K) & (all_melted < END_K) else 0.0


@njit(cache=True, nogil=True)
def settle_in_lanes(temperature_k, fraction, front_k, excess_k, melting, indices, work, fingerprint):
    """:func:`~.latent_heat.settle_melting_mixture` for the compiled material (PA 2200's
    melt specific heat), in place on the state's arrays (any shape, C order), through the
    work arrays of :func:`lane_scratch` (at least as many entries as the temperatures)."""
    temperature, held_fraction = temperature_k.reshape(-1), fraction.reshape(-1)
    fronts, excesses = front_k.reshape(-1), excess_k.reshape(-1)
    entries = temperature.shape[0]
    _check_call(entries, melting, fingerprint)
    melting = melting[:entries]
    _settle_at_held_fraction(temperature, held_fraction, fronts, excesses, HELD_LATENT_K, EXCESS, ONSET_K, END_K,
                             melting)
    count = _listed(melting, indices)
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
        all_melted = mixture_all_melted_k(level, LATENT_K, EXCESS, REFERENCE_K)
        if all_melted >= END_K:
            temperature[k], held_fraction[k], fronts[k], excesses[k] = melted_through_outcome(level, all_melted, END_K)
            continue
        front = fronts[k]
        current = _mixture_root(level, front, min(held, END_K), LATENT_K, EXCESS, REFERENCE_K, ONSET_K, END_K, PER_K,
                                VALUES, SLOPES)
        melted = _melted_fraction(current, ONSET_K, END_K, PER_K, VALUES, SLOPES)
        temperature[k], held_fraction[k], fronts[k], excesses[k] = mixture_outcome(level, old, held, front, current,
                                                                                  melted)


@njit(cache=True, nogil=True, error_model="numpy")
def _polish_in_lanes(level_of, old_of, front_of, done_of):
    """The entries that melt further, gathered: each level (T_raw + e_old, K), held
    fraction and melt front becomes, where it settles here, the temperature, fraction and
    front it settles at, and ``done_of`` 1; 0 where the Newton step from the inverse
    table's guess is not small or the whole melt fits below T_end (the caller solves
    those). The table look-ups and the Newton step of
    :func:`~.latent_heat.settle_melting_mixture`, written out as selects (``done_of``, a
    row of the float work array, holds 1.0 or 0.0)."""
    for c in range(level_of.shape[0]):
        level, old, front = level_of[c], old_of[c], front_of[c]
        held = (level - old * HELD_LATENT_K) / (1.0 + EXCESS * old)
        all_melted = mixture_all_melted_k(level, LATENT_K, EXCESS, REFERENCE_K)
        guess = _hermite(*_interval(level, LEVEL_LOW_K, LEVEL_PER_K, LEVEL_INTERVALS), LEVEL_TEMPERATURE_K,
                         LEVEL_SLOPES)
        current = min(max(guess, front), min(held, END_K))
        melted, rate = _fraction_and_rate(current, ONSET_K, END_K, PER_K, VALUES, SLOPES)
        latent = LATENT_K + EXCESS * (current - REFERENCE_K)
        step = (current + melted * latent - level) / (1.0 + rate * latent + EXCESS * melted)
        polished = current - step
        melted = min(melted - rate * step, 1.0)
        further = melted > old
        level_of[c] = polished if further else held
        old_of[c] = melted if further else old
        front_of[c] = polished if further else front
        done_of[c] = 1.0 if (abs(step) <= POLISH_LIMIT_K) & (all_melted < END_K) else 0.0
