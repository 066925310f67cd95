"""Conduction through the gas between neighbouring spheres (``gas_conduction``): the gas
lens of one pair against its integral and its closed-form limit, lattices against their
exact conductivity, a settled PA12 bed against measured loose powder, and the books."""

import math
from dataclasses import replace

import numpy as np
import pytest
from helpers import assert_message_names, bed_conductivity_w_mk
from scipy.integrate import quad

from sls_env.dem import gas_gap
from sls_env.dem import simulator as simulator_module
from sls_env.dem.beds import regular_bed_3d
from sls_env.dem.conductance import ContactConductance
from sls_env.dem.gas_gap import AIR_CONDUCTIVITY_W_MK, AIR_JUMP_LENGTH_M, GasGap, temperature_jump_length_m
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.laser import Laser
from sls_env.dem.material import PA12
from sls_env.dem.packing import packed_bed_3d
from sls_env.dem.paper import paper_scene
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator

RADIUS_M = 30e-6  # d50 = 60 µm
SOLID_W_MK = PA12.conductivity_w_mk
BED_K = 443.15
DEFAULT_GAS_GAP = GasGap()


def lens_by_quadrature(r_i, r_j, distance, inner, gas_w_mk=AIR_CONDUCTIVITY_W_MK, jump_m=AIR_JUMP_LENGTH_M,
                       solid_w_mk=SOLID_W_MK):
    """∫ 2πρ dρ / ((u_i + u_j)/k_s + (h + ℓ)/k_g) by adaptive quadrature in ρ, from the
    larger of ``inner`` and the radius where the two surfaces cross, to the smaller radius."""
    small, large = min(r_i, r_j), max(r_i, r_j)
    start = inner
    if distance < r_i + r_j:
        along = (distance**2 + small**2 - large**2) / (2.0 * distance)
        start = max(start, math.sqrt(small**2 - along**2))

    def integrand(rho):
        u_i, u_j = math.sqrt(max(r_i**2 - rho**2, 0.0)), math.sqrt(max(r_j**2 - rho**2, 0.0))
        gap = max(distance - u_i - u_j, 0.0)
        return 2.0 * math.pi * rho / ((u_i + u_j) / solid_w_mk + (gap + jump_m) / gas_w_mk)

    value, _ = quad(integrand, start, small, epsabs=0.0, epsrel=1e-13, limit=400)
    return value


PAIRS = [
    ("touching equal spheres", RADIUS_M, RADIUS_M, 2 * RADIUS_M, 0.0),
    ("touching, size ratio 1.7", RADIUS_M, 1.7 * RADIUS_M, 2.7 * RADIUS_M, 0.0),
    ("gap of a tenth of the radius", RADIUS_M, RADIUS_M, 2.1 * RADIUS_M, 0.0),
    ("overlap 1 % of the radius, Hertz contact", RADIUS_M, RADIUS_M, 1.99 * RADIUS_M,
     math.sqrt(RADIUS_M / 2 * 0.01 * RADIUS_M)),
    ("neck of 0.3 r", RADIUS_M, RADIUS_M, 2 * RADIUS_M, 0.3 * RADIUS_M),
    ("unequal, gap of 0.15 r_min", 0.6 * RADIUS_M, 1.2 * RADIUS_M, 1.89 * RADIUS_M, 0.0),
]


@pytest.mark.parametrize("name, r_i, r_j, distance, inner", PAIRS, ids=[pair[0] for pair in PAIRS])
def test_gas_lens_of_a_pair_matches_adaptive_quadrature_of_its_integral(name, r_i, r_j, distance, inner):
    computed = GasGap().lens_conductance_w_k(r_i, r_j, distance, inner, SOLID_W_MK)
    assert computed == pytest.approx(lens_by_quadrature(r_i, r_j, distance, inner), rel=1e-9)


@pytest.mark.parametrize("gap_fraction", [0.02, 0.1, 0.5])
def test_rigid_pair_without_rarefaction_tends_to_the_closed_form_gas_lens(gap_fraction):
    # k_s → ∞, ℓ = 0, equal spheres with gap s: G = π k_g R [(1 + s/2R) ln(1 + 2R/s) − 1]
    gap = gap_fraction * RADIUS_M
    gas = GasGap(jump_length_m=0.0)
    computed = gas.lens_conductance_w_k(RADIUS_M, RADIUS_M, 2 * RADIUS_M + gap, 0.0, 1e12)
    closed_form = math.pi * gas.gas_conductivity_w_mk * RADIUS_M * (
        (1 + gap / (2 * RADIUS_M)) * math.log(1 + 2 * RADIUS_M / gap) - 1)
    assert computed == pytest.approx(closed_form, rel=1e-9)


