"""A still beam's control step of one integration substep in one compiled call.

Where the beam holds still, the bed only conducts (no melt, no necks) and the step is one
RKL2 advance (StaticSpot at the default fidelity), the episode core's step is the beam
share's deposit and books, the integrator's advance and the close of the step
(:func:`~sls_env.envs.tracking.track_and_close`). Made from Python, those are two compiled
calls with some twenty small array operations and calls between them, which on the
paper's 1200 particles cost about a fifth of the step. :func:`still_step` runs them as
one call, the same arithmetic in the same order, so that every number is the one the
general path gives to the bit (tests/test_still_step.py compares the two).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from ..dem.integrators import NON_FINITE_TEMPERATURE
from ..dem.kernels import HeatOperator, rkl2_advance
from .tracking import FIRST_LIT_ROW, track_and_close

if TYPE_CHECKING:
    from ..dem.simulator import Simulator


NUMBER_NAMES = ("count", "step_s", "safety", "minimum_stages", "tolerance_k", "substep_s")
"""Entries of :func:`still_step`'s ``numbers``: :func:`~sls_env.dem.kernels.rkl2_advance`'s
steps, their length (s), its safety, least stages and tolerance (K) (the whole numbers
held as floats, exactly), and the control step's one integration substep, s. One array
crosses into the call where six numbers would each be typed."""
COUNT, STEP_S, SAFETY, MINIMUM_STAGES, TOLERANCE_K, SUBSTEP_S = range(len(NUMBER_NAMES))

BEAM_NAMES = ("absorbed_scale", "gain", "delivered_j")
"""Rows of :func:`still_step`'s ``beam`` ``(3, B)``: each member's gain × absorption
scale and gain (the beam share's), and the energy its laser delivers over the step, J
(written by the call)."""
ABSORBED_SCALE, GAIN, DELIVERED_J = range(len(BEAM_NAMES))


@njit(cache=True, nogil=True)
def still_step(temperature, out, power_w, numbers, work, flows, threaded, neighbour_index, neighbour_w_k,
               inverse_capacity, boundary_slot, boundary_coefficient, radiation_index, stability_rates, scalars,
               row_start, row_column, row_w_k, member_conduction, laser_rows, laser_share, laser_power_w, beam,
               masks, particles, watched_rows, patch_index, settings, state, observation, report, features,
               lit_share, constants, coax_rows, coax_particle, coax_weight):
    """One control step of a still beam: each member's absorbed power
    ``power_w · absorbed_scale · lit`` written into the deposit's ``laser_power_w`` (the
    beam share's :meth:`~sls_env.dem.beam_share.BeamShare.open_step` and ``deposit``),
    the energy its laser delivers ``lit · power_w · gain · substep_s`` into ``beam``'s
    last row (``close_step``), :func:`~sls_env.dem.kernels.rkl2_advance` from
    ``temperature`` into ``out``, then :func:`~sls_env.envs.tracking.track_and_close`
    of ``out`` (``numbers``: :data:`NUMBER_NAMES`; ``beam``: :data:`BEAM_NAMES`;
    ``threaded``: the advance's, True or None, so that a bed too small for threads does
    not compile them). Returns ``(passes, rounds, finite)``."""
    last_lit, substep_s = report.shape[0] - 1, numbers[SUBSTEP_S]
    absorbed_scale, gain, delivered_j = beam[ABSORBED_SCALE], beam[GAIN], beam[DELIVERED_J]
    for b in range(power_w.shape[0]):
        laser_power_w[b] = power_w[b] * absorbed_scale[b] * report[FIRST_LIT_ROW, b]
        delivered_j[b] = report[last_lit, b] * power_w[b] * gain[b] * substep_s
    operator = HeatOperator(neighbour_index, neighbour_w_k, inverse_capacity, boundary_slot, boundary_coefficient,
                            radiation_index, stability_rates, scalars, row_start, row_column, row_w_k)
    passes, rounds = rkl2_advance(operator, member_conduction, laser_rows, laser_share, laser_power_w, temperature,
                                  int(numbers[COUNT]), numbers[STEP_S], numbers[SAFETY], int(numbers[MINIMUM_STAGES]),
                                  numbers[TOLERANCE_K], out, work, flows, threaded)
    finite = track_and_close(out, masks, particles, watched_rows, patch_index, power_w, settings, state, observation,
                             report, features, lit_share, delivered_j, constants, coax_rows, coax_particle, coax_weight)
    return passes, rounds, finite


class StillStep:
    """:meth:`EpisodeBatch.advance <sls_env.envs.core.EpisodeBatch.advance>` as one
    compiled call (:func:`still_step`) for a batch it fits (:meth:`fits`). Its
    arguments are gathered at each reset (:meth:`prepare`), when the beam share's
    deposit, scales and the camera patch are made anew, and again whenever the heat
    model's packing changes (a new conductivity scale)."""

    def __init__(self, batch, substep_s: float) -> None:
        """``batch``: the :class:`~sls_env.envs.core.EpisodeBatch` it steps (which
        imports this module), ``substep_s`` its one integration substep, s."""
        self._batch = batch
        self._substep_s = substep_s
        self._simulator = batch.simulator
        self._integrator = batch.simulator.integrator
        self._beam = np.zeros((len(BEAM_NAMES), batch.size))
        self._operator = None
        self._arguments = None

    def __getstate__(self):
        # the gathered arguments are a cache of the batch's arrays: a copy gathers its own, since
        # unpickled arrays come back writable, to numba other types to compile for (14 s)
        return {**self.__dict__, "_operator": None, "_arguments": None}

    @staticmethod
    def fits(simulator: Simulator, beam_moves: bool, tracked_substeps: int) -> bool:
        """Whether a step of a batch on ``simulator`` is what :func:`still_step`
        computes: a still beam of one integration substep a control step, on a bed that
        only conducts, advanced by the compiled RKL2 (the caller rules out the
        multirate split)."""
        return (not beam_moves and tracked_substeps == 1 and simulator.advances_heat_alone
                and simulator.advances_in_one_call)

    def prepare(self) -> bool:
        """Gathers the arguments of the batch's step as they are now; False (and the
        batch steps the general way) where the beam share books a remainder."""
        batch, simulator = self._batch, self._simulator
        still = batch.beam_share.still_arrays()
        self._arguments = None
        if still is None:
            return False
        deposit, absorbed_scale, gain = still
        model = simulator.heat_model
        heat = self._integrator.fused_arguments(model, deposit, simulator.ledger,
                                                simulator.temperatures_k_view().shape, self._substep_s)
        if heat is None:
            return False
        count, step_s, safety, minimum_stages, tolerance_k, work, flows, threaded, *operator = heat
        numbers = np.array([count, step_s, safety, minimum_stages, tolerance_k, self._substep_s], dtype=float)
        self._beam[ABSORBED_SCALE], self._beam[GAIN] = absorbed_scale, gain
        self._operator = model.kernel_operator()
        self._arguments = (numbers, work, flows, threaded, *operator, self._beam,
                           *batch.close_arguments(batch.schedule.patch_particles_at(batch.step_count)))
        return True

    def advance(self, power_w: np.ndarray) -> bool:
        """The batch's step at ``power_w`` ``(B,)`` W, up to its sensor; False (nothing
        done) where the batch must step the general way."""
        if self._operator is not self._simulator.heat_model.kernel_operator() or self._arguments is None:
            if not self.prepare():
                return False
        simulator = self._simulator
        temperature_k = simulator.temperatures_k_view()
        out = np.empty_like(temperature_k)
        passes, rounds, finite = still_step(temperature_k, out, power_w, *self._arguments)
        simulator.adopt_advanced(out, self._substep_s)
        self._integrator.count_taken(passes, rounds)
        if not finite:
            raise FloatingPointError(NON_FINITE_TEMPERATURE)
        return True
