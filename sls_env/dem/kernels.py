"""Compiled (numba) kernels for the explicit temperature schemes of a static bed.

The numpy evaluation of a heat rate makes a dozen passes over the ``(N, B)`` array,
each with its own call overhead: on the paper's 1200 particles the overhead is most of
the cost, and on a 10⁶-particle bed the extra passes are. Here one heat-rate
evaluation is one pass over the rows (conduction, walls, convection and radiation of
each particle together) plus a scatter of the few laser-lit particles, and a whole
forward-Euler advance or RKL2 step is one call. The kernels compute what
:class:`~sls_env.dem.heat.HeatModel` computes, to round-off, and book the same heat per
effect. ``sls-bench`` prints their speed-up over the numpy path, measured in the same run.

The model reaches the kernels as the arrays of :meth:`HeatModel.kernel_arguments`:

- ``neighbour_index``, ``neighbour_w_k``: M in equal-width rows (ELL) stored slot by
  slot, ``(W, N)``;
- ``inverse_capacity``: 1/C_i, 1/(J/K);
- ``boundary_slot``: for each particle its row in ``boundary_coefficient``, or
  ``NO_BOUNDARY_SLOT`` (indices are unsigned: numba then skips its negative-index test);
- ``boundary_coefficient``: ``(K, 4)``, per boundary particle g_i·T_w + hA_i·T_a (W),
  g_i (W/K), h·A_i (W/K) and ζσA_i (W/K⁴), side by side so that one cache line holds them;
- ``radiation_index``, ``stability_rates``: the radiating particles and, for the
  stability bound, their (D_i/C_i, 4ζσA_i/C_i) in 1/s and 1/(s·K³);
- ``scalars``: see ``SCALAR_NAMES``;
- ``member_conduction``: None while every member's contact conductances are those in
  M (all members at one conductivity scale: M is assembled at it). When the members'
  scales differ, ``(2, B)``: each member's scale s_b and its stability bound apart from
  the radiating particles (1/s); M's rows then hold the conduction operator −L alone,
  the kernels scale it per member and subtract the walls' and convection's
  T-proportional parts (g_i + hA_i)·T_i themselves, and ``stability_rates`` is
  ``(3, K)``: (Σ_j G_ij/C_i, (g_i + hA_i)/C_i, 4ζσA_i/C_i).

Per-effect heat is added to ``flows``, ``(4, B)`` in J, in the row order of
:data:`~sls_env.dem.energy.FLOW_EFFECTS`: the energy ledger's own array.

The compiled code is cached in ``__pycache__``. numba checks a cached function against
its own file only, not against the files of the functions it calls: after editing this
module, delete the caches if a kernel in another module that calls one of these
misbehaves.
"""

import math

import numpy as np
from numba import njit, prange

NO_BOUNDARY_SLOT = np.uint32(np.iinfo(np.uint32).max)
"""``boundary_slot`` of a particle with no boundary term (as in :mod:`sls_env.dem.heat`)."""

SCALAR_NAMES = ("wall_temperature_k", "ambient_temperature_k", "ambient_fourth_k4",
                "linear_limit_s", "off_surface_limit_s", "radiates", "wall_sum_w_k", "convection_sum_w_k")
"""The entries of the ``scalars`` array, in order (``radiates`` is 1.0 or 0.0; the sums
are Σg and Σ hA over the bed)."""

(WALL_K, AMBIENT_K, AMBIENT_FOURTH, LINEAR_LIMIT, OFF_SURFACE_LIMIT, RADIATES,
 WALL_SUM, CONVECTION_SUM) = range(len(SCALAR_NAMES))

_compile = njit(cache=True, nogil=True, fastmath={"contract"})
"""Kernels compile with fused multiply-adds allowed (one rounding instead of two; the
paper scene's pass: 7.3 µs against 7.7 µs) and nothing else of fastmath: no assumption
of finite values, no reassociation. The exception is the stability bound, a maximum (exact
in any order) compiled with full fastmath: for a non-finite state it may return any
value, which the callers' test for a positive finite bound and the finiteness check that
follows every step make harmless."""

THREAD_BLOCKS = 16
"""Row blocks a threaded pass is cut into (a few per thread, so that a slow thread
does not hold up the rest)."""

THREADED_MIN_ROWS = 16384
"""Particles from which a pass is shared among threads. Measured on two cores: a
10⁵-particle bed's pass 0.39 ms threaded against 0.62 ms, 10⁶ particles 7.1 against
11.2 ms; the paper's 1200 particles gain nothing at any batch size (a 64-member RKL2
step: 0.61 ms threaded, 0.54 ms not)."""