def test_gas_lens_shrinks_to_nothing_as_the_neck_reaches_the_smaller_radius():
    gas = GasGap()
    necks = np.linspace(0.0, 1.0, 11) * RADIUS_M
    lens = gas.lens_conductance_w_k(RADIUS_M, 1.5 * RADIUS_M, 2.5 * RADIUS_M, necks, SOLID_W_MK)
    assert np.all(np.diff(lens) < 0.0) and lens[-1] == 0.0
    # while the neck's own 2·k_s·x grows faster than the lens shrinks: necking raises G
    assert np.all(np.diff(2 * SOLID_W_MK * necks + lens) > 0.0)


def test_smoluchowski_length_agrees_with_kennards_form_from_the_mean_free_path():
    # Kennard: ℓ = 2 (2 − α)/α · 2γ/(γ + 1) · Λ / Pr, Λ = μ/p · √(π R T / 2M), with air's
    # viscosity 2.479e-5 Pa·s at 443 K (Incropera & DeWitt Table A.4: 2.301e-5 at 400 K,
    # 2.507e-5 at 450 K), γ = 1.4
    accommodation, pressure, viscosity, specific_heat = 0.8, 101325.0, 2.479e-5, 1020.0
    gas_constant = 8.314462618 / 0.02897
    mean_free_path = viscosity / pressure * math.sqrt(math.pi * gas_constant * BED_K / 2.0)
    prandtl = viscosity * specific_heat / AIR_CONDUCTIVITY_W_MK
    kennard = 2.0 * (2.0 - accommodation) / accommodation * (2.8 / 2.4) * mean_free_path / prandtl
    assert AIR_JUMP_LENGTH_M == pytest.approx(kennard, rel=0.01)
    # a gas twice as dense has half the mean free path
    doubled = temperature_jump_length_m(AIR_CONDUCTIVITY_W_MK, BED_K, 2 * pressure, specific_heat, 0.02897,
                                        accommodation)
    assert doubled == pytest.approx(AIR_JUMP_LENGTH_M / 2.0, rel=1e-12)


def powder_scene(particles, box, effects=("conduction", "gas_conduction"), gas=DEFAULT_GAS_GAP, temperature_k=BED_K,
                 **fields):
    return Scene(
        particles=particles,
        box=box,
        material=PA12,
        surroundings=ThermalSurroundings(temperature_k, temperature_k),
        initial_temperature_k=temperature_k,
        effects=effects,
        conductance=ContactConductance("geometric"),
        gas_gap=gas,
        name="powder",
        **fields,
    )


def test_simple_cubic_lattice_conducts_its_pair_conductance_over_its_spacing():
    particles, box = regular_bed_3d(PA12.density_kg_m3, 5, 5, 7, RADIUS_M)
    # spaced a part in 10¹² apart: round-off overlaps of 1e-19 m would give Hertz contacts of
    # 1e-12 m, which conduct a few parts in 10⁷ of the lens, unevenly
    spacing = 2 * RADIUS_M * (1 + 1e-12)
    particles.positions_m[:] *= 1 + 1e-12
    simulator = Simulator(powder_scene(particles, box))
    # its only pairs within reach are the touching face neighbours: the diagonal ones'
    # gap, (2√2 − 2)·r, lies beyond 0.2·r
    assert len(simulator.contact_pairs) == 3 * 5 * 5 * 7 - 5 * 7 - 5 * 7 - 5 * 5
    pair_w_k = lens_by_quadrature(RADIUS_M, RADIUS_M, spacing, 0.0)
    measured = bed_conductivity_w_mk(simulator)
    assert measured == pytest.approx(pair_w_k / spacing, rel=1e-9)
    # a gas-filled lattice of touching spheres conducts a third of the solid
    assert 0.08 < measured < 0.09 < SOLID_W_MK / 3.0


@pytest.fixture(scope="module")
def settled_bed():
    particles, box, report = packed_bed_3d(PA12, 8, 8, 6, seed=2, polydisperse=True, rest_fraction=1e-4)
    assert report.settled
    return particles, box


def bulk_solid_fraction(particles, box):
    height = particles.positions_m[:, 2]
    low, high = np.quantile(height, [0.3, 0.7])
    inside = (height > low) & (height < high)
    return float(np.sum(4.0 / 3.0 * np.pi * particles.radii_m[inside] ** 3)
                 / (box.size_m[0] * box.size_m[1] * (high - low)))


