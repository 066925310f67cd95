"""A moving beam's substeps of a control step in one compiled call.

A moving beam's control step (ScanTrack, LayerScan) is a loop over the beam's substeps:
at each, the beam share gathers the deposit at the beam's column, the integrator
advances the bed under it, the melt settles, consolidation exchanges and grows its
necks, the deposit's lost light is booked, and the peaks and doses are tracked. Made
from Python, that is four or five compiled calls and some twenty small array operations
and calls a substep (seven to ten substeps a LayerScan step), each compiled call
unboxing its twenty to forty arguments anew. :func:`moving_substeps` runs the loop as
one call, the same arithmetic in the same order, so that every number is the one the
loop in Python gives, to the bit (tests/test_moving_step.py compares the two). Where
consolidation moves the operator's base, the call returns at once, the caller rebuilds
the heat model in Python, and the call takes up the loop where it stopped. The close of
the step (:func:`~sls_env.envs.tracking.track_and_close`) stays a call of its own: the
schedule marks the step's active particles between the two.

What it wins is the Python, which weighs most where a step is cheap: measured in one
process, blocks of steps alternating with the loop in Python
(``python -m sls_env.accuracy.fused_substeps``, two runs in docs/performance.md), a
single ScanTrack-v2 env at "hard" steps 1.17× as fast, a single LayerScan-v1 env
1.06–1.09×, while an 8-member LayerScan-v1 vector env, whose compiled physics takes
90 % of its step, gains 1–4 % at "easy" and −2 to +5 % at "hard" (1.11 in a later
15-block run), and a 64-member ScanTrack batch nothing measurable. Each combination of
the optional pieces is a signature numba compiles on a first step (7–18 s each): whether
the batch takes the eight-lane tracking pass is therefore a flag read at run time, not
a None that would compile a second signature.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dem.beam_share import gather_deposit
from ..dem.consolidation import REBUILT, consolidate
from ..dem.integrators import NON_FINITE_TEMPERATURE
from ..dem.kernels import HeatOperator, rkl2_advance
from ..dem.latent_heat import settle_melting, settle_melting_mixture
from ..dem.melt_lanes import settle_in_lanes, settle_plain_in_lanes
from .tracking import track_dose, track_dose_eight

NUMBER_NAMES = ("count", "step_s", "safety", "minimum_stages", "tolerance_k", "substep_s", "piece_s", "pieces",
                "substeps_per_beam")
"""Entries of :func:`moving_substeps`'s ``numbers``: the RKL2 steps of a piece, their
length (s), the integrator's safety, least stages and tolerance (K), the integration
substep (s), the piece of it after which consolidation refreshes (s) and how many pieces
make a substep, and the substeps of a beam substep (the whole numbers held as floats,
exactly)."""
COUNT, STEP_S, SAFETY, MINIMUM_STAGES, TOLERANCE_K, SUBSTEP_S, PIECE_S, PIECES, SUBSTEPS_PER_BEAM = range(
    len(NUMBER_NAMES))

DONE, REBUILD, NOT_FINITE = 0, 1, 2
"""Why :func:`moving_substeps` stopped, as bits: 0 when every substep is taken; REBUILD
where a piece's consolidation moved the operator's base (the heat model must be rebuilt
before the next piece), NOT_FINITE where the temperatures are no longer finite (the step
fails), both where the same piece did both (the loop in Python rebuilds before it finds
the temperatures gone)."""

OUTCOME_NAMES = ("substeps", "passes", "rounds", "refreshes", "rebuilds")
"""Entries of :func:`moving_substeps`'s ``outcome``, counted over the call: integration
substeps completed, RKL2 stage passes and rounds, consolidation advances that refreshed
conductances and that moved the operator's base."""
SUBSTEPS, PASSES, ROUNDS, REFRESHES, REBUILDS = range(len(OUTCOME_NAMES))


MELT_KINDS = ("lanes", "plain lanes", "mixture", "plain")
"""The melt settles :func:`moving_substeps` takes arguments for, in its order, by the
kinds of :meth:`~sls_env.dem.latent_heat.MeltState.settle_arguments`."""


