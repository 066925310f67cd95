"""Beer–Lambert absorption of the laser through the depth of a packed 3D bed (the effect
``depth_absorption``).

The surface footprint of :mod:`~sls_env.dem.laser` gives the beam to the particles seen
from above and loses the light that falls into the gaps between them. Here the beam is
followed down through the bed instead:

- the top-hat disc of radius r_l is sampled by the vertical rays of a square grid of
  spacing h = r_l / n (n = ``rays_per_beam_radius``) that lie within it, M ≈ π n² of
  them, each carrying the same share 1/M of the power P: the intensity
  I = P / (π r_l²) times the area π r_l² / M it stands for;
- a ray meets the spheres whose projected discs contain it, in order of height. At the
  first surface it meets, the share 1 − A is reflected and lost (A the absorptance);
- inside a sphere it travels the chord ℓ = 2·√(r² − ρ²) at its offset ρ from the
  centre and keeps exp(−ℓ/δ_s) of its power; the sphere absorbs the rest (Beer–Lambert,
  δ_s the extinction length in solid PA12). Where spheres overlap, a length of the path
  is counted once, for the sphere the ray entered first;
- between particles the ray goes on unchanged; what is left below the lowest sphere it
  meets, and a ray that meets none, leaves the modelled bed downwards (the transmitted
  share). :meth:`DepthFootprint.beam_balance` returns that share and the reflected one,
  beam by beam.

The substrate. The modelled bed lies on the powder of the earlier layers, as deep as the
build (the scene's bounding planes held at the preheat stand for it). Light leaving the
bed's bottom has already entered the powder, and goes on being absorbed there: the
transmitted share is absorbed by the substrate, except that a ray which met no particle
meets the substrate's powder as its first surface, which reflects 1 − A of it as the
bed's top does. What the substrate scatters back up of the light that reached it through
the particles is second order: at most its reflectance 1 − A of that share,
0.05 × 0.12 ≈ 0.6 % of the beam, part of which the bed would take up again on the way.
The substrate is a heat sink held at the preheat, so the light it absorbs heats
nothing in the model: it lies about 0.35 mm below the bed's mean surface (the physical
bed's depth below it), and heat diffuses 2√(α t) ≈ 20 µm in a ms through the powder
(α = k / ρc_p ≈ 1.1e-7 m²/s), so within an episode of milliseconds its heat cannot reach
the surface. The energy books keep it apart from the particles' heat
(:attr:`~sls_env.dem.energy.EnergyLedger.beam_remainder_j`): the delivered energy P·t is
the particles' laser entry plus the reflected and the substrate's shares, to round-off.

Particle i then absorbs share_i · P with

    share_i = Σ_rays (1/M) · A · exp(−L_above/δ_s) · (1 − exp(−ℓ_i/δ_s)),

L_above the solid path the ray crossed before reaching i, and for every beam
Σ share + reflected + transmitted = 1 to round-off. Nothing is fitted: over a bed deep
compared with δ_bed, Σ share ≈ A.

The ray grid is fixed to the bed, not to the beam: every ray of it is followed down
once, when the footprint is built (a compiled march over a grid of columns holding every
particle, not only the surface), and a beam then adds up the stored profiles of the
rays in its disc. A lookup is a sum over a few thousand short lists, 4–7 times cheaper
than marching the rays again for every beam centre of an episode (measured on 8–12
layers). The grid is turned by
the angle whose tangent is the golden ratio's inverse, so that none of its rows line up
with a regular stacking: an unturned grid commensurate with a cubic bed puts a fifth of
its rays exactly on the tangent lines between the columns of spheres, where they meet
nothing (a 4 % shortfall of the absorbed total in a trial).

The extinction length in the solid. The literature gives the bed's optical penetration
depth δ_bed, over which the power still travelling into the powder falls by a factor e
(80–200 µm for PA12 powder at 10.6 µm). A ray that meets solid over a depth z crosses a
solid path L ≈ φ_ray·z, φ_ray the solid share of its way down; exp(−L/δ_s) is
exp(−z/δ_bed) when

    δ_s = φ_ray · δ_bed.

φ_ray is measured on the bed itself, on the same rays: the solid path over the depth
spanned (from a ray's first surface to its last exit), summed over every ray of the
grid. In a random packing every ray soon meets solid and φ_ray is close to the solid
fraction φ (0.55–0.6 for the engine's settled beds). A simple-cubic stacking differs: a
ray through a column of spheres is in solid 2/3 of its way down (the mean chord 4r/3 per
layer of 2r), while the straight gaps between the columns (1 − π/4 of the area) meet
nothing at all; δ_s = φ·δ_bed with φ = π/6 would give the columns a penetration depth
21 % short of δ_bed, φ_ray gives them δ_bed. The match is first order: rays of different
chords decay at different rates, so deep in the bed the mean decays more slowly than
exp(−z/δ_bed) (the tests measure by how much).

What the model leaves out: refraction and scattering between particles (light is taken
to go straight down; the measured δ_bed lumps scattering into the extinction), and the
dependence of the reflectance on the angle of incidence (A is the bed's normal
absorptance at every surface a ray first meets). Osmanlic et al. (2018, "Modeling of
Laser Beam Absorption in a Polymer Powder Bed", Polymers 10(7), 784) trace refracted and
reflected rays through PA12 powder at the sub-particle scale and find that the powder's
effective penetration depth can be below that of the bulk solid; Gusarov (2020,
"Radiative transfer, absorption, and reflection by metal powder beds in laser
powder-bed processing", J. Quant. Spectrosc. Radiat. Transf. 257, 107366) finds
penetration depths of a few particle diameters for close-packed regular structures
(80–200 µm is 1.5–4 diameters of 50 µm PA12 particles).
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .attenuation import BedRays, calibrated_extinction_m
from .laser import BeamFootprint
from .material import PA12
from .ray_march import ColumnGrid, RayGrid, _count_crossings, _ray_hits, _ray_position, _union_chords
from .ray_sums import fixed_point, gather_beams
from .validation import require_in_range, require_positive

_compile = njit(cache=True, nogil=True)

PA12_PENETRATION_DEPTH_RANGE_M = (80e-6, 200e-6)
"""Optical penetration depth of PA12 powder at the CO₂ wavelength 10.6 µm, m (COMSOL
PA12 selective laser sintering model; see the module docstring)."""

PA12_PENETRATION_DEPTH_M = 140e-6
"""The middle of :data:`PA12_PENETRATION_DEPTH_RANGE_M`, m: the default bed penetration
depth δ_bed."""

PENETRATION_REFERENCES = ("first_surface", "mean_surface")
"""Where a declared bed penetration depth may be measured from (see :class:`DepthAbsorption`)."""

MAX_RAYS_PER_BEAM_RADIUS = 200
"""More than π·200² ≈ 1.3e5 rays a beam would make its lookup take milliseconds for no
gain: the ray grid is then far finer than any particle."""

MAX_GRID_RAYS = 20_000_000
"""Most rays a bed's grid may hold (16 B each, 320 MB): beyond it ask for fewer rays per
beam radius."""

MAX_STORED_CROSSINGS = 40_000_000
"""Most ray–sphere crossings a bed's rays may store (12 B each, 480 MB)."""


