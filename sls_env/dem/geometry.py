"""Plane geometry the laser and the upper surface need: lens areas and what is visible from above."""

import numpy as np
from numba import njit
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
    0 for a buried one. Every 3D simulator computes it once, at its build: compiled, it
    takes about a tenth of the 0.17–0.19 s that the process bed's 5000 spheres took in numpy
    (half of a LayerScan env's make).
    """
    positions_m = np.asarray(positions_m, dtype=float)
    radii_m = np.asarray(radii_m, dtype=float)
    if radii_m.ndim > 1 or radii_m.size not in (1, len(positions_m)):
        raise ValueError(f"radii_m must be one radius or one per particle ({len(positions_m)}), got shape "
                         f"{radii_m.shape}")
    radii_m = np.array(np.broadcast_to(radii_m, (len(positions_m),)))  # writable: one type for the kernel
    spacing = float(np.min(radii_m)) / pixels_per_radius
    xy = positions_m[:, :2]
    half_width = int(np.ceil(np.max(radii_m) / spacing)) + 1
    origin = xy.min(axis=0) - (half_width + 1) * spacing  # every stencil cell index stays ≥ 0
    centre_cells = np.floor((xy - origin) / spacing).astype(np.int64)
    grid_shape = centre_cells.max(axis=0) + 2 * half_width + 2
    owned, covered = _owned_and_covered_cells(np.ascontiguousarray(positions_m), radii_m,
                                              centre_cells, origin, spacing, half_width, int(grid_shape[1]),
                                              int(grid_shape[0] * grid_shape[1]))
    return np.divide(owned, covered, out=np.zeros_like(owned), where=covered > 0)


@njit(cache=True, nogil=True)
def _owned_and_covered_cells(positions_m, radii_m, centre_cells, origin, spacing, half_width, grid_columns,
                             grid_cells):
    """Each sphere's count of raster cells it owns (meets highest) and of cells its disc
    covers, in two passes over every sphere's stencil of cells: the highest surface over
    each cell, then who reaches it."""
    count = len(radii_m)
    best_height = np.full(grid_cells, -np.inf)
    owned, covered = np.zeros(count), np.zeros(count)
    for owning in (False, True):
        for i in range(count):
            r_sq, top_z = radii_m[i] * radii_m[i], positions_m[i, 2]
            for dx in range(-half_width, half_width + 1):
                cell_x = centre_cells[i, 0] + dx
                gap_x = origin[0] + (cell_x + 0.5) * spacing - positions_m[i, 0]
                for dy in range(-half_width, half_width + 1):
                    cell_y = centre_cells[i, 1] + dy
                    gap_y = origin[1] + (cell_y + 0.5) * spacing - positions_m[i, 1]
                    planar_sq = gap_x * gap_x + gap_y * gap_y
                    if planar_sq >= r_sq:
                        continue
                    height = top_z + np.sqrt(r_sq - planar_sq)
                    flat = cell_x * grid_columns + cell_y
                    if not owning:
                        best_height[flat] = max(best_height[flat], height)
                    else:
                        covered[i] += 1.0
                        owned[i] += height == best_height[flat]
    return owned, covered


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
