"""Sums of the depth footprint's stored ray profiles over a beam's disc, exact and
incremental along a path.

A beam's share of a particle is the sum, over the rays of the grid within the beam's
disc, of what each ray deposits in it (:mod:`~sls_env.dem.absorption`). Along a path the
disc moves by a fraction of its radius from one substep to the next (at a LayerScan
substep about 20 µm of a 200 µm radius), so most of its rays stay in it: the sums are
carried from one centre to the next, adding the rays the disc takes in and taking away
those it leaves, a few hundred rays a centre instead of the disc's few thousand.

Carried float sums would depend on the order of the additions and keep the rounding of
every ray that has left. The sums are therefore kept in fixed point, in two 64-bit words
of integers (a high word of 2⁻⁴⁰ and a low word of 2⁻⁸⁰): integer additions and
subtractions are exact, so a carried sum equals the sum taken afresh, bit for bit,
whatever path led to it, and a particle the disc has left holds exactly 0. Each stored
share is rounded once, to 2⁻⁸¹ (4e-25), when the footprint is built, and a beam's sum
once more when it is read out: it is the exact sum of the stored shares to within an ulp
or two. The float sums this replaced, a few thousand additions in a row, differed from it
by up to 1.4e-14 of a share on LayerScan's bed.

The carried sums visit the entries of a few hundred rays a centre, scattered over the
disc's edge, where the sums afresh visit every entry of the disc in long runs: a carried
entry costs about three times as much (its memory is not in the caches yet), so a
LayerScan path's gather is about twice as fast, not the 4.5 times its entry count says.
"""

import math

import numpy as np
from numba import njit

_compile = njit(cache=True, nogil=True)

_HIGH_BITS = 40
_HIGH_UNIT = 2.0 ** -_HIGH_BITS
"""What one unit of a high word stands for."""
_LOW_UNIT = 2.0 ** (-2 * _HIGH_BITS)
"""What one unit of a low word stands for."""
_ONE = 1 << _HIGH_BITS
"""1 in high-word units: a whole ray."""

LARGEST_SHARE = 1.0
"""The largest share a ray's profile may hold (of the ray's unit power): a disc's sum is
then at most its ray count, under 2¹⁷ for a beam of
:data:`~sls_env.dem.absorption.MAX_RAYS_PER_BEAM_RADIUS` (1.3e5 rays), whose high word
stays under 2⁵⁸, far from int64's 2⁶³."""

INCREMENTAL_SHIFT = 0.5
"""A beam centred within this share of its radius of the one gathered before it carries
that one's sums; one further away sums its disc afresh (the rays that change then
approach the disc's own number). Either way the sums are the same, bit for bit. Measured
on LayerScan's bed (a 200 µm beam of 32 ray spacings, straight paths of 20 centres or
more, this kernel recompiled with the shift at 0 and at 1.5, medians of three rounds):
carried over fresh 0.20 at steps of 0.02 radius, 0.33 at 0.1 (a LayerScan substep's),
0.53 at 0.3, 0.70 at 0.49, 0.86 at 0.6, then 1.08 at 0.8 and 1.21 at 1.0: carrying wins
up to about 0.7 of the radius, and 0.5 keeps within it."""


def fixed_point(values):
    """``(high, low)`` int64 words of ray shares ``values``, each from 0 to
    :data:`LARGEST_SHARE`: value = high·2⁻⁴⁰ + low·2⁻⁸⁰ to within 2⁻⁸¹."""
    values = np.asarray(values, dtype=float)
    if values.size and not (np.all(values >= 0.0) and np.all(values <= LARGEST_SHARE)):
        raise ValueError(f"ray shares must lie in [0, {LARGEST_SHARE:g}] (of a ray's power); got values from "
                         f"{values.min():g} to {values.max():g}")
    scaled = np.ldexp(values, _HIGH_BITS)  # exact: a power of two
    high = np.floor(scaled)
    # the fraction of a float is exact; its 2⁴⁰ multiple is rounded once
    low = np.rint(np.ldexp(scaled - high, _HIGH_BITS))
    return high.astype(np.int64), low.astype(np.int64)


@njit(cache=True, nogil=True, inline="always")
def _value(high, low):
    return float(high) * _HIGH_UNIT + float(low) * _LOW_UNIT


