"""The compiled surface grid answers the beam lookups exactly as the k-d tree and the
numpy lens areas do, on a monolayer, a polydisperse 3D bed and points off the bed."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sls_env.dem.beam_grid import SurfaceGrid
from sls_env.dem.geometry import circle_overlap_area_m2
from sls_env.dem.paper import paper_scene


def beds():
    square = paper_scene().particles
    rng = np.random.default_rng(3)
    count = 3000
    positions = rng.uniform([0, 0, 0], [2e-3, 1e-3, 0.2e-3], (count, 3))
    radii = rng.uniform(5e-6, 40e-6, count)  # 8:1 polydisperse
    return [("paper monolayer", square.positions_m[:, :2], square.radii_m),
            ("polydisperse", positions[:, :2], radii)]


@pytest.mark.parametrize("name, xy, radii", beds())
def test_within_nearest_and_shares_match_the_tree_and_the_numpy_lens_area(name, xy, radii):
    rng = np.random.default_rng(0)
    surface = np.flatnonzero(rng.random(len(xy)) < 0.8)  # some particles are hidden
    grid = SurfaceGrid(xy, surface, 2 * radii.max())
    tree = cKDTree(xy[surface])
    low, high = xy.min(axis=0), xy.max(axis=0)
    centers = rng.uniform(low - 0.3e-3, high + 0.3e-3, (400, 2))  # some far off the bed
    for radius in (10e-6, 100e-6, 250e-6):
        particle, beam = grid.within(centers, radius)
        found = tree.query_ball_point(centers, radius)
        expected = {(k, int(surface[j])) for k, hits in enumerate(found) for j in hits}
        assert set(zip(beam.tolist(), particle.tolist())) == expected
        assert len(particle) == len(expected)  # no row twice
    nearest = grid.nearest(centers)
    distance, _ = tree.query(centers)
    np.testing.assert_allclose(np.linalg.norm(xy[nearest] - centers, axis=1), distance, rtol=0, atol=1e-18)
    beam_radius, weight = 100e-6, rng.uniform(0.1, 1.0, len(xy))
    reach = beam_radius + radii.max()
    particle, beam, share = grid.lens_shares(centers, beam_radius, reach, radii, weight)
    candidate, owner = grid.within(centers, reach)
    area = circle_overlap_area_m2(np.linalg.norm(xy[candidate] - centers[owner], axis=1), radii[candidate], beam_radius)
    expected = weight[candidate] * area / (np.pi * beam_radius**2)
    keep = expected > 0
    reference = dict(zip(zip(owner[keep].tolist(), candidate[keep].tolist()), expected[keep]))
    computed = dict(zip(zip(beam.tolist(), particle.tolist()), share))
    assert computed.keys() == reference.keys()
    np.testing.assert_allclose([computed[key] for key in reference], list(reference.values()), rtol=1e-11)
