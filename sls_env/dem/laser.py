"""Laser deposition (paper eq. 13), in a form whose every term is a heat flow in W.

The paper prints q0 = P / (π² r_l²) and multiplies it by an area ratio S_i / S_l, which
is a flux in W/m², not a heat flow. Here the beam is a top hat of intensity
I = P / (π r_l²) (W/m²); a particle absorbs

    Q_i = η · I · S_i · v_i            (W),

with S_i the area its projected disc shares with the beam (exact lens area, so fully and
partly covered particles are both eq. 13's cases), v_i the share of that disc seen from
above (1 in a monolayer) and η the absorbed fraction. The total absorbed power is then
η · P times the covered share of the spot: energy is conserved by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .beam_grid import SurfaceGrid
from .geometry import circle_overlap_area_m2
from .validation import require_choice, require_finite, require_in_range, require_positive

FOOTPRINT_MODELS = ("exact", "centre")
"""``exact``: lens area of the beam and each projected disc. ``centre``: a particle takes
its whole disc area if its centre lies in the beam, else nothing (the cheap variant)."""


@dataclass(frozen=True)
class Laser:
    """A top-hat beam of radius ``radius_m`` centred at ``center_m`` (x, y) on the bed surface.

    ``absorbed_fraction`` (dimensionless, 0–1) is the share of the incident power that the
    particles it lands on take up: the material's absorptance for a physically grounded
    scene, or the single calibration scalar of the paper scene. With the effect
    ``depth_absorption`` it must be 1: what is absorbed, reflected and lost below then
    follows from :class:`~sls_env.dem.absorption.DepthAbsorption` and the bed.
    """

    radius_m: float
    center_m: tuple[float, float]
    power_w: float = 0.0
    absorbed_fraction: float = 1.0
    footprint: str = "exact"

    def __post_init__(self) -> None:
        require_positive("laser radius_m", self.radius_m, "m")
        require_finite("laser center_m", self.center_m)
        if np.asarray(self.center_m).shape != (2,):
            raise ValueError(f"laser center_m must be (x, y) in m, got {self.center_m!r}")
        if not np.isfinite(self.power_w) or self.power_w < 0.0:
            raise ValueError(f"laser power_w must be a non-negative finite number in W, got {self.power_w!r}")
        require_in_range("laser absorbed_fraction", self.absorbed_fraction, 0.0, 1.0)
        require_choice("laser footprint", self.footprint, FOOTPRINT_MODELS)

    @property
    def spot_area_m2(self) -> float:
        return np.pi * self.radius_m**2


class BeamFootprint:
    """Finds, for any beam position, the particles it reaches and the share of the power
    each absorbs. Only particles within r_l + r_max of the centre are ever looked at: the
    tree over the surface particles is built once per static bed."""

    def __init__(self, laser, positions_m, radii_m, visible_fraction):
        self.laser = laser
        self._radii_m = np.asarray(radii_m, dtype=float)
        self._xy_m = np.ascontiguousarray(positions_m[:, :2])
        self._visible_fraction = np.asarray(visible_fraction, dtype=float)
        self._surface = np.flatnonzero(self._visible_fraction > 0.0)
        self._tree = cKDTree(self._xy_m[self._surface])
        self._reach_m = laser.radius_m + float(np.max(self._radii_m))
        # the compiled lookups: a diameter per cell keeps a beam's candidates to a few cells
        self._grid = SurfaceGrid(self._xy_m, self._surface, 2.0 * float(np.max(self._radii_m)))
        self._absorbed_weight = np.ascontiguousarray(laser.absorbed_fraction * self._visible_fraction)

    def absorbed_share(self, centers_m):
        """``(particle, beam, share)`` rows for a ``(K, 2)`` array of beam centres: particle
        i absorbs ``share · P_k`` W from beam k carrying P_k W. One compiled grid query
        serves all beams (the exact footprint); the centre footprint asks the tree."""
        centers = np.atleast_2d(np.asarray(centers_m, dtype=float))
        if self.laser.footprint == "exact":
            return self._grid.lens_shares(centers, self.laser.radius_m, self._reach_m, self._radii_m,
                                          self._absorbed_weight)
        particle, beam = self._within(centers, self._reach_m)
        radii = self._radii_m[particle]
        distance = np.linalg.norm(self._xy_m[particle] - centers[beam], axis=1)
        if self.laser.footprint == "exact":
            area = circle_overlap_area_m2(distance, radii, self.laser.radius_m)
        else:
            area = np.where(distance <= self.laser.radius_m, np.pi * radii**2, 0.0)
        share = self.laser.absorbed_fraction * area * self._visible_fraction[particle] / self.laser.spot_area_m2
        keep = share > 0.0
        return particle[keep], beam[keep], share[keep]

    def deposit_shares(self, centers_m):
        """``(particle, beam, share, remainder)``: the rows of :meth:`absorbed_share` and,
        per beam, the shares of its power that the particles do not take and the energy
        books account for, ``(2, K)`` (reflected; absorbed by the substrate below the
        bed). None here: the surface footprint's lost light is folded into its absorbed
        fraction (the paper scene's calibrated η) and is booked nowhere."""
        particle, beam, share = self.absorbed_share(centers_m)
        return particle, beam, share, None

    def particles_within(self, centers_m, radius_m):
        """``(particle, beam)`` rows: surface particles whose centres lie within ``radius_m``
        of each beam centre (a compiled grid query)."""
        return self._grid.within(centers_m, float(radius_m))

    def _within(self, centers, radius_m):
        """``(particle, beam)`` rows of one tree query over all beam centres ``(K, 2)``."""
        found = self._tree.query_ball_point(centers, radius_m)
        lengths = np.fromiter((len(hits) for hits in found), dtype=np.int64, count=len(found))
        if lengths.sum() == 0:
            return np.empty(0, np.int64), np.empty(0, np.int64)
        local = np.concatenate([np.asarray(hits, dtype=np.int64) for hits in found])
        return self._surface[local], np.repeat(np.arange(len(centers)), lengths)

    def nearest_particles(self, centers_m):
        """Surface particles closest to each beam centre, ``(K,)`` (a compiled grid query)."""
        return self._grid.nearest(centers_m)


class LaserDeposit:
    """The absorbed laser heat of a batch for one interval, kept sparse: batch member
    ``member[k]`` puts ``share[k] · power_w[member[k]]`` W into particle ``particle[k]``.
    A beam covers a few dozen particles, so this is what the kernels take instead of
    a dense ``(N, B)`` array.

    ``remainder``, ``(2, B)`` or None, holds the shares of each member's beam that the
    particles do not take and the energy books account for (see
    :meth:`BeamFootprint.deposit_shares`): row 0 reflected at the first surfaces, row 1
    absorbed by the substrate below the bed. Over an advance of Δt the books add
    ``remainder · power_w · Δt`` to :attr:`~sls_env.dem.energy.EnergyLedger.beam_remainder_j`."""

    def __init__(self, particle: np.ndarray, member: np.ndarray, share: np.ndarray, power_w: np.ndarray,
                 remainder: np.ndarray | None = None) -> None:
        self.rows = np.ascontiguousarray(np.stack([particle, member]), dtype=np.int64)
        self.particle, self.member = self.rows
        self.share = np.ascontiguousarray(share, dtype=float)
        self.power_w = np.ascontiguousarray(power_w, dtype=float)
        self.remainder = None if remainder is None else np.ascontiguousarray(remainder, dtype=float)

    @classmethod
    def from_rows(cls, rows: np.ndarray, share: np.ndarray, power_w: np.ndarray,
                  remainder: np.ndarray | None = None) -> LaserDeposit:
        """A deposit of ready ``(2, n)`` int64 (particle, member) rows and their float
        shares, taken as they are (the envs' beam schedule gathers them so)."""
        deposit = cls.__new__(cls)
        deposit.rows = rows
        deposit.particle, deposit.member = rows
        deposit.share = share
        deposit.power_w = power_w
        deposit.remainder = remainder
        return deposit

    @property
    def total_w(self) -> np.ndarray:
        """Absorbed power per batch member, W."""
        return np.bincount(self.member, weights=self.share, minlength=len(self.power_w)) * self.power_w

    def add_to(self, rate_w: np.ndarray) -> None:
        """Adds the deposit to a ``(N, B)`` heat rate in place (the rows are distinct)."""
        rate_w[self.particle, self.member] += self.share * self.power_w[self.member]
