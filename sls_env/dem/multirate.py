"""Multirate stepping of a moving beam's control step: the beam's neighbourhood
substepped, the far field integrated once.

A moving beam's control step is cut into beam substeps because its deposit moves, not
because conduction needs them (the stiffest contact's forward-Euler bound is about two
orders of magnitude above the substep). Within one control step most of the bed barely
changes. So the bed is split, once per control step, into

- the near set: every particle some member's beam deposits on during the step, every
  particle :data:`HOT_RISE_K` above the preheat, and :data:`HALO_LAYERS` layers of
  conducting neighbours around them. It is advanced substep by substep, as the exact
  path advances the whole bed (RKL2 with the preset's error control, the melt settled
  after each substep), with the far particles it touches held at their temperatures at
  the start of the step (Dirichlet values);
- the far set: the rest. It is advanced once, one RKL2 step over the whole control step
  (cut where its error control asks), with the near particles it touches held at their
  time averages over the substeps.

Energy is conserved across the interface exactly: the heat the near set took from the
far one over the substeps (Σ C ΔT of the near set less what its own boundary terms and
the laser booked) is what the far set must give. The far step gives nearly that; the
difference (the error of either side's held boundary values, small because the halo
keeps the interface away from the hot region) is taken from the far particles at the
interface in proportion to their conductance into the near set. So the books close to
round-off, as on the exact path.

The nonlinear work that matters only where it is hot follows the split. The melt is
settled on the near set at every substep and on the whole bed once, after the far step
(settling a settled particle leaves it as it is, to round-off). Consolidation runs on the
near set after every substep as the exact path runs it on the bed: the excess
conductance of the contacts within the near set exchanged, the near particles' states
grown and, where they outgrew their allowance, the necks and conductances refreshed
(a refresh that asks for a new operator re-packs the near set's). The rest of the bed's
contacts exchange, and its states grow, once per control step, over the whole step.
The temperatures of the whole bed are current for the near set after each substep (the
caller's peak tracking and decomposition dose read them there) and for the far set
after the control step, where the caller's close of the step tracks the whole bed: a far
particle's peak is the larger of its start and end temperatures, and its dose, which the
caller's substeps took at its start temperature, is completed in :meth:`MultirateStep.close_step`
to the log-mean rule over the whole control step from its start to its end temperature
(:meth:`MultirateStep.book_dose`).

The error this costs is measured against the exact path on LayerScan-v0 and -v1 under
random and bang-bang power (tests/test_multirate.py): :data:`MULTIRATE_ERROR_BOUND_K`.
"""

from __future__ import annotations

import copy

import numpy as np
from numba import njit

from . import kernels
from .decomposition import accumulate_dose
from .integrators import STABILITY_SAFETY, finite_or_raise
from .severity import accumulate_excess

HALO_LAYERS = 1
"""Layers of conducting neighbours added around the particles the beam deposits on in a
control step. The near set's outer boundary is held at its start-of-step temperatures;
one layer already puts it where the step's heat has not arrived in a measurable amount:
with consolidation once per control step (``fine_consolidation=False``), one and three
layers gave the same largest deviation from the exact path on LayerScan-v0 and -v1 to
within 0.01 K, at 450 against 790 near particles a step; with the near set's necks
refreshed at every substep, 0.77 and 0.80 K over an 8-member episode of LayerScan-v1,
hard, under bang-bang power (the largest of the cases measured)."""

HOT_RISE_K = 250.0
"""A particle more than this above the coldest temperature the bed exchanges heat with
(the preheat, for the envs) joins the near set wherever the beam is, K: it cools by
radiation and conduction, and its necks grow, too fast for one step of the far field
over the control step. On LayerScan-v1, hard, under bang-bang power (particles reaching
1050 K), the far field's deviation from the exact path fell from 0.77 K to 0.16 K with
particles above 700 K in the near set (to 0.49 K above 900 K), at about 1 % more near
particles; where the power keeps the bed in the sintering window, none is that hot."""

MULTIRATE_ERROR_BOUND_K = 1.0
"""The stated bound of the multirate preset against the exact path (the "fast" preset's
substep-by-substep RKL2 on the whole bed): the largest |T − T_exact| over every particle,
member and step of a LayerScan episode, at any power up to the env's max_power_w, K."""

