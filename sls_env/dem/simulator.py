"""The simulator: a scene's effects assembled once, advanced in time.

A static bed (no mechanical effect) finds its contacts, builds its conduction operator
and locates its surface once, at construction; advancing it is then only temperature
integration. A moving bed re-finds contacts through a Verlet list and re-assembles the
heat operator on each mechanical step.

Temperatures carry an optional batch dimension: ``batch_size=B`` runs B independent
thermal histories (each with its own laser power, beam position and conductivity scale)
on one shared bed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import absorption, mechanics
from . import contacts as contact_search
from .beam_share import BeamShare, measured_absorptance
from .conductance import LaplacianPattern, conduction_laplacian
from .consolidation import ConsolidationState
from .effects import HEAT_EFFECTS, KNOWN_EFFECTS
from .energy import EnergyLedger
from .gas_gap import conducting_pairs
from .geometry import visible_fraction_from_above
from .heat import BACKENDS, HeatModel
from .integrators import equal_steps, finite_or_raise, make_integrator
from .laser import BeamFootprint, LaserDeposit
from .latent_heat import MeltState
from .melt_lanes import lanes_for
from .units import kelvin_to_celsius
from .validation import require_choice, require_positive

if TYPE_CHECKING:
    from .integrators import (
        RKL2,
        ExplicitEuler,
        Exponential,
        SubsteppedEuler,
        ThetaMethod,
    )
    from .scene import Scene

    Integrator = ExplicitEuler | SubsteppedEuler | RKL2 | ThetaMethod | Exponential

VERLET_SKIN_FRACTION = 0.3
"""Verlet-list skin as a share of the smallest radius (dimensionless): candidate pairs
are re-searched only after some particle has moved half of it."""


class Simulator:
    """Advances one scene. ``integrator`` names the temperature scheme of a static bed
    (see :mod:`sls_env.dem.integrators`); ``mechanical_step_s`` defaults to the contact
    laws' safe step and may not exceed their critical step. ``backend`` picks how the
    explicit schemes evaluate the heat rate (see :data:`sls_env.dem.heat.BACKENDS`)."""

    def __init__(self, scene: Scene, integrator: str | Integrator = "substepped_euler", batch_size: int | None = None,
                 mechanical_step_s: float | None = None, backend: str = "compiled") -> None:
        if batch_size is not None and (int(batch_size) != batch_size or batch_size < 1):
            raise ValueError(f"batch_size must be a positive integer or None, got {batch_size!r}")
        self.scene = scene
        self.backend = require_choice("backend", backend, BACKENDS)
        self.effects = scene.effects
        self.batch_size = batch_size
        self._members = 1 if batch_size is None else int(batch_size)
        self.moves = not scene.is_static
        if self.moves and batch_size is not None:
            raise ValueError("batch_size needs a static bed: a moving bed cannot be shared by a batch")
        self.particles = scene.particles.copy()
        self.integrator = make_integrator(integrator)
        self.heat_capacity_j_k = self.particles.masses_kg * scene.material.specific_heat_j_kgk
        self.time_s = 0.0
        self._time_carry_s = 0.0  # Kahan compensation of the clock (see ``advance``)
        self.contact_pairs = np.empty((0, 2), dtype=np.int64)
        self.wall_conductance_w_k = np.zeros(self.particles.count)

        initial = np.broadcast_to(np.asarray(scene.initial_temperature_k, dtype=float), (self.particles.count,))
        self._temperature_k = np.repeat(initial[:, None], self._members, axis=1)
        self._initial_temperature_k = initial.copy()
        self._melt = None  # the melted fractions, kept only where the scene calls for latent heat
        if "latent_heat" in self.effects:
            self._melt = MeltState(scene.latent_heat, self.particles.masses_kg, scene.material.specific_heat_j_kgk,
                                   self._temperature_k, lanes=lanes_for)
        self.ledger = EnergyLedger(self._members, self.heat_capacity_j_k, self._temperature_k, self._melt)

        self._visible_fraction = self._find_visible_fraction()
        self.exposed_area_m2 = self._visible_fraction * np.pi * self.particles.radii_m**2
        self._conductivity_scale = np.ones(self._members)
        self._conducting = None  # the pairs of gas conduction and consolidation, found once
        self._consolidation = None
        if "gas_conduction" in self.effects or "consolidation" in self.effects:
            self._set_up_powder()
        if self.moves:
            self._set_up_mechanics(mechanical_step_s)
        if self.runs_heat:
            self._build_heat_model()

        self.footprint = None
        self.beam_share = None
        """Each member's share of its beam (:class:`~sls_env.dem.beam_share.BeamShare`):
        the power gain, absorption scale and uneven bed of a caller that deposits through
        :meth:`advance_deposit`; None without a laser."""
        self._deposit = None  # the absorbed shares at the beam centres now, made when first needed
        if "laser" in self.effects:
            if "depth_absorption" in self.effects:
                self.footprint = absorption.DepthFootprint(scene.laser, scene.depth_absorption,
                                                           self.particles.positions_m,
                                                           self.particles.radii_m, self._visible_fraction)
            else:
                self.footprint = BeamFootprint(scene.laser, self.particles.positions_m, self.particles.radii_m,
                                               self._visible_fraction)
            self.beam_share = BeamShare(self._members, self.particles.count, measured_absorptance(scene), self.ledger)
            self._beam_center_m = np.tile(np.asarray(scene.laser.center_m, dtype=float), (self._members, 1))
            self._laser_power_w = np.full(self._members, float(scene.laser.power_w))

    # ------------------------------------------------------------------ queries
    @property
    def runs_heat(self) -> bool:
        return any(name in HEAT_EFFECTS for name in self.effects)

    @property
    def temperature_k(self) -> NDArray[np.float64]:
        """``(N,)`` without a batch, ``(B, N)`` with one (a copy)."""
        return self._per_member(self._temperature_k)

    def _per_member(self, state):
        """A copy of an ``(N, B)`` per-particle state in the public shape: ``(N,)``
        without a batch, ``(B, N)`` with one."""
        return state[:, 0].copy() if self.batch_size is None else state.T.copy()

    def temperatures_k_view(self) -> NDArray[np.float64]:
        """The ``(N, B)`` temperature array itself, K (B = 1 without a batch), for
        per-step bookkeeping that must not pay for a copy: read it, never write it."""
        return self._temperature_k

    @property
    def temperature_c(self) -> NDArray[np.float64]:
        return kelvin_to_celsius(self.temperature_k)

    @property
    def melted_fraction(self) -> NDArray[np.float64] | None:
        """Each particle's melted fraction f (dimensionless, 0–1), shaped as
        :attr:`temperature_k` (a copy); None for a scene without latent heat."""
        return None if self._melt is None else self._per_member(self._melt.fraction)

    @property
    def consolidation(self) -> NDArray[np.float64] | None:
        """Each particle's consolidation state C (0 loose powder, 1 fully dense), shaped as
        :attr:`temperature_k` (a copy); None for a scene without consolidation."""
        return None if self._consolidation is None else self._per_member(self._consolidation.consolidation)

    @property
    def consolidated(self) -> NDArray[np.bool_] | None:
        """Whether each particle has consolidated, C ≥ the scene's
        ``consolidation.consolidated_threshold``, shaped as :attr:`temperature_k`; None
        for a scene without consolidation."""
        state = self.consolidation
        return None if state is None else state >= self.scene.consolidation.consolidated_threshold

    @property
    def beam_center_m(self) -> NDArray[np.float64]:
        return self._beam_center_m[0].copy() if self.batch_size is None else self._beam_center_m.copy()

    @property
    def conductivity_scale(self) -> NDArray[np.float64]:
        """Each batch member's factor on its contact conductances, ``(B,)`` (B = 1 without
        a batch; a copy). All ones unless :meth:`set_conductivity_scale` changed it."""
        return self._conductivity_scale.copy()

    def stability_limit_s(self) -> float | NDArray[np.float64]:
        """The forward-Euler bound of the current conductance graph and temperatures."""
        return self.heat_model.stability_limit_s(self._temperature_k)

    def center_particle(self, beam_center_m: ArrayLike | None = None) -> int:
        """Index of the surface particle nearest the beam centre (where the paper measures)."""
        center = self.scene.laser.center_m if beam_center_m is None else beam_center_m
        return int(self.footprint.nearest_particles(center)[0])

    def energy_balance_error_j(self) -> float | NDArray[np.float64]:
        """Stored heat gained minus heat booked for every effect, J per batch member."""
        error = self.ledger.balance_error_j(self._temperature_k)
        return float(error[0]) if self.batch_size is None else error

    def describe(self) -> str:
        """What this scene runs and what it skips, in words a user can check."""
        scene = self.scene
        lines = [
            f"Scene {scene.name!r}: {self.particles.count} particles, {self.particles.dimension}D bed, "
            f"box {' × '.join(f'{size * 1e3:g}' for size in scene.box.size_m)} mm",
        ]
        details = {
            "conduction": f"{scene.conductance.model} conductance, {len(self.contact_pairs)} contacts"
            + (f", λ_c = {scene.conductance.constant_w_k:.3g} W/K" if scene.conductance.model == "constant" else ""),
            "wall_conduction": f"{int(np.count_nonzero(self.wall_conductance_w_k))} particles on "
            f"{len(scene.box.planes())} planes at {kelvin_to_celsius(scene.surroundings.wall_temperature_k):g} °C",
            "convection": f"h = {scene.surroundings.convection_coefficient_w_m2k:g} W/(m²·K) on "
            f"{int(np.count_nonzero(self.exposed_area_m2))} surface particles",
            "radiation": f"ζ = {scene.material.emissivity:g} to "
            f"{kelvin_to_celsius(scene.surroundings.ambient_temperature_k):g} °C",
            "laser": (
                f"r_l = {scene.laser.radius_m * 1e6:g} µm, absorbed through the depth (below)"
                if "depth_absorption" in self.effects
                else f"{scene.laser.footprint} footprint, r_l = {scene.laser.radius_m * 1e6:g} µm, "
                f"absorbed fraction {scene.laser.absorbed_fraction:.4g}"
                if scene.laser is not None
                else ""
            ),
            "depth_absorption": self.footprint.describe() if "depth_absorption" in self.effects else "",
            "contact_forces": f"{scene.mechanics.normal_model} normal, "
            f"restitution {scene.mechanics.restitution_coefficient:g}, "
            f"μ = {scene.mechanics.friction_coefficient:g}",
            "wall_forces": f"k_b = {scene.mechanics.wall_stiffness_n_m:g} N/m",
            "gravity": f"g = {tuple(scene.gravity_m_s2)} m/s²",
            "latent_heat": (
                f"L = {scene.latent_heat.latent_heat_j_kg / 1e3:g} kJ/kg over "
                f"{kelvin_to_celsius(scene.latent_heat.onset_k):g}–{kelvin_to_celsius(scene.latent_heat.end_k):g} °C, "
                f"peak {kelvin_to_celsius(scene.latent_heat.peak_k):g} °C, one-way melt"
                + ("" if scene.latent_heat.melt_specific_heat_j_kgk is None
                   else f", melt c_p {scene.latent_heat.melt_specific_heat_j_kgk:g} J/(kg·K)")
                if scene.latent_heat is not None
                else ""
            ),
            "gas_conduction": (
                f"k_g = {scene.gas_gap.gas_conductivity_w_mk:g} W/(m·K), "
                f"ℓ = {scene.gas_gap.jump_length_m * 1e6:.3g} µm, "
                f"reach {scene.gas_gap.reach_fraction:g}·r_min, {len(self._conducting.pairs)} pairs "
                f"({len(self._conducting.pairs) - self._conducting.contact_count} beyond touching)"
                if self._conducting is not None and scene.gas_gap is not None
                else ""
            ),
            "consolidation": (
                f"{scene.consolidation.describe()}; conductances recomputed past a "
                f"{scene.consolidation.conductance_tolerance:g} relative growth, the operator past "
                f"{scene.consolidation.rebuild_tolerance:g} (rebuilt {self._consolidation.rebuilds} times so far)"
                if self._consolidation is not None
                else ""
            ),
        }
        lines.append("runs:")
        lines += [f"  {name:<16} {KNOWN_EFFECTS[name]}; {details[name]}" for name in self.effects]
        skipped = [name for name in KNOWN_EFFECTS if name not in self.effects]
        lines.append("skips: " + (", ".join(skipped) if skipped else "nothing"))
        if self.moves:
            lines.append(
                f"moving bed: {scene.mechanics.integrator} at {self.mechanical_step_s:.3g} s per mechanical step, "
                f"contacts re-found by a Verlet list"
            )
        elif self._consolidation is not None:
            lines.append("static bed: contacts were found once and the conduction operator is rebuilt only as necks "
                         "grow; no force is ever evaluated")
        else:
            lines.append("static bed: contacts and the conduction operator were built once; no force is ever evaluated")
        if self.runs_heat:
            lines.append(
                f"temperature: {self.integrator.name}, stability bound {self.stability_limit_s():.3g} s"
            )
        return "\n".join(lines)

    # ------------------------------------------------------------------ stepping
    def set_laser(self, power_w: ArrayLike | None = None, beam_center_m: ArrayLike | None = None) -> None:
        """Set the laser power (W; scalar or one per batch member) and beam centre (x, y in m)."""
        if power_w is not None:
            power = np.broadcast_to(np.asarray(power_w, dtype=float), (self._members,))
            lowest, highest = power.min(), power.max()
            if not (lowest >= 0.0 and highest < np.inf):  # NaN fails both comparisons
                raise ValueError(f"laser power_w must be finite and non-negative W, got {power_w!r}")
            self._laser_power_w = power.copy()
        if beam_center_m is not None:
            center = np.broadcast_to(np.asarray(beam_center_m, dtype=float), (self._members, 2))
            if not np.all(np.isfinite(center)):
                raise ValueError(f"beam_center_m must be finite (x, y) in m, got {beam_center_m!r}")
            if not np.array_equal(center, self._beam_center_m):
                self._beam_center_m = center.copy()
                self._deposit = None  # the beam moved: its shares are looked up again

    def set_conductivity_scale(self, scale: ArrayLike, members: NDArray[np.bool_] | None = None) -> None:
        """Multiply each batch member's particle–particle contact conductances G_ij by its
        own factor s_b (dimensionless): the member then conducts like a material of
        conductivity s_b·λ (G is proportional to λ, see
        :mod:`~sls_env.dem.conductance`). With gas conduction the factor multiplies the gas
        lenses too (which also depend on the gas, so the member is no longer exactly a
        material of s_b·λ), and with consolidation the necks' growth. The walls, convection, radiation and the laser
        are not scaled; nor is anything in a scene without the conduction effect.

        ``scale`` is one positive finite number for every member, or one per member of
        the whole batch, shape ``(B,)`` (B = 1 without a batch). ``members``, a boolean
        mask ``(B,)`` (as :meth:`reset_temperatures` takes), sets only the masked
        members; ``scale`` is then a number, one value per member of the batch (the
        masked members take their entries, the others' are ignored but must be valid),
        or one value per masked member, in member order, shape ``(count of True,)``.
        The two shapes agree where they coincide (a mask of all True). A bad value
        raises ``ValueError`` and changes nothing. The scales last until set again (a
        reset of the temperatures keeps them); all ones is the bed as assembled, step
        for step the same arithmetic as a simulator whose scale was never set."""
        count = self._members
        mask = None
        if members is not None:
            mask = np.asarray(members)
            if mask.dtype != bool or mask.shape != (count,):
                raise ValueError(
                    f"members must be a boolean mask of shape ({count},), one entry per batch member; "
                    f"got {members!r}"
                )
        chosen = count if mask is None else int(np.count_nonzero(mask))
        try:
            values = np.asarray(scale, dtype=float)
        except (TypeError, ValueError):
            values = None
        if values is None or values.ndim > 1 or (values.ndim == 1 and values.shape[0] not in (count, chosen)) or not (
                np.all(np.isfinite(values)) and np.all(values > 0.0)):
            shapes = f"({count},)" if chosen == count else f"({count},) or, one per masked member, ({chosen},)"
            raise ValueError(
                f"conductivity_scale must be a positive finite number (dimensionless), or one per batch "
                f"member (shape {shapes}); got {scale!r}"
            )
        if mask is None:
            updated = np.broadcast_to(values, (count,)).copy()
        else:
            updated = self._conductivity_scale.copy()
            updated[mask] = values if values.ndim == 0 or values.shape[0] == chosen else values[mask]
        if self.runs_heat:
            self.heat_model.set_conductivity_scale(updated)
        self._conductivity_scale = updated

    def advance(self, duration_s: float, laser_power_w: ArrayLike | None = None,
                beam_center_m: ArrayLike | None = None) -> None:
        """Advance by ``duration_s`` seconds with the laser held at the given power and
        position over the whole interval (a piecewise-constant source)."""
        duration_s = require_positive("duration_s", duration_s, "s")
        if self.footprint is not None:
            self.set_laser(laser_power_w, beam_center_m)
        laser_w = self._laser_deposit_w()
        if self.moves:
            self._advance_moving(duration_s, laser_w)
        elif self.runs_heat:
            self._advance_static(duration_s, laser_w)
        else:
            self.ledger.add_beam_remainder(laser_w, duration_s)
        finite_or_raise(self._temperature_k, compiled=self.backend == "compiled")
        self._tick(duration_s)

    def advance_deposit(self, duration_s: float, deposit: LaserDeposit) -> None:
        """Advance a static bed by ``duration_s`` seconds with the absorbed heat given as a
        :class:`~sls_env.dem.laser.LaserDeposit`, for a caller that looked up the beam's
        shares once and checks its arguments and the result (the envs, whose beam
        schedule hands every substep's lookups to :attr:`beam_share`, which builds the
        deposits, and whose bookkeeping tests the temperatures for finiteness):
        ``duration_s`` a positive float, the deposit's powers finite and non-negative, one
        per member. The simulator's own beam (:meth:`set_laser`) is left as it was."""
        self._advance_static(duration_s, deposit)
        self._tick(duration_s)

    @property
    def advances_heat_alone(self) -> bool:
        """Whether an advance of this bed is its integrator's advance alone, with nothing
        after it but the clock: a static bed without latent heat or consolidation."""
        return not self.moves and self.runs_heat and self._melt is None and self._consolidation is None

    @property
    def advances_in_one_call(self) -> bool:
        """Whether a caller may make this bed's advances inside a compiled call of its own
        (:meth:`adopt_advanced`, :meth:`substep_arguments`): a static bed that runs heat,
        advanced by the compiled RKL2."""
        from .integrators import RKL2

        return (not self.moves and self.runs_heat and type(self.integrator) is RKL2
                and self.heat_model.compiled)

    def adopt_advanced(self, temperature_k: NDArray[np.float64], duration_s: float, advances: int = 1) -> None:
        """Takes ``temperature_k`` ``(N, B)``, a fresh array of this bed's temperatures
        ``advances`` advances of ``duration_s`` seconds on, as advanced by a caller's
        compiled call that fused them into its own: on a bed that
        :attr:`advances_heat_alone`, one advance by the integrator (the envs' still beam),
        for a deposit without a remainder to book; on any static bed, advances made
        through :meth:`substep_arguments` (a moving beam's), which book their own."""
        self._temperature_k = temperature_k
        for _ in range(advances):
            self._tick(duration_s)

    def substep_arguments(self, duration_s: float) -> tuple | None:
        """What a caller needs to make :meth:`advance_deposit`'s advances of
        ``duration_s`` inside a compiled call of its own, deposits of its own making
        (the envs' moving beam: :mod:`sls_env.envs.moving_step`): ``(pieces, piece_s,
        heat, melt, consolidation)``, the advance's equal pieces (one refresh of the
        necks each), the RKL2 arguments of a piece
        (:meth:`~sls_env.dem.integrators.RKL2.substep_arguments`), the melt's
        ``(kind, arguments)`` (:meth:`~sls_env.dem.latent_heat.MeltState.settle_arguments`)
        and consolidation's ``(head, tail)``
        (:meth:`~sls_env.dem.consolidation.ConsolidationState.advance_arguments`), each
        None where the scene has no such effect. None where an advance is not made so:
        a moving bed, no heat, or another integrator than the compiled RKL2. A piece
        whose consolidation returns :data:`~sls_env.dem.consolidation.REBUILT` must be
        followed by :meth:`rebuild_heat_model`, and the arguments taken anew."""
        if not self.advances_in_one_call:
            return None
        pieces, piece_s = self._pieces(duration_s)
        heat = self.integrator.substep_arguments(self.heat_model, self.ledger, self._temperature_k.shape, piece_s)
        melt = None if self._melt is None else self._melt.settle_arguments()
        consolidation = (None if self._consolidation is None else self._consolidation.advance_arguments(
            self._conductivity_scale, self._melted_for_consolidation()))
        return pieces, piece_s, heat, melt, consolidation

    def count_consolidation(self, refreshed: int, rebuilt: int) -> None:
        """Counts the consolidation advances made through :meth:`substep_arguments` that
        refreshed conductances (``refreshed``) and moved the operator's base
        (``rebuilt``); nothing without consolidation."""
        if self._consolidation is not None:
            self._consolidation.count_outcome(refreshed, rebuilt)

    def rebuild_heat_model(self) -> None:
        """The heat model built anew from the contacts' conductances (what an advance does
        when consolidation moves the operator's base)."""
        self._build_heat_model()

    def _advance_static(self, duration_s, laser_w):
        """A static bed's temperatures over ``duration_s``, then the melt and the necks.
        Consolidation is split from the heat step, so a neck that grows within an advance
        conducts only after it: with consolidation on, an advance longer than
        ``consolidation.refresh_interval_s`` is taken in equal pieces no longer than that,
        each followed by its own refresh."""
        pieces, piece_s = self._pieces(duration_s)
        for _ in range(pieces):
            self._temperature_k = self.integrator.advance(self.heat_model, self._temperature_k, piece_s, laser_w,
                                                          self.ledger)
            if self._melt is not None:
                self._melt.settle(self._temperature_k)
            self._consolidate(piece_s)
        self.ledger.add_beam_remainder(laser_w, duration_s)

    def _pieces(self, duration_s):
        """``(count, length)`` of the equal pieces an advance of ``duration_s`` is taken in:
        one, or with consolidation on, as many as keep each within its refresh interval."""
        if self._consolidation is None:
            return 1, duration_s
        return equal_steps(duration_s, self.scene.consolidation.refresh_interval_s)

    def _consolidate(self, duration_s):
        """Consolidation after an advance: the members' necks beyond the operator, the
        states' growth, and a new operator when its conductances have moved enough."""
        if self._consolidation is not None and self._consolidation.advance(
                self._temperature_k, duration_s, self._conductivity_scale, self._melted_for_consolidation()):
            self._build_heat_model()

    def _melted_for_consolidation(self):
        # with latent heat on, consolidation follows its melt rather than a ramp of its own
        return None if self._melt is None else self._melt.fraction

    def _tick(self, duration_s):
        # compensated summation: 10⁵ steps of 10 µs summed naively lose 2e-12 s; with the
        # carry the clock stays within one rounding of the exact sum
        increment = duration_s - self._time_carry_s
        total = self.time_s + increment
        self._time_carry_s = (total - self.time_s) - increment
        self.time_s = total

    def reset_temperatures(self, members: ArrayLike | None = None, temperature_k: ArrayLike | None = None) -> None:
        """Return batch members (a boolean mask; all by default) to a uniform or
        per-particle temperature (their melted fractions to its melting curve, and to loose
        powder with consolidation), and open their energy books afresh."""
        mask = np.ones(self._members, dtype=bool) if members is None else np.asarray(members, dtype=bool)
        value = self._initial_temperature_k if temperature_k is None else temperature_k
        value = np.broadcast_to(np.asarray(value, dtype=float), (self._members, self.particles.count))
        if mask.all():
            self._temperature_k[...] = value.T
        else:
            self._temperature_k[:, mask] = value[mask].T
        if self._melt is not None:
            self._melt.reset(mask, self._temperature_k)
        if self._consolidation is not None and self._consolidation.reset(mask, self._temperature_k,
                                                                         self._melted_for_consolidation()):
            self._build_heat_model()
        self.ledger.reset(mask, self._temperature_k)

    # ------------------------------------------------------------------ set-up
    def _find_visible_fraction(self):
        if self.particles.dimension == 2:
            return np.ones(self.particles.count)  # a top view: every particle faces the beam
        return visible_fraction_from_above(self.particles.positions_m, self.particles.radii_m)

    def _find_contacts(self):
        scene = self.scene
        return contact_search.find_contacts(
            self.particles.positions_m,
            self.particles.radii_m,
            scene.contact_search,
            scene.max_contacts_per_particle,
        )

    def _set_up_powder(self):
        """The pairs that conduct through the gas or neck, and the consolidation state."""
        scene = self.scene
        gas = scene.gas_gap if "gas_conduction" in self.effects else None
        radii = self.particles.radii_m
        self.contact_pairs = self._find_contacts()
        self._conducting = conducting_pairs(self.particles.positions_m, radii, self.contact_pairs, scene.conductance,
                                            scene.material.conductivity_w_mk, "conduction" in self.effects, gas)
        self._laplacian_pattern = LaplacianPattern(self.particles.count, self._conducting.pairs)
        if "consolidation" in self.effects:
            self._consolidation = ConsolidationState(scene.consolidation, self._conducting, radii,
                                                     self.heat_capacity_j_k, scene.material.conductivity_w_mk, gas,
                                                     self._temperature_k)
            if self._melt is not None:  # start from the latent-heat model's melt, as every later step does
                self._consolidation.reset(np.ones(self._members, dtype=bool), self._temperature_k, self._melt.fraction)

    def _build_heat_model(self, pairs=None):
        scene = self.scene
        if pairs is None and self._conducting is None and ("conduction" in self.effects or self.moves):
            pairs = self._find_contacts()
        laplacian = None
        if self._conducting is not None:
            conductance = (self._conducting.conductance_w_k if self._consolidation is None
                           else self._consolidation.conductance_w_k())
            laplacian = self._laplacian_pattern.laplacian(conductance)
        elif "conduction" in self.effects:
            self.contact_pairs = pairs
            overlap = contact_search.overlaps_m(self.particles.positions_m, self.particles.radii_m, pairs)
            conductance = scene.conductance.pair_conductance_w_k(
                self.particles.radii_m, pairs, overlap, scene.material.conductivity_w_mk
            )
            laplacian = conduction_laplacian(self.particles.count, pairs, conductance)
        wall = None
        if "wall_conduction" in self.effects:
            distances = scene.box.plane_distances_m(self.particles.positions_m)
            touching = distances <= self.particles.radii_m[:, None] * (1.0 + contact_search.CONTACT_TOLERANCE)
            wall = scene.surroundings.wall_conductance_w_k * np.count_nonzero(touching, axis=1)
            self.wall_conductance_w_k = wall
        self.heat_model = HeatModel(
            self.heat_capacity_j_k,
            laplacian=laplacian,
            wall_conductance_w_k=wall,
            exposed_area_m2=self.exposed_area_m2,
            surroundings=scene.surroundings,
            convection="convection" in self.effects,
            radiation="radiation" in self.effects,
            emissivity=scene.material.emissivity,
            backend=self.backend,
        )
        if np.any(self._conductivity_scale != 1.0):
            self.heat_model.set_conductivity_scale(self._conductivity_scale)

    def _laser_deposit_w(self):
        """Absorbed laser heat (a sparse :class:`LaserDeposit`, looked up when the beam
        has moved), or None without a laser."""
        if self.footprint is None:
            return None
        if self._deposit is None:
            # one grid query serves every member's beam
            particle, member, share, remainder = self.footprint.deposit_shares(self._beam_center_m)
            self._deposit = LaserDeposit(particle, member, share, self._laser_power_w.copy(), remainder)
        # in place: a deposit's arrays stay the same objects, so an integrator may keep
        # them packed between calls
        self._deposit.power_w[...] = self._laser_power_w
        return self._deposit

    # ------------------------------------------------------------------ mechanics
    def _set_up_mechanics(self, mechanical_step_s):
        scene = self.scene
        critical = mechanics.critical_step_s(scene.mechanics, scene.material, self.particles.masses_kg,
                                             self.particles.radii_m)
        if mechanical_step_s is None:
            self.mechanical_step_s = critical
        else:
            step = require_positive("mechanical_step_s", mechanical_step_s, "s")
            safety = (mechanics.SPRING_STEP_SAFETY if scene.mechanics.normal_model == "hooke"
                      else mechanics.RAYLEIGH_STEP_SAFETY)
            bound = critical / safety
            if step > bound:
                raise ValueError(
                    f"mechanical_step_s {step:.3e} s exceeds the critical step {bound:.3e} s of these "
                    f"contact laws (√(m_min/k) or the Rayleigh step); at most {critical:.3e} s is advised"
                )
            self.mechanical_step_s = step
        self._skin_m = VERLET_SKIN_FRACTION * float(np.min(self.particles.radii_m))
        self._refresh_candidates()

    def _refresh_candidates(self):
        self._candidates = contact_search.neighbour_candidates(
            self.particles.positions_m, self.particles.radii_m, self._skin_m
        )
        self._positions_at_search = self.particles.positions_m.copy()

    def _current_contacts(self):
        drift = np.max(np.linalg.norm(self.particles.positions_m - self._positions_at_search, axis=1))
        if drift > 0.5 * self._skin_m:
            self._refresh_candidates()
        pairs = self._candidates
        if len(pairs) == 0:
            return pairs
        gaps = -contact_search.overlaps_m(self.particles.positions_m, self.particles.radii_m, pairs)
        radii = self.particles.radii_m
        reach = (radii[pairs[:, 0]] + radii[pairs[:, 1]]) * contact_search.CONTACT_TOLERANCE
        return pairs[gaps <= reach]

    def _advance_moving(self, duration_s, laser_w):
        scene = self.scene
        steps, step = equal_steps(duration_s, self.mechanical_step_s)
        gravity = np.asarray(scene.gravity_m_s2, dtype=float)
        for _ in range(steps):
            pairs = self._current_contacts()
            forces = np.zeros_like(self.particles.positions_m)
            if "contact_forces" in self.effects:
                forces += mechanics.contact_forces_n(
                    self.particles.positions_m, self.particles.velocities_m_s, self.particles.radii_m,
                    self.particles.masses_kg, pairs, scene.mechanics, scene.material, step,
                )
            if "wall_forces" in self.effects:
                forces += mechanics.wall_forces_n(
                    self.particles.positions_m, self.particles.velocities_m_s, self.particles.radii_m,
                    self.particles.masses_kg, scene.box, scene.mechanics,
                )
            if "gravity" in self.effects:
                forces += self.particles.masses_kg[:, None] * gravity
            if scene.mechanics.background_damping_per_s > 0.0:
                damping = scene.mechanics.background_damping_per_s
                forces -= damping * self.particles.masses_kg[:, None] * self.particles.velocities_m_s
            if self.runs_heat:
                self._build_heat_model(pairs)
                self._temperature_k = self.integrator.advance(self.heat_model, self._temperature_k, step, laser_w,
                                                              self.ledger)
                if self._melt is not None:
                    self._melt.settle(self._temperature_k)
            mechanics.integrate_motion(self.particles, forces, step, scene.mechanics.integrator)
