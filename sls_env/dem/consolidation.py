"""Consolidation of molten powder, and the necks it grows between particles (the
``consolidation`` effect).

Each particle of each batch member carries a consolidation state C ∈ [0, 1] (0 loose
powder, 1 fully dense) and a melt state M ∈ [0, 1]. By default C grows by the
Childs–Tontowi rate (Childs & Tontowi 2001, Proc. IMechE B 215; the PA2200 calibration of HSSSimulations.jl,
fitted to dilatometry):

    dC/dt = (1 − C) · A · exp(−E/T − β (1 − M)ⁿ),   A = 2.11e10 /s, E = 12400 K, β = 4.5, n = 4,

and only where the powder has begun to melt (M > 0), as HSSSimulations.jl has it. M is
the share melted so far, rising linearly from the melting onset, 175 °C (where the melt
curve of HSSSimulations.jl starts), to its end, 198 °C (where the DSC peak of PA12 has
returned to its melt baseline in the COMSOL PA12 SLS model's heat capacity), and never
falling: molten PA12 recrystallises only far below the 170 °C at which SLS holds the bed.
At constant T and M the state relaxes as C(t) = 1 − (1 − C₀)·exp(−k t): k is 0.087 /s at
200 °C fully molten (C = 0.5 after 8 s; coalescence at 200 °C takes ≈ 15 s in virgin PA12
powder, Polymers 16(5) 612, 2024), 1.1 /s at 250 °C and 8 /s at 300 °C. Over an episode of
tens of ms C therefore barely moves except where the melt is well above 200 °C.

Frenkel's viscous sintering instead (``law="frenkel"``). Two spheres of radius a of a
Newtonian melt of viscosity η and surface tension γ grow a neck of radius x by

    x²/a = (3/2)·(γ/η(T))·t                 (Frenkel 1945, J. Phys. USSR 9, 385),

the early-stage balance of the work of viscous flow against the surface energy released.
Each particle's state is then C = (x/a)², which grows at dC/dt = (3/2)·γ/(η(T)·a)·M (the
molten share M flows; the crystalline rest does not) up to C = 1, where the neck has the
particle's radius. The melt's zero-shear viscosity follows an Arrhenius law,
η(T) = η_ref·exp(E·(1/T − 1/T_ref)), with the activation temperature E = 12400 K of the
Childs–Tontowi rate, taken as that of the viscous flow (the rate of viscous sintering
is γ/(η·a)). The surface tension γ = 0.024 N/m is PA12's 37.1
mJ/m² at room temperature (the mean of surveyed values in Diversified Enterprises'
tables of polymer surface characteristics, accudynetest.com), carried to 200 °C at their
typical slope of −1 mJ/m² per 14 K; it moves by ±10 % over 175–250 °C, which the model
leaves out (the viscosity moves 53-fold over the same range at E = 12400 K). η_ref =
1.8e4 Pa·s at T_ref = 200 °C is what Frenkel's law gives for the coalescence time
measured on virgin PA12 pairs, 15 s at 200 °C (Polymers 16(5) 612, 2024), read as the
time to x = a, at a = 30 µm (d50 60 µm): η = (3/2)·γ·t/a. Both values are soft: γ is
extrapolated from room temperature, η_ref rests on reading that study's "consolidation
time" as full necking (it is a calibration, not a rheometer's value), and E is the
Childs–Tontowi rate's rather than one measured on the melt.
Haworth, Hopkinson, Hitt & Zhong (2013, "Shear viscosity measurements on Polyamide-12
polymers for laser sintering", Rapid Prototyping Journal, doi:10.1108/13552541311292709)
measured PA12's zero-shear viscosity and found re-used powder far more viscous than
virgin, as the 180 s that the same 2024 study measures for re-used powder implies (η
twelve times higher under the same law). At 200 °C the
two laws agree to within their calibration: Frenkel's early rate 0.067 /s for a 30 µm
particle, Childs–Tontowi's 0.088 /s. Frenkel's law is exact only while x ≪ a; Pokluda,
Bellehumeur & Vlachopoulos (1997, "Modification of Frenkel's model for sintering", AIChE
J. 43, 3253) extend it to full coalescence, which slows the late stage (left out: the
state stops at x = a).

A contact's neck radius follows from its two particles' states: x = r_min·√min(C_i, C_j),
never below its contact radius a₀. (x/r)² = C matches Frenkel's early-stage law, in which
(x/r)² grows linearly with time as C does at small C; its necks lie within 20 % of those
of the isotropic shrinkage geometry of two spheres, x/r = √((2/3)(1/φ₀ − 1)·C) at φ₀ =
0.49; and it reaches full necking, x = r_min, when the powder is fully dense. The neck then conducts 2·k_s·x
in parallel with the gas lens outside it (:mod:`~sls_env.dem.gas_gap`), so the bed
conducts more as it consolidates, up to the solid's own conductivity (a fully necked
cubic lattice conducts k_s). A particle counts as consolidated once C ≥
``consolidated_threshold``.

The batch members share one conduction operator (:class:`~sls_env.dem.heat.HeatModel`)
but not their states. The operator holds, for each contact, the smallest conductance any
member has (its ``base``); what a member's contact conducts beyond it is exchanged after
each advance, pair by pair, as the exact two-body solution over the advance
(q = (T_j − T_i)(1 − e^{−λΔt})/(1/C_i + 1/C_j), λ = G(1/C_i + 1/C_j)): heat is conserved
to round-off and no temperature overshoots, whatever the step (operator splitting, first
order in the advance's length). Conductances are recomputed from the states only when
some may have grown by more than ``conductance_tolerance`` (relative) since they were
last computed, and the operator is rebuilt only when its base has grown by more than
``rebuild_tolerance`` (or fallen, after a reset).
"""

import copy
import math
import numbers
from dataclasses import dataclass

import numpy as np
from numba import njit

from .gas_gap import STEP_NODES, STEP_WIDEST_RAD, gap_opening_radius_m, lens_between_w_k
from .units import celsius_to_kelvin, kelvin_to_celsius
from .validation import require_choice, require_in_range, require_non_negative, require_positive

CONSOLIDATION_LAWS = ("childs-tontowi", "frenkel")
"""How a particle's state grows: the Childs–Tontowi density rate, or Frenkel's viscous
neck growth (see the module docstring)."""


MIN_REFRESH_INTERVAL_S = 1e-7
"""The shortest refresh interval a :class:`Consolidation` takes, s: about a hundredth of the
15 µs beam substeps of LayerScan, and far below any step the kernels need; shorter
would only turn an advance into millions of pieces."""