_WALL_SUM, _CONVECTION_SUM = kernels.WALL_SUM, kernels.CONVECTION_SUM


@njit(cache=True, nogil=True)
def mark_deposits(offsets, particle, columns, mask):
    """``mask[p] = True`` for every particle p some member b's beam deposits on in its
    columns ``columns[:, b]`` of the beam share's tables (a column the laser does not
    fire in holds no rows)."""
    for b in range(offsets.shape[0]):
        for k in range(columns.shape[0]):
            c = columns[k, b]
            for r in range(offsets[b, c], offsets[b, c + 1]):
                mask[particle[r]] = True


@njit(cache=True, nogil=True)
def mark_hot(temperature, hot_k, mask):
    """``mask[i] = True`` where some member's particle i is above ``hot_k``."""
    rows, members = temperature.shape
    for i in range(rows):
        for b in range(members):
            if temperature[i, b] > hot_k:
                mask[i] = True
                break


@njit(cache=True, nogil=True)
def grow_halo(neighbour_index, neighbour_w_k, mask, layers):
    """``mask`` grown ``layers`` times by every particle that conducts to a marked one
    (M is symmetric: the neighbours of the marked rows are the rows that conduct to
    them, so each layer costs the marked rows alone)."""
    width, count = neighbour_index.shape
    front = np.flatnonzero(mask)
    grown = np.empty(count, dtype=np.int64)
    for _ in range(layers):
        added = 0
        for i in front:
            for s in range(width):
                if neighbour_w_k[s, i] != 0.0:
                    j = neighbour_index[s, i]
                    if not mask[j]:
                        mask[j] = True
                        grown[added] = j
                        added += 1
        front = grown[:added].copy()


@njit(cache=True, nogil=True)
def compact_operator(own, compact_of, neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot,
                     boundary_coefficient, radiation_position, stability_rates):
    """The heat operator of the rows ``own`` alone, their other neighbours as ghost rows
    that hold their temperature (no weights, no boundary term, no capacity), ordered own
    rows first. ``compact_of`` ``(N,)`` must hold −1 everywhere; it is left holding each
    kept particle's compact row (the caller restores it). Returns the compact rows' full
    indices, the ELL pair, 1/C, the boundary slots, the radiating compact rows and their
    stability rates, Σg and ΣhA over the own rows, and each own row's conductance into
    the ghosts (its off-diagonal weights on them, W/K)."""
    width = neighbour_index.shape[0]
    kept = own.shape[0]
    for k in range(kept):
        compact_of[own[k]] = k
    ghosts = np.empty(compact_of.shape[0], dtype=np.int64)
    count = 0
    for k in range(kept):
        i = own[k]
        for s in range(width):
            if neighbour_w_k[s, i] != 0.0:
                j = neighbour_index[s, i]
                if compact_of[j] < 0:
                    compact_of[j] = kept + count
                    ghosts[count] = j
                    count += 1
    size = kept + count
    rows = np.empty(size, dtype=np.int64)
    rows[:kept] = own
    rows[kept:] = ghosts[:count]
    index = np.empty((width, size), dtype=np.uint32)
    weight = np.zeros((width, size))
    inverse = np.zeros(size)
    slot = np.full(size, kernels.NO_BOUNDARY_SLOT, dtype=np.uint32)
    to_ghosts = np.zeros(kept)
    radiating = 0
    wall, convection = 0.0, 0.0
    for k in range(kept):
        i = own[k]
        for s in range(width):
            w = neighbour_w_k[s, i]
            if w != 0.0:
                c = compact_of[neighbour_index[s, i]]
                index[s, k] = c
                weight[s, k] = w
                if c >= kept:
                    to_ghosts[k] += w
            else:
                index[s, k] = k
        inverse[k] = inverse_capacity[i]
        slot[k] = boundary_slot[i]
        if boundary_slot[i] != kernels.NO_BOUNDARY_SLOT:
            wall += boundary_coefficient[boundary_slot[i], 1]
            convection += boundary_coefficient[boundary_slot[i], 2]
        if radiation_position[i] >= 0:
            radiating += 1
    for k in range(kept, size):
        for s in range(width):
            index[s, k] = k
    radiation_index = np.empty(radiating, dtype=np.uint32)
    rates = np.empty((stability_rates.shape[0], radiating))
    r = 0
    for k in range(kept):
        p = radiation_position[own[k]]
        if p >= 0:
            radiation_index[r] = k
            for q in range(stability_rates.shape[0]):
                rates[q, r] = stability_rates[q, p]
            r += 1
    return rows, index, weight, inverse, slot, radiation_index, rates, wall, convection, to_ghosts