@njit(cache=True, nogil=True, fastmath=True)
def member_stability_limits_s(temperature, radiation_index, stability_rates, scalars, limits, member_conduction=None):
    """The forward-Euler bound of :meth:`HeatModel.member_stability_limits_s` for each
    batch member, into ``limits`` ``(B,)``: T³ at the member's hottest radiating particle
    (or the ambient) bounds its every particle's radiative stiffness. Taken as
    1 / max_i (D_i + 4ζσA_i T³) / C_i, a maximum of products (exact in any order, so
    ``fastmath`` may vectorise it). Running maxima are kept per member, and in eight
    lanes for a single one: one would chain every comparison through the last."""
    if member_conduction is not None:
        _member_scaled_limits_s(temperature, radiation_index, stability_rates, scalars, limits, member_conduction)
        return
    members = temperature.shape[1]
    if scalars[RADIATES] == 0.0:
        limits[:] = scalars[LINEAR_LIMIT]
        return
    lanes = 8 if members == 1 else members
    hottest = np.full(lanes, scalars[AMBIENT_FOURTH] ** 0.25)
    fastest = np.zeros(lanes)
    if members == 1:
        for k in range(radiation_index.shape[0]):
            lane = k & 7
            hottest[lane] = max(hottest[lane], temperature[radiation_index[k], 0])
        hottest[:] = hottest.max()
        cube = hottest[0] * hottest[0] * hottest[0]
        for k in range(stability_rates.shape[1]):
            lane = k & 7
            fastest[lane] = max(fastest[lane], stability_rates[0, k] + stability_rates[1, k] * cube)
        fastest[:] = fastest.max()
    else:
        for k in range(radiation_index.shape[0]):
            row = radiation_index[k]
            for b in range(members):
                hottest[b] = max(hottest[b], temperature[row, b])
        cube = hottest * hottest * hottest
        for k in range(stability_rates.shape[1]):  # members innermost: independent maxima
            rate, four_rate = stability_rates[0, k], stability_rates[1, k]
            for b in range(members):
                fastest[b] = max(fastest[b], rate + four_rate * cube[b])
    limit = scalars[OFF_SURFACE_LIMIT]
    for b in range(members):
        limits[b] = min(1.0 / fastest[b], limit) if fastest[b] > 0.0 else limit


@njit(cache=True, nogil=True, fastmath=True)
def _member_scaled_limits_s(temperature, radiation_index, stability_rates, scalars, limits, member_conduction):
    """:func:`member_stability_limits_s` of members whose conductivity scales differ:
    member b's diagonal on the radiating particles is s_b·Σ_j G_ij + g_i + hA_i, and
    its bound elsewhere is its own (``member_conduction[1]``)."""
    members = temperature.shape[1]
    if scalars[RADIATES] == 0.0:
        for b in range(members):
            limits[b] = member_conduction[1, b]
        return
    hottest = np.full(members, scalars[AMBIENT_FOURTH] ** 0.25)
    fastest = np.zeros(members)
    for k in range(radiation_index.shape[0]):
        row = radiation_index[k]
        for b in range(members):
            hottest[b] = max(hottest[b], temperature[row, b])
    cube = hottest * hottest * hottest
    scale = member_conduction[0]
    for k in range(stability_rates.shape[1]):
        conduction, leak, four_rate = stability_rates[0, k], stability_rates[1, k], stability_rates[2, k]
        for b in range(members):
            fastest[b] = max(fastest[b], scale[b] * conduction + leak + four_rate * cube[b])
    for b in range(members):
        limit = member_conduction[1, b]
        limits[b] = min(1.0 / fastest[b], limit) if fastest[b] > 0.0 else limit


@_compile
def stability_limit_s(temperature, radiation_index, stability_rates, scalars, member_conduction=None):
    """The bound of the whole batch, :meth:`HeatModel.stability_limit_s`: the smallest
    member's (the bound falls as the hottest temperature rises, so this is the bound at
    the batch's hottest particle)."""
    limits = np.empty(temperature.shape[1])
    member_stability_limits_s(temperature, radiation_index, stability_rates, scalars, limits, member_conduction)
    return limits.min()


