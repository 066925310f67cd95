"""Every temperature integrator: convergence order on analytic oracles, exactness of the
exponential, stability of implicit radiation, an exact ledger, batches, factorisation reuse."""

import math

import numpy as np
import pytest
from helpers import RADIUS_M, chain_scene, heat_capacity_j_k
from scipy.optimize import brentq

from sls_env.dem.constants import STEFAN_BOLTZMANN_W_M2K4
from sls_env.dem.integrators import INTEGRATORS, RKL2, make_integrator, rkl2_coefficients, rkl2_stages
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator

G = 1e-5  # W/K, the chain's contact (and end-wall) conductance
CHAIN_COUNT = 12
WALL_K = 400.0
MODES = (1, 3)
CHAIN_END_S = 0.02  # s: mode 1 decays by ≈ 10 %, mode 3 by ≈ 60 %: both still resolved
STEP_COUNTS = (16, 32, 64, 128)  # steps of 1.25 ms down to 0.16 ms, all below Euler's 5.5 ms bound


def chain_exact_k(time_s):
    """Fixed-end chain: each sine mode decays at (4G/C)·sin²(kπ/(2(n+1))), the eigenvalues of a
    fixed-end path-graph Laplacian."""
    index = np.arange(1, CHAIN_COUNT + 1)
    capacity = heat_capacity_j_k()
    total = np.full(CHAIN_COUNT, WALL_K)
    for mode in MODES:
        rate = 4.0 * G / capacity * np.sin(mode * np.pi / (2 * (CHAIN_COUNT + 1))) ** 2
        total += 10.0 * np.sin(index * mode * np.pi / (CHAIN_COUNT + 1)) * np.exp(-rate * time_s)
    return total


def chain_error_k(integrator, steps):
    scene = chain_scene(CHAIN_COUNT, chain_exact_k(0.0), conductance_w_k=G, wall_temperature_k=WALL_K)
    simulator = Simulator(scene, integrator=integrator)
    for _ in range(steps):
        simulator.advance(CHAIN_END_S / steps)
    return float(np.max(np.abs(simulator.temperature_k - chain_exact_k(CHAIN_END_S))))


def fitted_order(errors, steps):
    slope = np.polyfit(np.log([1.0 / n for n in steps]), np.log(errors), 1)[0]
    return float(slope)


CHAIN_ORDERS = {
    "explicit_euler": 1.0,
    "substepped_euler": 1.0,
    "backward_euler": 1.0,
    "crank_nicolson": 2.0,
    "rkl2": 2.0,
}


@pytest.mark.parametrize("name", sorted(CHAIN_ORDERS))
def test_convergence_order_on_the_chain_oracle(name):
    errors = [chain_error_k(make_integrator(name), n) for n in STEP_COUNTS]
    assert fitted_order(errors, STEP_COUNTS) == pytest.approx(CHAIN_ORDERS[name], abs=0.2)


def test_rkl2_keeps_second_order_with_many_stages_per_step():
    # five stages are stable up to 7 Euler steps; here they take steps far below that, so
    # the error is RKL2's truncation error with a constant stage count
    errors = [chain_error_k(RKL2(stages=5), n) for n in STEP_COUNTS]
    assert fitted_order(errors, STEP_COUNTS) == pytest.approx(2.0, abs=0.2)


def test_rkl2_super_steps_past_the_euler_bound_stay_stable_and_accurate():
    scene = chain_scene(CHAIN_COUNT, chain_exact_k(0.0), conductance_w_k=G, wall_temperature_k=WALL_K)
    limit = Simulator(scene).stability_limit_s()
    integrator = RKL2()
    simulator = Simulator(scene, integrator=integrator)
    step = 2.0 * limit  # Euler would refuse this; RKL2 takes 3 stages
    for _ in range(4):
        simulator.advance(step)
    assert integrator.stages_taken == 4 * rkl2_stages(step / (0.9 * limit))
    # steps with λh ≈ 1 on mode 3: still within 2 % of the modes' 10 K amplitude
    assert np.max(np.abs(simulator.temperature_k - chain_exact_k(4 * step))) < 0.2


def test_rkl2_stage_count_and_coefficients_are_consistent():
    assert [rkl2_stages(ratio) for ratio in (0.5, 1.0, 1.01, 2.5, 7.0)] == [2, 2, 3, 3, 5]
    for stages in (2, 3, 7):
        # a constant source must be deposited exactly once per step: the stage weights of
        # the recursion sum to one
        mu1, rows = rkl2_coefficients(stages)
        weights = [0.0, mu1]
        for mu, nu, mu_tilde, gamma_tilde in rows:
            weights.append(mu * weights[-1] + nu * weights[-2] + mu_tilde + gamma_tilde)
        assert weights[-1] == pytest.approx(1.0, abs=1e-12)


def test_exponential_is_exact_for_a_linear_bed_in_one_step():
    scene = chain_scene(CHAIN_COUNT, chain_exact_k(0.0), conductance_w_k=G, wall_temperature_k=WALL_K)
    simulator = Simulator(scene, integrator="exponential")
    simulator.advance(CHAIN_END_S)  # one step, four times Euler's bound
    np.testing.assert_allclose(simulator.temperature_k, chain_exact_k(CHAIN_END_S), rtol=0, atol=1e-9)


# ---------------------------------------------------------------------- radiation
RADIATION_T0_K, RADIATION_AMBIENT_K, RADIATION_END_K = 2000.0, 400.0, 800.0