@njit(cache=True, nogil=True)
def held_operator(held, neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                  radiation_index, stability_rates, row_start, row_column, row_w_k):
    """The heat operator of the whole bed with the rows ``held`` ``(N,)`` marks holding
    their temperature (no weights, no boundary term, no capacity, not radiating), in the
    bed's own numbering: the far field's system, whose rows are every particle, so that
    nothing is renumbered or gathered (what :func:`compact_operator` builds for it, the
    same numbers: each kept row's entries in the same order). Returns the padded weights,
    1/C, the boundary slots, the kept radiating rows and their stability rates, Σg and
    ΣhA over the kept rows, the unpadded rows ``(start, column, value)``, each kept row's
    conductance into the held rows (W/K), and the held rows no kept row conducts to
    (they take part in nothing)."""
    width, count = neighbour_w_k.shape
    weight = neighbour_w_k.copy()
    inverse = inverse_capacity.copy()
    slot = boundary_slot.copy()
    to_held = np.zeros(count)
    touched = np.zeros(count, dtype=np.bool_)
    wall, convection = 0.0, 0.0
    start = np.empty(count + 1, dtype=np.uint32)
    column = np.empty(row_column.shape[0], dtype=np.uint32)
    value = np.empty(row_column.shape[0])
    start[0] = 0
    entries = 0
    # the kept rows read through the unpadded rows: the slots' (W, N) planes are W strided
    # streams, which took 0.47 ms a control step where these take a fraction
    for i in range(count):
        if held[i]:
            for s in range(width):
                weight[s, i] = 0.0
            inverse[i] = 0.0
            slot[i] = kernels.NO_BOUNDARY_SLOT
        else:
            for q in range(row_start[i], row_start[i + 1]):
                j, w = row_column[q], row_w_k[q]
                if w != 0.0 and held[j]:
                    to_held[i] += w
                    touched[j] = True
                column[entries] = j
                value[entries] = w
                entries += 1
            if boundary_slot[i] != kernels.NO_BOUNDARY_SLOT:
                wall += boundary_coefficient[boundary_slot[i], 1]
                convection += boundary_coefficient[boundary_slot[i], 2]
        start[i + 1] = entries
    column, value = column[:entries], value[:entries]
    radiating = 0
    for r in range(radiation_index.shape[0]):
        radiating += not held[radiation_index[r]]
    kept_radiation = np.empty(radiating, dtype=np.uint32)
    rates = np.empty((stability_rates.shape[0], radiating))
    k = 0
    for r in range(radiation_index.shape[0]):
        if not held[radiation_index[r]]:
            kept_radiation[k] = radiation_index[r]
            for q in range(stability_rates.shape[0]):
                rates[q, k] = stability_rates[q, r]
            k += 1
    isolated = np.empty(count, dtype=np.int64)
    alone = 0
    for i in range(count):
        if held[i] and not touched[i]:
            isolated[alone] = i
            alone += 1
    return weight, inverse, slot, kept_radiation, rates, wall, convection, start, column, value, to_held, \
        isolated[:alone].copy()


@njit(cache=True, nogil=True)
def remap_laser_rows(laser_rows, compact_of):
    """A deposit's (particle, member) rows with the particles as compact rows."""
    out = np.empty_like(laser_rows)
    for k in range(laser_rows.shape[1]):
        out[0, k] = compact_of[laser_rows[0, k]]
        out[1, k] = laser_rows[1, k]
    return out


@njit(cache=True, nogil=True)
def interface_heat_j(before, after, inverse_capacity, rows, flows, heat):
    """``heat[b] +=`` Σ C ΔT over the rows ``rows`` of member b less the heat its own
    boundary terms and the laser booked (``flows``): what came in through the rows held
    (the near set's ghosts, or the far field's held near rows)."""
    for b in range(before.shape[1]):
        total = 0.0
        for k in range(rows.shape[0]):
            i = rows[k]
            total += (after[i, b] - before[i, b]) / inverse_capacity[i]
        for e in range(flows.shape[0]):
            total -= flows[e, b]
        heat[b] += total


