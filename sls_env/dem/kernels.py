"""Compiled (numba) kernels for the explicit temperature schemes of a static bed.

The numpy evaluation of a heat rate makes a dozen passes over the ``(N, B)`` array,
each with its own call overhead: on the paper's 1200 particles the overhead is most of
the cost, and on a 10⁶-particle bed the extra passes are. Here one heat-rate
evaluation is one pass over the rows (conduction, walls, convection and radiation of
each particle together) plus a scatter of the few laser-lit particles, and a whole
forward-Euler advance or RKL2 step is one call. The kernels compute what
:class:`~sls_env.dem.heat.HeatModel` computes, to round-off, and book the same heat per
effect. ``sls-bench`` prints their speed-up over the numpy path, measured in the same run.

The bed reaches the kernels as one :class:`HeatOperator` (its fields are listed there),
packed by :meth:`HeatModel.kernel_operator`, and the members' conductivity scales as
``member_conduction``: None while every member's contact conductances are those in M
(all members at one conductivity scale: M is assembled at it), which numba compiles as
kernels without the per-member branches. When the members' scales differ, ``(2, B)``:
each member's scale s_b and its stability bound apart from the radiating particles
(s); the operator's ``neighbour_w_k`` then holds the conduction operator −L alone, the
kernels scale it per member and subtract the walls' and convection's T-proportional
parts (g_i + hA_i)·T_i themselves, and its ``stability_rates`` are
(Σ_j G_ij/C_i, (g_i + hA_i)/C_i, 4ζσA_i/C_i). Python calls the two advances in their
``_spread`` form, which takes the operator's arrays one by one.

Per-effect heat is added to ``flows``, ``(4, B)`` in J, in the row order of
:data:`~sls_env.dem.energy.FLOW_EFFECTS`: the energy ledger's own array.

``rkl2_advance`` cuts each member's steps where its state asks for it (the criteria
follow it: :func:`rkl2_piece_passes`); :class:`~sls_env.dem.integrators.RKL2` mirrors
them on the numpy path with the same compiled tests.

The compiled code is cached in ``__pycache__``. numba checks a cached function against
its own file only, not against the files of the functions it calls: after editing this
module, delete the caches if a kernel in another module that calls one of these
misbehaves.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

NO_BOUNDARY_SLOT = np.uint32(np.iinfo(np.uint32).max)
"""``boundary_slot`` of a particle with no boundary term (as in :mod:`sls_env.dem.heat`)."""

SCALAR_NAMES = ("wall_temperature_k", "ambient_temperature_k", "ambient_fourth_k4",
                "linear_limit_s", "off_surface_limit_s", "radiates", "wall_sum_w_k", "convection_sum_w_k",
                "radiative_rate_max")
"""The entries of :attr:`HeatOperator.scalars`, in order (``radiates`` is 1.0 or 0.0; the
sums are Σg and Σ hA over the bed; ``radiative_rate_max`` is max_i ζσA_i/C_i in
1/(s·K³), 0 without radiation: the largest T⁴ coefficient, which bounds the curvature of
radiation the step controller allows for)."""

(WALL_K, AMBIENT_K, AMBIENT_FOURTH, LINEAR_LIMIT, OFF_SURFACE_LIMIT, RADIATES,
 WALL_SUM, CONVECTION_SUM, RADIATIVE_RATE_MAX) = range(len(SCALAR_NAMES))


def pack_scalars(**values):
    """:attr:`HeatOperator.scalars` from its entries by name, ``(len(SCALAR_NAMES),)`` in
    that order: every name of ``SCALAR_NAMES`` must be given, and no other."""
    unknown = sorted(set(values) - set(SCALAR_NAMES))
    if unknown:
        raise ValueError(f"pack_scalars got unknown scalars {', '.join(unknown)}; the kernels' scalars are "
                         f"{', '.join(SCALAR_NAMES)}")
    missing = [name for name in SCALAR_NAMES if name not in values]
    if missing:
        raise ValueError(f"pack_scalars needs every one of the kernels' scalars; missing: {', '.join(missing)}")
    return np.array([values[name] for name in SCALAR_NAMES], dtype=float)


class HeatOperator(NamedTuple):
    """A heat model as the kernels read it, packed by :meth:`HeatModel.kernel_operator`,
    the same for every batch member. Terms that are off have zero coefficients or empty
    sets."""

    neighbour_index: np.ndarray
    """Columns of M in equal-width rows (ELL) stored slot by slot, ``(W, N)`` uint32."""
    neighbour_w_k: np.ndarray
    """M's entries in those slots, ``(W, N)`` W/K (−L's for members whose scales differ)."""
    inverse_capacity: np.ndarray
    """1/C_i, ``(N,)`` 1/(J/K)."""
    boundary_slot: np.ndarray
    """Each particle's row of ``boundary_coefficient``, or ``NO_BOUNDARY_SLOT``, ``(N,)``
    (unsigned: numba then skips its negative-index test)."""
    boundary_coefficient: np.ndarray
    """``(K, 4)``, per boundary particle g_i·T_w + hA_i·T_a (W), g_i (W/K), h·A_i (W/K) and
    ζσA_i (W/K⁴), side by side so that one cache line holds them."""
    radiation_index: np.ndarray
    """The radiating particles, ``(R,)`` uint32."""
    stability_rates: np.ndarray
    """For the stability bound, per radiating particle (D_i/C_i, 4ζσA_i/C_i) in 1/s and
    1/(s·K³), ``(2, R)``; ``(3, R)`` for members whose scales differ (module docstring)."""
    scalars: np.ndarray
    """The model's numbers, ``SCALAR_NAMES`` in order (:func:`pack_scalars`)."""
    row_start: np.ndarray
    """M's rows unpadded (CSR), for a batch: row i's entries are ``row_start[i]`` to
    ``row_start[i + 1]`` of ``row_column`` and ``row_w_k``, ``(N + 1,)`` uint32."""
    row_column: np.ndarray
    """The columns of those entries, in the order of ``neighbour_index``'s slots, ``(nnz,)`` uint32."""
    row_w_k: np.ndarray
    """Their values, as ``neighbour_w_k``'s, ``(nnz,)`` W/K."""


_compile = njit(cache=True, nogil=True, fastmath={"contract"})
"""Kernels compile with fused multiply-adds allowed (one rounding and one instruction
instead of two each) and nothing else of fastmath: no assumption of finite values, no
reassociation. The exception is the stability bound, a maximum (exact in any order)
compiled with full fastmath: for a non-finite state it may return any value, which the
callers' test for a positive finite bound and the finiteness check that follows every
step make harmless."""

THREAD_BLOCKS = 16
"""Row blocks a threaded pass is cut into (a few per thread, so that a slow thread
does not hold up the rest)."""

WIDE_BATCH_MEMBERS = 16
"""Members from which a batch's heat pass runs the padded rows with the members
innermost (:func:`_wide_batch_rows`) instead of each row's own entries four members at a
time: enough members to fill the vector lanes (measured: a 64-member paper bed 1.3×
faster padded, an 8-member LayerScan bed faster on its CSR rows)."""

THREADED_MIN_ROWS = 16384
"""Particles from which a pass is shared among threads: below it, starting the threads
costs more than they save (the paper's 1200 particles gain nothing at any batch size);
docs/performance.md, "What the step is made of", has the measurements."""