@dataclass(frozen=True)
class Consolidation:
    """The consolidation kinetics of PA12 (PA2200) and when to refresh the conductances.

    - ``law``: ``"childs-tontowi"`` (the default) or ``"frenkel"`` (:data:`CONSOLIDATION_LAWS`).

    - ``rate_constant_per_s``: A, 1/s (2.11138e10, HSSSimulations.jl's PA2200, after Childs
      & Tontowi 2001).
    - ``activation_temperature_k``: E, K (12400, ibid.).
    - ``melt_coefficient``: β (4.5) and ``melt_exponent``: n (4), dimensionless (ibid.).
    - ``melt_onset_k``, ``melt_end_k``: M rises linearly between them, K (175 °C,
      HSSSimulations.jl's melt curve; 198 °C, the end of the DSC peak in the COMSOL PA12
      SLS model).
    - ``conductance_tolerance``: the relative growth of a contact's conductance past which
      the conductances are recomputed from the states (dimensionless, 0.05): what a
      member's contacts conduct lags its state by at most this share.
    - ``rebuild_tolerance``: the relative growth of the operator's base past which the
      operator is rebuilt (dimensionless, 0.5); below it the growth is exchanged on the
      operator's side. A rebuild costs a new heat model; the exchange, a pass over the
      contacts that have grown.
    - ``consolidated_threshold``: C from which a particle counts as consolidated
      (dimensionless, 0.5: half-way from loose powder to full density).
    - ``refresh_interval_s``: the longest advance between two updates of the states and
      conductances, s (2.5e-4; at least 1e-7). Consolidation is split from the heat step,
      so a neck that grows within an advance conducts only after it; the simulator cuts
      longer advances into pieces. 0.25 ms is the "balanced" preset's step, at which a
      still beam held 50 ms on the physical bed lands where the reference does
      (docs/stability.md); it makes every preset take a still beam's long control steps
      in 0.25 ms pieces there ("fast" then costs what "balanced" does).

    Frenkel's law (``law="frenkel"``) reads, besides the melt range:

    - ``surface_tension_n_m``: γ of the PA12 melt, N/m (0.024: 37.1 mJ/m² at 20 °C,
      Diversified Enterprises' polymer tables, carried to 200 °C at −1 mJ/m² per 14 K).
    - ``reference_viscosity_pa_s``: η_ref, the melt's zero-shear viscosity at
      ``reference_temperature_k``, Pa·s (1.8e4 at 473.15 K: Frenkel's law at the 15 s
      coalescence of virgin PA12 pairs at 200 °C, Polymers 16(5) 612, 2024).
    - ``viscosity_activation_k``: E of η(T) = η_ref·exp(E·(1/T − 1/T_ref)), K (12400, the
      Childs–Tontowi activation temperature).
    """

    rate_constant_per_s: float = 2.11138e10
    activation_temperature_k: float = 12400.0
    melt_coefficient: float = 4.5
    melt_exponent: float = 4.0
    melt_onset_k: float = float(celsius_to_kelvin(175.0))
    melt_end_k: float = float(celsius_to_kelvin(198.0))
    conductance_tolerance: float = 0.05
    rebuild_tolerance: float = 0.5
    consolidated_threshold: float = 0.5
    refresh_interval_s: float = 2.5e-4
    law: str = "childs-tontowi"
    surface_tension_n_m: float = 0.024
    reference_viscosity_pa_s: float = 1.8e4
    reference_temperature_k: float = float(celsius_to_kelvin(200.0))
    viscosity_activation_k: float = 12400.0

    def __post_init__(self):
        require_choice("consolidation law", self.law, CONSOLIDATION_LAWS)
        require_positive("consolidation surface_tension_n_m", self.surface_tension_n_m, "N/m")
        require_positive("consolidation reference_viscosity_pa_s", self.reference_viscosity_pa_s, "Pa·s")
        require_positive("consolidation reference_temperature_k", self.reference_temperature_k, "K")
        require_non_negative("consolidation viscosity_activation_k", self.viscosity_activation_k)
        require_positive("consolidation rate_constant_per_s", self.rate_constant_per_s, "1/s")
        require_positive("consolidation activation_temperature_k", self.activation_temperature_k, "K")
        require_non_negative("consolidation melt_coefficient", self.melt_coefficient)
        require_positive("consolidation melt_exponent", self.melt_exponent)
        require_positive("consolidation melt_onset_k", self.melt_onset_k, "K")
        require_positive("consolidation melt_end_k", self.melt_end_k, "K")
        if not self.melt_end_k > self.melt_onset_k:
            raise ValueError(
                f"consolidation melt_end_k must exceed melt_onset_k, got melt_onset_k={self.melt_onset_k!r} "
                f"and melt_end_k={self.melt_end_k!r} K"
            )
        require_in_range("consolidation conductance_tolerance", self.conductance_tolerance, 1e-6, 1.0)
        interval = self.refresh_interval_s
        if isinstance(interval, bool) or not isinstance(interval, numbers.Real) or not (
                MIN_REFRESH_INTERVAL_S <= interval <= math.inf):
            raise ValueError(f"consolidation refresh_interval_s must be a number of s from {MIN_REFRESH_INTERVAL_S:g} "
                             f"up to inf (inf: refresh after each advance only), got {interval!r}")
        require_in_range("consolidation rebuild_tolerance", self.rebuild_tolerance, 0.0, 100.0)
        require_in_range("consolidation consolidated_threshold", self.consolidated_threshold, 0.0, 1.0)
        if self.law == "frenkel":
            # the Arrhenius factor must stay a number over the melt range, or the rate
            # overflows inside the kernels
            try:
                rates = [math.exp(self.viscosity_activation_k * (1.0 / t - 1.0 / self.reference_temperature_k))
                         for t in (self.melt_onset_k, self.melt_end_k)]
                constant = math.exp(self.viscosity_activation_k / self.reference_temperature_k)
            except OverflowError:
                rates, constant = [math.inf], math.inf
            if not (math.isfinite(constant) and all(math.isfinite(rate) and rate > 0.0 for rate in rates)):
                raise ValueError(
                    f"consolidation viscosity_activation_k={self.viscosity_activation_k!r} K with "
                    f"reference_temperature_k={self.reference_temperature_k!r} K puts η(T) beyond floating point over "
                    f"the melt range: both must give exp(E/T_ref) and exp(E·(1/T − 1/T_ref)) finite and positive"
                )

    def melt_state(self, temperature_k):
        """The melted share a particle reaches at T (dimensionless): linear from the onset
        to the end of melting."""
        span = self.melt_end_k - self.melt_onset_k
        return np.clip((np.asarray(temperature_k, dtype=float) - self.melt_onset_k) / span, 0.0, 1.0)

    def rate_per_s(self, temperature_k, melt_state):
        """k = A·exp(−E/T − β(1 − M)ⁿ), 1/s, where M > 0; 0 where nothing has melted."""
        temperature = np.asarray(temperature_k, dtype=float)
        melt = np.asarray(melt_state, dtype=float)
        rate = self.rate_constant_per_s * np.exp(
            -self.activation_temperature_k / temperature - self.melt_coefficient * (1.0 - melt) ** self.melt_exponent)
        return np.where(melt > 0.0, rate, 0.0)

    def describe(self):
        """The kinetics in one line, for :meth:`~sls_env.dem.simulator.Simulator.describe`."""
        melting = f"melting {kelvin_to_celsius(self.melt_onset_k):g}–{kelvin_to_celsius(self.melt_end_k):g} °C"
        if self.law == "frenkel":
            return (f"Frenkel x²/a = (3/2)(γ/η)t, γ = {self.surface_tension_n_m:g} N/m, η = "
                    f"{self.reference_viscosity_pa_s:.3g} Pa·s at "
                    f"{kelvin_to_celsius(self.reference_temperature_k):g} °C, E = {self.viscosity_activation_k:g} K, "
                    f"{melting}")
        return (f"Childs–Tontowi A = {self.rate_constant_per_s:.4g}/s, E = {self.activation_temperature_k:g} K, "
                f"{melting}")

    def viscosity_pa_s(self, temperature_k):
        """The melt's zero-shear viscosity η(T) = η_ref·exp(E·(1/T − 1/T_ref)), Pa·s."""
        temperature = np.asarray(temperature_k, dtype=float)
        return self.reference_viscosity_pa_s * np.exp(
            self.viscosity_activation_k * (1.0 / temperature - 1.0 / self.reference_temperature_k))

    def frenkel_rate_per_s(self, temperature_k, radius_m, melt_state=1.0):
        """d(x/a)²/dt = (3/2)·γ/(η(T)·a)·M, 1/s: Frenkel's neck growth of particles of
        radius a (m), where M > 0; 0 where nothing has melted."""
        melt = np.asarray(melt_state, dtype=float)
        rate = 1.5 * self.surface_tension_n_m / (self.viscosity_pa_s(temperature_k) * np.asarray(radius_m, dtype=float))
        return np.where(melt > 0.0, rate * melt, 0.0)

    def growth_rate_per_s(self, temperature_k, melt_state, radius_m):
        """The law's rate, 1/s: Childs–Tontowi's k (dC/dt = (1 − C)·k), or Frenkel's
        dC/dt (until C = 1)."""
        if self.law == "frenkel":
            return self.frenkel_rate_per_s(temperature_k, radius_m, melt_state)
        return self.rate_per_s(temperature_k, melt_state)

    def _kinetics(self):
        if self.law == "frenkel":
            # rate = constant·exp(−E/T)·M / a: constant = (3/2)·γ·exp(E/T_ref)/η_ref
            constant = 1.5 * self.surface_tension_n_m * math.exp(
                self.viscosity_activation_k / self.reference_temperature_k) / self.reference_viscosity_pa_s
            return np.array([constant, self.viscosity_activation_k, 0.0, 1.0, self.melt_onset_k,
                             self.melt_end_k - self.melt_onset_k, 1.0])
        return np.array([self.rate_constant_per_s, self.activation_temperature_k, self.melt_coefficient,
                         self.melt_exponent, self.melt_onset_k, self.melt_end_k - self.melt_onset_k, 0.0])