def multirate_step(fidelity, simulator, beam_share, beam_moves):
    """The :class:`MultirateStep` of an env's bed under the preset ``fidelity``, or None
    where it steps as "fast": a preset without ``multirate``, a still beam (one deposit
    per control step: nothing to substep) or a monolayer. ScanTrack-v1's monolayer holds
    each of its 4 beam substeps for 0.25 ms, and its far field's one step over the 1 ms
    control step took it 2–4 K from the exact path (one to six halo layers), beyond the
    preset's bound; the 3D beds' 0.1 ms control steps do not."""
    if fidelity is None or not fidelity.multirate or not beam_moves or simulator.particles.dimension != 3:
        return None
    return MultirateStep(simulator, beam_share, fidelity.error_bound_k)


class _Part:
    """One side's compact system for a control step."""

    def __init__(self, operator, built, scalars):
        rows, index, weight, inverse, slot, radiation_index, rates, wall, convection, to_ghosts = built
        self.rows, self.kept = rows, len(to_ghosts)
        self.own = rows[:self.kept]
        self.inverse_capacity = inverse
        self.to_ghosts = to_ghosts
        scalars = scalars.copy()
        scalars[_WALL_SUM], scalars[_CONVECTION_SUM] = wall, convection
        self.arguments = (index, weight, inverse, slot, operator.boundary_coefficient, radiation_index, rates, scalars,
                          *_unpadded(index, weight))


@njit(cache=True, nogil=True)
def _unpadded(index, weight):
    """The padded slots ``(W, N)`` as the kernels' unpadded rows ``(start, column, value)``,
    each row's entries in slot order: a padding slot holds weight 0, and leaving it out
    leaves every sum as it was (it adds an exact zero). Compiled: the far set's rows are
    most of the bed, and numpy's masks and gathers over them took 0.3 ms a control step."""
    width, size = weight.shape
    start = np.zeros(size + 1, dtype=np.uint32)
    total = 0
    for k in range(size):
        for s in range(width):
            total += weight[s, k] != 0.0
        start[k + 1] = total
    column = np.empty(total, dtype=np.uint32)
    value = np.empty(total)
    entry = 0
    for k in range(size):
        for s in range(width):
            if weight[s, k] != 0.0:
                column[entry] = index[s, k]
                value[entry] = weight[s, k]
                entry += 1
    return start, column, value


