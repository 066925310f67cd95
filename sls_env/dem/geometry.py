"""Plane geometry the laser and the upper surface need: lens areas and what is visible from above."""

import numpy as np
from scipy.spatial import cKDTree


def circle_overlap_area_m2(distance_m, radius_a_m, radius_b_m):
    """Area shared by two circles whose centres are ``distance_m`` apart (exact lens area).

    Vectorised over all arguments; covers the disjoint, partly overlapping and
    contained cases of paper eq. (13) (S_inter, and S_i when a particle lies wholly
    inside the beam).
    """
    d, ra, rb = np.broadcast_arrays(
        np.asarray(distance_m, dtype=float),
        np.asarray(radius_a_m, dtype=float),
        np.asarray(radius_b_m, dtype=float),
    )
    area = np.zeros(d.shape)
    contained = d <= np.abs(ra - rb)
    area[contained] = np.pi * np.minimum(ra, rb)[contained] ** 2
    partial = ~contained & (d < ra + rb)
    if np.any(partial):
        dp, ap, bp = d[partial], ra[partial], rb[partial]
        cos_a = np.clip((dp**2 + ap**2 - bp**2) / (2.0 * dp * ap), -1.0, 1.0)
        cos_b = np.clip((dp**2 + bp**2 - ap**2) / (2.0 * dp * bp), -1.0, 1.0)
        kite = (-dp + ap + bp) * (dp + ap - bp) * (dp - ap + bp) * (dp + ap + bp)
        area[partial] = (
            ap**2 * np.arccos(cos_a) + bp**2 * np.arccos(cos_b) - 0.5 * np.sqrt(np.maximum(kite, 0.0))
        )
    return area


def visible_fraction_from_above(positions_m, radii_m, pixels_per_radius=4):
    """Share of each sphere's projected disc that is seen from straight above (3D beds).

    A vertical ray is cast through every cell of a raster of spacing r_min / ``pixels_per_radius``;
    the sphere whose surface the ray meets highest owns the cell. A sphere's share is the
    cells it owns over the cells its disc covers: 1 for an unshadowed top-layer particle,
    0 for a buried one. Used once per static bed, so clarity beats speed here.
    """
    radii_m = np.asarray(radii_m, dtype=float)
    spacing = float(np.min(radii_m)) / pixels_per_radius
    xy = positions_m[:, :2]
    top_z = positions_m[:, 2]
    half_width = int(np.ceil(np.max(radii_m) / spacing)) + 1
    origin = xy.min(axis=0) - (half_width + 1) * spacing  # every stencil cell index stays ≥ 0
    offsets = np.arange(-half_width, half_width + 1)
    centre_cells = np.floor((xy - origin) / spacing).astype(np.int64)
    grid_shape = centre_cells.max(axis=0) + 2 * half_width + 2
    flat_size = int(grid_shape[0] * grid_shape[1])

    def stencil():
        """Every (cell, height) a sphere's disc covers, one stencil offset at a time, so that
        memory stays at a few arrays of N however fine the raster."""
        for dx in offsets:
            for dy in offsets:
                cells = centre_cells + np.array([dx, dy])
                cell_centres = origin + (cells + 0.5) * spacing
                planar_sq = np.sum((cell_centres - xy) ** 2, axis=1)
                inside = planar_sq < radii_m**2
                height = np.where(inside, top_z + np.sqrt(np.maximum(radii_m**2 - planar_sq, 0.0)), -np.inf)
                yield cells[:, 0] * grid_shape[1] + cells[:, 1], inside, height

    # pass 1: the highest surface over every cell; pass 2: who reaches it
    best_height = np.full(flat_size, -np.inf)
    for flat, _, height in stencil():
        np.maximum.at(best_height, flat, height)
    owned = np.zeros(len(radii_m))
    covered = np.zeros(len(radii_m))
    for flat, inside, height in stencil():
        covered += inside
        owned += inside & (height == best_height[flat])
    return np.divide(owned, covered, out=np.zeros_like(owned), where=covered > 0)


def depth_below_surface_m(positions_m, radii_m, reach_m):
    """How far each sphere's centre lies below the bed's local surface, m: the highest
    sphere top whose centre lies within ``reach_m`` of it in plan (its own included), so
    that a rough bed's hollows and heaps each carry their own surface."""
    positions_m = np.asarray(positions_m, dtype=float)
    tops = positions_m[:, 2] + np.asarray(radii_m, dtype=float)
    pairs = cKDTree(positions_m[:, :2]).query_pairs(float(reach_m), output_type="ndarray")
    surface = tops.copy()
    np.maximum.at(surface, pairs[:, 0], tops[pairs[:, 1]])
    np.maximum.at(surface, pairs[:, 1], tops[pairs[:, 0]])
    return surface - positions_m[:, 2]