class ConsolidationState:
    """The consolidation of every particle of every member, and the contact conductances
    it gives them.

    ``pairs`` is the bed's :class:`~sls_env.dem.gas_gap.ConductingPairs`; its contact rows
    neck, its other rows (gas neighbours that do not touch) keep their conductance.
    ``gas`` is the :class:`~sls_env.dem.gas_gap.GasGap` when the scene runs
    ``gas_conduction``, else None. Temperatures are ``(N, B)``.
    """

    def __init__(self, params, pairs, radii_m, heat_capacity_j_k, conductivity_w_mk, gas, temperature_k):
        self.params = params
        self._pairs = pairs
        contacts = pairs.pairs[pairs.contact_rows]
        self._contacts = np.ascontiguousarray(contacts)
        radius_i, radius_j = radii_m[contacts[:, 0]], radii_m[contacts[:, 1]]
        distance = pairs.distance_m[pairs.contact_rows]
        opening = np.empty(len(contacts))
        _opening_radii(radius_i, radius_j, distance, opening)
        self._geometry = np.ascontiguousarray(np.stack([
            radius_i, radius_j, distance, np.minimum(radius_i, radius_j),
            pairs.contact_radius_m[pairs.contact_rows], pairs.conductance_w_k[pairs.contact_rows], opening]))
        self._gas = (np.array([0.0, 1.0, 0.0]) if gas is None else
                     np.array([1.0, float(gas.gas_conductivity_w_mk), float(gas.jump_length_m)]))
        self._conductivity = float(conductivity_w_mk)
        self._radii = np.ascontiguousarray(radii_m, dtype=float)
        self._inverse_capacity = 1.0 / np.asarray(heat_capacity_j_k, dtype=float)
        self._kinetics = params._kinetics()
        count, members = temperature_k.shape
        edges = len(contacts)
        self.consolidation = np.zeros((count, members))
        self.melt = np.zeros((count, members))
        self._rate = np.zeros((count, members))
        base_radius, base_w_k = self._geometry[4], self._geometry[5]
        self._neck_radius = np.repeat(base_radius[:, None], members, axis=1)
        self._conductance = np.repeat(base_w_k[:, None], members, axis=1)
        self.operator_w_k = base_w_k.copy()
        self._lowest = base_w_k.copy()
        self._due = np.ones(count, dtype=np.bool_)  # whose √C outgrew its allowance since the last refresh
        self._melting = np.zeros(count, dtype=np.bool_)  # which some member has melted
        self._root_at_refresh = np.zeros((count, members))
        self._allowance = np.full((count, members), np.inf)
        # β·(1 − M)ⁿ as of each particle's M: M moves in only a third of the molten
        # particles' substeps, so the power is taken only where it moved
        self._melt_term = np.zeros((count, members))
        self._scratch = np.zeros((3, count, members))  # the exponentials' arguments and results, flags
        self._rows = np.empty(edges, dtype=np.int64)  # the contacts some member conducts more through, in order
        self._active = np.zeros(1, dtype=np.int64)  # how many of them
        self._excess = np.zeros((edges, members))
        # what the exchange passes per kelvin of difference over an advance, kept until the
        # excess, the advance or the conductivity scale moves (about a tenth of the
        # active contacts' excess moves at a refresh)
        self._share = np.zeros((edges, members))
        self._stale = np.ones(edges, dtype=np.bool_)
        self._above = np.zeros(edges, dtype=np.bool_)  # the contacts in the active set
        # each particle's contacts, in order (rows touch_start[i]:touch_start[i + 1] of
        # touch_contact), so that a refresh visits the due particles' contacts alone
        ends = np.concatenate([contacts[:, 0], contacts[:, 1]])
        order = np.argsort(ends, kind="stable")
        self._touch_contact = np.ascontiguousarray(np.concatenate([np.arange(edges)] * 2)[order], dtype=np.int64)
        self._touch_start = np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=count))]).astype(np.int64)
        self._touched = np.zeros(edges, dtype=np.bool_)
        self._touching = np.empty(edges, dtype=np.int64)
        self._due_rows = np.empty(count, dtype=np.int64)
        self._share_key = np.full(1 + members, np.nan)  # the advance and scales the shares hold
        self.refreshes = 0
        self.rebuilds = 0
        self.reset(np.ones(members, dtype=bool), temperature_k)

    # ------------------------------------------------------------------ queries
    def conductance_w_k(self):
        """Every conducting pair's conductance in the operator, W/K (the contacts' base)."""
        conductance = self._pairs.conductance_w_k.copy()
        conductance[self._pairs.contact_rows] = self.operator_w_k
        return conductance

    def conductance_in_use_w_k(self):
        """What each contact conducts for each member, ``(contacts, B)`` W/K: the operator's
        base plus the member's excess exchanged after each advance."""
        in_use = np.repeat(self.operator_w_k[:, None], self._conductance.shape[1], axis=1)
        rows = self._rows[:self._active[0]]
        in_use[rows] += self._excess[rows]
        return in_use

    def conductance_at_states_w_k(self):
        """What each contact would conduct for each member at the states now, computed
        afresh at every contact, ``(contacts, B)`` W/K: the truth that the held
        conductances track within ``conductance_tolerance``."""
        fresh = copy.deepcopy(self)
        fresh._due[:] = True
        fresh._refresh()
        return fresh._conductance

    # ------------------------------------------------------------------ stepping
    def advance(self, temperature_k, duration_s, conductivity_scale, melted_fraction=None):
        """After an advance of ``duration_s``: exchange over it what the members' contacts
        conduct beyond the operator's (in place on ``temperature_k``), then grow the states
        at the temperatures it ended at. ``melted_fraction`` ``(N, B)``, where the scene
        also runs latent heat, is the melt the latent-heat model holds, which M then
        follows instead of its own linear ramp (one melt for both effects). Returns True
        when the operator must be rebuilt from :meth:`conductance_w_k`."""
        head, tail = self.advance_arguments(conductivity_scale, melted_fraction)
        outcome = consolidate(*head, float(duration_s), temperature_k, *tail)
        self.count_outcome(outcome != 0, outcome == REBUILT)
        return outcome == REBUILT

    def advance_arguments(self, conductivity_scale, melted_fraction=None):
        """What :meth:`advance` passes :func:`consolidate` before its duration and
        temperatures and after them, ``(head, tail)``, for a caller that advances inside
        a compiled call of its own and counts each outcome with :meth:`count_outcome`."""
        given = melted_fraction is not None
        head = (self._contacts, self._rows, self._active, self._excess, self._share, self._stale, self._share_key,
                np.asarray(conductivity_scale, dtype=float), self._inverse_capacity)
        tail = (self._kinetics, self._radii, self.consolidation, self.melt, self._melt_term, self._rate,
                self._root_at_refresh, self._allowance, self._due, self._melting,
                melted_fraction if given else self.melt, given, self._scratch, self._touch_start,
                self._touch_contact, self._touched, self._touching, self._due_rows, *self._refresh_arguments())
        return head, tail

    def count_outcome(self, refreshed, rebuilt):
        """Counts ``refreshed`` advances made through :meth:`advance_arguments` that
        refreshed conductances, ``rebuilt`` of them moving the operator's base."""
        self.refreshes += refreshed
        self.rebuilds += rebuilt

    # multirate stepping (sls_env.dem.multirate) exchanges and grows the beam's
    # neighbourhood after every substep and the rest of the bed once per control step
    def contacts_within(self, mask):
        """The active contacts (those some member conducts more through than the
        operator), in the order :meth:`advance` exchanges them, whose two particles
        ``mask`` ``(N,)`` both marks."""
        rows = self._rows[:self._active[0]]
        pairs = self._contacts[rows]
        return np.ascontiguousarray(rows[mask[pairs[:, 0]] & mask[pairs[:, 1]]])

    def exchange_excess(self, temperature_k, duration_s, conductivity_scale, contacts):
        """The exchange of :meth:`advance` over ``duration_s`` through the active
        ``contacts`` (:meth:`contacts_within`) alone, in place on ``temperature_k``. The
        shares it keeps are those of the last duration asked for: a near set's substeps
        and the far field's control step take theirs afresh when they alternate."""
        _exchange_excess(self._contacts, contacts, len(contacts), self._excess, self._share, self._stale,
                         self._share_key, np.asarray(conductivity_scale, dtype=float), self._inverse_capacity,
                         float(duration_s), temperature_k)

    def gather_rows(self, rows):
        """Copies of the growth states of the particles ``rows``, for :meth:`grow_rows`."""
        members = self.consolidation.shape[1]
        states = {name: np.ascontiguousarray(getattr(self, attribute)[rows]) for name, attribute in _GROWTH_STATES}
        states["radii"] = np.ascontiguousarray(self._radii[rows])
        states["scratch"] = np.zeros((3, len(rows), members))
        return states

    def grow_rows(self, states, temperature_k, duration_s, melted_fraction=None):
        """The growth of :meth:`advance` on gathered ``states`` (:meth:`gather_rows`) at
        their particles' ``temperature_k``, in place on ``states``; whether any of them
        outgrew its allowance (then :meth:`put_rows` and :meth:`refresh`)."""
        given = melted_fraction is not None
        return _grow(temperature_k, float(duration_s), self._kinetics, states["radii"], states["consolidation"],
                     states["melt"], states["melt_term"], states["rate"], states["root_at_refresh"],
                     states["allowance"], states["due"], states["melting"],
                     melted_fraction if given else states["melt"], given, states["scratch"])

    def put_rows(self, rows, states):
        """Gathered states written back over their particles' (which have not been
        refreshed since they were gathered, so that their own flags of what is due are
        the particles'); whether any is due (then :meth:`refresh`)."""
        for name, attribute in _GROWTH_STATES:
            getattr(self, attribute)[rows] = states[name]
        return bool(states["due"].any())

    def regather_rows(self, rows, states):
        """``states`` gathered from ``rows`` (:meth:`gather_rows`) and put back since, taken
        again after a :meth:`refresh`, in place: the refresh moved only the allowances, the
        roots at refresh and the flags of what is due (all cleared)."""
        states["root_at_refresh"][...] = self._root_at_refresh[rows]
        states["allowance"][...] = self._allowance[rows]
        states["due"][...] = False

    def refresh(self):
        """The refresh :meth:`advance` makes after a growth that outgrew an allowance, for
        states put back by :meth:`put_rows`; True when the operator must be rebuilt."""
        return self._refresh()

    def contacts_touching(self, mask):
        """Every contact with a particle ``mask`` ``(N,)`` marks, in order, for
        :meth:`refresh_within`."""
        return np.flatnonzero(mask[self._contacts[:, 0]] | mask[self._contacts[:, 1]])

    def refresh_within(self, rows, contacts):
        """:meth:`refresh` where no particle but ``rows`` (those put back by
        :meth:`put_rows` since the last refresh) can be due and ``contacts`` holds every
        contact of theirs (:meth:`contacts_touching`): the same values, at a cost of those
        contacts and particles rather than the bed's."""
        self.refreshes += 1
        rebuild = _refresh_within(self._contacts, contacts, rows, self._rows, self._active, self._excess, self._stale,
                                  self._radii, self.consolidation, self._root_at_refresh, self._allowance, self._due,
                                  *self._refresh_arguments())
        self.rebuilds += rebuild
        return rebuild

    def advance_outside(self, temperature_k, duration_s, conductivity_scale, mask, melted_fraction=None,
                        grown=None):
        """:meth:`advance` over a control step for the bed outside the near set ``mask``
        ``(N,)``, whose contacts within were exchanged and whose particles were grown
        substep by substep: the other active contacts exchanged, the states grown, then
        ``grown``, ``(rows, states)`` of :meth:`gather_rows`, put back over the near
        particles' growth (the bed's growth of them over the whole step is discarded)."""
        rows = self._rows[:self._active[0]]
        pairs = self._contacts[rows]
        self.exchange_excess(temperature_k, duration_s, conductivity_scale,
                             np.ascontiguousarray(rows[~(mask[pairs[:, 0]] & mask[pairs[:, 1]])]))
        given = melted_fraction is not None
        grew = _grow(temperature_k, float(duration_s), self._kinetics, self._radii, self.consolidation, self.melt,
                     self._melt_term, self._rate, self._root_at_refresh, self._allowance, self._due, self._melting,
                     melted_fraction if given else self.melt, given, self._scratch)
        if grown is not None:  # its flags of what is due replace the whole step's growth's
            self.put_rows(*grown)
            grew = bool(self._due.any())
        return self._refresh_due() if grew else False

    def reset(self, members, temperature_k, melted_fraction=None):
        """Return the masked members to loose powder at ``temperature_k``: C = 0, M the
        melted share of that temperature (or the latent-heat model's, ``melted_fraction``
        ``(N, B)``, where the scene runs it). Returns True when the operator must be rebuilt."""
        melt = (self.params.melt_state(temperature_k[:, members]) if melted_fraction is None
                else melted_fraction[:, members])
        self.consolidation[:, members] = 0.0
        self.melt[:, members] = melt
        _melt_terms(self.melt, self._kinetics, members, self._melt_term)
        self._rate[:, members] = self.params.growth_rate_per_s(temperature_k[:, members], melt, self._radii[:, None])
        self._melting = np.any(self.melt > 0.0, axis=1)
        self._due[:] = True
        return self._refresh()

    # ------------------------------------------------------------------ conductances
    def _refresh(self):
        """Necks and conductances from the states, at the contacts of the particles whose
        √C outgrew its allowance (every other contact is still within the tolerance of
        what it conducts); a new base when it moved past the tolerance (the caller then
        rebuilds the operator); the members' excess over it."""
        self.refreshes += 1
        rebuild = _refresh_contacts(self._contacts, self._rows, self._active, self._excess, self._stale,
                                    self._radii, self.consolidation, self._root_at_refresh, self._allowance,
                                    self._due, *self._refresh_arguments())
        self.rebuilds += rebuild
        return rebuild

    def _refresh_due(self):
        """:meth:`_refresh` through the due particles' contacts alone (:func:`_refresh_within`:
        the same values): a control step's growth of the bed outside a multirate near set
        leaves a few dozen particles of 5000 due, and the pass over every contact took
        0.7 ms of a 7 ms LayerScan vector step."""
        particles, contacts_of_due = _due_contacts(self._due, self._touch_start, self._touch_contact, self._touched,
                                                   self._touching, self._due_rows)
        return self.refresh_within(self._due_rows[:particles], self._touching[:contacts_of_due])

    def _refresh_arguments(self):
        params = self.params
        return (self._geometry, self._neck_radius, self._conductance, self._conductivity, self._gas, *STEP_NODES,
                self._lowest, self.operator_w_k, self._above, float(params.rebuild_tolerance),
                params.conductance_tolerance / (2.0 * self._conductivity))