@dataclass(frozen=True)
class DepthAbsorption:
    """Parameters of the beam's absorption through the bed (see the module docstring);
    the defaults are PA12 powder under a CO₂ laser (10.6 µm).

    ``absorptance`` A (dimensionless, 0–1): the share of a ray's power that enters the
    first surface it meets; ≈ 0.95 for PA12 at 10.6 µm (COMSOL PA12 selective laser
    sintering model; the value of :data:`~sls_env.dem.material.PA12`).

    ``bed_penetration_depth_m`` δ_bed (m): depth over which the power still travelling
    into the powder falls by a factor e; 80–200 µm for PA12 powder at 10.6 µm (same
    source), 140 µm by default. The extinction length in the solid is then derived from
    the bed: δ_s = φ_ray · δ_bed.

    ``penetration_reference``: where δ_bed is measured from when δ_s is derived.
    ``"first_surface"``: from each ray's own first surface, δ_s = φ_ray · δ_bed (the
    first order above); ``"mean_surface"``: from the bed's mean surface, δ_s chosen so
    that the bed's mean attenuation below it falls with the e-folding length δ_bed
    (:mod:`~sls_env.dem.attenuation`), what a continuum of a flat-topped powder layer
    of that depth does.

    ``solid_extinction_length_m`` δ_s (m): the extinction length in solid PA12 given
    directly instead (then ``bed_penetration_depth_m`` must be left out).

    ``rays_per_beam_radius`` n (a whole number, 1–200): the beam is sampled by the
    vertical rays of a square grid r_l / n apart that fall within it, about π n². Each
    particle's share converges as its disc holds more rays; the default 32 spaces them
    by a quarter of a 25 µm radius under a 200 µm beam (about 50 rays on a particle's
    disc; a particle's share is then within 2 % of the converged one on average).

    With the effect on, the scene's ``Laser.absorbed_fraction`` must be 1: A, δ and the
    bed decide what is absorbed, and a second factor would count the losses twice.
    """

    absorptance: float = PA12.absorptance
    bed_penetration_depth_m: float = None
    solid_extinction_length_m: float = None
    rays_per_beam_radius: int = 32
    penetration_reference: str = "first_surface"

    def __post_init__(self):
        require_in_range("depth_absorption absorptance", self.absorptance, 0.0, 1.0)
        if self.penetration_reference not in PENETRATION_REFERENCES:
            raise ValueError(
                f"depth_absorption penetration_reference must be one of {', '.join(PENETRATION_REFERENCES)}, got "
                f"{self.penetration_reference!r}"
            )
        if self.bed_penetration_depth_m is not None and self.solid_extinction_length_m is not None:
            raise ValueError(
                f"depth_absorption takes bed_penetration_depth_m or solid_extinction_length_m, not both; got "
                f"bed_penetration_depth_m={self.bed_penetration_depth_m!r} m and "
                f"solid_extinction_length_m={self.solid_extinction_length_m!r} m"
            )
        if self.solid_extinction_length_m is not None:
            require_positive("depth_absorption solid_extinction_length_m", self.solid_extinction_length_m, "m")
        else:
            depth = PA12_PENETRATION_DEPTH_M if self.bed_penetration_depth_m is None else self.bed_penetration_depth_m
            object.__setattr__(
                self, "bed_penetration_depth_m",
                require_positive("depth_absorption bed_penetration_depth_m", depth, "m")
            )
        rays = self.rays_per_beam_radius
        if (isinstance(rays, bool) or not isinstance(rays, (int, np.integer))
                or not 1 <= rays <= MAX_RAYS_PER_BEAM_RADIUS):
            raise ValueError(
                f"depth_absorption rays_per_beam_radius must be a whole number from 1 to {MAX_RAYS_PER_BEAM_RADIUS}, "
                f"got {rays!r}"
            )


