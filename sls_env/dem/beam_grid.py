"""Compiled (numba) beam lookups over a uniform cell grid of the bed's surface.

An episode's beam schedule (:mod:`sls_env.envs.schedule`) looks up every substep's beam
position when the episode starts, hundreds at each reset on a randomised path; a k-d
tree answers them with Python around every query and its hits. Here the surface
particles are binned once into square cells of side
``cell_m`` (at least the largest diameter), and a query visits only the cells within
its reach: a compiled loop over a few dozen candidates per beam.

The grid answers what :class:`~sls_env.dem.laser.BeamFootprint` needs: the particles
whose centres lie within a radius of each of many centres, the lens area each shares
with a disc there, and the particle nearest to each of many points.
"""

import math

import numpy as np
from numba import njit

_compile = njit(cache=True, nogil=True)


class SurfaceGrid:
    """The (x, y) of the surface particles ``surface`` binned into square cells."""

    def __init__(self, xy_m, surface, cell_m):
        self.xy_m = np.ascontiguousarray(xy_m, dtype=float)
        self.surface = np.ascontiguousarray(surface, dtype=np.int64)
        points = self.xy_m[self.surface]
        self.cell_m = float(cell_m)
        self.origin_m = points.min(axis=0) if len(points) else np.zeros(2)
        shape = (np.floor((points.max(axis=0) - self.origin_m) / self.cell_m).astype(np.int64) + 1 if len(points)
                 else np.ones(2, np.int64))
        self.shape = (int(shape[0]), int(shape[1]))
        cells = self._cells(points)
        order = np.argsort(cells, kind="stable")
        self.particles = self.surface[order]
        self.starts = np.searchsorted(cells[order], np.arange(self.shape[0] * self.shape[1] + 1)).astype(np.int64)

    def _cells(self, points):
        index = np.floor((points - self.origin_m) / self.cell_m).astype(np.int64)
        index = np.clip(index, 0, np.array(self.shape) - 1)
        return index[:, 0] * self.shape[1] + index[:, 1]

    def arrays(self):
        return self.xy_m, self.particles, self.starts, self.origin_m, self.cell_m, self.shape[0], self.shape[1]

    def within(self, centers_m, radius_m):
        """``(particle, beam)`` rows: particles whose centres lie within ``radius_m`` of
        each centre (``<=``, as the tree's ball query)."""
        centers = _writable_rows(centers_m)
        capacity = _candidate_count(centers, radius_m, *self.arrays())
        particle = np.empty(capacity, np.int64)
        beam = np.empty(capacity, np.int64)
        found = _within(centers, radius_m, *self.arrays(), particle, beam)
        return particle[:found], beam[:found]

    def lens_shares(self, centers_m, beam_radius_m, reach_m, radii_m, weight):
        """``(particle, beam, share)``: for every particle whose centre lies within
        ``reach_m`` of a beam centre, ``weight[particle] · lens area / (π r_beam²)``,
        where the lens is its disc's overlap with the beam; rows with no overlap dropped."""
        centers = _writable_rows(centers_m)
        capacity = _candidate_count(centers, reach_m, *self.arrays())
        particle = np.empty(capacity, np.int64)
        beam = np.empty(capacity, np.int64)
        share = np.empty(capacity)
        found = _lens_shares(centers, beam_radius_m, reach_m, *self.arrays(), radii_m, weight, particle, beam, share)
        return particle[:found], beam[:found], share[:found]

    def nearest(self, points_m):
        """The surface particle nearest to each point, ``(K,)`` (ties: the lower index)."""
        points = np.ascontiguousarray(np.atleast_2d(points_m), dtype=float)
        out = np.empty(len(points), np.int64)
        _nearest(points, *self.arrays(), out)
        return out


def _writable_rows(centers_m):
    """``centers_m`` as a C-ordered, writable float array of rows: the kernels read it only,
    but a read-only array is another type to numba, compiled for again."""
    centers = np.ascontiguousarray(np.atleast_2d(centers_m), dtype=float)
    return centers if centers.flags.writeable else centers.copy()


@_compile
def _cell_range(value, origin, cell, count, reach):
    low = int(math.floor((value - reach - origin) / cell))
    high = int(math.floor((value + reach - origin) / cell))
    return max(low, 0), min(high, count - 1)


@_compile
def _candidate_count(centers, reach, xy, particles, starts, origin, cell, nx, ny):
    """An upper bound of the rows a query returns: every particle of every visited cell."""
    total = 0
    for k in range(centers.shape[0]):
        x0, x1 = _cell_range(centers[k, 0], origin[0], cell, nx, reach)
        y0, y1 = _cell_range(centers[k, 1], origin[1], cell, ny, reach)
        for cx in range(x0, x1 + 1):
            total += starts[cx * ny + y1 + 1] - starts[cx * ny + y0] if y1 >= y0 else 0
    return total