_GROWTH_STATES = (("consolidation", "consolidation"), ("melt", "melt"), ("melt_term", "_melt_term"),
                  ("rate", "_rate"), ("root_at_refresh", "_root_at_refresh"), ("allowance", "_allowance"),
                  ("due", "_due"), ("melting", "_melting"))
"""The per-particle states :func:`_grow` moves, by the names :meth:`ConsolidationState.gather_rows`
gives them and their attributes."""

REFRESHED, REBUILT = 1, 2
"""What :func:`consolidate` returns besides 0 (the states grew within their allowances):
the conductances were refreshed, or refreshed and the operator's base moved past its
tolerance (the caller rebuilds the operator)."""


@njit(cache=True, nogil=True)
def consolidate(contacts, rows, active, excess, share, stale, share_key, scale, inverse_capacity, duration_s,
                temperature, kinetics, radii, consolidation, melt, melt_term, rate, root_at_refresh, allowance, due,
                melting, melted, follow_melted, scratch, touch_start, touch_contact, touched, touching, due_rows,
                geometry, neck, conductance, solid_w_mk, gas, nodes, weights, lowest, operator, above,
                rebuild_tolerance, allowance_factor):
    """One advance's consolidation in a single call: the exchange of the excess over it,
    the states' growth, and, where some state outgrew its allowance, the refresh of the
    due particles' contacts (:func:`_refresh_within`, the values of
    :func:`_refresh_contacts` at the cost of those contacts: a few dozen particles are
    due at a LayerScan substep, of 5000); returns 0, :data:`REFRESHED` or
    :data:`REBUILT`."""
    _exchange_excess(contacts, rows, active[0], excess, share, stale, share_key, scale, inverse_capacity,
                     duration_s, temperature)
    if not _grow(temperature, duration_s, kinetics, radii, consolidation, melt, melt_term, rate, root_at_refresh,
                 allowance, due, melting, melted, follow_melted, scratch):
        return 0
    particles, contacts_of_due = _due_contacts(due, touch_start, touch_contact, touched, touching, due_rows)
    if _refresh_within(contacts, touching[:contacts_of_due], due_rows[:particles], rows, active, excess, stale, radii,
                       consolidation, root_at_refresh, allowance, due, geometry, neck, conductance, solid_w_mk, gas,
                       nodes, weights, lowest, operator, above, rebuild_tolerance, allowance_factor):
        return REBUILT
    return REFRESHED