@_compile
def _heat_rows(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
               source, scale, add_source, out, first, last, sums, member_conduction=None):
    """Rows ``first:last`` of out = [source +] scale·C⁻¹·(heat rate at ``source`` without
    the laser), and the sums Σg·T, ΣhA·T and the radiated heat over those rows added to
    ``sums`` ``(3, B)``.

    Rows of equal width keep the inner loop free of data-dependent exits (they cost more
    than the padding). Walls and convection add only their constant g·T_w + hA·T_a here,
    their T-proportional parts being in M's diagonal. A bed without radiation has
    ``radiates`` 0 and never forms T⁴. Sums are kept in locals: summing into ``sums``
    would chain every term through a store and a reload. Members with distinct
    conductivity scales (``member_conduction`` given) take :func:`_member_scaled_rows`;
    without it numba compiles this function with that branch removed."""
    if member_conduction is not None:
        _member_scaled_rows(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            scalars, source, scale, add_source, out, first, last, sums, member_conduction[0])
        return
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
    wall = np.zeros(members)
    convection = np.zeros(members)
    radiation = np.zeros(members)
    total = np.empty(members)
    for i in range(first, last):
        j = neighbour_index[0, i]
        weight = neighbour_w_k[0, i]
        for b in range(members):
            total[b] = weight * source[j, b]
        for k in range(1, width):
            j = neighbour_index[k, i]
            weight = neighbour_w_k[k, i]
            for b in range(members):
                total[b] += weight * source[j, b]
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
def _member_scaled_rows(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                        scalars, source, scale, add_source, out, first, last, sums, member_scale):
    """:func:`_heat_rows` for members whose conductivity scales differ: the rows hold −L
    alone, member b's sum over them is multiplied by ``member_scale[b]``, and a boundary
    particle's −(g_i + hA_i)·T_i, which M would hold in its diagonal, is added here."""
    members = source.shape[1]
    width = neighbour_index.shape[0]
    ambient_fourth = scalars[AMBIENT_FOURTH]
    radiates = scalars[RADIATES] != 0.0
    wall = np.zeros(members)
    convection = np.zeros(members)
    radiation = np.zeros(members)
    total = np.empty(members)
    for i in range(first, last):
        j = neighbour_index[0, i]
        weight = neighbour_w_k[0, i]
        for b in range(members):
            total[b] = weight * source[j, b]
        for k in range(1, width):
            j = neighbour_index[k, i]
            weight = neighbour_w_k[k, i]
            for b in range(members):
                total[b] += weight * source[j, b]
        slot = boundary_slot[i]
        if slot != NO_BOUNDARY_SLOT:
            constant, g, h = boundary_coefficient[slot, 0], boundary_coefficient[slot, 1], boundary_coefficient[slot, 2]
            leak = g + h
            for b in range(members):
                value = source[i, b]
                total[b] = member_scale[b] * total[b] + constant - leak * value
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
        else:
            for b in range(members):
                total[b] *= member_scale[b]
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


@njit(cache=True, nogil=True, parallel=True, fastmath={"contract"})
def _heat_rows_threaded(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                        scalars, source, scale, add_source, out, sums, member_conduction=None):
    """:func:`_heat_rows` over all rows in ``THREAD_BLOCKS`` blocks shared by the threads,
    each block summing into its own slice of the sums."""
    rows, members = source.shape
    partial = np.zeros((THREAD_BLOCKS, 3, members))
    for block in prange(THREAD_BLOCKS):
        first = rows * block // THREAD_BLOCKS
        last = rows * (block + 1) // THREAD_BLOCKS
        _heat_rows(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
                   source, scale, add_source, out, first, last, partial[block], member_conduction)
    for block in range(THREAD_BLOCKS):
        for e in range(3):
            for b in range(members):
                sums[e, b] += partial[block, e, b]


@_compile
def _heat_pass(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
               laser_rows, laser_share, laser_power_w, source, scale, add_source, out, flows, book_scale, threaded,
               member_conduction=None):
    """out = [source +] scale·C⁻¹·q(source), q the whole heat rate (W), and book_scale ×
    each effect's heat flow added to ``flows``: the walls' T_w·Σg − Σg·T (convection
    likewise), the radiated heat, and the laser's, which a scatter over the lit
    particles adds last. ``threaded`` shares the rows among numba's threads."""
    rows, members = source.shape
    sums = np.zeros((3, members))
    if threaded:
        _heat_rows_threaded(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            scalars, source, scale, add_source, out, sums, member_conduction)
    else:
        _heat_rows(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
                   source, scale, add_source, out, 0, rows, sums, member_conduction)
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
def euler_advance(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                  radiation_index, stability_rates, scalars, member_conduction, laser_rows, laser_share,
                  laser_power_w, temperature, duration_s, max_step_s, safety, out, scratch, flows, threaded):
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
            limit = min(safety * stability_limit_s(source, radiation_index, stability_rates, scalars,
                                                   member_conduction), max_step_s)
            usable = limit > 0.0 and math.isfinite(limit)  # not so for a non-finite state
            pieces = max(1, math.ceil(remaining / limit - 1e-12)) if usable else 1
        else:
            pieces = 1
        step = remaining / pieces
        target = out if taken % 2 == 0 else scratch
        _heat_pass(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
                   laser_rows, laser_share, laser_power_w, source, step, True, target, flows, step, threaded,
                   member_conduction)
        source = target
        taken += 1
        remaining = 0.0 if pieces == 1 else remaining - step
    if taken % 2 == 0:
        out[:, :] = scratch
    return taken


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


