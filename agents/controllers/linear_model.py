"""The engine's heat equation of a static bed as a linear model, exact over a control step.

The heat model of :mod:`sls_env.dem.heat` is

    C dT/dt = M T + c + Q(u) + ζσA (T_a⁴ − T⁴),

with C the particles' heat capacities (diagonal), M the conduction, wall and convection
operator (W/K, symmetric: every term is a conductance between two particles or to a
fixed temperature), c the walls' and the chamber's constant inflow and Q the laser's
deposit, linear in the power. Only radiation is nonlinear. Splitting off its tangent at
a fixed temperature T_ref,

    C dT/dt = A T + ρ(T) + Q(u),   A = M − diag(4ζσA T_ref³),
    ρ(T) = c + ζσA (T_a⁴ − T⁴) + 4ζσA T_ref³ T,

leaves a remainder ρ whose slope 4ζσA (T_ref³ − T³) is below 2.5e-8 W/K per particle
from 150 to 300 °C with T_ref = 240 °C (ζ = 0.92, A = π (25 µm)²), against a heat
capacity of 1.1e-7 J/K: ρ changes so little over a few milliseconds that the model
freezes it at the temperatures a prediction starts from. What remains is linear with
constant coefficients over every beam substep and is solved exactly in the eigenbasis
of the symmetric C^{-1/2} A C^{-1/2} = V Λ Vᵀ: in modal coordinates x = Vᵀ C^{1/2} T a
substep of length δ is

    x ← e^{Λδ} x + φ(Λ, δ) Vᵀ C^{-1/2} (ρ + Q_substep),   φ(λ, δ) = (e^{λδ} − 1)/λ,

so one control step is T_{k+1} = Φ T_k + b_k u_k + d_k with Φ = e^{Δt C⁻¹A}, b_k the
deposit of the beam's substep positions carried to the step's end, d_k the frozen
remainder's. Predicted rows need only the rows of C^{-1/2} V, never a dense power of Φ.

Measured against ``Simulator.advance`` with the exponential integrator (re-linearised
every 0.1 ms) on the paper's bed with the laser at 0.5–2 W: see tests/test_mpc.py for
the stated tolerances (0.02 K after one control step, 0.2 K after ten).

Scaling the inter-particle conductances by κ (the envs' ``conductivity_scale``) gives
M(κ) = M − (κ − 1)·L with L the conduction Laplacian: walls, convection and radiation are
not scaled, which is how the envs draw it.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from sls_env.dem.simulator import Simulator
from sls_env.dem.units import celsius_to_kelvin
from sls_env.dem.validation import require_positive

from .memo import ArrayMemo

LINEARISATION_TEMPERATURE_K = float(celsius_to_kelvin(240.0))
"""T_ref of the radiative tangent, K: the middle of PA12's sintering window 180–300 °C
(paper Table 1), where the particles the controller cares about spend their time; the
frozen remainder's slope is largest at the window's ends, ≤ 2.5e-8 W/K from 150 °C up."""

GAIN_MEMO_ENTRIES = 16
"""Gain tables kept per model: each is (H·K) × R × H doubles (≈ 0.5 MB at H = 8, K = 4,
R = 200). A static beam needs one; a scan needs a new one every step, shared by the
members on the same path, which ask for it one after the other."""

SYMMETRY_TOLERANCE = 1e-12
"""Largest relative asymmetry of M accepted (dimensionless): M is assembled from pair
conductances and diagonal terms, so anything above round-off means it is not that."""


@dataclass(frozen=True)
class HorizonResponse:
    """Predicted temperatures of some particles over a horizon, affine in the powers.

    At the end of substep m (``m = k·K + q`` for control step k, substep q),
    ``T[m, r] = free_k[m, r] + gain_k_w[m, r, :] @ u`` with u the ``(H,)`` commanded
    powers in W, one per control step; ``rows`` are the particle indices of r.
    """

    rows: np.ndarray
    free_k: np.ndarray
    gain_k_w: np.ndarray
    substeps: int

    def temperatures_k(self, powers_w):
        """``(H·K, R)`` temperatures for the ``(H,)`` powers."""
        return self.free_k + self.gain_k_w @ np.asarray(powers_w, dtype=float)


class LinearThermalModel:
    """The static bed of ``scene`` as the exact linear model of the module docstring.

    ``conductivity_scale`` multiplies every inter-particle conductance, as the envs'
    parameter of that name; ``control_dt_s`` is the control step, divided into equal
    substeps by the beam positions a call passes. Every power is the absorbed power's
    multiple ``laser_scale`` of ``share × P``, ``share`` the scene's footprint's
    (:meth:`~sls_env.dem.laser.BeamFootprint.absorbed_share`): the envs' power gain times
    absorption scale. An uneven bed multiplies each particle's share by its own factor
    (``absorption_field``, ``(N,)``, the envs' absorptance field; None: even).
    """

    def __init__(self, scene, control_dt_s, conductivity_scale=1.0,
                 linearisation_temperature_k=LINEARISATION_TEMPERATURE_K):
        self.control_dt_s = require_positive("control_dt_s", control_dt_s, "s")
        self.conductivity_scale = require_positive("conductivity_scale", conductivity_scale)
        self.linearisation_temperature_k = require_positive("linearisation_temperature_k",
                                                            linearisation_temperature_k, "K")
        if not scene.is_static:
            raise ValueError(f"scene {scene.name!r} moves (effects {scene.effects}); a linear model needs a static bed")
        if "laser" not in scene.effects:
            raise ValueError(f"scene {scene.name!r} has no laser effect; the model's input is the laser power")
        # the engine's own assembly: contacts, conductances, walls and the footprint
        simulator = Simulator(scene, integrator="exponential", backend="numpy")
        self.scene = scene
        self.heat_model = simulator.heat_model
        self.footprint = simulator.footprint
        self.count = simulator.particles.count
        self.heat_capacity_j_k = simulator.heat_capacity_j_k.copy()
        self._nominal_operator = self.heat_model.linear_operator_w_k()
        laplacian = self.heat_model.laplacian
        operator = self._nominal_operator
        if laplacian is not None and self.conductivity_scale != 1.0:
            operator = operator - (self.conductivity_scale - 1.0) * laplacian
        self._reference_slope_w_k = self.heat_model.radiation_jacobian_w_k(
            np.full((self.count, 1), self.linearisation_temperature_k))[:, 0]
        system = (operator - sp.diags(self._reference_slope_w_k)).toarray()
        asymmetry = np.max(np.abs(system - system.T))
        if asymmetry > SYMMETRY_TOLERANCE * max(np.max(np.abs(system)), 1e-300):
            raise ValueError(f"scene {scene.name!r}: the heat operator is not symmetric (largest asymmetry "
                             f"{asymmetry:.3g} W/K), so it is not a conductance network this model can diagonalise")
        self._root_capacity = np.sqrt(self.heat_capacity_j_k)
        symmetric = system / self._root_capacity[:, None] / self._root_capacity[None, :]
        self.rates_per_s, self._modes = np.linalg.eigh(symmetric)
        if np.max(self.rates_per_s) > 0.0:
            raise ValueError(f"scene {scene.name!r}: the linearised heat operator has a growing mode "
                             f"({np.max(self.rates_per_s):.3g} /s); a conductance network only decays")
        self._substep_tables = {}
        self._lag_tables = {}
        self._gains = ArrayMemo(GAIN_MEMO_ENTRIES)

    # ------------------------------------------------------------------ pieces
    def remainder_w(self, temperature_k):
        """ρ(T) of the module docstring, W, for ``(N,)`` or ``(N, B)`` temperatures."""
        temperature_k = np.asarray(temperature_k, dtype=float)
        column = temperature_k if temperature_k.ndim == 2 else temperature_k[:, None]
        # the engine's heat rate without a laser, less its linear part: walls' and the
        # chamber's constant and the whole of radiation, exactly as the engine has them
        rest = self.heat_model.heat_rate_w(column.copy()) - self._nominal_operator @ column
        rest += self._reference_slope_w_k[:, None] * column
        return rest if temperature_k.ndim == 2 else rest[:, 0]

    def to_modes(self, temperature_k):
        """x = Vᵀ C^{1/2} T for ``(N,)`` or ``(N, B)`` temperatures."""
        temperature_k = np.asarray(temperature_k, dtype=float)
        root = self._root_capacity if temperature_k.ndim == 1 else self._root_capacity[:, None]
        return self._modes.T @ (root * temperature_k)

    def from_modes(self, modes, rows=None):
        """T = C^{-1/2} V x, all particles or only ``rows``."""
        modes = np.asarray(modes, dtype=float)
        if rows is None:
            root = self._root_capacity if modes.ndim == 1 else self._root_capacity[:, None]
            return (self._modes @ modes) / root
        return self.out_of_modes(rows) @ modes

    def out_of_modes(self, rows=None):
        """C^{-1/2} V, or its ``rows``: the map from modes to those temperatures (only the
        rows are formed, so no second N × N array is kept)."""
        if rows is None:
            return self._modes / self._root_capacity[:, None]
        return self._modes[rows] / self._root_capacity[rows, None]

    def source_modes(self, heat_w):
        """A heat source in W on every particle, ``(N,)`` or ``(N, B)``, in modal form Vᵀ C^{-1/2} q."""
        heat_w = np.asarray(heat_w, dtype=float)
        scaled = heat_w / (self._root_capacity if heat_w.ndim == 1 else self._root_capacity[:, None])
        return self._modes.T @ scaled

    def deposit_modes(self, beam_centers_m, absorption_field=None):
        """Modal form of the absorbed heat per commanded W of each beam centre ``(S, 2)``:
        ``(N, S)``, share × 1 W through Vᵀ C^{-1/2} (the footprint is sparse: a few dozen
        particles per beam, so this costs (their count) × N, not N²)."""
        centers = np.asarray(beam_centers_m, dtype=float).reshape(-1, 2)
        particle, beam, share = self.footprint.absorbed_share(centers)
        if absorption_field is not None:
            share = share * np.asarray(absorption_field, dtype=float)[particle]
        deposit = sp.csr_matrix((share / self._root_capacity[particle], (beam, particle)),
                                shape=(len(centers), self.count))
        return np.asarray((deposit @ self._modes).T)

    def substep_factors(self, substeps):
        """``(e^{λδ}, φ(λ, δ))`` per mode for δ = control_dt / substeps (memoised)."""
        if substeps not in self._substep_tables:
            step = self.control_dt_s / substeps
            rate_step = self.rates_per_s * step
            # φ = (e^{λδ} − 1)/λ = δ·expm1(λδ)/(λδ), which tends to δ for a mode that does not decay
            safe = np.where(rate_step == 0.0, 1.0, rate_step)
            phi = np.where(rate_step == 0.0, step, step * np.expm1(rate_step) / safe)
            self._substep_tables[substeps] = (np.exp(rate_step), phi)
        return self._substep_tables[substeps]

    # ------------------------------------------------------------------ prediction
    def step(self, temperature_k, power_w, beam_centers_m, laser_scale=1.0, steps=1, absorption_field=None):
        """All particles' temperatures ``(N,)`` K after ``steps`` control steps at the
        commanded ``power_w`` (W, one per step or a scalar) with the beam at
        ``beam_centers_m``: ``(K, 2)`` substep centres, the same every step, or
        ``(steps, K, 2)``. The remainder ρ is re-frozen at the start of every step."""
        temperature_k = np.asarray(temperature_k, dtype=float)
        centers = np.asarray(beam_centers_m, dtype=float)
        if centers.ndim == 2:
            centers = np.broadcast_to(centers, (steps, *centers.shape))
        powers = np.broadcast_to(np.asarray(power_w, dtype=float), (steps,))
        substeps = centers.shape[1]
        decay, phi = self.substep_factors(substeps)
        modes = self.to_modes(temperature_k)
        for step in range(steps):
            remainder = self.source_modes(self.remainder_w(temperature_k))
            deposit = self.deposit_modes(centers[step], absorption_field) * (powers[step] * laser_scale)
            for substep in range(substeps):
                modes = decay * modes + phi * (remainder + deposit[:, substep])
            temperature_k = self.from_modes(modes)
        return temperature_k

    def horizon_response(self, temperature_k, beam_centers_m, rows, laser_scale=1.0, laser_on=None,
                         absorption_field=None, modes=None, remainder_modes=None):
        """:class:`HorizonResponse` of the particles ``rows`` over the control steps of
        ``beam_centers_m`` ``(H, K, 2)``, from all particles' ``(N,)`` temperatures K, with
        ρ frozen at them. The gains are per commanded W, times ``laser_scale``;
        ``laser_on`` ``(H, K)`` (all on if None) marks the substeps whose beam fires.
        ``modes`` and ``remainder_modes``, if the caller has them, are those temperatures
        and their ρ in modal form (each costs a pass over the N × N eigenvectors)."""
        centers = np.asarray(beam_centers_m, dtype=float)
        if centers.ndim != 3 or centers.shape[2] != 2:
            raise ValueError(f"beam_centers_m must be (steps, substeps, 2) in m, got shape {centers.shape}")
        rows = np.asarray(rows, dtype=np.int64)
        horizon, substeps = centers.shape[:2]
        out_of = self.out_of_modes(rows)
        gain = self.gain_response(centers, rows, laser_on, out_of, absorption_field)
        free = self.free_response(temperature_k, horizon, substeps, rows, out_of, modes, remainder_modes)
        return HorizonResponse(rows=rows, free_k=free,
                               gain_k_w=gain * laser_scale if laser_scale != 1.0 else gain, substeps=substeps)

    def free_response(self, temperature_k, horizon, substeps, rows, out_of=None, modes=None, remainder_modes=None):
        """``(H·K, R)``: the temperatures of ``rows`` at every substep end with the laser
        off, from all particles' ``(N,)`` temperatures, ρ frozen at them (``out_of``:
        :meth:`out_of_modes` of ``rows``; ``modes``, ``remainder_modes``: the
        temperatures and ρ in modal form; each if the caller has it)."""
        lags = self._lags(horizon * substeps, substeps)
        _, phi = self.substep_factors(substeps)
        modes = self.to_modes(temperature_k) if modes is None else modes
        remainder = self.source_modes(self.remainder_w(temperature_k)) if remainder_modes is None else remainder_modes
        # e^{λ(m+1)δ} x₀ + Σ_{q≤m} e^{λ(m−q)δ} φ ρ̃: φ over (m+1)δ is the running sum of
        # the one-substep φ carried by the lags
        accumulated = np.cumsum(lags[:-1] * phi, axis=0)
        out_of = self.out_of_modes(rows) if out_of is None else out_of
        return (lags[1:] * modes + accumulated * remainder) @ out_of.T

    def gain_response(self, beam_centers_m, rows, laser_on=None, out_of=None, absorption_field=None):
        """``(H·K, R, H)`` K per commanded W: the temperature of each row at each substep
        end per W of each control step's power (zero before that step starts), with the
        absorbed shares of the scene. Memoised on the positions and rows: a static beam,
        or a path seen before, costs a lookup."""
        centers = np.ascontiguousarray(beam_centers_m, dtype=float)
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        horizon, substeps = centers.shape[:2]
        fires = np.ones((horizon, substeps), dtype=bool) if laser_on is None else np.asarray(laser_on, dtype=bool)
        field = np.empty(0) if absorption_field is None else np.asarray(absorption_field, dtype=float)
        key = np.concatenate([centers.ravel(), rows.astype(float), fires.ravel().astype(float), field])
        return self._gains.get(key, lambda: self._gain_response(centers, rows, fires, out_of, absorption_field))

    def _gain_response(self, centers, rows, fires, out_of=None, absorption_field=None):
        horizon, substeps = centers.shape[:2]
        samples = horizon * substeps
        lags = self._lags(samples, substeps)
        _, phi = self.substep_factors(substeps)
        deposit = self.deposit_modes(centers.reshape(-1, 2), absorption_field) * (phi[:, None] * fires.reshape(1, -1))
        # step j's power reaches substep end m through each of j's substeps q ≤ m, after
        # m − q substeps of decay; ends before the step began stay zero
        response = np.zeros((samples, horizon, self.count))
        for source in range(samples):
            response[source:, source // substeps] += lags[: samples - source] * deposit[:, source]
        # only the causal pairs (end m, step j ≤ m's step) go through the product: the
        # rest, about half of the (H·K) × H table, are zeros
        pairs_m, pairs_j = self._causal_pairs(horizon, substeps)
        gain = np.zeros((samples, len(rows), horizon))
        out_of = self.out_of_modes(rows) if out_of is None else out_of
        gain[pairs_m, :, pairs_j] = response[pairs_m, pairs_j] @ out_of.T
        return gain

    @staticmethod
    def _causal_pairs(horizon, substeps):
        samples = horizon * substeps
        return np.nonzero(np.arange(samples)[:, None] // substeps >= np.arange(horizon)[None, :])

    def _lags(self, samples, substeps):
        """``(samples + 1, N)``: e^{λ m δ} for m = 0..samples (memoised)."""
        key = (samples, substeps)
        if key not in self._lag_tables:
            decay, _ = self.substep_factors(substeps)
            self._lag_tables[key] = decay[None, :] ** np.arange(samples + 1)[:, None]
        return self._lag_tables[key]