@njit(cache=True, nogil=True)
def _due_contacts(due, touch_start, touch_contact, touched, touching, due_rows):
    """The due particles into ``due_rows`` and every contact of theirs, once each, into
    ``touching`` (``touched`` marks them on the way and is left clear); returns how many
    of each."""
    particles = contacts_of_due = 0
    for i in range(due.shape[0]):
        if due[i]:
            due_rows[particles] = i
            particles += 1
            for q in range(touch_start[i], touch_start[i + 1]):
                p = touch_contact[q]
                if not touched[p]:
                    touched[p] = True
                    touching[contacts_of_due] = p
                    contacts_of_due += 1
    for q in range(contacts_of_due):
        touched[touching[q]] = False
    return particles, contacts_of_due


@njit(cache=True, nogil=True, inline="always")
def _move_base(lowest, operator, rebuild_tolerance):
    """Whether the smallest conductances ``lowest`` left the operator's base by more than
    the tolerance (below it, or above it by ``rebuild_tolerance``); if so the base
    ``operator`` takes them (in place)."""
    for p in range(lowest.shape[0]):
        if lowest[p] < operator[p] or lowest[p] > operator[p] * (1.0 + rebuild_tolerance):
            operator[:] = lowest
            return True
    return False


@njit(cache=True, nogil=True)
def _refresh_contacts(contacts, rows, active, excess, stale, radii, consolidation, root_at_refresh, allowance, due,
                      geometry, neck, conductance, solid_w_mk, gas, nodes, weights, lowest, operator, above,
                      rebuild_tolerance, allowance_factor):
    """The necks and conductances of the due particles' contacts, a new base in
    ``operator`` (in place) when the smallest conductances moved past the tolerance, the
    members' excess over it and the due particles' allowances; returns whether the base
    moved."""
    _update_necks(contacts, geometry, consolidation, due, neck, conductance, solid_w_mk, gas, nodes, weights,
                  lowest)
    rebuild = _move_base(lowest, operator, rebuild_tolerance)
    active[0] = _split_excess(contacts, due, rebuild, conductance, operator, above, rows, excess, stale)
    _set_allowance(contacts, conductance, radii, allowance_factor, consolidation, due, allowance, root_at_refresh)
    due[:] = False
    return rebuild