@njit(cache=True, nogil=True)
def moving_substeps(temperature, start, numbers, columns, lit, absorbed, offsets, particle, share, remainder,
                    beam_remainder_j, work, flows, threaded, neighbour_index, neighbour_w_k, inverse_capacity,
                    boundary_slot, boundary_coefficient, radiation_index, stability_rates, scalars, row_start,
                    row_column, row_w_k, member_conduction, melt_lanes, melt_plain_lanes, melt_mixture, melt_plain,
                    consolidation_head, consolidation_tail, masks, particles, report, constants, eight, outcome):
    """The control step's pieces from flat index ``start`` on (beam substep, its
    integration substeps, their pieces: ``(beam · substeps_per_beam + substep) · pieces +
    piece``; ``numbers``: :data:`NUMBER_NAMES`): at each beam substep the deposit of
    member b's row ``columns[beam, b]`` of the beam share's tables (``offsets``,
    ``particle``, ``share``; :func:`~sls_env.dem.beam_share.gather_deposit`) at
    ``absorbed[b] · lit[beam, b]`` W; at each piece :func:`~sls_env.dem.kernels.rkl2_advance`
    into a fresh array, then the melt's settle (``melt_lanes``, ``melt_plain_lanes``,
    ``melt_mixture`` or ``melt_plain``, the arguments of
    :func:`~sls_env.dem.melt_lanes.settle_in_lanes`,
    :func:`~sls_env.dem.melt_lanes.settle_plain_in_lanes`,
    :func:`~sls_env.dem.latent_heat.settle_melting_mixture` or
    :func:`~sls_env.dem.latent_heat.settle_melting` after the temperatures, the others
    None) and consolidation's advance (``consolidation_head`` and ``_tail``, the
    arguments of :func:`~sls_env.dem.consolidation.consolidate` around the duration and
    temperatures, or None); at the end of each integration substep the deposit's lost
    light into ``beam_remainder_j`` (``remainder`` ``(2, B, columns)`` or None) and, but
    after the last, the peaks and doses (``eight``: whether the batch is of eight, which
    takes :func:`~sls_env.envs.tracking.track_dose_eight`; a flag read at run time, so
    that a batch of eight and any other share a compiled signature). ``threaded``:
    the advance's, True or None. Counts into ``outcome`` (:data:`OUTCOME_NAMES`) and
    returns ``(temperature, next, stop)``: the temperatures reached, the flat index to
    take up from and :data:`DONE`, :data:`REBUILD` or :data:`NOT_FINITE`."""
    operator = HeatOperator(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            radiation_index, stability_rates, scalars, row_start, row_column, row_w_k)
    count, step_s, safety = int(numbers[COUNT]), numbers[STEP_S], numbers[SAFETY]
    minimum_stages, tolerance_k = int(numbers[MINIMUM_STAGES]), numbers[TOLERANCE_K]
    substep_s, piece_s, pieces = numbers[SUBSTEP_S], numbers[PIECE_S], int(numbers[PIECES])
    per_beam = int(numbers[SUBSTEPS_PER_BEAM])
    members = temperature.shape[1]
    last = columns.shape[0] * per_beam * pieces - 1
    power = np.empty(members)
    rows, shares = np.empty((2, 0), np.int64), np.empty(0)
    for flat in range(start, last + 1):
        beam, within = flat // (per_beam * pieces), flat % (per_beam * pieces)
        if flat == start or within == 0:  # the deposit is held over the beam substep
            rows, shares = gather_deposit(offsets, columns[beam], particle, share)
            for b in range(members):
                power[b] = absorbed[b] * lit[beam, b]
        advanced = np.empty_like(temperature)
        passes, rounds = rkl2_advance(operator, member_conduction, rows, shares, power, temperature, count, step_s,
                                      safety, minimum_stages, tolerance_k, advanced, work, flows, threaded)
        outcome[PASSES] += passes
        outcome[ROUNDS] += rounds
        temperature = advanced
        if melt_lanes is not None:
            settle_in_lanes(temperature, *melt_lanes)
        elif melt_plain_lanes is not None:
            settle_plain_in_lanes(temperature, *melt_plain_lanes)
        elif melt_mixture is not None:
            settle_melting_mixture(temperature, *melt_mixture)
        elif melt_plain is not None:
            settle_melting(temperature, *melt_plain)
        rebuild = False
        if consolidation_head is not None:
            advance = consolidate(*(consolidation_head + (piece_s, temperature) + consolidation_tail))
            outcome[REFRESHES] += advance != 0
            outcome[REBUILDS] += advance == REBUILT
            rebuild = advance == REBUILT
        if flat % pieces == pieces - 1:  # the end of an integration substep
            if remainder is not None:
                for b in range(members):
                    held_j = power[b] * substep_s
                    beam_remainder_j[0, b] += remainder[0, b, columns[beam, b]] * held_j
                    beam_remainder_j[1, b] += remainder[1, b, columns[beam, b]] * held_j
            outcome[SUBSTEPS] += 1
            if flat < last:  # the last is tracked with the close of the step
                if eight:
                    finite = track_dose_eight(temperature, masks, particles, report, constants)
                else:
                    finite = track_dose(temperature, masks, particles, report, constants)
                if not finite:
                    return temperature, flat + 1, NOT_FINITE | (REBUILD if rebuild else DONE)
        if rebuild:
            return temperature, flat + 1, REBUILD
    return temperature, last + 1, DONE


