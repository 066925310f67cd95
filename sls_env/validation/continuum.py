"""The temperature rise of a homogeneous half-space under a top-hat beam absorbed by the
Beer–Lambert law: the continuum solution the DEM bed is checked against.

The medium fills z ≥ 0 (z down from the surface), with conductivity k (W/(m·K)), density
ρ (kg/m³) and specific heat c_p (J/(kg·K)), diffusivity α = k/(ρ c_p); its surface is
insulated. A disc of radius R centred at c(τ) on the surface receives the absorbed power
P (W), deposited as the volumetric source

    q(x, y, z, τ) = P / (π R²) · e^{−z/δ} / δ       (W/m³; inside the disc, else 0),

δ the e-folding depth. The insulated surface is the mirror image of the source in
z = 0, so the rise is the free-space Green's function (Carslaw & Jaeger 1959, Conduction
of Heat in Solids, §10.2) integrated over the source:

    ΔT(x, y, z, t) = P / (π R² ρ c_p) ∫₀ᵗ D(b(τ), s) · Z(z, s) dτ,   s = α (t − τ),

with the lateral factor D the share of a Gaussian of variance 2s per axis, centred at the
observation point, that falls in the disc at distance b from it, a non-central χ² of two
degrees of freedom:

    D(b, s) = F_χ²(R²/(2s); 2, b²/(2s)),

and the depth factor Z the image-symmetric source e^{−|z'|/δ}/δ convolved with the
one-dimensional kernel, in closed form:

    Z(z, s) = (1/(2δ)) [e^{s/δ² − z/δ} erfc((2s/δ − z)/(2√s)) + e^{s/δ² + z/δ} erfc((2s/δ + z)/(2√s))].

Averages over an observation disc (radius ρ_obs around a point moving with the beam)
and a depth range are taken by Gauss–Legendre quadrature, and the time integral by
scipy's adaptive quadrature. Nothing here knows about particles.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad
from scipy.special import chdtr, chndtr, erfc, erfcx

from ..dem.validation import require_positive


@dataclass(frozen=True)
class HalfSpace:
    """A homogeneous medium: ``conductivity_w_mk`` k, ``density_kg_m3`` ρ,
    ``specific_heat_j_kgk`` c_p."""

    conductivity_w_mk: float
    density_kg_m3: float
    specific_heat_j_kgk: float

    def __post_init__(self):
        require_positive("half-space conductivity_w_mk", self.conductivity_w_mk, "W/(m·K)")
        require_positive("half-space density_kg_m3", self.density_kg_m3, "kg/m³")
        require_positive("half-space specific_heat_j_kgk", self.specific_heat_j_kgk, "J/(kg·K)")

    @property
    def diffusivity_m2_s(self):
        return self.conductivity_w_mk / (self.density_kg_m3 * self.specific_heat_j_kgk)

    @property
    def volumetric_heat_capacity_j_m3k(self):
        return self.density_kg_m3 * self.specific_heat_j_kgk


def depth_factor_per_m(z_m, s_m2, depth_m):
    """Z(z, s) of the module docstring, 1/m: the image-symmetric Beer–Lambert source
    e^{−|z'|/δ}/δ after spreading by a Gaussian of variance 2s. Written with the scaled
    erfcx where its argument is positive, so that a thin source (δ² ≪ s) cannot overflow."""
    z, s = np.asarray(z_m, dtype=float), np.asarray(s_m2, dtype=float)
    root = np.sqrt(s)

    def branch(sign):
        w = (2.0 * s / depth_m + sign * z) / (2.0 * root)
        # e^{s/δ² ± z/δ} erfc(w) = erfcx(w)·e^{−z²/(4s)}, exact, safe for w ≥ 0
        scaled = erfcx(np.maximum(w, 0.0)) * np.exp(-z * z / (4.0 * s))
        direct = np.exp(np.minimum(s / depth_m**2 + sign * z / depth_m, 700.0)) * erfc(w)
        return np.where(w >= 0.0, scaled, direct)

    return (branch(-1.0) + branch(1.0)) / (2.0 * depth_m)


def disc_share(offset_m, s_m2, radius_m):
    """D(b, s): the share of an isotropic Gaussian of variance 2s per axis, centred ``offset_m``
    from the centre of a disc of ``radius_m``, that lies in the disc."""
    variance = 2.0 * np.asarray(s_m2, dtype=float)
    x, centrality = radius_m**2 / variance, np.asarray(offset_m, dtype=float) ** 2 / variance
    # the non-central χ² CDF with 2 degrees of freedom (the central one at zero offset), as
    # scipy.stats.ncx2.cdf computes it, called as ufuncs: the quadrature calls this tens of
    # thousands of times, and the distribution's argument handling cost 3× the functions
    return np.where(centrality != 0.0, chndtr(x, 2.0, centrality), chdtr(2.0, x))


def _disc_nodes(radius_m, radial=6, angular=12):
    """Observation points and weights that average a smooth function over a disc."""
    if radius_m == 0.0:
        return np.zeros((1, 2)), np.ones(1)
    x, w = np.polynomial.legendre.leggauss(radial)
    rho = 0.5 * radius_m * (x + 1.0)
    phi = 2.0 * np.pi * (np.arange(angular) + 0.5) / angular
    points = np.stack([np.outer(rho, np.cos(phi)).ravel(), np.outer(rho, np.sin(phi)).ravel()], axis=1)
    weights = np.repeat(w * rho, angular)
    return points, weights / weights.sum()


def _depth_nodes(top_m, bottom_m, count=8):
    if bottom_m == top_m:
        return np.array([top_m]), np.ones(1)
    x, w = np.polynomial.legendre.leggauss(count)
    return top_m + 0.5 * (bottom_m - top_m) * (x + 1.0), w / w.sum()


def beam_rise_k(medium, absorbed_power_w, beam_radius_m, depth_m, times_s, speed_m_s=0.0, observe_radius_m=0.0,
                observe_depth_m=(0.0, 0.0), rtol=1e-6):
    """The mean rise ΔT (K) at each of ``times_s`` over the disc of ``observe_radius_m``
    around the beam's current centre and the depths ``observe_depth_m`` (top, bottom),
    for a beam that switched on at t = 0 and has since moved along x at ``speed_m_s``
    (0 for a still spot): the formula of the module docstring."""
    require_positive("absorbed_power_w", absorbed_power_w, "W")
    require_positive("beam_radius_m", beam_radius_m, "m")
    require_positive("depth_m", depth_m, "m")
    points, point_weights = _disc_nodes(observe_radius_m)
    depths, depth_weights = _depth_nodes(*observe_depth_m)
    alpha = medium.diffusivity_m2_s
    scale = absorbed_power_w / (np.pi * beam_radius_m**2 * medium.volumetric_heat_capacity_j_m3k)

    def integrand(lag_s):  # lag = t − τ: where the source was, relative to the beam now
        s = alpha * max(lag_s, 1e-30)
        offset = np.hypot(points[:, 0] + speed_m_s * lag_s, points[:, 1])
        lateral = point_weights @ disc_share(offset, s, beam_radius_m)
        return lateral * (depth_weights @ depth_factor_per_m(depths, s, depth_m))

    times_s = np.atleast_1d(np.asarray(times_s, dtype=float))
    refused = times_s[~(np.isfinite(times_s) & (times_s >= 0.0))]
    if len(refused):
        raise ValueError(f"times_s must be finite and at least 0 s, got {float(refused[0])!r} among them")
    # the lags when the source has left the observed disc or spread past the depth
    breaks = [lag for lag in (beam_radius_m / speed_m_s if speed_m_s else None, depth_m**2 / alpha) if lag]
    # the integrand does not depend on t, so the rise at each time is a running integral:
    # each piece between consecutive times is integrated once, not again for every later time
    order = np.argsort(times_s, kind="stable")
    rises, total, start = np.empty(len(times_s)), 0.0, 0.0
    for index in order:
        end = times_s[index]
        if end > start:
            inside = [lag for lag in breaks if start < lag < end]
            # a piece need only be exact to within the tolerance of the sum it joins: a late
            # piece worth nothing (a moving beam's source long gone) otherwise exhausts
            # quad's subdivisions on its own relative error
            total += quad(integrand, start, end, points=inside or None, epsabs=0.5 * rtol * total, epsrel=rtol,
                          limit=400)[0]
            start = end
        rises[index] = scale * total
    return rises


def surface_disc_centre_rise_k(medium, flux_w_m2, radius_m, time_s):
    """Closed form for the centre of a disc of uniform surface flux q on an insulated
    half-space (Carslaw & Jaeger 1959, §10.5): ΔT = (2q√(αt)/k)·(ierfc(0) − ierfc(R/(2√(αt)))),
    ierfc(x) = e^{−x²}/√π − x·erfc(x)."""
    root = np.sqrt(medium.diffusivity_m2_s * np.asarray(time_s, dtype=float))
    x = radius_m / (2.0 * root)
    ierfc = np.exp(-x * x) / np.sqrt(np.pi) - x * erfc(x)
    return 2.0 * flux_w_m2 * root / medium.conductivity_w_mk * (1.0 / np.sqrt(np.pi) - ierfc)