@njit(cache=True, nogil=True)
def _refresh_within(contacts, touching, particles, rows, active, excess, stale, radii, consolidation, root_at_refresh,
                    allowance, due, geometry, neck, conductance, solid_w_mk, gas, nodes, weights, lowest, operator,
                    above, rebuild_tolerance, allowance_factor):
    """:func:`_refresh_contacts` where no particle but ``particles`` is due and
    ``touching`` lists every contact of theirs: the same values, with the passes over
    every contact and particle cut to these but the active set's, which is kept in the
    order of all contacts."""
    for q in range(touching.shape[0]):
        p = touching[q]
        i, j = contacts[p, 0], contacts[p, 1]
        if due[i] or due[j]:
            _update_neck(p, i, j, geometry, consolidation, neck, conductance, solid_w_mk, gas, nodes, weights, lowest)
    rebuild = _move_base(lowest, operator, rebuild_tolerance)
    active[0] = _split_excess(contacts, due, rebuild, conductance, operator, above, rows, excess, stale)
    for i in particles:
        if due[i]:
            allowance[i] = np.inf
    for q in range(touching.shape[0]):
        _bound_allowance(touching[q], contacts, conductance, due, allowance)
    for i in particles:
        if due[i]:
            _scale_allowance(i, allowance_factor, radii, consolidation, allowance, root_at_refresh)
            due[i] = False
    return rebuild


@njit(cache=True, nogil=True, inline="always")
def _power(base, exponent):
    """baseⁿ: by products for the small whole n the kinetics use (n = 4: two roundings,
    within 2 ulp of ``pow``, at a tenth of its cost), else ``pow``."""
    if exponent == 4.0:
        square = base * base
        return square * square
    if exponent == 1.0:
        return base
    return base ** exponent


@njit(cache=True, nogil=True)
def _melt_terms(melt, kinetics, members, out):
    """β·(1 − M)ⁿ of the masked members, as :func:`_grow` takes it."""
    coefficient, exponent = kinetics[2], kinetics[3]
    for i in range(melt.shape[0]):
        for b in range(melt.shape[1]):
            if members[b]:
                out[i, b] = coefficient * _power(1.0 - melt[i, b], exponent)


@njit(cache=True, nogil=True)
def _opening_radii(radius_i, radius_j, distance, out):
    for p in range(out.shape[0]):
        out[p] = gap_opening_radius_m(radius_i[p], radius_j[p], distance[p])


_LOG2_E = 1.4426950408889634
_LN2_HIGH = 6.93147180369123816490e-01  # ln 2 in its leading 32 bits: k·ln2 is exact for |k| < 2²⁰
_LN2_LOW = 1.90821492927058770002e-10
_POWERS_OF_TWO = np.ldexp(1.0, -np.arange(1076))  # 2⁻ᵏ, k = 0 … 1075


@njit(cache=True, nogil=True, inline="always")
def _reduced(x):
    """2ᵏ and e^r − 1 with x = k·ln 2 + r, |r| ≤ ln2/2, for −745.2 ≤ x ≤ 0: the C library's
    exp and expm1 are calls the compiler cannot run in vector lanes, these are plain
    arithmetic and a table look-up. The Taylor series of e^r − 1 to r¹³ leaves 1e-17 of it."""
    k = math.floor(x * _LOG2_E + 0.5)
    if not -1075.0 <= k <= 0.0:
        # NaN (an advance gone unstable, which the caller reports after it) must not read
        # outside the table: it stays NaN through r
        k = 0.0
    r = (x - k * _LN2_HIGH) - k * _LN2_LOW
    p = 1.0 / 6227020800.0
    p = 1.0 / 479001600.0 + r * p
    p = 1.0 / 39916800.0 + r * p
    p = 1.0 / 3628800.0 + r * p
    p = 1.0 / 362880.0 + r * p
    p = 1.0 / 40320.0 + r * p
    p = 1.0 / 5040.0 + r * p
    p = 1.0 / 720.0 + r * p
    p = 1.0 / 120.0 + r * p
    p = 1.0 / 24.0 + r * p
    p = 1.0 / 6.0 + r * p
    p = 0.5 + r * p
    return _POWERS_OF_TWO[int(-k)], r + r * (r * p)


@njit(cache=True, nogil=True, inline="always")
def _exp(x):
    """e^x for x ≤ 0, within 2 ulp of ``math.exp`` down to x = −708, where e^x turns
    subnormal (and 0 below −745.2, as there: 2⁻¹⁰⁷⁵ is the table's 0)."""
    scale, reduced = _reduced(max(x, -745.2))
    return scale + scale * reduced


@njit(cache=True, nogil=True, inline="always")
def _expm1(x):
    """e^x − 1 for x ≤ 0, within 2 ulp of ``math.expm1`` (exactly e^r − 1 where |x| ≤
    ln2/2). Below x = −40, e^x is under half an ulp of 1 and the result −1, as there; the
    bound keeps 2ᵏ clear of the subnormals, which cost a hundred cycles each."""
    scale, reduced = _reduced(max(x, -40.0))
    return (scale - 1.0) + scale * reduced


@njit(cache=True, nogil=True)
def _exp_in_place(values):
    """e^x of each value (≤ 0), in place: a loop of its own over one array, which the
    compiler runs in vector lanes (within a larger kernel it keeps it scalar)."""
    for k in range(values.shape[0]):
        values[k] = _exp(values[k])


@njit(cache=True, nogil=True)
def _expm1_in_place(values):
    """e^x − 1 of each value (≤ 0), in place, as :func:`_exp_in_place`."""
    for k in range(values.shape[0]):
        values[k] = _expm1(values[k])


RUN_GAP_ROWS = 16
"""Melting rows with at most this many rows between them are grown as one run, the rows
between with them (their passes change nothing: no member has melted them). Merging costs these
rows' vector work, where a run of its own costs a call of each pass (about 0.7 µs a run
for the six): 30 steps into an 8-member LayerScan-v1 easy batch, 2,439 of 5,000 rows
melt, in 243 runs of about 10 rows over rows 0–4,781; merged across gaps of 16 they are
26 runs over 3,119 rows, and the advance's growth runs 1.24× faster than over the
whole span (gaps of 4: 1.15×, 32: 1.28×, 64: 1.20×, 128: 1.08×; medians of 15 alternated
rounds in one process). A batch with a member preheated past the melt onset (hard draws
±6 K about 172 °C, the onset is 175 °C) melts every row, and gains nothing."""


