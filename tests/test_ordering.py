"""Cell-sorted particle order: locality in memory, and physics that does not depend on it."""

from dataclasses import replace

import numpy as np
import pytest

from sls_env.dem.beds import regular_bed_3d
from sls_env.dem.contacts import find_contacts
from sls_env.dem.material import PA12
from sls_env.dem.ordering import cell_order, morton_codes, near_pair_share, sort_by_cell
from sls_env.dem.packing import packed_bed_3d
from sls_env.dem.paper import paper_scene
from sls_env.dem.particles import Particles
from sls_env.dem.simulator import Simulator


def shuffled_bed(columns, rows, layers, seed=0):
    particles, box = regular_bed_3d(PA12.density_kg_m3, columns, rows, layers)
    shuffle = np.random.default_rng(seed).permutation(particles.count)
    return Particles(particles.positions_m[shuffle], particles.velocities_m_s[shuffle],
                     particles.radii_m[shuffle], particles.masses_kg[shuffle]), box


def test_morton_codes_interleave_cell_coordinates():
    # cells (x, y, z) = (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1), (2, 0, 0): x is bit 0
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [2, 0, 0]], dtype=float) + 0.5
    codes = morton_codes(positions, 1.0)
    np.testing.assert_array_equal(codes - codes[0], [0, 1, 2, 4, 7, 8])


def test_cell_order_brings_touching_particles_close_in_memory():
    particles, _ = shuffled_bed(20, 20, 10)
    sorted_particles, order = sort_by_cell(particles)
    shuffled_pairs = find_contacts(particles.positions_m, particles.radii_m)
    sorted_pairs = find_contacts(sorted_particles.positions_m, sorted_particles.radii_m)
    assert len(sorted_pairs) == len(shuffled_pairs) == 19 * 20 * 10 + 20 * 19 * 10 + 20 * 20 * 9
    # numbered at random, 3 % of the partners lie within 64 entries of each other (64/2000
    # of the bed); along the curve most do (84 % measured)
    assert near_pair_share(shuffled_pairs) < 0.1
    assert near_pair_share(sorted_pairs) > 0.75
    np.testing.assert_array_equal(np.sort(order), np.arange(particles.count))


def test_temperatures_do_not_depend_on_the_particle_order():
    base = paper_scene()
    particles, box = shuffled_bed(12, 8, 3, seed=4)
    sorted_particles, order = sort_by_cell(particles)
    laser = replace(base.laser, center_m=(0.3e-3, 0.2e-3), radius_m=100e-6)
    runs = []
    for bed in (particles, sorted_particles):
        simulator = Simulator(replace(base, particles=bed, box=box, laser=laser))
        for _ in range(10):
            simulator.advance(1e-3, laser_power_w=1.5)
        runs.append(simulator)
    shuffled, ordered = runs
    assert shuffled.temperature_k.max() > 500.0
    np.testing.assert_allclose(ordered.temperature_k, shuffled.temperature_k[order], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ordered.ledger.total_j(), shuffled.ledger.total_j(), rtol=1e-12)


def test_a_packed_bed_comes_out_in_cell_order():
    particles, _, _ = packed_bed_3d(PA12, 4, 4, 2, seed=11)
    np.testing.assert_array_equal(cell_order(particles.positions_m, 2.0 * particles.radii_m.max()),
                                  np.arange(particles.count))


def test_a_bad_cell_size_is_refused():
    with pytest.raises(ValueError, match="cell_size_m"):
        morton_codes(np.zeros((3, 3)), 0.0)