@njit(cache=True, nogil=True, fastmath=True)
def member_hottest_k(temperature, operator, hottest):
    """Each batch member's hottest radiating particle, or the ambient if that is hotter,
    into ``hottest`` ``(B,)`` K: its T³ bounds the radiative stiffness of the member's
    every particle. A maximum (exact in any order, so ``fastmath`` may vectorise it),
    kept in eight lanes for a single member: one would chain every comparison through
    the last."""
    radiation_index = operator.radiation_index
    members = temperature.shape[1]
    ambient = operator.scalars[AMBIENT_FOURTH] ** 0.25
    if members == 1:
        lanes = np.full(8, ambient)
        for k in range(radiation_index.shape[0]):
            lane = k & 7
            lanes[lane] = max(lanes[lane], temperature[radiation_index[k], 0])
        hottest[0] = lanes.max()
        return
    # four members' running maxima at a time in locals: kept in an array, each would be
    # stored and reloaded at every row (the compiler cannot tell that the array does not
    # overlap ``temperature``)
    b = 0
    while b + 4 <= members:
        h0 = h1 = h2 = h3 = ambient
        for k in range(radiation_index.shape[0]):
            row = radiation_index[k]
            h0 = max(h0, temperature[row, b])
            h1 = max(h1, temperature[row, b + 1])
            h2 = max(h2, temperature[row, b + 2])
            h3 = max(h3, temperature[row, b + 3])
        hottest[b], hottest[b + 1], hottest[b + 2], hottest[b + 3] = h0, h1, h2, h3
        b += 4
    while b < members:
        h0 = ambient
        for k in range(radiation_index.shape[0]):
            h0 = max(h0, temperature[radiation_index[k], b])
        hottest[b] = h0
        b += 1


@njit(cache=True, nogil=True, fastmath=True)
def member_limits_at_s(hottest, operator, limits, member_conduction=None):
    """The forward-Euler bound of each batch member whose radiating particles are at most
    ``hottest[b]`` K, into ``limits`` ``(B,)``: 1 / max_i (D_i + 4ζσA_i T³) / C_i at
    T = hottest[b], and at most the bound of the particles that do not radiate. Members
    whose conductivity scales differ (``member_conduction`` given) take
    :func:`_member_scaled_limits_s`."""
    if member_conduction is not None:
        _member_scaled_limits_s(hottest, operator, limits, member_conduction)
        return
    stability_rates, scalars = operator.stability_rates, operator.scalars
    members = hottest.shape[0]
    if scalars[RADIATES] == 0.0:
        limits[:] = scalars[LINEAR_LIMIT]
        return
    limit = scalars[OFF_SURFACE_LIMIT]
    if members == 1:
        cube = hottest[0] * hottest[0] * hottest[0]
        lanes = np.zeros(8)
        for k in range(stability_rates.shape[1]):
            lane = k & 7
            lanes[lane] = max(lanes[lane], stability_rates[0, k] + stability_rates[1, k] * cube)
        fastest = lanes.max()
        limits[0] = min(1.0 / fastest, limit) if fastest > 0.0 else limit
        return
    # four members' maxima at a time in locals (see :func:`member_hottest_k`)
    b = 0
    while b + 4 <= members:
        c0, c1, c2, c3 = (hottest[b] * hottest[b] * hottest[b], hottest[b + 1] * hottest[b + 1] * hottest[b + 1],
                          hottest[b + 2] * hottest[b + 2] * hottest[b + 2],
                          hottest[b + 3] * hottest[b + 3] * hottest[b + 3])
        f0 = f1 = f2 = f3 = 0.0
        for k in range(stability_rates.shape[1]):
            rate, four_rate = stability_rates[0, k], stability_rates[1, k]
            f0 = max(f0, rate + four_rate * c0)
            f1 = max(f1, rate + four_rate * c1)
            f2 = max(f2, rate + four_rate * c2)
            f3 = max(f3, rate + four_rate * c3)
        limits[b] = min(1.0 / f0, limit) if f0 > 0.0 else limit
        limits[b + 1] = min(1.0 / f1, limit) if f1 > 0.0 else limit
        limits[b + 2] = min(1.0 / f2, limit) if f2 > 0.0 else limit
        limits[b + 3] = min(1.0 / f3, limit) if f3 > 0.0 else limit
        b += 4
    while b < members:
        c0 = hottest[b] * hottest[b] * hottest[b]
        f0 = 0.0
        for k in range(stability_rates.shape[1]):
            f0 = max(f0, stability_rates[0, k] + stability_rates[1, k] * c0)
        limits[b] = min(1.0 / f0, limit) if f0 > 0.0 else limit
        b += 1


@njit(cache=True, nogil=True, fastmath=True)
def _member_scaled_limits_s(hottest, operator, limits, member_conduction):
    """:func:`member_limits_at_s` of members whose conductivity scales differ: member b's
    diagonal on the radiating particles is s_b·Σ_j G_ij + g_i + hA_i, and its bound
    elsewhere is its own (``member_conduction[1]``)."""
    stability_rates, scalars = operator.stability_rates, operator.scalars
    members = hottest.shape[0]
    if scalars[RADIATES] == 0.0:
        for b in range(members):
            limits[b] = member_conduction[1, b]
        return
    cube = hottest * hottest * hottest
    fastest = np.zeros(members)
    scale = member_conduction[0]
    for k in range(stability_rates.shape[1]):
        conduction, leak, four_rate = stability_rates[0, k], stability_rates[1, k], stability_rates[2, k]
        for b in range(members):
            fastest[b] = max(fastest[b], scale[b] * conduction + leak + four_rate * cube[b])
    for b in range(members):
        limit = member_conduction[1, b]
        limits[b] = min(1.0 / fastest[b], limit) if fastest[b] > 0.0 else limit


@njit(cache=True, nogil=True, fastmath=True)
def member_stability_limits_s(temperature, operator, limits, member_conduction=None):
    """The forward-Euler bound of :meth:`HeatModel.member_stability_limits_s` for each
    batch member, into ``limits`` ``(B,)``: :func:`member_limits_at_s` at the member's
    :func:`member_hottest_k` (a bed without radiation never reads its temperatures)."""
    hottest = np.empty(temperature.shape[1])
    if operator.scalars[RADIATES] != 0.0:
        member_hottest_k(temperature, operator, hottest)
    member_limits_at_s(hottest, operator, limits, member_conduction)


@_compile
def stability_limit_s(temperature, operator, member_conduction=None):
    """The bound of the whole batch, :meth:`HeatModel.stability_limit_s`: the smallest
    member's (the bound falls as the hottest temperature rises, so this is the bound at
    the batch's hottest particle)."""
    limits = np.empty(temperature.shape[1])
    member_stability_limits_s(temperature, operator, limits, member_conduction)
    return limits.min()


_inlined = njit(cache=True, nogil=True, fastmath={"contract"}, inline="always")


@_inlined
def _four_member_sums(start, stop, row_column, row_w_k, source, b):
    """Σ_k w_k·source[j_k, b..b+3] over one CSR row's entries, in their order (the first a
    product, the rest fused multiply-adds: what the padded slots sum, since a zero
    weight's product adds nothing), as four locals: sums kept in an array would go
    through a store and a reload per entry, since numba cannot tell that it is not
    ``source``."""
    t0 = t1 = t2 = t3 = 0.0
    if start < stop:
        j = row_column[start]
        weight = row_w_k[start]
        t0, t1, t2, t3 = (weight * source[j, b], weight * source[j, b + 1], weight * source[j, b + 2],
                          weight * source[j, b + 3])
        for k in range(start + 1, stop):
            j = row_column[k]
            weight = row_w_k[k]
            t0 += weight * source[j, b]
            t1 += weight * source[j, b + 1]
            t2 += weight * source[j, b + 2]
            t3 += weight * source[j, b + 3]
    return t0, t1, t2, t3


@_inlined
def _eight_member_sums(start, stop, row_column, row_w_k, source, b):
    """:func:`_four_member_sums` for members b..b+7: eight chains side by side, which the
    SLP vectorizer (:mod:`.slp_vectorizer`) packs into one eight-lane multiply-add an
    entry (the entry's eight temperatures are contiguous in the ``(N, B)`` layout)."""
    t0 = t1 = t2 = t3 = t4 = t5 = t6 = t7 = 0.0
    if start < stop:
        j = row_column[start]
        weight = row_w_k[start]
        t0, t1, t2, t3 = (weight * source[j, b], weight * source[j, b + 1], weight * source[j, b + 2],
                          weight * source[j, b + 3])
        t4, t5, t6, t7 = (weight * source[j, b + 4], weight * source[j, b + 5], weight * source[j, b + 6],
                          weight * source[j, b + 7])
        for k in range(start + 1, stop):
            j = row_column[k]
            weight = row_w_k[k]
            t0 += weight * source[j, b]
            t1 += weight * source[j, b + 1]
            t2 += weight * source[j, b + 2]
            t3 += weight * source[j, b + 3]
            t4 += weight * source[j, b + 4]
            t5 += weight * source[j, b + 5]
            t6 += weight * source[j, b + 6]
            t7 += weight * source[j, b + 7]
    return t0, t1, t2, t3, t4, t5, t6, t7