def test_settled_pa12_powder_conducts_what_loose_pa12_powder_is_measured_to(settled_bed):
    particles, box = settled_bed
    assert 0.45 < bulk_solid_fraction(particles, box) < 0.56
    assert np.median(2 * particles.radii_m) == pytest.approx(60e-6, rel=0.1)
    with_gas = bed_conductivity_w_mk(Simulator(powder_scene(particles, box)))
    # 0.08–0.12 W/(m·K) below 170 °C (Yuan 2014; Rietzel 2011); 0.118 at 170 °C in the
    # table HSSSimulations.jl takes from Yuan 2014
    assert 0.08 <= with_gas <= 0.12
    assert with_gas == pytest.approx(0.118, rel=0.15)
    # in air at 30 °C (k_g = 0.0265 W/(m·K), c_p = 1007 J/(kg·K); Incropera & DeWitt Table
    # A.4) the same table has 0.092
    cold_air = GasGap(gas_conductivity_w_mk=0.0265, jump_length_m=temperature_jump_length_m(
        0.0265, 303.15, 101325.0, 1007.0, 0.02897, 0.8))
    at_30_c = bed_conductivity_w_mk(Simulator(powder_scene(particles, box, gas=cold_air)))
    assert at_30_c == pytest.approx(0.092, rel=0.15) and at_30_c < with_gas
    # without the gas the bed's tiny Hertz contacts conduct almost nothing
    contacts_only = bed_conductivity_w_mk(Simulator(powder_scene(particles, box, effects=("conduction",))))
    assert contacts_only < 0.1 * with_gas
    # the near pairs' gas adds to the touching pairs'
    touching_only = bed_conductivity_w_mk(Simulator(powder_scene(particles, box, gas=GasGap(reach_fraction=0.0))))
    assert touching_only < with_gas


def test_the_books_close_with_gas_conduction_on(settled_bed):
    particles, box = settled_bed
    scene = powder_scene(particles, box, effects=("conduction", "gas_conduction", "wall_conduction", "convection",
                                                  "radiation", "laser"),
                         laser=Laser(radius_m=100e-6, center_m=tuple(box.size_m[:2] / 2), power_w=0.5,
                                     absorbed_fraction=PA12.absorptance))
    simulator = Simulator(scene, batch_size=2)
    for _ in range(20):
        simulator.advance(5e-4, laser_power_w=np.array([0.3, 0.6]))
    moved = np.sum(np.abs(np.array(list(simulator.ledger.entries_j.values()))), axis=0)
    assert np.all(moved > 0.0)
    assert np.all(np.abs(simulator.energy_balance_error_j()) <= 1e-9 * moved)


def test_a_scene_without_gas_conduction_never_runs_it(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("gas conduction ran in a scene that does not name it")

    monkeypatch.setattr(simulator_module, "conducting_pairs", refuse)
    monkeypatch.setattr(gas_gap, "_lens_conductance", refuse)
    simulator = Simulator(paper_scene(), batch_size=2)
    simulator.advance(1e-3, laser_power_w=1.7)
    assert "gas_conduction" not in simulator.describe().split("skips:")[0]


def test_describe_lists_the_gas_and_its_pairs():
    particles, box = regular_bed_3d(PA12.density_kg_m3, 3, 3, 3, RADIUS_M)
    text = Simulator(powder_scene(particles, box)).describe()
    assert "gas_conduction" in text.split("skips:")[0]
    assert "k_g = 0.0368 W/(m·K)" in text and "reach 0.2·r_min" in text and "54 pairs (0 beyond touching)" in text


@pytest.mark.parametrize(
    "make, parts",
    [
        (lambda: GasGap(gas_conductivity_w_mk=0.0), ("gas_conductivity_w_mk", "0.0", "positive")),
        (lambda: GasGap(jump_length_m=-1e-7), ("jump_length_m", "-1e-07", "non-negative")),
        (lambda: GasGap(reach_fraction=3.0), ("reach_fraction", "3.0", "[0.0, 2.0]")),
        (lambda: replace(paper_scene(), effects=("conduction", "gas_conduction")),
         ("'gas_conduction'", "no gas_gap", "gas_gap=GasGap(...)")),
        (lambda: replace(paper_scene(), gas_gap=0.4), ("gas_gap", "GasGap", "float")),
        (lambda: replace(paper_scene(), effects=("conduction", "gas_conduction", "contact_forces"), gas_gap=GasGap()),
         ("'gas_conduction'", "static bed")),
    ],
)
def test_bad_gas_input_names_the_parameter_and_what_is_allowed(make, parts):
    with pytest.raises(ValueError) as error:
        make()
    assert_message_names(error, *parts)