class MovingStep:
    """The substeps of :meth:`EpisodeBatch.advance <sls_env.envs.core.EpisodeBatch.advance>`
    as one compiled call (:func:`moving_substeps`) for a batch it fits (:meth:`fits`).
    Its arguments are gathered at every step: the beam share's tables change at each
    reset, the heat model at each rebuild, and gathering them costs a few attribute
    reads."""

    def __init__(self, batch, substep_s: float, substeps_per_beam: int) -> None:
        """``batch``: the :class:`~sls_env.envs.core.EpisodeBatch` it steps (which
        imports this module), ``substep_s`` its integration substep, s, of which
        ``substeps_per_beam`` make a beam substep."""
        self._batch = batch
        self._simulator = batch.simulator
        self._substep_s = substep_s
        self._substeps_per_beam = substeps_per_beam
        self._outcome = np.zeros(len(OUTCOME_NAMES), dtype=np.int64)
        self._numbers = np.zeros(len(NUMBER_NAMES))

    @staticmethod
    def fits(simulator, beam_moves: bool) -> bool:
        """Whether a step of a batch on ``simulator`` is what :func:`moving_substeps`
        computes: a moving beam over a static bed advanced by the compiled RKL2 (the
        caller rules out the multirate split)."""
        return beam_moves and simulator.beam_share is not None and simulator.advances_in_one_call

    def advance(self, columns: np.ndarray, lit: np.ndarray, absorbed: np.ndarray) -> np.ndarray:
        """Every substep of the step, the beam at ``columns`` ``(S, B)`` of the loaded
        tables with the shares ``lit[:S]`` of it on (the batch's lit rows, ``(S + 1, B)``),
        its absorbed power at a share of 1 ``absorbed`` ``(B,)`` W; returns the
        temperatures after the last substep, its peaks and doses left to the close."""
        simulator, batch = self._simulator, self._batch
        tables = simulator.beam_share.path_tables()
        offsets, particle, share, remainder = tables
        masks, particles, report, constants = batch.tracking_arguments()
        eight = masks.shape[2] == 8
        outcome, numbers = self._outcome, self._numbers
        outcome[:] = 0
        start, temperature_k = 0, simulator.temperatures_k_view()
        total = columns.shape[0] * self._substeps_per_beam
        taken = 0
        while True:
            pieces, piece_s, heat, melt, consolidation = simulator.substep_arguments(self._substep_s)
            count, step_s, safety, minimum_stages, tolerance_k, work, flows, threaded, *operator = heat
            numbers[:] = (count, step_s, safety, minimum_stages, tolerance_k, self._substep_s, piece_s, pieces,
                          self._substeps_per_beam)
            kind, melt_arguments = (None, None) if melt is None else melt
            assert kind is None or kind in MELT_KINDS, kind
            melts = tuple(melt_arguments if kind == taken_by else None for taken_by in MELT_KINDS)
            head, tail = (None, None) if consolidation is None else consolidation
            temperature_k, start, stop = moving_substeps(
                temperature_k, start, numbers, columns, lit, absorbed, offsets, particle, share, remainder,
                simulator.ledger.beam_remainder_j, work, flows, threaded, *operator,
                *melts, head, tail, masks, particles, report, constants, eight, outcome)
            simulator.adopt_advanced(temperature_k, self._substep_s, int(outcome[SUBSTEPS]) - taken)
            taken = int(outcome[SUBSTEPS])
            if stop & REBUILD:
                simulator.rebuild_heat_model()
            if stop & NOT_FINITE or stop == DONE or start == total * pieces:
                break
        simulator.integrator.count_taken(int(outcome[PASSES]), int(outcome[ROUNDS]))
        simulator.count_consolidation(int(outcome[REFRESHES]), int(outcome[REBUILDS]))
        if stop & NOT_FINITE:
            raise FloatingPointError(NON_FINITE_TEMPERATURE)
        return temperature_k