class MultirateStep:
    """The multirate control step of a :class:`~sls_env.dem.simulator.Simulator` whose
    beam's heat comes from ``beam_share`` (see the module docstring). ``tolerance_k`` is
    the RKL2 error control's (the preset's). A control step is :meth:`open_step`, one
    :meth:`substep` per beam substep, then :meth:`close_step`. ``fine_consolidation``
    grows the near set's necks and refreshes their conductances after every substep, as
    the exact path does (False: once per control step, with the far field's, which is
    cheaper and, on LayerScan-v0, about twice as far from the exact path; the near
    contacts' excess is exchanged at every substep either way)."""

    def __init__(self, simulator, beam_share, tolerance_k, halo_layers=HALO_LAYERS, fine_consolidation=True,
                 hot_rise_k=HOT_RISE_K):
        self.simulator = simulator
        self.beam_share = beam_share
        self.tolerance_k = tolerance_k
        self.halo_layers = int(halo_layers)
        self.fine_consolidation = bool(fine_consolidation)
        self.hot_rise_k = float(hot_rise_k)
        count = simulator.particles.count
        members = simulator.temperatures_k_view().shape[1]
        self._near_of = np.full(count, -1, dtype=np.int64)
        self._mask = np.zeros(count, dtype=np.bool_)
        self._radiation_for = None
        self._near = None
        self._heat_in_j = np.zeros(members)
        self._flows = np.zeros((4, members))
        self._dose = None
        self._severity = None
        self._last_s = 0.0
        # for the record: control steps split, the last near set's size and the largest
        self.split_steps = 0
        self.near_count = 0
        self.largest_near_count = 0

    def book_dose(self, dose, gate_k, log_prefactor, activation_k):
        """Have :meth:`close_step` complete the far particles' decomposition dose ``dose``
        ``(N, B)``, which the caller accumulates after every substep by
        :func:`~sls_env.dem.decomposition.accumulate_dose` with these constants: over
        the step's substeps but its last, it read the far particles at their start
        temperatures, and over the last it ran from there to their end temperatures;
        :meth:`close_step` replaces the former by the same logarithmic mean over the
        held time, so that the far particles' dose is the log-mean rule over the control
        step from their start to their end temperatures."""
        self._dose = (dose, float(gate_k), float(log_prefactor), float(activation_k))

    def book_severity(self, severity_k_s, threshold_k, added_k_s):
        """Have :meth:`close_step` complete the far particles' degree-seconds above
        ``threshold_k`` (K), ``severity_k_s`` ``(N, B)``, which the caller accumulates
        from the same two end temperatures as the dose (:meth:`book_dose`), over the
        held time by :func:`~sls_env.dem.severity.excess_integral` from their start to
        their end temperatures in place of their start held; each member's correction is
        added to ``added_k_s`` ``(B,)`` too (the caller's sum of the step's severity)."""
        self._severity = (severity_k_s, float(threshold_k), added_k_s)

    def _complete_far_severity(self, own, start_k, end_k):
        severity_k_s, threshold_k, added_k_s = self._severity
        held_s = self._elapsed_s - self._last_s
        hot = np.flatnonzero(((start_k > threshold_k) | (end_k > threshold_k)).any(axis=1))
        if held_s <= 0.0 or not hot.size:
            return
        start_k, end_k = np.ascontiguousarray(start_k[hot]), np.ascontiguousarray(end_k[hot])
        spanned, flat = np.zeros_like(start_k), np.zeros_like(start_k)
        added_k_s += accumulate_excess(start_k, end_k, spanned, threshold_k, held_s)
        added_k_s -= accumulate_excess(start_k, start_k, flat, threshold_k, held_s)
        severity_k_s[own[hot]] += spanned - flat

    def _complete_far_dose(self, own, start_k, end_k):
        dose, gate_k, log_prefactor, activation_k = self._dose
        held_s = self._elapsed_s - self._last_s
        # the rows some member has above the gate at either end: the others take no dose
        warm = np.flatnonzero(((start_k > gate_k) | (end_k > gate_k)).any(axis=1))
        if held_s <= 0.0 or not warm.size:
            return
        start_k, end_k = start_k[warm], end_k[warm]
        spanned, flat = np.zeros_like(start_k), np.zeros_like(start_k)
        accumulate_dose(end_k, start_k.copy(), np.full(start_k.shape, -1.0), spanned, gate_k, log_prefactor,
                        activation_k, held_s)
        accumulate_dose(start_k, start_k.copy(), np.full(start_k.shape, -1.0), flat, gate_k, log_prefactor,
                        activation_k, held_s)
        dose[own[warm]] += spanned - flat

    def _radiation_position(self, operator):
        if self._radiation_for is not operator.radiation_index:
            position = np.full(self._near_of.shape[0], -1, dtype=np.int64)
            position[operator.radiation_index.astype(np.int64)] = np.arange(len(operator.radiation_index))
            self._radiation_for, self._radiation_position_of = operator.radiation_index, position
        return self._radiation_position_of

    def _part(self, operator, own, compact_of):
        built = compact_operator(own, compact_of, operator.neighbour_index, operator.neighbour_w_k,
                                 operator.inverse_capacity, operator.boundary_slot, operator.boundary_coefficient,
                                 self._radiation_position(operator), operator.stability_rates)
        return _Part(operator, built, operator.scalars)

    def open_step(self, columns):
        """Split the bed for a control step whose beam substeps deposit on each member b's
        columns ``columns[:, b]`` of the beam share's tables (``(beam substeps, B)``)."""
        simulator = self.simulator
        model = simulator.heat_model
        operator = model.kernel_operator()
        mask = self._mask
        mask[:] = False
        share = self.beam_share
        mark_deposits(share._offsets, share._particle, np.ascontiguousarray(columns, dtype=np.int64), mask)
        coldest = kernels.coldest_boundary_k(operator.scalars)
        if coldest == coldest:
            mark_hot(simulator.temperatures_k_view(), coldest + self.hot_rise_k, mask)
        grow_halo(operator.neighbour_index, operator.neighbour_w_k, mask, self.halo_layers)
        near = self._near = self._part(operator, np.flatnonzero(mask), self._near_of)
        self.split_steps += 1
        self.near_count = near.kept
        self.largest_near_count = max(self.largest_near_count, near.kept)
        temperature = simulator.temperatures_k_view()
        self._near_k = np.ascontiguousarray(temperature[near.rows])
        self._mean_k = np.zeros((near.kept, temperature.shape[1]))
        self._elapsed_s = 0.0
        self._heat_in_j[:] = 0.0
        self._work = np.empty((5, *self._near_k.shape))
        self._out = np.empty_like(self._near_k)
        # the contacts within the near set conduct their excess at every substep
        consolidation = simulator._consolidation
        self._exchanged = None if consolidation is None else consolidation.contacts_within(mask)
        self._grown = (None if consolidation is None or not self.fine_consolidation
                       else consolidation.gather_rows(near.own))
        # no particle but the near set's is due between its refreshes: theirs visit its contacts alone
        self._touching = None if self._grown is None else consolidation.contacts_touching(mask)
        melt = simulator._melt
        self._melt = None
        if melt is not None:
            view = self._melt = copy.copy(melt)
            own = near.own
            view.fraction = np.ascontiguousarray(melt.fraction[own])
            view.front_k = np.ascontiguousarray(melt.front_k[own])
            if melt.excess_k is not None:
                view.excess_k = np.ascontiguousarray(melt.excess_k[own])

    def substep(self, duration_s, deposit):
        """The near set over one beam substep of ``duration_s`` with ``deposit``'s heat
        (all of it on the near set, which holds every particle the step's beams reach)."""
        simulator, near = self.simulator, self._near
        self._last_s = float(duration_s)
        if near.kept == 0:  # no beam deposits in this step (every member past its end): all is far field
            simulator.ledger.add_beam_remainder(deposit, duration_s)
            self._elapsed_s += duration_s
            simulator._tick(duration_s)
            return
        model = simulator.heat_model
        before, out = self._near_k, self._out
        flows = self._flows
        flows[:] = 0.0
        laser_rows = remap_laser_rows(deposit.rows, self._near_of)
        kernels.rkl2_advance_spread(*near.arguments, model.member_conduction, laser_rows, deposit.share,
                                    deposit.power_w, before, 1, float(duration_s), STABILITY_SAFETY, 0,
                                    self.tolerance_k, out, self._work, flows, None)
        interface_heat_j(before, out, near.inverse_capacity, np.arange(near.kept), flows, self._heat_in_j)
        book = simulator.ledger.open_flow_rows(model.booked_rows_with_laser)
        book += flows
        kept = near.kept
        if self._melt is not None:
            self._melt.settle(out[:kept])
        temperature = simulator.temperatures_k_view()
        temperature[near.own] = out[:kept]
        if self._exchanged is not None:
            self._consolidate_near(temperature, out, duration_s)
        self._mean_k += (0.5 * duration_s) * (before[:kept] + out[:kept])
        if self._near is near:
            self._near_k, self._out = out, before
        else:  # re-packed for a new operator: the same own rows, its ghosts taken afresh from the bed
            self._near_k = np.ascontiguousarray(temperature[self._near.rows])
            self._out = np.empty_like(self._near_k)
            self._work = np.empty((5, *self._near_k.shape))
        simulator.ledger.add_beam_remainder(deposit, duration_s)
        self._elapsed_s += duration_s
        simulator._tick(duration_s)

    def _consolidate_near(self, temperature, out, duration_s):
        """The consolidation of the exact path after a substep, on the near set: its
        contacts' excess exchanged, its states grown and, where they outgrew their
        allowance, its necks and conductances refreshed (a new operator, when that asks
        for one, re-packed for the near set). ``out`` is the near system's temperatures,
        ``temperature`` the bed's, which hold the same near values and are updated with it."""
        simulator, near = self.simulator, self._near
        consolidation, kept = simulator._consolidation, near.kept
        if self._exchanged.size:
            consolidation.exchange_excess(temperature, duration_s, simulator._conductivity_scale, self._exchanged)
            out[:kept] = temperature[near.own]
        if self._grown is None:
            return
        melted = None if self._melt is None else self._melt.fraction
        if not consolidation.grow_rows(self._grown, out[:kept], duration_s, melted):
            return  # none due: every contact is within its tolerance
        consolidation.put_rows(near.own, self._grown)
        if consolidation.refresh_within(near.own, self._touching):
            simulator._build_heat_model()
            self._near_of[near.rows] = -1
            self._near = near = self._part(simulator.heat_model.kernel_operator(), near.own, self._near_of)
        consolidation.regather_rows(near.own, self._grown)
        self._exchanged = consolidation.contacts_within(self._mask)

    def close_step(self):
        """The far set over the whole control step, the interface's energy closed, the
        melt settled and the necks grown over the step."""
        simulator, near = self.simulator, self._near
        model = simulator.heat_model
        operator = model.kernel_operator()
        temperature = simulator.temperatures_k_view()
        duration_s = self._elapsed_s
        self._near_of[near.rows] = -1
        if self._melt is not None:
            melt, own = simulator._melt, near.own
            melt.fraction[own] = self._melt.fraction
            melt.front_k[own] = self._melt.front_k
            if melt.excess_k is not None:
                melt.excess_k[own] = self._melt.excess_k
        mask = self._mask
        # the far field's system is the bed's with the near set's rows held: those the far
        # set touches at their time averages over the substeps; the others take part in
        # nothing, and hold a far particle's temperature so that no extreme moves
        (weight, inverse, slot, radiation_index, rates, wall, convection, row_start, row_column, row_w_k, to_near,
         isolated) = held_operator(mask, operator.neighbour_index, operator.neighbour_w_k, operator.inverse_capacity,
                                   operator.boundary_slot, operator.boundary_coefficient, operator.radiation_index,
                                   operator.stability_rates, operator.row_start, operator.row_column,
                                   operator.row_w_k)
        scalars = operator.scalars.copy()
        scalars[_WALL_SUM], scalars[_CONVECTION_SUM] = wall, convection
        far_rows = np.flatnonzero(~mask)
        start = temperature.copy()
        start[near.own] = self._mean_k / duration_s
        if far_rows.size:
            start[isolated] = start[far_rows[0]]
        out = np.empty_like(start)
        flows = self._flows
        flows[:] = 0.0
        no_rows, no_share = np.empty((2, 0), dtype=np.int64), np.empty(0)
        kernels.rkl2_advance_spread(operator.neighbour_index, weight, inverse, slot, operator.boundary_coefficient,
                                    radiation_index, rates, scalars, row_start, row_column, row_w_k,
                                    model.member_conduction, no_rows, no_share, np.zeros(start.shape[1]), start, 1,
                                    float(duration_s), STABILITY_SAFETY, 0, self.tolerance_k, out,
                                    np.empty((5, *start.shape)), flows, None)
        far_in = np.zeros(start.shape[1])
        interface_heat_j(start, out, inverse, far_rows, flows, far_in)
        book = simulator.ledger.open_flow_rows(model.booked_rows)
        book += flows
        # what the far set must give is what the near set took: the difference is taken
        # from the far particles at the interface, by their conductance into the near set
        imbalance = -(self._heat_in_j + far_in)
        far_start, far_end = start[far_rows], out[far_rows]
        into_near = to_near[far_rows]
        total = into_near.sum()
        if total > 0.0:
            far_end += (into_near * inverse[far_rows] / total)[:, None] * imbalance[None, :]
        temperature[far_rows] = far_end
        if simulator._melt is not None:
            simulator._melt.settle(temperature)
        consolidation = simulator._consolidation
        if consolidation is not None and consolidation.advance_outside(
                temperature, duration_s, simulator._conductivity_scale, mask, simulator._melted_for_consolidation(),
                grown=None if self._grown is None else (near.own, self._grown)):
            simulator._build_heat_model()
        finite_or_raise(temperature, compiled=True)
        if self._dose is not None or self._severity is not None:  # at the temperatures the caller's close tracks
            end = np.ascontiguousarray(temperature[far_rows])
            if self._dose is not None:
                self._complete_far_dose(far_rows, far_start, end)
            if self._severity is not None:
                self._complete_far_severity(far_rows, far_start, end)
        self._near = None