@_inlined
def _one_member_sum(start, stop, row_column, row_w_k, source, b):
    """:func:`_four_member_sums` for member b alone."""
    t0 = 0.0
    if start < stop:
        t0 = row_w_k[start] * source[row_column[start], b]
        for k in range(start + 1, stop):
            t0 += row_w_k[k] * source[row_column[k], b]
    return t0


@_inlined
def _padded_sums(neighbour_index, neighbour_w_k, i, source, total):
    """total[b] = Σ_k w_k·source[j_k, b] over row i's padded slots, the members innermost:
    a loop the compiler turns into vector lanes across members once there are enough of
    them (:data:`WIDE_BATCH_MEMBERS`)."""
    members = total.shape[0]
    j = neighbour_index[0, i]
    weight = neighbour_w_k[0, i]
    for b in range(members):
        total[b] = weight * source[j, b]
    for k in range(1, neighbour_index.shape[0]):
        j = neighbour_index[k, i]
        weight = neighbour_w_k[k, i]
        for b in range(members):
            total[b] += weight * source[j, b]


@_compile
def _row_sum(start, stop, row_column, row_w_k, source, total, b=0):
    """total[m] = Σ_k w_k·source[j_k, m] over one CSR row's entries for the members m from
    ``b`` on, eight at a time, then four (:func:`_eight_member_sums`,
    :func:`_four_member_sums`)."""
    members = total.shape[0]
    while b + 8 <= members:
        (total[b], total[b + 1], total[b + 2], total[b + 3], total[b + 4], total[b + 5], total[b + 6],
         total[b + 7]) = _eight_member_sums(start, stop, row_column, row_w_k, source, b)
        b += 8
    while b + 4 <= members:
        total[b], total[b + 1], total[b + 2], total[b + 3] = _four_member_sums(start, stop, row_column, row_w_k,
                                                                               source, b)
        b += 4
    while b < members:
        total[b] = _one_member_sum(start, stop, row_column, row_w_k, source, b)
        b += 1


@_compile
def _heat_rows(operator, source, scale, add_source, out, first, last, sums, member_conduction=None):
    """Rows ``first:last`` of out = [source +] scale·C⁻¹·(heat rate at ``source`` without
    the laser), and the sums Σg·T, ΣhA·T and the radiated heat over those rows added to
    ``sums`` ``(3, B)``.

    A single member runs down the equal-width rows slot by slot, free of data-dependent
    exits (they cost more than the padding). A batch runs each row's own entries (CSR),
    four members at a time with their sums and boundary terms in locals: padding would
    cost it a pass over the members per empty slot (LayerScan's rows average 7.3 entries
    of 12), and sums kept in arrays a store and a reload per entry. A batch of eight to
    fifteen members runs its first eight in eight such locals, which the SLP vectorizer
    makes one vector instruction an entry (:func:`_eight_member_sums`; 8-member LayerScan
    pass 122–176 → 67–71 µs, alternated). Each member's arithmetic is the single member's, operation for
    operation, except that the eight vector lanes may fuse a radiated heat's multiply and
    add where the scalar code rounds them apart (a few ulp). Walls and convection add
    only their constant g·T_w + hA·T_a here, their T-proportional parts being in M's
    diagonal. A bed without radiation has ``radiates`` 0 and never forms T⁴. Sums are
    kept in locals: summing into ``sums`` would chain every term through a store and a
    reload. Members with distinct
    conductivity scales (``member_conduction`` given) take :func:`_member_scaled_rows`;
    without it numba compiles this function with that branch removed."""
    if member_conduction is not None:
        _member_scaled_rows(operator, source, scale, add_source, out, first, last, sums, member_conduction[0])
        return
    neighbour_index, neighbour_w_k = operator.neighbour_index, operator.neighbour_w_k
    boundary_slot, boundary_coefficient = operator.boundary_slot, operator.boundary_coefficient
    inverse_capacity, scalars = operator.inverse_capacity, operator.scalars
    members = source.shape[1]
    width = neighbour_index.shape[0]
    ambient_fourth = scalars[AMBIENT_FOURTH]
    radiates = scalars[RADIATES] != 0.0
    if members == 1:
        # slot by slot into ``out``: W independent multiply-adds per row instead of one
        # chain (``out`` is never ``source``), then the boundary terms row by row
        index, weight = neighbour_index[0], neighbour_w_k[0]
        for i in range(first, last):
            out[i, 0] = weight[i] * source[index[i], 0]
        for k in range(1, width):
            index, weight = neighbour_index[k], neighbour_w_k[k]
            for i in range(first, last):
                out[i, 0] += weight[i] * source[index[i], 0]
        wall, convection, radiation = 0.0, 0.0, 0.0
        for i in range(first, last):
            total = out[i, 0]
            slot = boundary_slot[i]
            value = source[i, 0]
            if slot != NO_BOUNDARY_SLOT:
                total += boundary_coefficient[slot, 0]
                wall += boundary_coefficient[slot, 1] * value
                convection += boundary_coefficient[slot, 2] * value
                if radiates:
                    square = value * value
                    heat = boundary_coefficient[slot, 3] * (ambient_fourth - square * square)
                    total += heat
                    radiation += heat
            out[i, 0] = (value if add_source else 0.0) + scale * inverse_capacity[i] * total
        sums[0, 0] += wall
        sums[1, 0] += convection
        sums[2, 0] += radiation
        return
    if members >= WIDE_BATCH_MEMBERS:
        _wide_batch_rows(operator, source, scale, add_source, out, first, last, sums)
        return
    wall = np.zeros(members)
    convection = np.zeros(members)
    radiation = np.zeros(members)
    row_start, row_column, row_w_k = operator.row_start, operator.row_column, operator.row_w_k
    constant = g = h = c = 0.0
    for i in range(first, last):
        start, stop = row_start[i], row_start[i + 1]
        slot = boundary_slot[i]
        boundary = slot != NO_BOUNDARY_SLOT
        if boundary:
            constant, g, h = boundary_coefficient[slot, 0], boundary_coefficient[slot, 1], boundary_coefficient[slot, 2]
            c = boundary_coefficient[slot, 3]
        factor = scale * inverse_capacity[i]
        # eight members at a time, then four, their sums and boundary terms in locals (see
        # _four_member_sums)
        b = 0
        while b + 8 <= members:
            t0, t1, t2, t3, t4, t5, t6, t7 = _eight_member_sums(start, stop, row_column, row_w_k, source, b)
            if boundary:
                v0, v1, v2, v3 = source[i, b], source[i, b + 1], source[i, b + 2], source[i, b + 3]
                v4, v5, v6, v7 = source[i, b + 4], source[i, b + 5], source[i, b + 6], source[i, b + 7]
                t0, heat0 = _boundary_lane(t0, v0, constant, c, radiates, ambient_fourth)
                t1, heat1 = _boundary_lane(t1, v1, constant, c, radiates, ambient_fourth)
                t2, heat2 = _boundary_lane(t2, v2, constant, c, radiates, ambient_fourth)
                t3, heat3 = _boundary_lane(t3, v3, constant, c, radiates, ambient_fourth)
                t4, heat4 = _boundary_lane(t4, v4, constant, c, radiates, ambient_fourth)
                t5, heat5 = _boundary_lane(t5, v5, constant, c, radiates, ambient_fourth)
                t6, heat6 = _boundary_lane(t6, v6, constant, c, radiates, ambient_fourth)
                t7, heat7 = _boundary_lane(t7, v7, constant, c, radiates, ambient_fourth)
                wall[b] += g * v0
                wall[b + 1] += g * v1
                wall[b + 2] += g * v2
                wall[b + 3] += g * v3
                wall[b + 4] += g * v4
                wall[b + 5] += g * v5
                wall[b + 6] += g * v6
                wall[b + 7] += g * v7
                convection[b] += h * v0
                convection[b + 1] += h * v1
                convection[b + 2] += h * v2
                convection[b + 3] += h * v3
                convection[b + 4] += h * v4
                convection[b + 5] += h * v5
                convection[b + 6] += h * v6
                convection[b + 7] += h * v7
                if radiates:
                    radiation[b] += heat0
                    radiation[b + 1] += heat1
                    radiation[b + 2] += heat2
                    radiation[b + 3] += heat3
                    radiation[b + 4] += heat4
                    radiation[b + 5] += heat5
                    radiation[b + 6] += heat6
                    radiation[b + 7] += heat7
                if add_source:
                    out[i, b] = v0 + factor * t0
                    out[i, b + 1] = v1 + factor * t1
                    out[i, b + 2] = v2 + factor * t2
                    out[i, b + 3] = v3 + factor * t3
                    out[i, b + 4] = v4 + factor * t4
                    out[i, b + 5] = v5 + factor * t5
                    out[i, b + 6] = v6 + factor * t6
                    out[i, b + 7] = v7 + factor * t7
                else:
                    out[i, b] = factor * t0
                    out[i, b + 1] = factor * t1
                    out[i, b + 2] = factor * t2
                    out[i, b + 3] = factor * t3
                    out[i, b + 4] = factor * t4
                    out[i, b + 5] = factor * t5
                    out[i, b + 6] = factor * t6
                    out[i, b + 7] = factor * t7
            elif add_source:
                out[i, b], out[i, b + 1] = source[i, b] + factor * t0, source[i, b + 1] + factor * t1
                out[i, b + 2], out[i, b + 3] = source[i, b + 2] + factor * t2, source[i, b + 3] + factor * t3
                out[i, b + 4], out[i, b + 5] = source[i, b + 4] + factor * t4, source[i, b + 5] + factor * t5
                out[i, b + 6], out[i, b + 7] = source[i, b + 6] + factor * t6, source[i, b + 7] + factor * t7
            else:
                out[i, b], out[i, b + 1], out[i, b + 2], out[i, b + 3] = (factor * t0, factor * t1, factor * t2,
                                                                          factor * t3)
                out[i, b + 4], out[i, b + 5], out[i, b + 6], out[i, b + 7] = (factor * t4, factor * t5, factor * t6,
                                                                              factor * t7)
            b += 8
        while b + 4 <= members:
            t0, t1, t2, t3 = _four_member_sums(start, stop, row_column, row_w_k, source, b)
            v0, v1, v2, v3 = source[i, b], source[i, b + 1], source[i, b + 2], source[i, b + 3]
            if boundary:
                t0, heat0 = _boundary_lane(t0, v0, constant, c, radiates, ambient_fourth)
                t1, heat1 = _boundary_lane(t1, v1, constant, c, radiates, ambient_fourth)
                t2, heat2 = _boundary_lane(t2, v2, constant, c, radiates, ambient_fourth)
                t3, heat3 = _boundary_lane(t3, v3, constant, c, radiates, ambient_fourth)
                wall[b] += g * v0
                wall[b + 1] += g * v1
                wall[b + 2] += g * v2
                wall[b + 3] += g * v3
                convection[b] += h * v0
                convection[b + 1] += h * v1
                convection[b + 2] += h * v2
                convection[b + 3] += h * v3
                if radiates:
                    radiation[b] += heat0
                    radiation[b + 1] += heat1
                    radiation[b + 2] += heat2
                    radiation[b + 3] += heat3
            if add_source:
                out[i, b], out[i, b + 1] = v0 + factor * t0, v1 + factor * t1
                out[i, b + 2], out[i, b + 3] = v2 + factor * t2, v3 + factor * t3
            else:
                out[i, b], out[i, b + 1], out[i, b + 2], out[i, b + 3] = (factor * t0, factor * t1, factor * t2,
                                                                          factor * t3)
            b += 4
        while b < members:
            t0 = _one_member_sum(start, stop, row_column, row_w_k, source, b)
            v0 = source[i, b]
            if boundary:
                t0, heat0 = _boundary_lane(t0, v0, constant, c, radiates, ambient_fourth)
                wall[b] += g * v0
                convection[b] += h * v0
                if radiates:
                    radiation[b] += heat0
            out[i, b] = v0 + factor * t0 if add_source else factor * t0
            b += 1
    for b in range(members):
        sums[0, b] += wall[b]
        sums[1, b] += convection[b]
        sums[2, b] += radiation[b]


