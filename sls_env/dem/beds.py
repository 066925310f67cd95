"""Bed builders: the paper's 2D bed, regular 3D layers, PA12-like polydisperse radii.

Randomly packed 3D beds are settled by the engine's own mechanics in
:mod:`sls_env.dem.packing`.
"""

import numpy as np

from .domain import Box
from .particles import Particles
from .validation import require_positive

PAPER_PARTICLE_RADIUS_M = 25e-6
"""Particle radius r_i = 25 µm (paper Table 1 and section 3.1)."""

PAPER_BED_COLUMNS, PAPER_BED_ROWS = 60, 20
"""60 × 20 = 1200 touching particles fill the paper's 3 mm × 1 mm bed (section 3.1)."""

PA12_MEDIAN_DIAMETER_M = 60e-6
"""Volume-median diameter d50 ≈ 60 µm of PA12 SLS powder (paper Fig. 6, after its ref. [20])."""

PA12_GEOMETRIC_STD = 1.35
"""Geometric standard deviation of the log-normal size distribution (dimensionless), chosen
so that d90/d10 ≈ 2.2, the width of the distribution in the paper's Fig. 6 (an assumption:
the paper gives the curve, not its parameters)."""


def _require_count(name, value):
    if int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def square_lattice_2d(columns, rows, radius_m):
    """Touching particles on a square grid, the box fitted around them (centres at
    (r + 2r·i, r + 2r·j))."""
    columns, rows = _require_count("columns", columns), _require_count("rows", rows)
    radius_m = require_positive("radius_m", radius_m, "m")
    ix, iy = np.meshgrid(np.arange(columns), np.arange(rows), indexing="ij")
    positions = np.stack([ix.ravel(), iy.ravel()], axis=1) * 2.0 * radius_m + radius_m
    box = Box((0.0, 0.0), (2.0 * radius_m * columns, 2.0 * radius_m * rows))
    return positions, box


def paper_bed_2d(density_kg_m3, radius_m=PAPER_PARTICLE_RADIUS_M, columns=PAPER_BED_COLUMNS, rows=PAPER_BED_ROWS):
    """The paper's bed (section 3.1): 1200 spheres of 25 µm seen from above in 0–3 mm × 0–1 mm."""
    positions, box = square_lattice_2d(columns, rows, radius_m)
    return Particles.spheres(positions, radius_m, density_kg_m3), box


def regular_bed_3d(density_kg_m3, columns, rows, layers, radius_m=PAPER_PARTICLE_RADIUS_M):
    """Simple-cubic stacking of touching spheres, ``layers`` deep, resting on z = 0."""
    columns, rows = _require_count("columns", columns), _require_count("rows", rows)
    layers = _require_count("layers", layers)
    radius_m = require_positive("radius_m", radius_m, "m")
    ix, iy, iz = np.meshgrid(np.arange(columns), np.arange(rows), np.arange(layers), indexing="ij")
    positions = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1) * 2.0 * radius_m + radius_m
    box = Box((0.0, 0.0, 0.0), (2.0 * radius_m * columns, 2.0 * radius_m * rows, 2.0 * radius_m * layers))
    return Particles.spheres(positions, radius_m, density_kg_m3), box


def polydisperse_radii_m(count, seed, median_diameter_m=PA12_MEDIAN_DIAMETER_M, geometric_std=PA12_GEOMETRIC_STD,
                         max_ratio=None):
    """Radii drawn from a log-normal size distribution, reproducible for a seed.

    ``max_ratio`` (optional) truncates the draw to r_max / r_min ≤ max_ratio around the
    median, for beds that must respect a stated size ratio.
    """
    count = _require_count("count", count)
    median_diameter_m = require_positive("median_diameter_m", median_diameter_m, "m")
    geometric_std = require_positive("geometric_std", geometric_std)
    if geometric_std < 1.0:
        raise ValueError(f"geometric_std must be at least 1, got {geometric_std!r}")
    rng = np.random.default_rng(seed)
    diameters = median_diameter_m * np.exp(np.log(geometric_std) * rng.standard_normal(count))
    if max_ratio is not None:
        max_ratio = require_positive("max_ratio", max_ratio)
        half = np.sqrt(max_ratio)
        diameters = np.clip(diameters, median_diameter_m / half, median_diameter_m * half)
    return diameters / 2.0
