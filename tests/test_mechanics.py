"""Contact mechanics: integrator energy behaviour, step bounds, settling, walls."""

import numpy as np
import pytest

from sls_env.dem import mechanics
from sls_env.dem.domain import Box
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.material import PA12
from sls_env.dem.mechanics import ContactMechanics
from sls_env.dem.packing import packed_bed_3d
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator

RADIUS = 25e-6


def collision_scene(integrator, restitution=1.0, normal_model="hooke", speed=0.01):
    particles = Particles.spheres([[1e-4, 2e-4], [1e-4 + 2 * RADIUS + 1e-7, 2e-4]], RADIUS, PA12.density_kg_m3)
    particles.velocities_m_s[:] = [[speed, 0.0], [-speed, 0.0]]
    return Scene(
        particles=particles,
        box=Box((0.0, 0.0), (4e-4, 4e-4)),
        material=PA12,
        surroundings=ThermalSurroundings(300.0, 300.0),
        initial_temperature_k=300.0,
        effects=("contact_forces",),
        mechanics=ContactMechanics(
            normal_model=normal_model, normal_stiffness_n_m=50.0, restitution_coefficient=restitution,
            friction_coefficient=0.0, integrator=integrator,
        ),
    )


def rebound_ratio(integrator, restitution=1.0, step_fraction=0.1, normal_model="hooke"):
    scene = collision_scene(integrator, restitution, normal_model)
    period_scale = np.sqrt(scene.particles.masses_kg[0] / 50.0)
    step = step_fraction * period_scale if normal_model == "hooke" else None
    simulator = Simulator(scene, mechanical_step_s=step)
    simulator.advance(2e-5)
    return np.abs(simulator.particles.velocities_m_s[0, 0]) / 0.01


def test_forward_euler_gains_energy_on_a_spring_contact_semi_implicit_does_not():
    # ω·Δt = 0.1·√2 (the reduced mass is m/2): at such steps forward Euler rebounds at
    # about 1.17 of the impact speed and semi-implicit Euler at about 1.0012
    forward = rebound_ratio("forward_euler")
    symplectic = rebound_ratio("semi_implicit_euler")
    assert forward > 1.1
    assert abs(symplectic - 1.0) < 0.01


@pytest.mark.parametrize("restitution", [0.3, 0.7])
def test_dashpot_gives_the_requested_restitution(restitution):
    measured = rebound_ratio("semi_implicit_euler", restitution, step_fraction=0.01)
    assert measured == pytest.approx(restitution, rel=0.02)


def test_hertz_contacts_rebound_elastically_at_the_rayleigh_step():
    assert rebound_ratio("semi_implicit_euler", normal_model="hertz") == pytest.approx(1.0, abs=0.01)


def test_mechanical_step_is_bounded_by_spring_and_rayleigh_steps():
    scene = collision_scene("semi_implicit_euler")
    masses = scene.particles.masses_kg
    hooke = Simulator(scene)
    assert hooke.mechanical_step_s == pytest.approx(0.1 * np.sqrt(masses.min() / 50.0))
    with pytest.raises(ValueError, match="mechanical_step_s"):
        Simulator(scene, mechanical_step_s=2.0 * np.sqrt(masses.min() / 50.0))
    hertz = Simulator(collision_scene("semi_implicit_euler", normal_model="hertz"))
    rayleigh = mechanics.rayleigh_step_s(PA12, scene.particles.radii_m)
    assert hertz.mechanical_step_s <= 0.2 * rayleigh * (1 + 1e-12)
    # PA12's Rayleigh step π·r·√(ρ/G)/(0.1631ν + 0.8766) at r = 25 µm is of order 10⁻⁷ s
    assert 5e-8 < rayleigh < 2e-7


def test_a_bed_settled_under_gravity_comes_to_rest_with_small_overlaps():
    particles, box, report = packed_bed_3d(PA12, 5, 5, 3, seed=1)
    assert report.settled
    assert report.kinetic_energy_j < report.kinetic_energy_threshold_j
    assert report.max_overlap_fraction < 0.01
    assert np.all(particles.positions_m[:, 2] > 0.0)
    # it really packed: the bed is lower than the loose lattice it fell from
    assert box.upper_m[2] < 3 * 2.4 * 2 * RADIUS


def test_packing_is_reproducible_for_a_seed():
    first, _, _ = packed_bed_3d(PA12, 4, 4, 2, seed=11)
    second, _, _ = packed_bed_3d(PA12, 4, 4, 2, seed=11)
    np.testing.assert_array_equal(first.positions_m, second.positions_m)


def test_particles_thrown_at_the_walls_stay_inside():
    rng = np.random.default_rng(2)
    box = Box((0.0, 0.0, 0.0), (5e-4, 5e-4, 5e-4))
    positions = rng.uniform(1e-4, 4e-4, size=(20, 3))
    positions[:, 0] = 1e-4 + 1.2e-4 * np.arange(20) % 3e-4
    particles = Particles.spheres(positions[:4], RADIUS, PA12.density_kg_m3)
    particles.velocities_m_s[:] = rng.normal(0.0, 0.05, size=(4, 3))
    scene = Scene(
        particles=particles, box=box, material=PA12, surroundings=ThermalSurroundings(300.0, 300.0),
        initial_temperature_k=300.0, effects=("wall_forces", "contact_forces"),
        mechanics=ContactMechanics(normal_stiffness_n_m=20.0, wall_stiffness_n_m=20.0, restitution_coefficient=0.9),
    )
    simulator = Simulator(scene)
    for _ in range(20):
        simulator.advance(1e-3)
        position = simulator.particles.positions_m
        assert np.all(position >= 0.0) and np.all(position[:, :2] <= 5e-4)
