"""What a vertical beam sees of a 3D bed (:func:`~sls_env.dem.geometry.visible_fraction_from_above`):
closed cases, and a random bed against a ray cast cell by cell, each cell's highest sphere
found by looking at every sphere."""

import numpy as np
import pytest

from sls_env.dem.beds import regular_bed_3d
from sls_env.dem.geometry import visible_fraction_from_above
from sls_env.dem.material import PA12


def ray_cast_fraction(positions_m, radii_m, pixels_per_radius):
    """The share of each sphere's disc it owns, from a raster of the same spacing and
    origin, every cell's owner the sphere whose surface is highest there."""
    spacing = radii_m.min() / pixels_per_radius
    half_width = int(np.ceil(radii_m.max() / spacing)) + 1
    origin = positions_m[:, :2].min(axis=0) - (half_width + 1) * spacing
    cells = np.floor((positions_m[:, :2] - origin) / spacing).astype(int)
    owned, covered = np.zeros(len(radii_m)), np.zeros(len(radii_m))
    for cell in {tuple(c + (dx, dy)) for c in cells for dx in range(-half_width, half_width + 1)
                 for dy in range(-half_width, half_width + 1)}:
        centre = origin + (np.array(cell) + 0.5) * spacing
        planar_sq = ((centre - positions_m[:, :2]) ** 2).sum(axis=1)
        inside = planar_sq < radii_m**2
        if not inside.any():
            continue
        height = np.where(inside, positions_m[:, 2] + np.sqrt(np.maximum(radii_m**2 - planar_sq, 0.0)), -np.inf)
        covered += inside
        owned += inside & (height == height.max())
    return np.divide(owned, covered, out=np.zeros_like(owned), where=covered > 0)


def test_the_top_layer_of_a_cubic_stack_is_seen_whole_and_the_layers_under_it_not_at_all():
    particles, _ = regular_bed_3d(PA12.density_kg_m3, 4, 3, 3)
    fraction = visible_fraction_from_above(particles.positions_m, particles.radii_m)
    top = particles.positions_m[:, 2] == particles.positions_m[:, 2].max()
    assert np.all(fraction[top] == 1.0) and np.all(fraction[~top] == 0.0)


def test_a_sphere_half_under_a_higher_one_is_seen_about_half():
    # two equal spheres, the second higher and a radius across: the lower one shows the
    # part of its disc outside the higher one's, 1 − (lens area)/(π r²) = 0.609 for d = r
    radius = 25e-6
    positions = np.array([[0.0, 0.0, 0.0], [radius, 0.0, 3.0 * radius]])
    fraction = visible_fraction_from_above(positions, np.full(2, radius), pixels_per_radius=40)
    lens = 2.0 * radius**2 * np.arccos(0.5) - 0.5 * radius * np.sqrt(3.0 * radius**2)
    assert fraction[1] == 1.0
    assert fraction[0] == pytest.approx(1.0 - lens / (np.pi * radius**2), abs=0.01)


@pytest.mark.parametrize("pixels_per_radius", [2, 4, 7])
def test_a_random_polydisperse_bed_is_seen_as_a_cell_by_cell_ray_cast_sees_it(pixels_per_radius):
    rng = np.random.default_rng(3)
    positions = rng.uniform(0.0, 200e-6, (60, 3))
    radii = rng.uniform(10e-6, 30e-6, 60)
    expected = ray_cast_fraction(positions, radii, pixels_per_radius)
    assert 0.0 < expected.mean() < 1.0 and np.any(expected == 0.0) and np.any(expected == 1.0)
    np.testing.assert_array_equal(visible_fraction_from_above(positions, radii, pixels_per_radius), expected)


def test_radii_that_are_neither_one_nor_one_per_particle_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"radii_m must be one radius or one per particle \(3\), got shape \(2,\)"):
        visible_fraction_from_above(np.zeros((3, 3)), np.full(2, 25e-6))
