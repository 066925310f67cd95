"""Bed builders and the validation of their inputs."""

import numpy as np
import pytest

from sls_env.dem.beds import paper_bed_2d, polydisperse_radii_m, regular_bed_3d
from sls_env.dem.geometry import depth_below_surface_m
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.particles import Particles
from sls_env.dem.simulator import Simulator


def test_paper_bed_fills_three_by_one_millimetres_with_1200_touching_particles():
    particles, box = paper_bed_2d(PA12.density_kg_m3)
    assert particles.count == 1200 and particles.dimension == 2
    assert box.lower_m == (0.0, 0.0)
    np.testing.assert_allclose(box.upper_m, (3e-3, 1e-3))
    np.testing.assert_allclose(particles.positions_m.min(axis=0), [25e-6, 25e-6])
    np.testing.assert_allclose(particles.masses_kg, 1000.0 * 4 / 3 * np.pi * (25e-6) ** 3)
    assert len(box.planes()) == 4


def test_regular_3d_bed_has_layers_and_an_open_top():
    particles, box = regular_bed_3d(PA12.density_kg_m3, 10, 6, 3)
    assert particles.count == 180
    assert len(box.planes()) == 5  # four sides and the floor
    assert sorted(np.unique(np.round(particles.positions_m[:, 2] / 25e-6))) == [1, 3, 5]


def test_only_the_top_layer_of_a_3d_bed_faces_the_laser():
    from dataclasses import replace

    particles, box = regular_bed_3d(PA12.density_kg_m3, 8, 8, 3)
    scene = replace(paper_scene(), particles=particles, box=box, laser=None,
                    effects=("conduction", "convection"), name="3D")
    simulator = Simulator(scene)
    top = particles.positions_m[:, 2] > 100e-6
    assert np.all(simulator.exposed_area_m2[~top] == 0.0)
    np.testing.assert_allclose(simulator.exposed_area_m2[top], np.pi * (25e-6) ** 2)


def test_a_sphere_s_depth_is_measured_from_the_local_surface_above_it():
    # simple-cubic stack: the layer k below the top has its centres r + 2r·k below it, and
    # a column cut short carries its own, lower surface
    radius = 30e-6
    particles, _ = regular_bed_3d(PA12.density_kg_m3, 6, 3, 4, radius_m=radius)
    positions = particles.positions_m
    layer = np.rint((positions[:, 2] - radius) / (2 * radius)).astype(int)
    depth = depth_below_surface_m(positions, particles.radii_m, reach_m=radius)
    np.testing.assert_allclose(depth, radius + 2 * radius * (3 - layer), rtol=1e-12)
    short = (positions[:, 0] > 6 * radius) | (layer < 3)  # the top sphere of the first three columns gone
    depth = depth_below_surface_m(positions[short], particles.radii_m[short], reach_m=radius)
    lowered = positions[short, 0] < 6 * radius
    np.testing.assert_allclose(depth[lowered], radius + 2 * radius * (2 - layer[short][lowered]), rtol=1e-12)
    np.testing.assert_allclose(depth[~lowered], radius + 2 * radius * (3 - layer[short][~lowered]), rtol=1e-12)
    # reaching past the neighbouring column, the cut column's edge sees its neighbour's top
    wide = depth_below_surface_m(positions[short], particles.radii_m[short], reach_m=2.5 * radius)
    beside = np.isclose(positions[short, 0], 5 * radius)  # the cut column next to a full one
    np.testing.assert_allclose(wide[beside], radius + 2 * radius * (3 - layer[short][beside]), rtol=1e-12)
    inner = np.isclose(positions[short, 0], radius)  # two columns from the full ones
    np.testing.assert_allclose(wide[inner], radius + 2 * radius * (2 - layer[short][inner]), rtol=1e-12)


def test_polydisperse_radii_are_reproducible_and_pa12_like():
    first = polydisperse_radii_m(20000, seed=4)
    np.testing.assert_array_equal(first, polydisperse_radii_m(20000, seed=4))
    assert not np.array_equal(first, polydisperse_radii_m(20000, seed=5))
    assert np.median(2 * first) == pytest.approx(60e-6, rel=0.02)
    d10, d90 = np.percentile(2 * first, [10, 90])
    assert 1.9 < d90 / d10 < 2.5
    capped = polydisperse_radii_m(5000, seed=1, max_ratio=10.0)
    assert capped.max() / capped.min() <= 10.0 + 1e-9


@pytest.mark.parametrize(
    "call, parameter",
    [
        (lambda: Particles.spheres([[0.0, 0.0]], 0.0, 1000.0), "radius_m"),
        (lambda: Particles.spheres([[0.0, 0.0]], 1e-6, 0.0), "density_kg_m3"),
        (lambda: Particles.spheres([[np.nan, 0.0]], 1e-6, 1000.0), "positions_m"),
        (lambda: regular_bed_3d(1000.0, 0, 2, 2), "columns"),
        (lambda: polydisperse_radii_m(10, seed=0, geometric_std=0.5), "geometric_std"),
    ],
)
def test_bad_bed_input_names_the_parameter(call, parameter):
    with pytest.raises(ValueError, match=parameter):
        call()
