"""Vertical rays through a 3D bed of spheres: the grids that hold them and the compiled
march that finds, for each ray, the spheres it crosses and the solid path it takes in
each (the geometry :mod:`~sls_env.dem.absorption` turns into absorbed shares and
:mod:`~sls_env.dem.attenuation` into the bed's attenuation profile).

A ray meets the spheres whose projected discs contain it, in order of height; where
spheres overlap, a length of its path is counted once, for the sphere it entered first.
"""

import math

import numpy as np
from numba import njit

_compile = njit(cache=True, nogil=True)

GRID_TURN_RAD = math.atan((math.sqrt(5.0) - 1.0) / 2.0)
"""The ray grid's angle to the bed's x axis, ≈ 31.7° (its tangent the inverse golden
ratio, the slope worst approximated by fractions): no row of rays lines up with a
regular stacking along x or y."""


class ColumnGrid:
    """Every particle binned into each square cell of side ``cell_m`` that its projected
    disc's bounding square overlaps, the highest sphere top first: a vertical ray in a
    cell meets only particles of that cell's list, all through the bed's depth."""

    def __init__(self, positions_m, radii_m, cell_m):
        positions_m = np.ascontiguousarray(positions_m, dtype=float)
        radii_m = np.ascontiguousarray(radii_m, dtype=float)
        self.cell_m = float(cell_m)
        xy = positions_m[:, :2]
        self.origin_m = np.ascontiguousarray((xy - radii_m[:, None]).min(axis=0))
        extent = (xy + radii_m[:, None]).max(axis=0) - self.origin_m
        self.shape = tuple(int(v) for v in np.floor(extent / self.cell_m).astype(np.int64) + 1)
        self.starts, self.members = _register(positions_m, radii_m, self.origin_m, self.cell_m, *self.shape)
        # each slot's sphere (x, y, z, r²) beside it, so that a ray reads its cell's
        # candidates from one contiguous block
        self.slots = np.ascontiguousarray(np.column_stack([positions_m[self.members], radii_m[self.members] ** 2]))
        self.longest_list = int(np.max(np.diff(self.starts)))

    def arrays(self):
        return (self.slots, self.members, self.starts, self.origin_m, self.cell_m, self.shape[0], self.shape[1],
                self.longest_list)


class RayGrid:
    """The square grid of vertical rays, ``spacing_m`` apart, fixed to the bed and turned
    by :data:`GRID_TURN_RAD`, covering the rectangle ``low_m``–``high_m`` (x, y). Ray
    (i, j) stands at ``origin_m + spacing_m · (i·u + j·v)``, u and v the grid's unit
    axes (the rows of ``axes``); rays are numbered j·nu + i, so that a row of a beam's
    disc is one run of numbers."""

    def __init__(self, low_m, high_m, spacing_m):
        self.spacing_m = float(spacing_m)
        turn = GRID_TURN_RAD
        self.axes = np.array([[math.cos(turn), math.sin(turn)], [-math.sin(turn), math.cos(turn)]])
        (x0, y0), (x1, y1) = low_m, high_m
        corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
        grid_units = corners @ self.axes.T / self.spacing_m
        first, last = np.floor(grid_units.min(axis=0)), np.ceil(grid_units.max(axis=0))
        self.origin_m = np.ascontiguousarray(self.spacing_m * (first @ self.axes))
        self.shape = (int(last[0] - first[0]) + 1, int(last[1] - first[1]) + 1)

    @property
    def count(self):
        return self.shape[0] * self.shape[1]

    def arrays(self):
        return self.origin_m, self.axes, self.spacing_m, self.shape[0], self.shape[1]

    def rays_in_disc_m(self, center_m, radius_rays):
        """World (x, y) of the grid's rays within ``radius_rays`` spacings of
        ``center_m`` (those of the grid's lattice beyond its rectangle included), m: the
        rays :func:`~sls_env.dem.ray_sums.gather_beams` sums, chosen by the same rule."""
        grid = (np.asarray(center_m, dtype=float) - self.origin_m) @ self.axes.T / self.spacing_m
        rows = np.arange(math.ceil(grid[1] - radius_rays), math.floor(grid[1] + radius_rays) + 1)
        points = []
        for j in rows:
            half = math.sqrt(max(radius_rays * radius_rays - (j - grid[1]) ** 2, 0.0))
            for i in range(math.ceil(grid[0] - half), math.floor(grid[0] + half) + 1):
                points.append((i, j))
        points = np.array(points, dtype=float).reshape(-1, 2)
        return self.origin_m + self.spacing_m * (points @ self.axes)



@_compile
def _disc_cells(x, y, r, origin, cell, nx, ny):
    """The cell ranges ``(x0, x1, y0, y1)`` that a disc's bounding square overlaps."""
    x0 = max(int(math.floor((x - r - origin[0]) / cell)), 0)
    x1 = min(int(math.floor((x + r - origin[0]) / cell)), nx - 1)
    y0 = max(int(math.floor((y - r - origin[1]) / cell)), 0)
    y1 = min(int(math.floor((y + r - origin[1]) / cell)), ny - 1)
    return x0, x1, y0, y1


