"""Cell-sorted particle order: particles that touch sit close together in memory.

A conduction pass gathers every particle's neighbours' temperatures. In a bed whose
particles are numbered at random those gathers land anywhere in a 10⁶-particle array,
so nearly every one misses the cache; numbered along a space-filling curve over cells
about one particle wide, neighbours are mostly a few entries apart. The order is a
Morton (Z-order) curve over the cells: its locality holds in every direction at once,
so neither the bed's shape nor its dimension favours one axis.
"""

import numpy as np

from .particles import Particles

MORTON_BITS = 21
"""Bits per axis of a cell coordinate (3 × 21 = 63 fit an int64 code): up to 2·10⁶
cells along each axis, far more than any bed here."""


def _spread_bits(values, dimension):
    """Each bit k of ``values`` moved to bit ``dimension·k``."""
    spread = np.zeros_like(values)
    for bit in range(MORTON_BITS):
        spread |= ((values >> bit) & 1) << (dimension * bit)
    return spread


def morton_codes(positions_m, cell_size_m):
    """Morton code of the cell each position lies in, ``(N,)`` int64."""
    positions = np.asarray(positions_m, dtype=float)
    if not (cell_size_m > 0.0 and np.isfinite(cell_size_m)):
        raise ValueError(f"cell_size_m must be a positive finite length in m, got {cell_size_m!r}")
    cells = np.floor((positions - positions.min(axis=0)) / cell_size_m).astype(np.int64)
    if cells.size and cells.max() >= 2**MORTON_BITS:
        raise ValueError(f"cell_size_m {cell_size_m!r} m cuts the bed into more than 2**{MORTON_BITS} cells "
                         "along an axis")
    dimension = positions.shape[1]
    codes = np.zeros(len(positions), dtype=np.int64)
    for axis in range(dimension):
        codes |= _spread_bits(cells[:, axis], dimension) << axis
    return codes


def cell_order(positions_m, cell_size_m):
    """The permutation that lists particles cell by cell along the Morton curve (ties,
    particles in one cell, keep their order)."""
    return np.argsort(morton_codes(positions_m, cell_size_m), kind="stable")


def sort_by_cell(particles, cell_size_m=None):
    """``(particles in cell order, order)``; ``particles_sorted[k]`` is
    ``particles[order[k]]``. The cells default to the largest diameter."""
    if cell_size_m is None:
        cell_size_m = 2.0 * float(np.max(particles.radii_m))
    order = cell_order(particles.positions_m, cell_size_m)
    return Particles(
        particles.positions_m[order].copy(),
        particles.velocities_m_s[order].copy(),
        particles.radii_m[order].copy(),
        particles.masses_kg[order].copy(),
    ), order


def near_pair_share(pairs, within=64):
    """Share of contact pairs whose indices differ by less than ``within``: touching
    particles whose temperatures share a few cache lines (64 doubles are eight)."""
    pairs = np.asarray(pairs)
    return float(np.mean(np.abs(pairs[:, 0] - pairs[:, 1]) < within)) if len(pairs) else 1.0