def check_scene(scene):
    """Refuses a scene that names ``depth_absorption`` but cannot run it, saying why."""
    if scene.depth_absorption is None:
        raise ValueError("effects name 'depth_absorption' but the scene has none; "
                         "pass depth_absorption=DepthAbsorption(...)")
    if not isinstance(scene.depth_absorption, DepthAbsorption):
        raise ValueError(
            f"depth_absorption must be a DepthAbsorption record, got {type(scene.depth_absorption).__name__}"
        )
    if scene.particles.dimension != 3:
        raise ValueError(
            f"effects name 'depth_absorption' but the bed is {scene.particles.dimension}D: absorption through the "
            "depth needs spheres stacked along the beam (a 3D bed); a 2D monolayer keeps the surface footprint"
        )
    if "laser" not in scene.effects:
        raise ValueError("effects name 'depth_absorption' but not 'laser': it says how the laser's power is absorbed")
    if scene.laser.absorbed_fraction != 1.0:
        raise ValueError(
            f"laser absorbed_fraction must be 1.0 when effects name 'depth_absorption' (the absorptance is "
            f"depth_absorption.absorptance = {scene.depth_absorption.absorptance:g} and what is lost follows "
            f"from the bed), got {scene.laser.absorbed_fraction!r}"
        )
    if scene.laser.footprint != "exact":
        raise ValueError(
            f"laser footprint must be 'exact' when effects name 'depth_absorption' (the rays decide what each "
            f"particle takes), got {scene.laser.footprint!r}"
        )


class BeamBalance(NamedTuple):
    """Where each beam's power goes, as shares of P, ``(K,)`` each: absorbed by the
    particles, reflected at the first surfaces, and left below the bed; and the share of
    its rays that met no particle on the way."""

    absorbed: np.ndarray
    reflected: np.ndarray
    transmitted: np.ndarray
    missed: np.ndarray = None
    """The share of the beam's rays that met no particle (part of ``transmitted``)."""