@njit(cache=True, nogil=True)
def _grow(temperature, duration_s, kinetics, radii, consolidation, melt, melt_term, rate, root_at_refresh, allowance,
          due, melting, melted, follow_melted, scratch):
    """One advance of every particle's melt and consolidation state, in place: M rises to
    the melted share of the new T (never falls; with ``follow_melted``, M is ``melted``,
    the latent-heat model's melt, itself one-way), k is the law's rate at the new (T, M),
    and ∫k dt is taken by the trapezoid rule between the advance's start and end rates
    (exact at constant T and M): Childs–Tontowi's C relaxes by exp(−∫k dt), Frenkel's
    grows by ∫k dt up to 1. ``melting`` marks the particles some member has melted (past
    the onset, or with some melt to follow), ``due`` those whose √C has grown past its
    allowance for some member since their contacts were last computed; returns whether
    any has. ``melt_term`` holds β·(1 − M)ⁿ as of ``melt``, and is taken afresh only where
    M moved.

    Only the melting rows are grown, in runs of consecutive rows (:data:`RUN_GAP_ROWS`):
    a row no member has melted holds M = 0 and keeps its C and k, so that its passes
    would change nothing. The beam's path leaves the melting rows scattered over nearly
    the whole cell order, half of it a LayerScan bed's rows at mid-episode."""
    onset = kinetics[4]
    members = temperature.shape[1]
    count = temperature.shape[0]
    grew = False
    first = last = -1
    for i in range(count + 1):
        if i < count and not melting[i]:
            # a particle no member has melted yet costs one pass over its temperatures
            for b in range(members):
                if temperature[i, b] > onset or (follow_melted and melted[i, b] > 0.0):
                    melting[i] = True
                    break
        if i < count and melting[i]:
            if first < 0:
                first = i
            last = i
        elif first >= 0 and (i == count or i - last > RUN_GAP_ROWS):
            # every row of the run is marked by now, and the next melting row is more than the gap away
            grew |= _grow_rows(first, last, temperature, duration_s, kinetics, radii, consolidation, melt, melt_term,
                               rate, root_at_refresh, allowance, due, melting, melted, follow_melted, scratch)
            first = -1
    return grew


@njit(cache=True, nogil=True)
def _grow_rows(first, last, temperature, duration_s, kinetics, radii, consolidation, melt, melt_term, rate,
               root_at_refresh, allowance, due, melting, melted, follow_melted, scratch):
    """:func:`_grow`'s advance of rows ``first..last``. The exponentials run in passes of
    their own over these rows, through ``scratch`` ``(3, N, B)``: :func:`_exp` and
    :func:`_expm1` are arithmetic, which the compiler runs in vector lanes over a flat
    loop of two arrays (the members of one particle, with their many arrays, are too few
    and too entangled for it), within 2 ulp of the C library's. The melt step
    (:func:`_melt_and_exponents`) and Childs–Tontowi's relaxation (:func:`_relax_states`)
    run as flat passes of plain selects over the same rows; Frenkel's law stays row by
    row."""
    constant, frenkel = kinetics[0], kinetics[6]
    members = temperature.shape[1]
    exponent_of, decay = scratch[0], scratch[1]
    # flat views over whole rows, indexed from 0: a slice of rows loses its layout, an
    # index from an offset its sign, and either loop then its lanes
    start, stop = first * members, (last + 1) * members
    arrhenius = exponent_of.reshape(-1)[start:stop]
    hot = temperature.reshape(-1)[start:stop]
    # without a melt to follow, ``melted`` is M itself, which the pass writes: it reads T
    # in its place (and ignores it), so that no argument it writes aliases one it reads
    _melt_and_exponents(hot, melt.reshape(-1)[start:stop], melted.reshape(-1)[start:stop] if follow_melted else hot,
                        follow_melted, melt_term.reshape(-1)[start:stop], kinetics, arrhenius)
    _exp_in_place(arrhenius)
    if frenkel <= 0.0:
        relax, held_rate = decay.reshape(-1)[start:stop], rate.reshape(-1)[start:stop]
        _relax_exponents(held_rate, arrhenius, constant, duration_s, relax)
        _expm1_in_place(relax)
        return _relax_states(first, last, melting, constant, members, melt.reshape(-1)[start:stop], arrhenius,
                             relax, held_rate, consolidation.reshape(-1)[start:stop],
                             root_at_refresh.reshape(-1)[start:stop], allowance.reshape(-1)[start:stop], due,
                             scratch[2].reshape(-1)[start:stop])
    grew = False
    for i in range(first, last + 1):
        if not melting[i]:
            continue
        for b in range(members):
            m = melt[i, b]
            if m <= 0.0:
                continue
            c = consolidation[i, b]
            new_rate = constant * exponent_of[i, b] * m / radii[i]
            c = min(c + 0.5 * (rate[i, b] + new_rate) * duration_s, 1.0)
            rate[i, b] = new_rate
            consolidation[i, b] = c
            if math.sqrt(c) - root_at_refresh[i, b] > allowance[i, b]:
                due[i] = True
                grew = True
    return grew


@njit(cache=True, nogil=True)
def _relax_exponents(held_rate, arrhenius, constant, duration_s, out):
    """−∫k dt by the trapezoid rule, between the held rate and the new one, k = constant·exp(…)."""
    for k in range(out.shape[0]):
        out[k] = -0.5 * (held_rate[k] + constant * arrhenius[k]) * duration_s


@njit(cache=True, nogil=True, error_model="numpy")
def _melt_and_exponents(temperature, melt, melted, follow_melted, melt_term, kinetics, out):
    """:func:`_grow`'s melt step over flat rows: M rises to the melted share of T (or is
    ``melted``, with ``follow_melted``), β·(1 − M)ⁿ is taken afresh where M moved, and
    out = −E/T − β(1 − M)ⁿ. Plain selects, which run in vector lanes where a branch per
    entry (M moves in about a third of them, at random) kept the loop scalar and
    mispredicted; numba's default error model would also test every division for a zero
    divisor, a branch of its own, where the numpy model divides as IEEE 754 does (T is
    never 0 K here). Rows no member melts are below the onset in every member and hold
    M = 0, so they keep their M and β-term."""
    constant, activation, coefficient, exponent, onset, span, frenkel = kinetics
    fourth = exponent == 4.0
    for k in range(out.shape[0]):
        t, held = temperature[k], melt[k]
        ramp = max(held, min((t - onset) / span, 1.0)) if t > onset else held
        m = melted[k] if follow_melted else ramp
        left = 1.0 - m
        square = left * left
        term = coefficient * (square * square if fourth else _power(left, exponent))
        moved = m != held
        melt[k] = m
        melt_term[k] = term if moved else melt_term[k]
        out[k] = -activation / t - melt_term[k]


@njit(cache=True, nogil=True, error_model="numpy")
def _relax_states(first, last, melting, constant, members, melt, arrhenius, decay, rate, consolidation,
                  root_at_refresh, allowance, due, outgrew):
    """Childs–Tontowi's step of :func:`_grow` over the flat rows ``first..last``: where
    M > 0, C relaxes by its decay and k takes the new rate; ``outgrew`` (a flat scratch of
    its own: an argument that may alias another makes the compiled loop fall back to its
    scalar version) marks where √C passed its allowance, and its rows are marked ``due``.
    Plain selects over the flat rows, which run in vector lanes (√C included), where a
    branch per entry kept them scalar; entries with M = 0 keep their C and k, as rows no
    member melts do (their M is 0). Returns whether any row is due."""
    for k in range(melt.shape[0]):
        active = melt[k] > 0.0
        c = consolidation[k]
        relaxed = c - (1.0 - c) * decay[k]
        rate[k] = constant * arrhenius[k] if active else rate[k]
        consolidation[k] = relaxed if active else c
        passed = math.sqrt(relaxed) - root_at_refresh[k] > allowance[k]
        outgrew[k] = 1.0 if active & passed else 0.0
    grew = False
    for i in range(first, last + 1):
        if not melting[i]:
            continue
        base = (i - first) * members
        for b in range(members):
            if outgrew[base + b] != 0.0:
                due[i] = True
                grew = True
                break
    return grew