def radiative_elapsed_s(temperature_k):
    """Closed-form cooling time of a lumped radiating sphere (C dT/dt = −ζσA(T⁴ − T_a⁴),
    integrated by partial fractions)."""
    t0, ambient = RADIATION_T0_K, RADIATION_AMBIENT_K
    k = PA12.emissivity * STEFAN_BOLTZMANN_W_M2K4 * np.pi * RADIUS_M**2 / heat_capacity_j_k()
    return (
        np.log((t0 - ambient) * (temperature_k + ambient) / ((t0 + ambient) * (temperature_k - ambient)))
        + 2.0 * (np.arctan(temperature_k / ambient) - np.arctan(t0 / ambient))
    ) / (4.0 * k * ambient**3)


RADIATION_ORDERS = {"backward_euler": 1.0, "crank_nicolson": 2.0, "exponential": 2.0, "rkl2": 2.0}


@pytest.mark.parametrize("name", sorted(RADIATION_ORDERS))
def test_newton_linearised_radiation_keeps_each_scheme_s_order(name):
    duration = radiative_elapsed_s(RADIATION_END_K)
    exact = brentq(lambda t: radiative_elapsed_s(t) - duration, RADIATION_AMBIENT_K + 1e-6, RADIATION_T0_K)
    counts = (8, 16, 32, 64)
    errors = []
    for count in counts:
        scene = chain_scene(1, RADIATION_T0_K, effects=("radiation",), ambient_temperature_k=RADIATION_AMBIENT_K)
        options = {"max_step_s": math.inf}  # one step per call: the call's step is the one under test
        simulator = Simulator(scene, integrator=make_integrator(name, **options))
        for _ in range(count):
            simulator.advance(duration / count)
        errors.append(abs(simulator.temperature_k[0] - exact))
    assert fitted_order(errors, counts) == pytest.approx(RADIATION_ORDERS[name], abs=0.2)


@pytest.mark.parametrize("name", ["backward_euler", "crank_nicolson"])
def test_implicit_radiation_is_stable_at_a_step_that_breaks_explicit_euler(name):
    # from 3000 K the radiative stiffness 4ζσA·T³/C is ≈ 100 /s: steps of 0.1 s are ten
    # times explicit Euler's bound, which at such steps goes to −508 K
    scene = chain_scene(1, 3000.0, effects=("radiation",), ambient_temperature_k=RADIATION_AMBIENT_K)
    simulator = Simulator(scene, integrator=name)
    assert simulator.stability_limit_s() < 0.1 / 5
    excess = [3000.0 - RADIATION_AMBIENT_K]
    for _ in range(40):
        simulator.advance(0.1)
        excess.append(simulator.temperature_k[0] - RADIATION_AMBIENT_K)
    # the distance to the ambient shrinks at every step: stable, no growing oscillation
    assert np.all(np.abs(excess[1:]) < np.abs(excess[:-1]))
    if name == "backward_euler":
        # L-stable and linearised around the current T: it never undershoots the ambient
        assert min(excess) >= 0.0


# ---------------------------------------------------------------------- ledger, batches, reuse
ALL = sorted(INTEGRATORS)


def run_paper_bed(name, powers_w, batch_size=None, step_s=1e-3):
    simulator = Simulator(paper_scene(), integrator=make_integrator(name), batch_size=batch_size)
    for power in powers_w:
        simulator.advance(step_s, laser_power_w=power)
    return simulator


@pytest.mark.parametrize("name", ALL)
def test_every_integrator_closes_the_energy_ledger_to_round_off(name):
    rng = np.random.default_rng(11)
    powers = rng.uniform(0.0, 2.0, size=(12, 3))
    simulator = run_paper_bed(name, powers, batch_size=3)
    booked = simulator.ledger.entries_j
    assert set(booked) == {"laser", "wall_conduction", "convection", "radiation"}
    throughput = sum(np.abs(heat) for heat in booked.values())
    assert np.all(np.abs(simulator.energy_balance_error_j()) / throughput <= 1e-10)


@pytest.mark.parametrize("name", ALL)
def test_a_batch_gives_the_numbers_of_separate_runs(name):
    powers = np.array([[1.7, 0.3]] * 4 + [[0.0, 2.0]] * 4)
    batch = run_paper_bed(name, powers, batch_size=2).temperature_k
    for member in range(2):
        single = run_paper_bed(name, powers[:, member]).temperature_k
        # the θ-method's correction sweeps stop at 1e-6 K changes, leaving ≤ 5e-8 K
        np.testing.assert_allclose(batch[member], single, rtol=0, atol=1e-7)


def test_the_factorisation_is_computed_once_and_reused_while_the_graph_is_fixed():
    integrator = make_integrator("crank_nicolson", max_step_s=2.5e-4)
    simulator = Simulator(paper_scene(), integrator=integrator)
    for _ in range(20):
        simulator.advance(1e-3, laser_power_w=1.7)
    assert integrator.factorisations == 1
    simulator.advance(3e-4)  # a new step size needs its own factorisation
    assert integrator.factorisations == 2


def test_theta_method_without_sources_keeps_the_maximum_principle():
    rng = np.random.default_rng(5)
    scene = chain_scene(CHAIN_COUNT, rng.uniform(390.0, 520.0, CHAIN_COUNT), conductance_w_k=G,
                        wall_temperature_k=WALL_K)
    simulator = Simulator(scene, integrator="backward_euler")
    for _ in range(20):
        simulator.advance(0.05)  # ten times Euler's bound
        assert simulator.temperature_k.min() >= 390.0 - 1e-9 and simulator.temperature_k.max() <= 520.0 + 1e-9


def test_make_integrator_takes_options_and_names_the_allowed_schemes():
    assert make_integrator("crank_nicolson", max_step_s=1e-4).max_step_s == 1e-4
    with pytest.raises(ValueError, match="integrator must be one of .*crank_nicolson.*; got 'leapfrog'"):
        make_integrator("leapfrog")
    with pytest.raises(ValueError, match="max_step_s"):
        make_integrator("backward_euler", max_step_s=0.0)