class DepthFootprint(BeamFootprint):
    """A :class:`~sls_env.dem.laser.BeamFootprint` whose absorbed shares come from the
    beam's rays followed down through every particle of a 3D bed (see the module
    docstring). The surface lookups (the particles within a radius of a centre, the
    particle nearest a point) are the surface footprint's: they are what a camera sees.

    ``solid_extinction_length_m`` is δ_s, given or derived from the bed's
    ``solid_path_fraction`` φ_ray (measured either way); ``ray_grid`` the rays, each
    followed once here, and ``rays_per_beam`` the count of them in the disc of a beam at
    the laser's centre (a beam elsewhere may hold a few more or fewer)."""

    def __init__(self, laser, absorption, positions_m, radii_m, visible_fraction):
        positions_m = np.ascontiguousarray(positions_m, dtype=float)
        if positions_m.ndim != 2 or positions_m.shape[1] != 3:
            raise ValueError(f"depth absorption needs a 3D bed, positions (N, 3); got shape {positions_m.shape}")
        super().__init__(laser, positions_m, radii_m, visible_fraction)
        self.absorption = absorption
        radii = np.ascontiguousarray(radii_m, dtype=float)
        self._count = len(radii)
        self._positions_m, self._radii_m = positions_m, radii
        self._radius_rays = float(absorption.rays_per_beam_radius)
        xy = positions_m[:, :2]
        self.ray_grid = RayGrid((xy - radii[:, None]).min(axis=0), (xy + radii[:, None]).max(axis=0),
                                laser.radius_m / absorption.rays_per_beam_radius)
        if self.ray_grid.count > MAX_GRID_RAYS:
            raise ValueError(
                f"depth_absorption rays_per_beam_radius={absorption.rays_per_beam_radius} puts "
                f"{self.ray_grid.count:.3g} rays on this bed, more than {MAX_GRID_RAYS:.3g}: ask for fewer"
            )
        # a cell of a median radius keeps a ray's candidates to about two spheres a layer
        columns = ColumnGrid(positions_m, radii, float(np.median(radii)))
        crossings, solid_m, span_m = _count_crossings(*self.ray_grid.arrays(), *columns.arrays())
        if crossings.sum() > MAX_STORED_CROSSINGS:
            raise ValueError(
                f"depth_absorption rays_per_beam_radius={absorption.rays_per_beam_radius} gives "
                f"{crossings.sum():.3g} ray–particle crossings on this bed, more than {MAX_STORED_CROSSINGS:.3g} "
                f"can be stored: ask for fewer"
            )
        if span_m <= 0.0:
            raise ValueError("no vertical ray of the grid meets a particle of this bed")
        self.solid_path_fraction = solid_m / span_m
        if absorption.solid_extinction_length_m is not None:
            self.solid_extinction_length_m = float(absorption.solid_extinction_length_m)
        elif absorption.penetration_reference == "mean_surface":
            self.solid_extinction_length_m = calibrated_extinction_m(self.ray_grid, positions_m, radii,
                                                                     absorption.bed_penetration_depth_m)
        else:
            self.solid_extinction_length_m = self.solid_path_fraction * absorption.bed_penetration_depth_m
        self._ray_starts = np.zeros(self.ray_grid.count + 1, np.int64)
        np.cumsum(crossings, out=self._ray_starts[1:])
        crossed = np.empty(self._ray_starts[-1], np.int32)
        absorbed = np.empty(self._ray_starts[-1])
        lost = np.empty((3, self.ray_grid.count))  # reflected, transmitted, met no particle
        _follow_rays(*self.ray_grid.arrays(), *columns.arrays(), float(absorption.absorptance),
                     self.solid_extinction_length_m, self._ray_starts, crossed, absorbed, *lost)
        # the profiles as ray_sums adds them, each entry's particle beside its share
        high, low = fixed_point(absorbed)
        self._crossings = np.stack([crossed.astype(np.int64), high, low], axis=1)
        high, low = fixed_point(lost)
        self._losses = np.ascontiguousarray(np.stack([high, low], axis=2).transpose(1, 0, 2)).reshape(-1, 6)
        self.rays_per_beam = len(self.beam_rays_m(np.asarray(laser.center_m, dtype=float)))

    def attenuation_profile(self):
        """The bed's mean attenuation below its mean surface at this footprint's δ_s (an
        :class:`~sls_env.dem.attenuation.AttenuationProfile`)."""
        return BedRays(self.ray_grid, self._positions_m, self._radii_m).profile(self.solid_extinction_length_m)

    def beam_rays_m(self, center_m):
        """World (x, y) of the rays that make up a beam centred at ``center_m``, ``(M, 2)``, m."""
        return self.ray_grid.rays_in_disc_m(center_m, self._radius_rays)

    def _gather(self, centers_m):
        centers = np.ascontiguousarray(np.atleast_2d(np.asarray(centers_m, dtype=float)))
        reflected = np.empty(len(centers))
        transmitted = np.empty(len(centers))
        missed = np.empty(len(centers))
        particle, beam, share = gather_beams(centers, self._radius_rays, *self.ray_grid.arrays(), self._ray_starts,
                                             self._crossings, self._losses, self._count, reflected, transmitted, missed)
        return particle, beam, share, reflected, transmitted, missed

    def absorbed_share(self, centers_m):
        """``(particle, beam, share)`` rows for a ``(K, 2)`` array of beam centres:
        particle i absorbs ``share · P_k`` W from beam k carrying P_k W. Rows come beam
        by beam, each particle once per beam, in index order; one compiled pass over the
        stored ray profiles serves all beams."""
        particle, beam, share, *_ = self._gather(centers_m)
        return particle, beam, share

    def deposit_shares(self, centers_m):
        """``(particle, beam, share, remainder)``: :meth:`absorbed_share`'s rows and
        ``(2, K)`` shares of every beam's power reflected (row 0) and absorbed by the
        substrate below the bed (row 1), from one pass. The substrate is powder too: what
        reaches it through the bed's particles is already inside the powder and is
        absorbed whole, while a ray that met no particle meets the substrate as its first
        surface, which reflects 1 − A of it as the bed's top does."""
        particle, beam, share, reflected, transmitted, missed = self._gather(centers_m)
        bounced = (1.0 - self.absorption.absorptance) * missed
        return particle, beam, share, np.stack([reflected + bounced, transmitted - bounced])

    def beam_balance(self, centers_m):
        """Where each beam's power goes (a :class:`BeamBalance` of shares of P): what
        leaves the particles, before the substrate takes its part of it."""
        particle, beam, share, reflected, transmitted, missed = self._gather(centers_m)
        absorbed = np.bincount(beam, weights=share, minlength=len(reflected))
        return BeamBalance(absorbed, reflected, transmitted, missed)

    def describe(self):
        """One line for :meth:`~sls_env.dem.simulator.Simulator.describe`."""
        absorption = self.absorption
        if absorption.solid_extinction_length_m is not None:
            extinction = f"δ_s = {self.solid_extinction_length_m * 1e6:.4g} µm (given)"
        elif absorption.penetration_reference == "mean_surface":
            extinction = (f"δ_bed = {absorption.bed_penetration_depth_m * 1e6:.4g} µm below the mean surface → "
                          f"δ_s = {self.solid_extinction_length_m * 1e6:.4g} µm")
        else:
            extinction = (f"δ_bed = {absorption.bed_penetration_depth_m * 1e6:.4g} µm → δ_s = φ_ray·δ_bed = "
                          f"{self.solid_extinction_length_m * 1e6:.4g} µm (φ_ray = {self.solid_path_fraction:.3f})")
        return (f"A = {absorption.absorptance:g}, {extinction}; rays {self.ray_grid.spacing_m * 1e6:.3g} µm apart, "
                f"{self.rays_per_beam} a beam, {len(self._crossings):.3g} ray–particle crossings stored; the light "
                f"leaving the bed's bottom is absorbed by the substrate (a heat sink at the preheat)")