@_compile
def _wide_batch_rows(operator, source, scale, add_source, out, first, last, sums):
    """:func:`_heat_rows` for a wide batch (:data:`WIDE_BATCH_MEMBERS` members or more):
    the padded rows slot by slot with the members innermost, a loop the compiler turns
    into vector lanes across members, which beats the CSR rows' four scalar lanes once
    there are enough members to fill them (a 64-member paper bed: 430 against 600 µs a
    step). Each member's arithmetic is the same as the other paths', operation for
    operation (a padding slot adds an exact zero)."""
    neighbour_index, neighbour_w_k = operator.neighbour_index, operator.neighbour_w_k
    boundary_slot, boundary_coefficient = operator.boundary_slot, operator.boundary_coefficient
    inverse_capacity, scalars = operator.inverse_capacity, operator.scalars
    members = source.shape[1]
    ambient_fourth = scalars[AMBIENT_FOURTH]
    radiates = scalars[RADIATES] != 0.0
    wall = np.zeros(members)
    convection = np.zeros(members)
    radiation = np.zeros(members)
    total = np.empty(members)
    for i in range(first, last):
        _padded_sums(neighbour_index, neighbour_w_k, i, source, total)
        slot = boundary_slot[i]
        if slot != NO_BOUNDARY_SLOT:
            constant, g, h = boundary_coefficient[slot, 0], boundary_coefficient[slot, 1], boundary_coefficient[slot, 2]
            for b in range(members):
                value = source[i, b]
                total[b] += constant
                wall[b] += g * value
                convection[b] += h * value
            if radiates:
                c = boundary_coefficient[slot, 3]
                for b in range(members):
                    value = source[i, b]
                    square = value * value
                    heat = c * (ambient_fourth - square * square)
                    total[b] += heat
                    radiation[b] += heat
        factor = scale * inverse_capacity[i]
        if add_source:
            for b in range(members):
                out[i, b] = source[i, b] + factor * total[b]
        else:
            for b in range(members):
                out[i, b] = factor * total[b]
    for b in range(members):
        sums[0, b] += wall[b]
        sums[1, b] += convection[b]
        sums[2, b] += radiation[b]


@_compile
def _boundary_lane(total, value, constant, coefficient, radiates, ambient_fourth):
    """One member's row total with a boundary particle's constant g·T_w + hA·T_a and its
    radiation ζσA(T_a⁴ − T⁴) added, and that radiated heat (0 without radiation)."""
    total += constant
    heat = 0.0
    if radiates:
        square = value * value
        heat = coefficient * (ambient_fourth - square * square)
        total += heat
    return total, heat