@_compile
def rkl2_advance(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                 radiation_index, stability_rates, scalars, member_conduction, laser_rows, laser_share,
                 laser_power_w, temperature, count, step_s, safety, minimum_stages, out, work, flows, threaded):
    """``count`` RKL2 steps of ``step_s`` (Meyer, Balsara & Aslam 2014, eqs. 16–20): the
    recursion of :class:`RKL2`, each member with the fewest stages its own stability
    bound needs. The members share every heat-rate pass (as many as the most any member
    needs); a member that has taken its stages is carried through the rest unchanged
    (coefficients 1, 0, 0, 0, 0, exact in floating point). The per-effect heat follows
    the same affine recursion, so the ledger stays exact. ``temperature`` is left
    untouched; the result is written to ``out``; ``work`` ``(5, N, B)`` is scratch, kept
    by the caller so that a step allocates no stage buffers. Returns the passes taken."""
    rows, members = temperature.shape
    effects = flows.shape[0]
    stage_flows = np.empty((4, effects, members))
    # the step starts from ``temperature`` itself (read only); stages rotate through
    # three buffers, and a later step starts from a copy of the last stage
    base, rate0 = temperature, work[4]
    flows0, previous_book, current_book, following_book = stage_flows[0], stage_flows[1], stage_flows[2], stage_flows[3]
    per_member = np.empty((7, members))  # one allocation for the per-member coefficients
    limits, w1, mu, nu, rest, mu_tilde, gamma_tilde = per_member
    stages = np.empty(members, dtype=np.int64)
    passes = 0
    for step in range(count):
        current, following, spare = work[1], work[2], work[3]
        member_stability_limits_s(base, radiation_index, stability_rates, scalars, limits, member_conduction)
        most = 2
        for b in range(members):
            limit = safety * limits[b]
            # a non-finite state has no positive finite bound: take the fewest stages and
            # let the finiteness check that follows every step report it
            usable = limit > 0.0 and math.isfinite(limit)
            stages[b] = rkl2_stage_count(step_s / limit, minimum_stages) if usable else max(2, minimum_stages)
            w1[b] = 4.0 / (stages[b] * stages[b] + stages[b] - 2.0)
            most = max(most, stages[b])
        passes += most
        flows0[:, :] = 0.0
        _heat_pass(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
                   laser_rows, laser_share, laser_power_w, base, 1.0, False, rate0, flows0, 1.0, threaded,
                   member_conduction)
        for b in range(members):
            mu_tilde[b] = w1[b] / 3.0 * step_s  # μ̃₁·Δt
        uniform = stages.min() == most  # every member takes the same stages: scalar coefficients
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
                    mu_tilde[b] = mu_j * w1[b] * step_s  # μ̃_j·Δt
                    gamma_tilde[b] = -(1.0 - b_last) * mu_j * w1[b] * step_s  # γ̃_j·Δt
                else:
                    mu[b], nu[b], rest[b], mu_tilde[b], gamma_tilde[b] = 1.0, 0.0, 0.0, 0.0, 0.0
            # ``following`` first holds C⁻¹q(current), then the combination, in place; the
            # last stage of the last step is written straight into ``out``
            if step == count - 1 and j == most:
                following = out
            following_book[:, :] = 0.0
            _heat_pass(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient, scalars,
                       laser_rows, laser_share, laser_power_w, current, 1.0, False, following, following_book, 1.0,
                       threaded, member_conduction)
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
        if step < count - 1:
            work[0, :, :] = current
            base = work[0]
    return passes


@njit(cache=True, nogil=True)
def all_finite(values):
    """Whether every entry of a 2-D array is finite: x·0 is 0 for a finite x and NaN
    otherwise, so the sum of those (in eight lanes, to vectorise) says it in one pass."""
    flat = values.copy().reshape(-1) if not values.flags.c_contiguous else values.reshape(-1)
    lanes = np.zeros(8)
    for k in range(flat.shape[0]):
        lanes[k & 7] += flat[k] * 0.0
    return math.isfinite(lanes.sum())