# ---------------------------------------------------------------------- compiled kernels
@_compile
def _follow_rays(origin, axes, spacing, nu, nv, slots, members, starts, cell_origin, cell, nx, ny, longest,
                 absorptance, extinction_m, ray_starts, crossed, absorbed, reflected, transmitted, missed):
    """Each ray of unit power followed down: the share each sphere it crosses absorbs
    (``crossed``, ``absorbed`` in ``ray_starts`` order), the share reflected at its first
    surface, the share left below the bed, and whether it met no sphere at all
    (``missed``, 1 or 0)."""
    top, bottom, index, chord = np.empty(longest), np.empty(longest), np.empty(longest, np.int64), np.empty(longest)
    inverse_length = 1.0 / extinction_m
    for ray in range(nu * nv):
        px, py = _ray_position(origin, axes, spacing, nu, ray)
        hits = _ray_hits(px, py, slots, members, starts, cell_origin, cell, nx, ny, top, bottom, index)
        missed[ray] = 1.0
        if hits == 0:
            reflected[ray], transmitted[ray] = 0.0, 1.0
            continue
        _union_chords(hits, top, bottom, chord)
        for h in range(hits):
            if chord[h] > 0.0:
                missed[ray] = 0.0
                break
        if missed[ray] == 1.0:
            reflected[ray], transmitted[ray] = 0.0, 1.0
            continue
        flux = absorptance
        slot = ray_starts[ray]
        for h in range(hits):
            if chord[h] > 0.0:
                kept = flux * math.exp(-chord[h] * inverse_length)
                crossed[slot] = index[h]
                absorbed[slot] = flux - kept
                slot += 1
                flux = kept
        reflected[ray], transmitted[ray] = 1.0 - absorptance, flux
