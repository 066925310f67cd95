"""The heat solver against closed-form solutions (analytic oracles)."""

import numpy as np
import pytest
from helpers import RADIUS_M, chain_scene, heat_capacity_j_k
from scipy.optimize import brentq

from sls_env.dem.constants import STEFAN_BOLTZMANN_W_M2K4
from sls_env.dem.effects import STATIC_BED_EFFECTS
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator

G = 1e-5  # W/K


def two_sphere_simulator(integrator, t1=500.0, t2=400.0):
    return Simulator(chain_scene(2, [t1, t2], effects=("conduction",), conductance_w_k=G), integrator=integrator)


def test_two_spheres_explicit_euler_matches_its_exact_discrete_solution():
    capacity = heat_capacity_j_k()
    tau = capacity / (2.0 * G)
    step = 0.8 * tau
    simulator = two_sphere_simulator("explicit_euler")
    for n in range(1, 30):
        simulator.advance(step)
        difference = simulator.temperature_k[0] - simulator.temperature_k[1]
        assert difference == pytest.approx(100.0 * (1.0 - step / tau) ** n, rel=1e-9, abs=1e-11)


def test_two_spheres_at_a_fine_step_match_the_exponential_to_one_part_in_a_million():
    capacity = heat_capacity_j_k()
    tau = capacity / (2.0 * G)
    simulator = two_sphere_simulator("explicit_euler")
    steps = 200000
    step = 0.5 * tau / steps
    for _ in range(steps):
        simulator.advance(step)
    difference = simulator.temperature_k[0] - simulator.temperature_k[1]
    # relaxation time τ = C₁C₂ / (G(C₁ + C₂)); Euler's global error here is ≈ (t/τ)(Δt/τ)/2 = 6e-7
    assert abs(difference / (100.0 * np.exp(-0.5)) - 1.0) <= 1e-6


@pytest.mark.parametrize("mode", [1, 2, 5])
def test_chain_with_fixed_temperature_ends_decays_in_its_discrete_modes(mode):
    count = 12
    wall_k = 400.0
    shape = np.sin(np.arange(1, count + 1) * mode * np.pi / (count + 1))
    simulator = Simulator(
        chain_scene(count, wall_k + 10.0 * shape, conductance_w_k=G, wall_temperature_k=wall_k),
        integrator="explicit_euler"
    )
    capacity = heat_capacity_j_k()
    rate = 4.0 * G / capacity * np.sin(mode * np.pi / (2 * (count + 1))) ** 2
    step = 0.3 * simulator.stability_limit_s()
    for _ in range(1, 41):
        simulator.advance(step)
    expected = wall_k + 10.0 * shape * (1.0 - step * rate) ** 40
    np.testing.assert_allclose(simulator.temperature_k, expected, rtol=0, atol=1e-9)


def test_lumped_radiative_cooling_follows_the_closed_form():
    t0, ambient = 2000.0, 400.0
    scene = chain_scene(1, t0, effects=("radiation",), ambient_temperature_k=ambient)
    simulator = Simulator(scene, integrator="explicit_euler")
    capacity = heat_capacity_j_k()
    k = PA12.emissivity * STEFAN_BOLTZMANN_W_M2K4 * np.pi * RADIUS_M**2 / capacity

    def elapsed(temperature):
        return (
            np.log((t0 - ambient) * (temperature + ambient) / ((t0 + ambient) * (temperature - ambient)))
            + 2.0 * (np.arctan(temperature / ambient) - np.arctan(t0 / ambient))
        ) / (4.0 * k * ambient**3)

    duration = elapsed(800.0)
    steps = 20000
    for _ in range(steps):
        simulator.advance(duration / steps)
    expected = brentq(lambda temperature: elapsed(temperature) - duration, ambient + 1e-6, t0)
    assert simulator.temperature_k[0] == pytest.approx(expected, rel=1e-4)


def test_energy_balance_closes_to_round_off_over_ten_thousand_steps():
    rng = np.random.default_rng(7)
    simulator = Simulator(paper_scene(), integrator="explicit_euler")
    for _ in range(10_000):
        simulator.advance(1e-5, laser_power_w=rng.uniform(0.0, 1.0))
    booked = simulator.ledger.entries_j
    assert set(booked) == {"laser", "wall_conduction", "convection", "radiation"}
    throughput = sum(float(np.abs(heat).sum()) for heat in booked.values())
    assert abs(simulator.energy_balance_error_j()) / throughput <= 1e-10


def test_energy_balance_holds_with_automatic_substeps():
    simulator = Simulator(paper_scene(), integrator="substepped_euler")
    for _ in range(50):
        simulator.advance(5e-3, laser_power_w=2.0)
    throughput = sum(float(np.abs(heat).sum()) for heat in simulator.ledger.entries_j.values())
    assert abs(simulator.energy_balance_error_j()) / throughput <= 1e-10


@pytest.mark.parametrize("integrator", ["explicit_euler", "substepped_euler"])
def test_maximum_principle_without_sources(integrator):
    rng = np.random.default_rng(3)
    low, high = 380.0, 520.0
    scene = paper_scene(effects=tuple(e for e in STATIC_BED_EFFECTS if e != "laser"), preheat_c=150.0)
    initial = rng.uniform(low, high, size=scene.particles.count)
    from dataclasses import replace

    scene = replace(scene, initial_temperature_k=initial)
    simulator = Simulator(scene, integrator=integrator)
    step = simulator.stability_limit_s() if integrator == "explicit_euler" else 0.05
    bounds = (min(low, scene.surroundings.wall_temperature_k), high)
    for _ in range(200):
        simulator.advance(step)
        temperature = simulator.temperature_k
        assert temperature.min() >= bounds[0] - 1e-9 and temperature.max() <= bounds[1] + 1e-9


def test_explicit_euler_refuses_an_unstable_step_and_substeps_split_it():
    simulator = Simulator(paper_scene(), integrator="explicit_euler")
    limit = simulator.stability_limit_s()
    with pytest.raises(ValueError, match="stability bound"):
        simulator.advance(1.5 * limit)
    substepped = Simulator(paper_scene())
    substepped.advance(10 * limit, laser_power_w=50.0)
    assert substepped.integrator.substeps_taken >= 11
    assert np.all(np.isfinite(substepped.temperature_k))