@_compile
def gather_beams(centers, radius_rays, origin, axes, spacing, nu, nv, ray_starts, crossings, losses, count, reflected,
                 transmitted, missed):
    """``(particle, beam, share)`` rows of every beam centre in ``centers`` ``(K, 2)``,
    from the stored profiles of the rays within ``radius_rays`` spacings of it. Entry e
    of ray r's run ``ray_starts[r]:ray_starts[r + 1]`` of ``crossings`` ``(E, 3)`` is
    the particle it crosses and the fixed-point words of the share of the ray's power
    that particle absorbs; row r of ``losses`` ``(R, 6)`` holds the words of ray r's
    reflected and transmitted shares and of whether it met no particle (1 or 0).
    ``reflected[k]``, ``transmitted[k]`` and ``missed[k]`` receive beam k's lost shares
    and the share of its rays that met no particle. A ray of the lattice beyond the grid
    meets no particle: it counts in the beam and leaves below. Rows come beam by beam,
    each particle once, in index order; a beam centred where the one before it was
    repeats its rows, and one within :data:`INCREMENTAL_SHIFT` of its radius of the last
    one summed carries that one's sums."""
    total_high = np.zeros(count, np.int64)
    total_low = np.zeros(count, np.int64)
    held = np.zeros(count, np.bool_)  # in ``live``: some ray of the disc crossed it
    live = np.empty(count, np.int64)
    held_count = 0
    sorted_count = 0  # how many of ``live`` lead it in index order
    # the disc's rays in each grid row, first..last (none where last < first)
    row_first = np.zeros(nv, np.int64)
    row_last = np.full(nv, -1, np.int64)
    rows_low, rows_high = 0, -1  # the grid rows the carried disc holds rays in
    # the rows' runs to take in (+1) or away (−1): (row, first, last, sign), at most two a
    # row over the rows of the carried disc and the new one, which lie within
    # (2 + INCREMENTAL_SHIFT)·radius + 2 rows of each other
    runs = np.empty((2 * (int(math.ceil((2.0 + INCREMENTAL_SHIFT) * radius_rays)) + 3), 4), np.int64)
    # the disc's reflected, transmitted and unmet shares, high and low words
    reflected_high = reflected_low = transmitted_high = transmitted_low = unmet_high = unmet_low = 0
    particle_out = np.empty(1024, np.int64)
    beam_out = np.empty(1024, np.int64)
    share_out = np.empty(1024)
    found = 0
    previous = 0  # the first row of the beam before
    carried = False  # whether the sums hold a disc, at (last_u, last_v)
    last_u = last_v = 0.0
    for k in range(centers.shape[0]):
        if k > 0 and centers[k, 0] == centers[k - 1, 0] and centers[k, 1] == centers[k - 1, 1]:
            reflected[k], transmitted[k], missed[k] = reflected[k - 1], transmitted[k - 1], missed[k - 1]
            repeated = found - previous
            particle_out, beam_out, share_out = _with_room(particle_out, beam_out, share_out, found, repeated)
            for r in range(repeated):
                particle_out[found + r] = particle_out[previous + r]
                beam_out[found + r] = k
                share_out[found + r] = share_out[previous + r]
            previous = found
            found += repeated
            continue
        previous = found
        dx, dy = centers[k, 0] - origin[0], centers[k, 1] - origin[1]
        uc = (dx * axes[0, 0] + dy * axes[0, 1]) / spacing
        vc = (dx * axes[1, 0] + dy * axes[1, 1]) / spacing
        near = carried and (uc - last_u) ** 2 + (vc - last_v) ** 2 < (INCREMENTAL_SHIFT * radius_rays) ** 2
        if not near:
            # afresh: every carried sum back to 0, and no row holds rays
            for q in range(held_count):
                i = live[q]
                total_high[i] = total_low[i] = 0
                held[i] = False
            held_count = sorted_count = 0
            reflected_high = reflected_low = transmitted_high = transmitted_low = unmet_high = unmet_low = 0
            for j in range(rows_low, rows_high + 1):
                row_first[j], row_last[j] = 0, -1
            rows_low, rows_high = 0, -1
        carried, last_u, last_v = True, uc, vc
        # the new disc's rows: its ray count, the rays beyond the grid, and each grid
        # row's change of run against the carried one
        rays, beyond = 0, 0
        j_low, j_high = int(math.ceil(vc - radius_rays)), int(math.floor(vc + radius_rays))
        visit_low, visit_high = j_low, j_high
        if rows_high >= rows_low:
            visit_low, visit_high = min(visit_low, rows_low), max(visit_high, rows_high)
        n_runs = 0
        for j in range(visit_low, visit_high + 1):
            first, last = 0, -1
            if j_low <= j <= j_high:
                half = math.sqrt(max(radius_rays * radius_rays - (j - vc) ** 2, 0.0))
                i0, i1 = int(math.ceil(uc - half)), int(math.floor(uc + half))
                if i1 >= i0:
                    rays += i1 - i0 + 1
                    first, last = max(i0, 0), min(i1, nu - 1)
                    if j < 0 or j >= nv or last < first:
                        beyond += i1 - i0 + 1
                        first, last = 0, -1
                    else:
                        beyond += (i1 - i0) - (last - first)
            if j < 0 or j >= nv:
                continue
            old_first, old_last = row_first[j], row_last[j]
            if old_last < old_first or last < first or last < old_first or old_last < first:
                if old_last >= old_first:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, old_first, old_last, -1
                    n_runs += 1
                if last >= first:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, first, last, 1
                    n_runs += 1
            else:  # overlapping runs: only their ends change
                if old_first < first:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, old_first, first - 1, -1
                    n_runs += 1
                elif first < old_first:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, first, old_first - 1, 1
                    n_runs += 1
                if last < old_last:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, last + 1, old_last, -1
                    n_runs += 1
                elif old_last < last:
                    runs[n_runs, 0], runs[n_runs, 1], runs[n_runs, 2], runs[n_runs, 3] = j, old_last + 1, last, 1
                    n_runs += 1
            row_first[j], row_last[j] = first, last
        rows_low, rows_high = max(j_low, 0), min(j_high, nv - 1)
        for q in range(n_runs):
            j, first, last, sign = runs[q, 0], runs[q, 1], runs[q, 2], runs[q, 3]
            for ray in range(j * nu + first, j * nu + last + 1):
                reflected_high += sign * losses[ray, 0]
                reflected_low += sign * losses[ray, 1]
                transmitted_high += sign * losses[ray, 2]
                transmitted_low += sign * losses[ray, 3]
                unmet_high += sign * losses[ray, 4]
                unmet_low += sign * losses[ray, 5]
            for entry in range(ray_starts[j * nu + first], ray_starts[j * nu + last + 1]):
                i = crossings[entry, 0]
                total_high[i] += sign * crossings[entry, 1]
                total_low[i] += sign * crossings[entry, 2]
                if not held[i]:
                    held[i] = True
                    live[held_count] = i
                    held_count += 1
        scale = 1.0 / rays
        reflected[k] = _value(reflected_high, reflected_low) * scale
        transmitted[k] = _value(transmitted_high + beyond * _ONE, transmitted_low) * scale
        missed[k] = _value(unmet_high + beyond * _ONE, unmet_low) * scale
        # the particles some ray of the disc still crosses, in index order: ``live``
        # was left sorted, those that left are dropped and those just taken in (at its
        # end, a few against the disc's hundreds) are inserted in place
        kept = 0
        for q in range(held_count):
            i = live[q]
            if total_high[i] != 0 or total_low[i] != 0:
                position = kept
                if q >= sorted_count:
                    while position > 0 and live[position - 1] > i:
                        live[position] = live[position - 1]
                        position -= 1
                live[position] = i
                kept += 1
            else:
                held[i] = False
        held_count = sorted_count = kept
        particle_out, beam_out, share_out = _with_room(particle_out, beam_out, share_out, found, held_count)
        for q in range(held_count):
            i = live[q]
            particle_out[found] = i
            beam_out[found] = k
            share_out[found] = _value(total_high[i], total_low[i]) * scale
            found += 1
    return particle_out[:found].copy(), beam_out[:found].copy(), share_out[:found].copy()


@_compile
def _with_room(particle_out, beam_out, share_out, used, needed):
    """The output rows with room for ``needed`` more past the ``used`` ones: as they are,
    or copied into arrays twice as long (or as long as needed)."""
    if used + needed <= particle_out.shape[0]:
        return particle_out, beam_out, share_out
    capacity = max(2 * particle_out.shape[0], used + needed)
    return _grown(particle_out, capacity, used), _grown(beam_out, capacity, used), _grown(share_out, capacity, used)


@_compile
def _grown(array, capacity, used):
    larger = np.empty(capacity, array.dtype)
    larger[:used] = array[:used]
    return larger