@_compile
def _within(centers, radius, xy, particles, starts, origin, cell, nx, ny, particle_out, beam_out):
    found = 0
    radius_sq = radius * radius
    for k in range(centers.shape[0]):
        px, py = centers[k, 0], centers[k, 1]
        x0, x1 = _cell_range(px, origin[0], cell, nx, radius)
        y0, y1 = _cell_range(py, origin[1], cell, ny, radius)
        for cx in range(x0, x1 + 1):
            if y1 < y0:
                continue
            for slot in range(starts[cx * ny + y0], starts[cx * ny + y1 + 1]):
                i = particles[slot]
                dx, dy = xy[i, 0] - px, xy[i, 1] - py
                if dx * dx + dy * dy <= radius_sq:
                    particle_out[found] = i
                    beam_out[found] = k
                    found += 1
    return found


@_compile
def _lens_area(distance, ra, rb):
    """Area shared by two circles ``distance`` apart (the formula of
    :func:`sls_env.dem.geometry.circle_overlap_area_m2`, one pair at a time)."""
    if distance <= abs(ra - rb):
        small = min(ra, rb)
        return math.pi * small * small
    if distance >= ra + rb:
        return 0.0
    cos_a = min(max((distance * distance + ra * ra - rb * rb) / (2.0 * distance * ra), -1.0), 1.0)
    cos_b = min(max((distance * distance + rb * rb - ra * ra) / (2.0 * distance * rb), -1.0), 1.0)
    kite = (-distance + ra + rb) * (distance + ra - rb) * (distance - ra + rb) * (distance + ra + rb)
    return ra * ra * math.acos(cos_a) + rb * rb * math.acos(cos_b) - 0.5 * math.sqrt(max(kite, 0.0))


@_compile
def _lens_shares(centers, beam_radius, reach, xy, particles, starts, origin, cell, nx, ny, radii, weight,
                 particle_out, beam_out, share_out):
    found = 0
    reach_sq = reach * reach
    spot = math.pi * beam_radius * beam_radius
    for k in range(centers.shape[0]):
        px, py = centers[k, 0], centers[k, 1]
        x0, x1 = _cell_range(px, origin[0], cell, nx, reach)
        y0, y1 = _cell_range(py, origin[1], cell, ny, reach)
        for cx in range(x0, x1 + 1):
            if y1 < y0:
                continue
            for slot in range(starts[cx * ny + y0], starts[cx * ny + y1 + 1]):
                i = particles[slot]
                dx, dy = xy[i, 0] - px, xy[i, 1] - py
                distance_sq = dx * dx + dy * dy
                if distance_sq > reach_sq:
                    continue
                share = weight[i] * _lens_area(math.sqrt(distance_sq), radii[i], beam_radius) / spot
                if share > 0.0:
                    particle_out[found] = i
                    beam_out[found] = k
                    share_out[found] = share
                    found += 1
    return found


@_compile
def _nearest(points, xy, particles, starts, origin, cell, nx, ny, out):
    """Rings of cells around each point's cell, outwards, until no closer particle can
    lie in the next ring."""
    for k in range(points.shape[0]):
        px, py = points[k, 0], points[k, 1]
        cx = min(max(int(math.floor((px - origin[0]) / cell)), 0), nx - 1)
        cy = min(max(int(math.floor((py - origin[1]) / cell)), 0), ny - 1)
        best, best_sq = -1, np.inf
        ring = 0
        while True:
            for gx in range(cx - ring, cx + ring + 1):
                if gx < 0 or gx >= nx:
                    continue
                edge = gx == cx - ring or gx == cx + ring
                step = 1 if edge else 2 * ring
                gy = cy - ring
                while gy <= cy + ring:
                    if 0 <= gy < ny:
                        for slot in range(starts[gx * ny + gy], starts[gx * ny + gy + 1]):
                            i = particles[slot]
                            dx, dy = xy[i, 0] - px, xy[i, 1] - py
                            distance_sq = dx * dx + dy * dy
                            if distance_sq < best_sq or (distance_sq == best_sq and i < best):
                                best, best_sq = i, distance_sq
                    gy += step if step > 0 else 1
            # every particle outside the rings searched lies at least this far away
            gap_x = min(px - (origin[0] + (cx - ring) * cell), origin[0] + (cx + ring + 1) * cell - px)
            gap_y = min(py - (origin[1] + (cy - ring) * cell), origin[1] + (cy + ring + 1) * cell - py)
            gap = min(gap_x, gap_y)
            covered = cx - ring <= 0 and cy - ring <= 0 and cx + ring >= nx - 1 and cy + ring >= ny - 1
            if covered or (best >= 0 and gap > 0.0 and gap * gap >= best_sq):
                break
            ring += 1
        out[k] = best