@_compile
def _member_scaled_rows(operator, source, scale, add_source, out, first, last, sums, member_scale):
    """:func:`_heat_rows` for members whose conductivity scales differ: the rows hold −L
    alone, member b's sum over them is multiplied by ``member_scale[b]``, and a boundary
    particle's −(g_i + hA_i)·T_i, which M would hold in its diagonal, is added here."""
    boundary_slot, boundary_coefficient = operator.boundary_slot, operator.boundary_coefficient
    inverse_capacity, scalars = operator.inverse_capacity, operator.scalars
    members = source.shape[1]
    ambient_fourth = scalars[AMBIENT_FOURTH]
    radiates = scalars[RADIATES] != 0.0
    wall = np.zeros(members)
    convection = np.zeros(members)
    radiation = np.zeros(members)
    total = np.empty(members)
    row_start, row_column, row_w_k = operator.row_start, operator.row_column, operator.row_w_k
    neighbour_index, neighbour_w_k = operator.neighbour_index, operator.neighbour_w_k
    wide = members >= WIDE_BATCH_MEMBERS
    constant = g = h = c = leak = 0.0
    for i in range(first, last):
        slot = boundary_slot[i]
        boundary = slot != NO_BOUNDARY_SLOT
        if boundary:
            constant, g, h = boundary_coefficient[slot, 0], boundary_coefficient[slot, 1], boundary_coefficient[slot, 2]
            c = boundary_coefficient[slot, 3]
            leak = g + h
        factor = scale * inverse_capacity[i]
        lead = 0
        if not wide and members >= 8:  # the first eight members in locals, one vector lane each
            b, lead = 0, 8
            t0, t1, t2, t3, t4, t5, t6, t7 = _eight_member_sums(row_start[i], row_start[i + 1], row_column,
                                                                row_w_k, source, b)
            v0, v1, v2, v3 = source[i, b], source[i, b + 1], source[i, b + 2], source[i, b + 3]
            v4, v5, v6, v7 = source[i, b + 4], source[i, b + 5], source[i, b + 6], source[i, b + 7]
            if boundary:
                t0 = member_scale[b] * t0 + constant - leak * v0
                t1 = member_scale[b + 1] * t1 + constant - leak * v1
                t2 = member_scale[b + 2] * t2 + constant - leak * v2
                t3 = member_scale[b + 3] * t3 + constant - leak * v3
                t4 = member_scale[b + 4] * t4 + constant - leak * v4
                t5 = member_scale[b + 5] * t5 + constant - leak * v5
                t6 = member_scale[b + 6] * t6 + constant - leak * v6
                t7 = member_scale[b + 7] * t7 + constant - leak * v7
                wall[b] += g * v0
                wall[b + 1] += g * v1
                wall[b + 2] += g * v2
                wall[b + 3] += g * v3
                wall[b + 4] += g * v4
                wall[b + 5] += g * v5
                wall[b + 6] += g * v6
                wall[b + 7] += g * v7
                convection[b] += h * v0
                convection[b + 1] += h * v1
                convection[b + 2] += h * v2
                convection[b + 3] += h * v3
                convection[b + 4] += h * v4
                convection[b + 5] += h * v5
                convection[b + 6] += h * v6
                convection[b + 7] += h * v7
                if radiates:
                    square0 = v0 * v0
                    square1 = v1 * v1
                    square2 = v2 * v2
                    square3 = v3 * v3
                    square4 = v4 * v4
                    square5 = v5 * v5
                    square6 = v6 * v6
                    square7 = v7 * v7
                    heat0 = c * (ambient_fourth - square0 * square0)
                    heat1 = c * (ambient_fourth - square1 * square1)
                    heat2 = c * (ambient_fourth - square2 * square2)
                    heat3 = c * (ambient_fourth - square3 * square3)
                    heat4 = c * (ambient_fourth - square4 * square4)
                    heat5 = c * (ambient_fourth - square5 * square5)
                    heat6 = c * (ambient_fourth - square6 * square6)
                    heat7 = c * (ambient_fourth - square7 * square7)
                    t0 += heat0
                    t1 += heat1
                    t2 += heat2
                    t3 += heat3
                    t4 += heat4
                    t5 += heat5
                    t6 += heat6
                    t7 += heat7
                    radiation[b] += heat0
                    radiation[b + 1] += heat1
                    radiation[b + 2] += heat2
                    radiation[b + 3] += heat3
                    radiation[b + 4] += heat4
                    radiation[b + 5] += heat5
                    radiation[b + 6] += heat6
                    radiation[b + 7] += heat7
            else:
                t0 *= member_scale[b]
                t1 *= member_scale[b + 1]
                t2 *= member_scale[b + 2]
                t3 *= member_scale[b + 3]
                t4 *= member_scale[b + 4]
                t5 *= member_scale[b + 5]
                t6 *= member_scale[b + 6]
                t7 *= member_scale[b + 7]
            if add_source:
                out[i, b] = v0 + factor * t0
                out[i, b + 1] = v1 + factor * t1
                out[i, b + 2] = v2 + factor * t2
                out[i, b + 3] = v3 + factor * t3
                out[i, b + 4] = v4 + factor * t4
                out[i, b + 5] = v5 + factor * t5
                out[i, b + 6] = v6 + factor * t6
                out[i, b + 7] = v7 + factor * t7
            else:
                out[i, b] = factor * t0
                out[i, b + 1] = factor * t1
                out[i, b + 2] = factor * t2
                out[i, b + 3] = factor * t3
                out[i, b + 4] = factor * t4
                out[i, b + 5] = factor * t5
                out[i, b + 6] = factor * t6
                out[i, b + 7] = factor * t7
        if wide:  # the padded rows with the members innermost (see _wide_batch_rows)
            _padded_sums(neighbour_index, neighbour_w_k, i, source, total)
        elif lead < members:
            _row_sum(row_start[i], row_start[i + 1], row_column, row_w_k, source, total, lead)
        if boundary:
            for b in range(lead, members):
                value = source[i, b]
                total[b] = member_scale[b] * total[b] + constant - leak * value
                wall[b] += g * value
                convection[b] += h * value
            if radiates:
                for b in range(lead, members):
                    value = source[i, b]
                    square = value * value
                    heat = c * (ambient_fourth - square * square)
                    total[b] += heat
                    radiation[b] += heat
        else:
            for b in range(lead, members):
                total[b] *= member_scale[b]
        if add_source:
            for b in range(lead, members):
                out[i, b] = source[i, b] + factor * total[b]
        else:
            for b in range(lead, members):
                out[i, b] = factor * total[b]
    for b in range(members):
        sums[0, b] += wall[b]
        sums[1, b] += convection[b]
        sums[2, b] += radiation[b]


@njit(cache=True, nogil=True, parallel=True, fastmath={"contract"})
def _heat_rows_threaded(operator, source, scale, add_source, out, sums, member_conduction=None):
    """:func:`_heat_rows` over all rows in ``THREAD_BLOCKS`` blocks shared by the threads,
    each block summing into its own slice of the sums."""
    rows, members = source.shape
    partial = np.zeros((THREAD_BLOCKS, 3, members))
    for block in prange(THREAD_BLOCKS):
        first = rows * block // THREAD_BLOCKS
        last = rows * (block + 1) // THREAD_BLOCKS
        _heat_rows(operator, source, scale, add_source, out, first, last, partial[block], member_conduction)
    for block in range(THREAD_BLOCKS):
        for e in range(3):
            for b in range(members):
                sums[e, b] += partial[block, e, b]


@_compile
def _heat_pass(operator, laser_rows, laser_share, laser_power_w, source, scale, add_source, out, flows, book_scale,
               threaded, member_conduction=None):
    """out = [source +] scale·C⁻¹·q(source), q the whole heat rate (W), and book_scale ×
    each effect's heat flow added to ``flows``: the walls' T_w·Σg − Σg·T (convection
    likewise), the radiated heat, and the laser's, which a scatter over the lit
    particles adds last. ``threaded`` True shares the rows among numba's threads; None
    runs them on this one and leaves the threaded rows out of the compiled code (numba
    drops a branch on an argument's ``is None`` where the argument is None), so that a
    bed too small for threads never compiles them: 5–6 s of every signature's cold start.
    False works as None but compiles both."""
    rows, members = source.shape
    sums = np.zeros((3, members))
    if threaded is not None and threaded:
        _heat_rows_threaded(operator, source, scale, add_source, out, sums, member_conduction)
    else:
        _heat_rows(operator, source, scale, add_source, out, 0, rows, sums, member_conduction)
    scalars, inverse_capacity = operator.scalars, operator.inverse_capacity
    wall_total = scalars[WALL_K] * scalars[WALL_SUM]
    convection_total = scalars[AMBIENT_K] * scalars[CONVECTION_SUM]
    for b in range(members):
        flows[0, b] += book_scale * (wall_total - sums[0, b])
        flows[1, b] += book_scale * (convection_total - sums[1, b])
        flows[2, b] += book_scale * sums[2, b]
    for k in range(laser_share.shape[0]):
        row, member = laser_rows[0, k], laser_rows[1, k]
        heat = laser_share[k] * laser_power_w[member]
        out[row, member] += scale * inverse_capacity[row] * heat
        flows[3, member] += book_scale * heat


