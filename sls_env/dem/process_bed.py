"""The process-scale bed of the physical scenes: a settled, polydisperse 3D bed of PA12
powder, packed once by the engine's own mechanics and shipped with the package.

Settling 5000 spheres takes about ten minutes, so the bed is packed by
``python -m sls_env.dem.process_bed`` and read from ``data/process_bed.npz``; the
command packs it again from the same seed (the result depends on the platform's
floating point only through the settling's chaos, not its statistics).
"""

import argparse
import sys
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

from .beds import PA12_GEOMETRIC_STD, PA12_MEDIAN_DIAMETER_M
from .domain import Box
from .material import PA12
from .particles import Particles

PROCESS_BED_COLUMNS, PROCESS_BED_ROWS, PROCESS_BED_LAYERS = 50, 20, 5
"""Spheres dropped per row, per column and in layers: 5000 spheres over 3 mm × 1.2 mm,
which settle 0.35 mm deep below their mean surface, 0.5 mm to the highest sphere's top
(the fresh layer of 0.1–0.15 mm and the powder of the
layers below it)."""

PROCESS_BED_SEED = 2026
"""Seed of the radii and of the drop's jitter."""

PROCESS_BED_FILE = "process_bed.npz"
"""The shipped bed, in ``sls_env/dem/data``."""

STORED_ARRAYS = ("positions_m", "radii_m", "box_lower_m", "box_upper_m")
"""What :func:`save_bed` writes: the spheres' centres and radii (m) and the box's corners (m)."""


def pack_process_bed(seed=PROCESS_BED_SEED):
    """Pack the bed anew: ``(particles, box, report)`` (about ten minutes on one core);
    another ``seed`` packs another bed of the same recipe (radii and drop drawn anew)."""
    from .packing import packed_bed_3d

    return packed_bed_3d(PA12, PROCESS_BED_COLUMNS, PROCESS_BED_ROWS, PROCESS_BED_LAYERS, seed=seed,
                         radius_m=0.5 * PA12_MEDIAN_DIAMETER_M, polydisperse=True, max_settling_time_s=0.3,
                         geometric_std=PA12_GEOMETRIC_STD)


def save_bed(path, particles, box):
    arrays = (particles.positions_m, particles.radii_m, box.lower_m, box.upper_m)
    np.savez_compressed(path, **dict(zip(STORED_ARRAYS, arrays)))


def _stored(names, path=None):
    source = resources.files(__package__).joinpath("data", PROCESS_BED_FILE) if path is None else Path(path)
    try:
        with source.open("rb") as handle:
            stored = np.load(handle)
            return [stored[name] for name in names]
    except (OSError, ValueError, KeyError, IndexError, EOFError, zipfile.BadZipFile) as error:
        if path is None:  # the shipped file: a broken install, not a caller's mistake
            raise
        raise ValueError(f"bed_path must be an .npz of {', '.join(STORED_ARRAYS)} as save_bed writes it (python -m "
                         f"sls_env.dem.process_bed --seed S --out FILE), got {str(path)!r}: {error}") from None


def process_bed_box(path=None):
    """The shipped bed's bounding box (its bed planes and the open top at its highest
    sphere), or that of the bed ``save_bed`` wrote to ``path``."""
    lower, upper = _stored(("box_lower_m", "box_upper_m"), path)
    return Box(tuple(lower), tuple(upper))


def process_bed(density_kg_m3=PA12.density_kg_m3, path=None):
    """The shipped bed: ``(particles, box)``, particles in cell order at rest, masses from
    ``density_kg_m3``; or the bed ``save_bed`` wrote to ``path`` (another seed's, packed
    by this module's command)."""
    positions, radii = _stored(("positions_m", "radii_m"), path)
    return Particles.spheres(positions, radii, density_kg_m3), process_bed_box(path)


def bulk_solid_fraction(particles, box, middle=(0.3, 0.7)):
    """The bed's solid fraction φ, dimensionless: the sphere volume of the particles whose
    centres lie between the ``middle`` quantiles of their heights, over the box's cross-
    section times that height (the bulk, away from the floor and the open top). The bed's
    bulk density is φ·ρ_s."""
    height = particles.positions_m[:, 2]
    low, high = np.quantile(height, list(middle))
    inside = (height > low) & (height < high)
    area = box.size_m[0] * box.size_m[1]
    return float(np.sum(4.0 / 3.0 * np.pi * particles.radii_m[inside] ** 3) / (area * (high - low)))


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m sls_env.dem.process_bed",
        description="Pack the physical scenes' process-scale PA12 bed again (5000 log-normal spheres, d50 = 60 µm, "
                    "dropped and settled under gravity; about ten minutes) and write it as an .npz.")
    parser.add_argument("--out", type=Path, required=True, help="the .npz file to write")
    parser.add_argument("--seed", type=int, default=PROCESS_BED_SEED,
                        help="seed of the radii and the drop (default: %(default)s, the shipped bed's)")
    args = parser.parse_args(argv)
    particles, box, report = pack_process_bed(args.seed)
    save_bed(args.out, particles, box)
    print(f"{particles.count} particles in a {' × '.join(f'{size * 1e3:.3g}' for size in box.size_m)} mm box; {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