@njit(cache=True, nogil=True)
def _update_necks(contacts, geometry, consolidation, due, neck, conductance, solid_w_mk, gas, nodes, weights,
                  lowest):
    """Each contact's neck x = max(a₀, r_min·√min(C_i, C_j)) for each member and, where it
    moved, its conductance: 2·k_s·x plus what is left of the gas lens, updated by the
    stretch of lens the neck took over (or the contact's own value, back at a₀). Writes
    each contact's smallest conductance over the members into ``lowest``. Only the
    contacts of ``due`` particles are visited: x = r_min·√min(C_i, C_j) moves by at most
    r_min·max(Δ√C_i, Δ√C_j), so a contact neither of whose particles outgrew its
    allowance is still within the tolerance of the value it holds."""
    for p in range(contacts.shape[0]):
        i, j = contacts[p, 0], contacts[p, 1]
        if due[i] or due[j]:
            _update_neck(p, i, j, geometry, consolidation, neck, conductance, solid_w_mk, gas, nodes, weights, lowest)


@njit(cache=True, nogil=True, inline="always")
def _update_neck(p, i, j, geometry, consolidation, neck, conductance, solid_w_mk, gas, nodes, weights, lowest):
    """:func:`_update_necks` at contact ``p``, of particles ``i`` and ``j``."""
    radius_i, radius_j, distance, smaller, base_radius, base_w_k, opening = geometry
    has_gas, gas_w_mk, jump_m = gas[0] > 0.0, gas[1], gas[2]
    least = np.inf
    for b in range(consolidation.shape[1]):
        x = max(base_radius[p], smaller[p] * math.sqrt(min(consolidation[i, b], consolidation[j, b])))
        old = neck[p, b]
        if x != old:
            if x == base_radius[p]:
                value = base_w_k[p]
            else:
                value = conductance[p, b] + 2.0 * solid_w_mk * (x - old)
                if has_gas:
                    value -= lens_between_w_k(radius_i[p], radius_j[p], distance[p], max(old, opening[p]),
                                              max(x, opening[p]), solid_w_mk, gas_w_mk, jump_m, nodes, weights,
                                              STEP_WIDEST_RAD)
            conductance[p, b] = value
            neck[p, b] = x
        least = min(least, conductance[p, b])
    lowest[p] = least


@njit(cache=True, nogil=True)
def _split_excess(contacts, due, everywhere, conductance, operator, above, rows, excess, stale):
    """The contacts some member conducts more through than the operator (``above``, and
    in ``rows``, in order) and each member's excess (into their rows of ``excess``);
    returns how many. Only the contacts of ``due`` particles are looked at again unless
    ``everywhere`` (the operator moved): no other contact's conductance has. Marks
    ``stale`` the contacts whose excess moved or that left the active set, whose exchange
    shares are then taken afresh."""
    count = 0
    for p in range(conductance.shape[0]):
        if everywhere or due[contacts[p, 0]] or due[contacts[p, 1]]:
            is_above = False
            for b in range(conductance.shape[1]):
                if conductance[p, b] > operator[p]:
                    is_above = True
                    break
            above[p] = is_above
            if is_above:
                for b in range(conductance.shape[1]):
                    value = conductance[p, b] - operator[p]
                    if value != excess[p, b]:
                        excess[p, b] = value
                        stale[p] = True
            else:
                stale[p] = True
        if above[p]:
            rows[count] = p
            count += 1
    return count


@njit(cache=True, nogil=True)
def _set_allowance(contacts, conductance, radii, factor, consolidation, due, allowance, root_at_refresh):
    """How far √C_i may grow before some contact of particle i may have gained more than
    the tolerance: x grows by at most r_min·Δ√C, and G by at most 2·k_s·Δx (the gas lens
    outside a neck only shrinks as it widens), so a growth of √C_i below
    tolerance·min_j G_ij / (2·k_s·r_i) at every particle keeps every contact within it.
    ``factor`` is tolerance / (2·k_s); particles without contacts may grow without limit.
    Set afresh for the ``due`` particles, whose contacts were all just computed; the
    others' allowance and √C at refresh stay as they were: a contact of theirs computed
    since (for a due neighbour) holds a value nearer the truth, and G only grows, which
    leaves the old allowance on the safe side."""
    for i in range(allowance.shape[0]):
        if due[i]:
            allowance[i] = np.inf
    for p in range(contacts.shape[0]):
        _bound_allowance(p, contacts, conductance, due, allowance)
    for i in range(allowance.shape[0]):
        if due[i]:
            _scale_allowance(i, factor, radii, consolidation, allowance, root_at_refresh)


@njit(cache=True, nogil=True, inline="always")
def _bound_allowance(p, contacts, conductance, due, allowance):
    """Contact p's conductance bounds the allowance of each of its due particles."""
    i, j = contacts[p, 0], contacts[p, 1]
    if not (due[i] or due[j]):
        return
    for b in range(conductance.shape[1]):
        value = conductance[p, b]
        if due[i]:
            allowance[i, b] = min(allowance[i, b], value)
        if due[j]:
            allowance[j, b] = min(allowance[j, b], value)


@njit(cache=True, nogil=True, inline="always")
def _scale_allowance(i, factor, radii, consolidation, allowance, root_at_refresh):
    """Due particle i's smallest contact conductance as the growth of √C_i it allows, and
    the √C_i it is measured from."""
    for b in range(allowance.shape[1]):
        allowance[i, b] *= factor / radii[i]
        root_at_refresh[i, b] = math.sqrt(consolidation[i, b])


@njit(cache=True, nogil=True)
def _exchange_excess(contacts, rows, count, excess, share, stale, share_key, scale, inverse_capacity, duration_s,
                     temperature):
    """Each active contact's excess conductance G (times the member's conductivity scale)
    as the exact two-body exchange over ``duration_s``, pair after pair, in place. The
    share (1 − e^{−λΔt})/(1/C_i + 1/C_j) of each contact is kept in ``share`` for the
    advance and scales in ``share_key`` and taken afresh where they or the excess moved
    (``stale``)."""
    members = temperature.shape[1]
    fresh = share_key[0] != duration_s
    for b in range(members):
        fresh = fresh or share_key[1 + b] != scale[b]
    if fresh:
        share_key[0] = duration_s
        share_key[1:] = scale
    for row in range(count):
        p = rows[row]
        i, j = contacts[p, 0], contacts[p, 1]
        inverse_i, inverse_j = inverse_capacity[i], inverse_capacity[j]
        if fresh or stale[p]:
            inverse_sum = inverse_i + inverse_j
            for b in range(members):
                conductance = excess[p, b] * scale[b]
                share[p, b] = (-math.expm1(-conductance * inverse_sum * duration_s) / inverse_sum
                               if conductance > 0.0 else 0.0)
            stale[p] = False
        # a share of 0 moves nothing: T ± 0 is T
        for b in range(members):
            heat = share[p, b] * (temperature[j, b] - temperature[i, b])
            temperature[i, b] += heat * inverse_i
            temperature[j, b] -= heat * inverse_j