@_compile
def euler_advance(operator, member_conduction, laser_rows, laser_share, laser_power_w, temperature, duration_s,
                  max_step_s, safety, out, scratch, flows, threaded):
    """Forward Euler over ``duration_s`` in equal substeps of at most min(safety × bound,
    max_step_s), the bound re-evaluated every substep (as ``SubsteppedEuler``); a
    non-positive ``safety`` takes the whole duration as one step (``ExplicitEuler``,
    which checks the bound itself). ``temperature`` is left untouched; the result is
    written to ``out``. Returns the number of substeps."""
    remaining = duration_s
    source = temperature
    taken = 0
    while remaining > 0.0:
        if safety > 0.0:
            limit = min(safety * stability_limit_s(source, operator, member_conduction), max_step_s)
            usable = limit > 0.0 and math.isfinite(limit)  # not so for a non-finite state
            pieces = max(1, math.ceil(remaining / limit - 1e-12)) if usable else 1
        else:
            pieces = 1
        step = remaining / pieces
        target = out if taken % 2 == 0 else scratch
        _heat_pass(operator, laser_rows, laser_share, laser_power_w, source, step, True, target, flows, step, threaded,
                   member_conduction)
        source = target
        taken += 1
        remaining = 0.0 if pieces == 1 else remaining - step
    if taken % 2 == 0:
        out[:, :] = scratch
    return taken


@_compile
def euler_advance_spread(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                         radiation_index, stability_rates, scalars, row_start, row_column, row_w_k, member_conduction,
                         laser_rows, laser_share, laser_power_w, temperature, duration_s, max_step_s, safety, out,
                         scratch, flows, threaded):
    """:func:`euler_advance` with the :class:`HeatOperator`'s fields one by one: the form
    to call from Python. At every call from Python numba types each argument: an array
    on a fast path, a named tuple (any tuple) by serialising its fields' types, a cost
    the paper scene's advance would notice."""
    operator = HeatOperator(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            radiation_index, stability_rates, scalars, row_start, row_column, row_w_k)
    return euler_advance(operator, member_conduction, laser_rows, laser_share, laser_power_w, temperature, duration_s,
                         max_step_s, safety, out, scratch, flows, threaded)


@_compile
def rkl2_stage_count(ratio, minimum):
    """Fewest RKL2 stages s ≥ 2, and at least ``minimum``, stable for a step ``ratio`` times
    the forward-Euler limit: s(s + 1) − 2 ≥ 4·ratio (Meyer, Balsara & Aslam 2014, eq. 20)."""
    stages = math.ceil((math.sqrt(9.0 + 16.0 * max(ratio, 0.0)) - 1.0) / 2.0 - 1e-12)
    return max(2, stages, minimum)


@_compile
def _axpy(out, x, a, y):
    """out = x + a·y over whole (contiguous) arrays, as one flat loop."""
    flat_out, flat_x, flat_y = out.reshape(-1), x.reshape(-1), y.reshape(-1)
    for k in range(flat_out.shape[0]):
        flat_out[k] = flat_x[k] + a * flat_y[k]


@_compile
def _combine_stage(following, current, previous, base, rate0, mu, nu, rest, mu_tilde, gamma_tilde):
    """following = μ·current + ν·previous + (1−μ−ν)·base + μ̃Δt·following + γ̃Δt·rate0,
    with one set of coefficients for every member, as one flat loop."""
    out, now, before, start, first = (following.reshape(-1), current.reshape(-1), previous.reshape(-1),
                                      base.reshape(-1), rate0.reshape(-1))
    for k in range(out.shape[0]):
        out[k] = mu * now[k] + nu * before[k] + rest * start[k] + mu_tilde * out[k] + gamma_tilde * first[k]


# ---------------------------------------------------------------------- RKL2 step control
SPREAD_SCALE_K = 100.0
"""Temperature span, K, up to which a tolerance is held as given: a member whose hottest
particle is ΔT above the coldest temperature the bed exchanges heat with (for the envs,
the preheat) is held to tolerance × max(1, ΔT / SPREAD_SCALE_K), a relative tolerance
of tolerance per 100 K. The presets' documented bounds scale the same way with an
episode's temperature rise (docs/accuracy.md)."""

LINEAR_ERROR_PER_K = 0.03
"""RKL2's error at the end of a step that starts a transient (a source switched on or
off), per kelvin of the step's predicted change h·max|C⁻¹q|, at a step of r = h / (safety
× bound) forward-Euler bounds: taken as LINEAR_ERROR_PER_K·r·min(r, 1). Measured on the
paper's bed, 1 W switched on for one step, against the exponential reference: 0.019 at
r = 0.84 (0.27 K after 1 ms, the lit particle predicted to gain 14.6 K), 0.0041 at 0.42,
0.00086 at 0.21 (second order below the bound); 0.018 at 1.26, 0.035 at 2.5 and 0.047 at
4.2 above it (these per kelvin of the step's largest rise, close to its predicted change
at such steps). The model lies above every measured point."""

RADIATION_SHARE = 0.15
"""Share of an RKL2 step's tolerance given to radiation's curvature
(:func:`linearisation_error_k`, which bounds the error of a tangent to T⁴ and so
overstates RKL2's, whose stages take T⁴ itself). With it the closest cell of the
hard-case grid (tests/test_error_control.py) is "balanced" at 0.79 of its scaled bound
(ScanTrack, 50 ms steps, 100 W)."""

STIFFNESS_GROWTH = 2.0
"""A step's predicted stiffness at its end may be at most this multiple of the stiffness
at its start (dimensionless): radiation's 4ζσA·T³ grows with the heating, and a step
over which it would more than double is cut, so that its stages, counted at the end's
stiffness, stay few and the prediction of the end stays close."""

MAX_HALVINGS = 60
"""Halvings a step may take before the controller accepts it anyway (a step of 2⁻⁶⁰ of
the interval passes every test for any finite state; only a non-finite one gets here)."""

MAX_ROUNDS = 1_000_000
"""Pieces one call may take per member; past them the rest is one piece. A guard for
states the criteria cannot tame (non-finite ones), which the finiteness check after
every step then reports."""


@_compile
def rkl2_piece_passes(step_s, rate_abs_k_s, hottest_k, spread_k, end_stiffness_per_s, start_stiffness_per_s,
                      radiative_rate_max, safety, tolerance_k):
    """Whether one RKL2 step of ``step_s`` may be taken from a state whose heat rates
    C⁻¹q are at most ``rate_abs_k_s`` in size, whose hottest radiating particle is at
    ``hottest_k``, ``spread_k`` above the coldest boundary temperature
    (:func:`coldest_boundary_k`);
    ``end_stiffness_per_s`` bounds 1/bound at the step's predicted end (from above),
    ``start_stiffness_per_s`` the start's (from below). Three tests:

    - the stiffness may at most double (``STIFFNESS_GROWTH``);
    - the linear error, LINEAR_ERROR_PER_K·r·min(r, 1) × the predicted change
      h·rate_abs, within the tolerance;
    - radiation's curvature (:func:`linearisation_error_k`) within RADIATION_SHARE × the
      tolerance.

    The tolerance is ``tolerance_k`` × max(1, spread / SPREAD_SCALE_K); at infinity only
    the first test applies (an RKL2 without error control still keeps its prediction of
    the stiffness close)."""
    if not end_stiffness_per_s <= STIFFNESS_GROWTH * start_stiffness_per_s:
        return False
    if tolerance_k == math.inf:
        return True
    tolerance = tolerance_k * max(1.0, spread_k / SPREAD_SCALE_K)
    change = step_s * rate_abs_k_s
    ratio = step_s * end_stiffness_per_s / safety
    if LINEAR_ERROR_PER_K * ratio * min(ratio, 1.0) * change > tolerance:
        return False
    return linearisation_error_k(step_s, rate_abs_k_s, hottest_k, radiative_rate_max) <= RADIATION_SHARE * tolerance