@_compile
def _register(positions, radii, origin, cell, nx, ny):
    """``(starts, members)``: cell c = cx·ny + cy lists ``members[starts[c]:starts[c + 1]]``."""
    starts = np.zeros(nx * ny + 1, np.int64)
    for i in range(positions.shape[0]):
        x0, x1, y0, y1 = _disc_cells(positions[i, 0], positions[i, 1], radii[i], origin, cell, nx, ny)
        for cx in range(x0, x1 + 1):
            for cy in range(y0, y1 + 1):
                starts[cx * ny + cy + 1] += 1
    for c in range(nx * ny):
        starts[c + 1] += starts[c]
    members = np.empty(starts[nx * ny], np.int64)
    filled = starts[:-1].copy()
    # highest sphere top first: a ray's hits then arrive nearly in the order it meets them
    for i in np.argsort(-(positions[:, 2] + radii)):
        x0, x1, y0, y1 = _disc_cells(positions[i, 0], positions[i, 1], radii[i], origin, cell, nx, ny)
        for cx in range(x0, x1 + 1):
            for cy in range(y0, y1 + 1):
                members[filled[cx * ny + cy]] = i
                filled[cx * ny + cy] += 1
    return starts, members


@_compile
def _ray_hits(px, py, slots, members, starts, origin, cell, nx, ny, top, bottom, index):
    """The spheres a vertical ray at (px, py) crosses, into ``top``, ``bottom`` (where it
    enters and leaves each, m) and ``index``, highest entry first; returns their count."""
    cx = int(math.floor((px - origin[0]) / cell))
    cy = int(math.floor((py - origin[1]) / cell))
    if cx < 0 or cx >= nx or cy < 0 or cy >= ny:
        return 0
    c = cx * ny + cy
    found = 0
    for slot in range(starts[c], starts[c + 1]):
        dx, dy = px - slots[slot, 0], py - slots[slot, 1]
        inside = slots[slot, 3] - dx * dx - dy * dy
        if inside <= 0.0:
            continue
        half = math.sqrt(inside)
        entry = slots[slot, 2] + half
        # insertion: the cell lists run from the highest top down, so this rarely moves
        j = found
        while j > 0 and top[j - 1] < entry:
            top[j], bottom[j], index[j] = top[j - 1], bottom[j - 1], index[j - 1]
            j -= 1
        top[j], bottom[j], index[j] = entry, slots[slot, 2] - half, members[slot]
        found += 1
    return found


@_compile
def _union_chords(hits, top, bottom, chord):
    """``chord[h]``: the length of the ray's path inside sphere h that lies in no sphere
    it entered before (0 when none); returns the lowest point the ray leaves solid at."""
    front = np.inf
    for h in range(hits):
        length = min(top[h], front) - bottom[h]
        if length > 0.0:
            chord[h] = length
            front = bottom[h]
        else:
            chord[h] = 0.0
    return front


@_compile
def _ray_position(origin, axes, spacing, nu, ray):
    i, j = ray % nu, ray // nu
    return (origin[0] + spacing * (i * axes[0, 0] + j * axes[1, 0]),
            origin[1] + spacing * (i * axes[0, 1] + j * axes[1, 1]))


@_compile
def _count_crossings(origin, axes, spacing, nu, nv, slots, members, starts, cell_origin, cell, nx, ny, longest):
    """Per ray, the spheres it crosses (``(nu·nv,)``), and over all rays the solid path
    and the depth spanned from first entry to last exit, m."""
    top, bottom, index, chord = np.empty(longest), np.empty(longest), np.empty(longest, np.int64), np.empty(longest)
    crossings = np.zeros(nu * nv, np.int64)
    solid, span = 0.0, 0.0
    for ray in range(nu * nv):
        px, py = _ray_position(origin, axes, spacing, nu, ray)
        hits = _ray_hits(px, py, slots, members, starts, cell_origin, cell, nx, ny, top, bottom, index)
        if hits == 0:
            continue
        lowest = _union_chords(hits, top, bottom, chord)
        for h in range(hits):
            if chord[h] > 0.0:
                crossings[ray] += 1
                solid += chord[h]
        span += top[0] - lowest
    return crossings, solid, span


@_compile
def _ray_surfaces(origin, axes, spacing, nu, nv, slots, members, starts, cell_origin, cell, nx, ny, longest):
    """Per ray, the height where it first enters solid, m (NaN for a ray that meets none)."""
    top, bottom, index, chord = np.empty(longest), np.empty(longest), np.empty(longest, np.int64), np.empty(longest)
    surface = np.full(nu * nv, np.nan)
    for ray in range(nu * nv):
        px, py = _ray_position(origin, axes, spacing, nu, ray)
        hits = _ray_hits(px, py, slots, members, starts, cell_origin, cell, nx, ny, top, bottom, index)
        if hits > 0:
            _union_chords(hits, top, bottom, chord)
            for h in range(hits):
                if chord[h] > 0.0:
                    surface[ray] = top[h]
                    break
    return surface


@_compile
def _solid_path_above(origin, axes, spacing, nu, nv, slots, members, starts, cell_origin, cell, nx, ny, longest,
                      rays, heights):
    """``(len(rays), len(heights))``: the solid path each of ``rays`` crosses above each
    of ``heights``, m."""
    top, bottom, index, chord = np.empty(longest), np.empty(longest), np.empty(longest, np.int64), np.empty(longest)
    path = np.zeros((rays.shape[0], heights.shape[0]))
    for row in range(rays.shape[0]):
        px, py = _ray_position(origin, axes, spacing, nu, rays[row])
        hits = _ray_hits(px, py, slots, members, starts, cell_origin, cell, nx, ny, top, bottom, index)
        if hits == 0:
            continue
        _union_chords(hits, top, bottom, chord)
        for h in range(hits):
            if chord[h] <= 0.0:
                continue
            upper = bottom[h] + chord[h]
            for level in range(heights.shape[0]):
                crossed = upper - max(bottom[h], heights[level])
                if crossed > 0.0:
                    path[row, level] += crossed
    return path