@_compile
def linearisation_error_k(step_s, rate_abs_k_s, hottest_k, radiative_rate_max):
    """A bound on the temperature error radiation's curvature makes over a step, K, for a
    scheme that takes T⁴ by its tangent at the step's start. No particle's temperature
    moves by more than δ(s) = s·rate_abs within the step (the rates obey a maximum
    principle), and T⁴ departs from its tangent by (T + δ)⁴ − T⁴ − 4T³δ ≤ 6T²δ² + 4Tδ³ + δ⁴
    (whichever the sign of δ; T the hottest radiating temperature), so at the largest
    ζσA/C the integral over the step is at most h·max(ζσA/C)·d²(2T² + T·d + d²/5), d =
    h·rate_abs: a bound on the part of RKL2's error that radiation's nonlinearity adds
    (the exponential scheme takes the same integral particle by particle, see
    :class:`~sls_env.dem.integrators.Exponential`)."""
    change = step_s * rate_abs_k_s
    return step_s * radiative_rate_max * change * change * (2.0 * hottest_k * hottest_k + hottest_k * change
                                                              + 0.2 * change * change)


@_compile
def rkl2_piece_s(step_s, rate_abs_k_s, rate_rise_k_s, hottest_k, spread_k, start_stiffness_per_s,
                 radiative_rate_max, safety, tolerance_k):
    """The longest of step/2, step/4, … that :func:`rkl2_piece_passes` accepts, for a
    step that failed whole. The stiffness at the piece's end is bounded by the start's
    plus 4·max(ζσA/C)·(T_end³ − T³), the most radiation can add (every other term is
    fixed)."""
    cube = hottest_k * hottest_k * hottest_k
    piece = step_s
    for _ in range(MAX_HALVINGS):
        piece *= 0.5
        end = hottest_k + piece * rate_rise_k_s
        stiffness = start_stiffness_per_s + 4.0 * radiative_rate_max * (end * end * end - cube)
        if rkl2_piece_passes(piece, rate_abs_k_s, hottest_k, spread_k, stiffness, start_stiffness_per_s,
                             radiative_rate_max, safety, tolerance_k):
            return piece
    return piece


@njit(cache=True, nogil=True, fastmath=True)
def member_extremes(values, out):
    """Per member, into ``out`` ``(2, B)``: the largest and the smallest entry of its
    column. Exact in any order, so ``fastmath`` may vectorise it; a single member's
    column is read four entries at a time into independent maxima and minima (faster
    than one chain of ``max``, which waits for each comparison before the next). For a
    non-finite column it may return anything, so a caller about to act on it checks the
    column with :func:`column_finite` first."""
    rows, members = values.shape
    if members == 1:
        high0 = high1 = high2 = high3 = -math.inf
        low0 = low1 = low2 = low3 = math.inf
        i = 0
        while i + 4 <= rows:
            v0, v1, v2, v3 = values[i, 0], values[i + 1, 0], values[i + 2, 0], values[i + 3, 0]
            high0 = v0 if v0 > high0 else high0
            high1 = v1 if v1 > high1 else high1
            high2 = v2 if v2 > high2 else high2
            high3 = v3 if v3 > high3 else high3
            low0 = v0 if v0 < low0 else low0
            low1 = v1 if v1 < low1 else low1
            low2 = v2 if v2 < low2 else low2
            low3 = v3 if v3 < low3 else low3
            i += 4
        while i < rows:
            value = values[i, 0]
            high0 = value if value > high0 else high0
            low0 = value if value < low0 else low0
            i += 1
        out[0, 0] = max(max(high0, high1), max(high2, high3))
        out[1, 0] = min(min(low0, low1), min(low2, low3))
        return
    # four members at a time, their extremes in locals as in :func:`member_hottest_k`
    b = 0
    while b + 4 <= members:
        high0 = high1 = high2 = high3 = -math.inf
        low0 = low1 = low2 = low3 = math.inf
        for i in range(rows):
            v0, v1, v2, v3 = values[i, b], values[i, b + 1], values[i, b + 2], values[i, b + 3]
            high0 = v0 if v0 > high0 else high0
            high1 = v1 if v1 > high1 else high1
            high2 = v2 if v2 > high2 else high2
            high3 = v3 if v3 > high3 else high3
            low0 = v0 if v0 < low0 else low0
            low1 = v1 if v1 < low1 else low1
            low2 = v2 if v2 < low2 else low2
            low3 = v3 if v3 < low3 else low3
        out[0, b], out[0, b + 1], out[0, b + 2], out[0, b + 3] = high0, high1, high2, high3
        out[1, b], out[1, b + 1], out[1, b + 2], out[1, b + 3] = low0, low1, low2, low3
        b += 4
    while b < members:
        high0, low0 = -math.inf, math.inf
        for i in range(rows):
            value = values[i, b]
            high0 = value if value > high0 else high0
            low0 = value if value < low0 else low0
        out[0, b], out[1, b] = high0, low0
        b += 1


@_compile
def coldest_boundary_k(scalars):
    """The coldest temperature the bed exchanges heat with (walls, chamber), K, or NaN for
    a bed that exchanges none: how far its hottest particle is above it is the span a
    step's tolerance scales with."""
    coldest = math.inf
    if scalars[WALL_SUM] > 0.0:
        coldest = scalars[WALL_K]
    if scalars[CONVECTION_SUM] > 0.0 or scalars[RADIATES] != 0.0:
        coldest = min(coldest, scalars[AMBIENT_K])
    return coldest if coldest < math.inf else math.nan


@njit(cache=True, nogil=True)
def column_finite(values, column):
    """Whether every entry of one column of a 2-D array is finite (x·0 is 0 for a finite
    x and NaN otherwise; compiled without fastmath, so the test is kept)."""
    total = 0.0
    for i in range(values.shape[0]):
        total += values[i, column] * 0.0
    return math.isfinite(total)


@_compile
def _stiffness(limit_s):
    """1 / bound, 1/s; infinite for a bound that is not positive (a non-finite state's,
    which compiled code would otherwise stop on with a division by zero)."""
    return 1.0 / limit_s if limit_s > 0.0 else math.inf


@_compile
def rkl2_advance(operator, member_conduction, laser_rows, laser_share, laser_power_w, temperature, count, step_s,
                 safety, minimum_stages, tolerance_k, out, work, flows, threaded):
    """``count`` RKL2 steps of ``step_s`` (Meyer, Balsara & Aslam 2014, eqs. 16–20), each
    member cutting each step into the pieces its own state needs: the recursion of
    :class:`RKL2`. Returns ``(passes, rounds)``.

    A round starts with the heat rate at every member's state (the first stage's pass).
    Each member then tries its whole remaining step; if :func:`rkl2_piece_passes` refuses
    it, it takes the piece :func:`rkl2_piece_s` finds. Its stages are the fewest stable at
    the piece's predicted end: no particle can end hotter than its hottest start plus the
    piece times the largest upward rate (the rate obeys a maximum principle of its own,
    dR/dt = C⁻¹J·R with J's off-diagonal entries ≥ 0 and rows summing to ≤ 0), so the
    bound there covers the whole piece. A member that has finished its steps is carried
    through the round unchanged (coefficients 1, 0, 0, 0, 0, exact in floating point), as
    is one whose stages are done. The members share every heat-rate pass (as many as the
    most any member needs). The per-effect heat follows the same affine recursion, so the
    ledger stays exact. ``temperature`` is left untouched; the result is written to
    ``out``; ``work`` ``(5, N, B)`` is scratch, kept by the caller so that a step
    allocates no stage buffers."""
    rows, members = temperature.shape
    effects = flows.shape[0]
    stage_flows = np.empty((4, effects, members))
    # rounds start from ``temperature`` itself (read only); stages rotate through three
    # buffers, and a later round starts from a copy of the last stage
    base, rate0 = temperature, work[4]
    flows0, previous_book, current_book, following_book = stage_flows[0], stage_flows[1], stage_flows[2], stage_flows[3]
    per_member = np.empty((15, members))  # one allocation for the per-member numbers
    limits, w1, mu, nu, rest, mu_tilde, gamma_tilde, piece, left_s, hottest = per_member[:10]
    extremes = per_member[10:12]
    rate_high, rate_low = extremes
    rate_abs, rate_rise, span = per_member[12:]
    counts = np.empty((2, members), dtype=np.int64)
    stages, steps_left = counts
    steps_left[:] = count
    left_s[:] = step_s  # what is left of each member's current step
    scalars = operator.scalars
    radiative_rate_max = scalars[RADIATIVE_RATE_MAX]
    coldest = coldest_boundary_k(scalars)
    passes = 0
    rounds = 0
    while True:
        current, following, spare = work[1], work[2], work[3]
        flows0[:, :] = 0.0
        _heat_pass(operator, laser_rows, laser_share, laser_power_w, base, 1.0, False, rate0, flows0, 1.0, threaded,
                   member_conduction)
        member_extremes(rate0, extremes)
        for b in range(members):
            rate_abs[b] = max(rate_high[b], -rate_low[b])
            rate_rise[b] = max(rate_high[b], 0.0)
        if scalars[RADIATES] != 0.0:
            member_hottest_k(base, operator, hottest)
        else:
            member_extremes(base, extremes)
            for b in range(members):  # element by element: a slice copy compiles its shape check's message
                hottest[b] = rate_high[b]  # the hottest particle (the extremes now hold T)
        for b in range(members):
            span[b] = hottest[b] - coldest if coldest == coldest else 0.0
        # first try: every member's whole remaining step, its stiffness at the predicted end
        for b in range(members):
            piece[b] = left_s[b] if steps_left[b] > 0 else 0.0
            mu[b] = hottest[b] + piece[b] * rate_rise[b]  # the predicted end, K (scratch)
        member_limits_at_s(mu, operator, limits, member_conduction)
        cut = False
        for b in range(members):
            if steps_left[b] == 0 or rounds >= MAX_ROUNDS:
                continue
            end_stiffness = _stiffness(limits[b])
            rise = mu[b] * mu[b] * mu[b] - hottest[b] * hottest[b] * hottest[b]
            start_floor = end_stiffness - 4.0 * radiative_rate_max * rise
            if not rkl2_piece_passes(piece[b], rate_abs[b], hottest[b], span[b], end_stiffness,
                                     start_floor, radiative_rate_max, safety, tolerance_k):
                # a non-finite state is not cut (no cut would tame it): the finiteness
                # check after the step reports it
                if column_finite(rate0, b) and column_finite(base, b):
                    piece[b] = -1.0  # to be cut below
                    cut = True
        if cut:
            member_limits_at_s(hottest, operator, limits, member_conduction)
            for b in range(members):
                if piece[b] < 0.0:
                    piece[b] = rkl2_piece_s(left_s[b], rate_abs[b], rate_rise[b], hottest[b], span[b],
                                            _stiffness(limits[b]), radiative_rate_max, safety, tolerance_k)
                mu[b] = hottest[b] + piece[b] * rate_rise[b]
            member_limits_at_s(mu, operator, limits, member_conduction)
        most = 2
        last = True
        for b in range(members):
            if steps_left[b] == 0:
                stages[b] = 1  # carried through the whole round
                w1[b] = 0.0
                continue
            if piece[b] != left_s[b] or steps_left[b] > 1:
                last = False
            limit = safety * limits[b]
            # a non-finite state has no positive finite bound: take the fewest stages and
            # let the finiteness check that follows every step report it
            usable = limit > 0.0 and math.isfinite(limit)
            stages[b] = rkl2_stage_count(piece[b] / limit, minimum_stages) if usable else max(2, minimum_stages)
            w1[b] = 4.0 / (stages[b] * stages[b] + stages[b] - 2.0)
            most = max(most, stages[b])
        passes += most
        rounds += 1
        for b in range(members):
            mu_tilde[b] = w1[b] / 3.0 * piece[b]  # μ̃₁·Δt
        # every member takes the same stages and piece: scalar coefficients
        uniform = stages.min() == most and piece.min() == piece.max()
        previous = base  # Y₀, never written: the first rotation swaps in the spare buffer
        if uniform:
            _axpy(current, base, mu_tilde[0], rate0)
        else:
            for i in range(rows):
                for b in range(members):
                    current[i, b] = base[i, b] + mu_tilde[b] * rate0[i, b]
        previous_book[:, :] = 0.0
        for e in range(effects):
            for b in range(members):
                current_book[e, b] = mu_tilde[b] * flows0[e, b]
        b_before, b_last = 1.0 / 3.0, 1.0 / 3.0  # b_{j-2}, b_{j-1}
        for j in range(2, most + 1):
            b_j = 1.0 / 3.0 if j == 2 else (j * j + j - 2.0) / (2.0 * j * (j + 1.0))
            mu_j = (2.0 * j - 1.0) / j * b_j / b_last
            nu_j = -(j - 1.0) / j * b_j / b_before
            for b in range(members):
                if j <= stages[b]:
                    mu[b], nu[b], rest[b] = mu_j, nu_j, 1.0 - mu_j - nu_j
                    mu_tilde[b] = mu_j * w1[b] * piece[b]  # μ̃_j·Δt
                    gamma_tilde[b] = -(1.0 - b_last) * mu_j * w1[b] * piece[b]  # γ̃_j·Δt
                else:
                    mu[b], nu[b], rest[b], mu_tilde[b], gamma_tilde[b] = 1.0, 0.0, 0.0, 0.0, 0.0
            # ``following`` first holds C⁻¹q(current), then the combination, in place; the
            # last stage of the last round is written straight into ``out``
            if last and j == most:
                following = out
            following_book[:, :] = 0.0
            _heat_pass(operator, laser_rows, laser_share, laser_power_w, current, 1.0, False, following, following_book,
                       1.0, threaded, member_conduction)
            if uniform:
                _combine_stage(following, current, previous, base, rate0,
                               mu[0], nu[0], rest[0], mu_tilde[0], gamma_tilde[0])
            else:
                for i in range(rows):
                    for b in range(members):
                        following[i, b] = (mu[b] * current[i, b] + nu[b] * previous[i, b] + rest[b] * base[i, b]
                                           + mu_tilde[b] * following[i, b] + gamma_tilde[b] * rate0[i, b])
            for e in range(effects):
                for b in range(members):
                    following_book[e, b] = (mu[b] * current_book[e, b] + nu[b] * previous_book[e, b]
                                            + mu_tilde[b] * following_book[e, b] + gamma_tilde[b] * flows0[e, b])
            previous, current, following = current, following, (spare if j == 2 else previous)
            previous_book, current_book, following_book = current_book, following_book, previous_book
            b_before, b_last = b_last, b_j
        for e in range(effects):
            for b in range(members):
                flows[e, b] += current_book[e, b]
        for b in range(members):
            if steps_left[b] == 0:
                continue
            if piece[b] == left_s[b]:
                steps_left[b] -= 1
                left_s[b] = step_s
            else:
                left_s[b] -= piece[b]
        if last:
            break
        base = work[0]
        for i in range(rows):
            for b in range(members):
                base[i, b] = current[i, b]
    return passes, rounds


@_compile
def rkl2_advance_spread(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                        radiation_index, stability_rates, scalars, row_start, row_column, row_w_k, member_conduction,
                        laser_rows, laser_share, laser_power_w, temperature, count, step_s, safety, minimum_stages,
                        tolerance_k, out, work, flows, threaded):
    """:func:`rkl2_advance` with the :class:`HeatOperator`'s fields one by one, the form
    to call from Python (see :func:`euler_advance_spread`)."""
    operator = HeatOperator(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            radiation_index, stability_rates, scalars, row_start, row_column, row_w_k)
    return rkl2_advance(operator, member_conduction, laser_rows, laser_share, laser_power_w, temperature, count, step_s,
                        safety, minimum_stages, tolerance_k, out, work, flows, threaded)


@njit(cache=True, nogil=True)
def all_finite(values):
    """Whether every entry of a 2-D array is finite: x·0 is 0 for a finite x and NaN
    otherwise, so the sum of those (in eight lanes, to vectorise) says it in one pass."""
    flat = values.copy().reshape(-1) if not values.flags.c_contiguous else values.reshape(-1)
    lanes = np.zeros(8)
    for k in range(flat.shape[0]):
        lanes[k & 7] += flat[k] * 0.0
    return math.isfinite(lanes.sum())

