"""Consolidation of molten powder (``consolidation``): the Childs–Tontowi state against its
closed form at constant temperature, necks that raise the conduction up to the solid's,
the members' states kept apart in a batch, and the books."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_message_names, bed_conductivity_w_mk
from scipy.integrate import quad

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem import consolidation as consolidation_module
from sls_env.dem import simulator as simulator_module
from sls_env.dem.beds import regular_bed_3d
from sls_env.dem.conductance import ContactConductance
from sls_env.dem.consolidation import Consolidation
from sls_env.dem.gas_gap import AIR_CONDUCTIVITY_W_MK, AIR_JUMP_LENGTH_M, GasGap
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.laser import Laser, LaserDeposit
from sls_env.dem.latent_heat import PA12_MELTING
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator

RADIUS_M = 30e-6
SOLID_W_MK = PA12.conductivity_w_mk

# Childs & Tontowi (2001) as HSSSimulations.jl calibrates it for PA2200
RATE_CONSTANT_PER_S, ACTIVATION_K, MELT_COEFFICIENT, MELT_EXPONENT = 2.11138e10, 12400.0, 4.5, 4.0
ONSET_K, END_K = 448.15, 471.15  # 175 and 198 °C
DEFAULT_CONSOLIDATION = Consolidation()


def childs_tontowi_rate_per_s(temperature_k):
    melt = min(max((temperature_k - ONSET_K) / (END_K - ONSET_K), 0.0), 1.0)
    if melt == 0.0:
        return 0.0
    return RATE_CONSTANT_PER_S * math.exp(-ACTIVATION_K / temperature_k
                                          - MELT_COEFFICIENT * (1.0 - melt) ** MELT_EXPONENT)


def lattice(columns=4, rows=4, layers=5):
    particles, box = regular_bed_3d(PA12.density_kg_m3, columns, rows, layers, RADIUS_M)
    particles.positions_m[:] *= 1 + 1e-12  # no round-off overlaps: every contact radius is 0
    return particles, box


def consolidating_scene(temperature_k, effects=("conduction", "gas_conduction", "consolidation"), bed=None,
                        wall_temperature_k=None, consolidation=DEFAULT_CONSOLIDATION, **fields):
    particles, box = lattice() if bed is None else bed
    wall = temperature_k if wall_temperature_k is None else wall_temperature_k
    return Scene(
        particles=particles,
        box=box,
        material=PA12,
        surroundings=ThermalSurroundings(wall, wall, wall_conductance_w_k=2.0 * SOLID_W_MK * 2 * RADIUS_M),
        initial_temperature_k=temperature_k,
        effects=effects,
        conductance=ContactConductance("geometric"),
        gas_gap=GasGap(),
        consolidation=consolidation,
        name="consolidating lattice",
        **fields,
    )


def necked_pair_w_k(neck_m, spacing_m):
    """2·k_s·x plus the gas lens outside the neck, by adaptive quadrature."""

    def integrand(rho):
        inside = math.sqrt(RADIUS_M**2 - rho**2)
        gap = spacing_m - 2.0 * inside
        return 2.0 * math.pi * rho / (2.0 * inside / SOLID_W_MK + (gap + AIR_JUMP_LENGTH_M) / AIR_CONDUCTIVITY_W_MK)

    return 2.0 * SOLID_W_MK * neck_m + quad(integrand, neck_m, RADIUS_M, epsabs=0.0, epsrel=1e-13, limit=400)[0]


@pytest.mark.parametrize("temperature_c", [180.0, 190.0, 200.0, 250.0])
def test_isothermal_consolidation_follows_the_closed_form_of_the_childs_tontowi_rate(temperature_c):
    temperature_k = temperature_c + 273.15
    simulator = Simulator(consolidating_scene(temperature_k))
    rate = childs_tontowi_rate_per_s(temperature_k)
    elapsed = 0.0
    for step in (1e-4, 1e-3, 1e-2, 5e-2, 2e-1):  # uneven steps: the state is exact at any step
        simulator.advance(step)
        elapsed += step
        expected = 1.0 - math.exp(-rate * elapsed)
        np.testing.assert_allclose(simulator.consolidation, expected, rtol=1e-9)
    # a uniform bed stays uniform (to round-off): its conduction moves nothing
    np.testing.assert_allclose(simulator.temperature_k, temperature_k, rtol=1e-14)


@pytest.mark.parametrize("temperature_c", [180.0, 183.0])
def test_with_latent_heat_on_consolidation_follows_its_melt_instead_of_a_ramp_of_its_own(temperature_c):
    # a bed held in the melting range: its melt is the DSC peak's share F(T), and the
    # Childs–Tontowi rate takes that M (at 180 °C the peak has melted under 1 %, the
    # linear ramp would say 22 %, and the rates differ by more than ten times)
    temperature_k = temperature_c + 273.15
    simulator = Simulator(consolidating_scene(temperature_k, effects=("conduction", "gas_conduction", "consolidation",
                                                                      "latent_heat"), latent_heat=PA12_MELTING))
    melt = PA12_MELTING.melted_fraction(np.array([temperature_k]))[0]
    np.testing.assert_allclose(simulator.melted_fraction, melt, rtol=1e-12)
    rate = RATE_CONSTANT_PER_S * math.exp(-ACTIVATION_K / temperature_k
                                          - MELT_COEFFICIENT * (1.0 - melt) ** MELT_EXPONENT)
    assert rate != pytest.approx(childs_tontowi_rate_per_s(temperature_k), rel=0.05)
    simulator.advance(0.1)
    np.testing.assert_allclose(simulator.consolidation, 1.0 - math.exp(-rate * 0.1), rtol=1e-9)


def test_childs_tontowi_times_are_seconds_at_200_c_as_coalescence_is_measured():
    # at 200 °C virgin PA12 powder coalesces in ≈ 15 s (Polymers 16(5) 612, 2024)
    half_time_s = math.log(2.0) / Consolidation().rate_per_s(473.15, 1.0)
    assert 5.0 < half_time_s < 15.0
    # so an episode of 50 ms at 200 °C leaves the powder all but loose
    simulator = Simulator(consolidating_scene(473.15))
    for _ in range(50):
        simulator.advance(1e-3)
    assert np.all(simulator.consolidation < 0.005) and not np.any(simulator.consolidated)


def test_powder_below_its_melting_onset_never_consolidates():
    simulator = Simulator(consolidating_scene(443.15))
    for _ in range(10):
        simulator.advance(0.1)
    assert np.all(simulator.consolidation == 0.0)


def test_molten_powder_keeps_consolidating_after_it_cools_below_its_melting_onset():
    # a bed melted at 200 °C cooling towards walls at 150 °C: its melt does not recrystallise
    bed = regular_bed_3d(PA12.density_kg_m3, 2, 2, 1, RADIUS_M)
    simulator = Simulator(consolidating_scene(473.15, bed=bed, wall_temperature_k=423.15,
                                              effects=("conduction", "wall_conduction", "consolidation")))
    while simulator.temperature_k.max() > ONSET_K - 5.0:
        simulator.advance(1e-3)
    cooled = simulator.consolidation.copy()
    simulator.advance(0.5)
    assert np.all(simulator.temperature_k < ONSET_K)
    assert np.all(simulator.consolidation > cooled)


def test_a_fully_consolidated_lattice_conducts_like_the_solid():
    scene = consolidating_scene(573.15, consolidation=Consolidation(conductance_tolerance=1e-6, rebuild_tolerance=0.0))
    simulator = Simulator(scene)
    cold = bed_conductivity_w_mk(simulator)
    simulator.advance(5.0)  # 300 °C: k ≈ 8 /s, C = 1 − e^(−40)
    # taken in 0.25 ms refresh pieces, C stops within ≈ ulp(1) / (2 k Δt) ≈ 6e-14 of 1: a
    # piece's growth (1 − C)·kΔt below half an ulp of 1 rounds away
    assert np.all(simulator.consolidation == pytest.approx(1.0, abs=1e-13))
    # full necks: x = r, no gas lens left, G = 2·k_s·r over a spacing of 2r
    # the conductances lag the states by at most their tolerance, 1e-6 here
    assert bed_conductivity_w_mk(simulator) == pytest.approx(SOLID_W_MK, rel=scene.consolidation.conductance_tolerance)
    assert cold < SOLID_W_MK / 3.0


@pytest.mark.parametrize("temperature_c", [200.0, 250.0])
def test_a_hot_necked_lattice_conducts_as_its_neck_radius_says(temperature_c):
    tolerance = 1e-6
    scene = consolidating_scene(temperature_c + 273.15,
                                consolidation=Consolidation(conductance_tolerance=tolerance, rebuild_tolerance=0.0))
    simulator = Simulator(scene)
    cold = bed_conductivity_w_mk(simulator)
    for _ in range(20):
        simulator.advance(5e-3)
    state = float(simulator.consolidation[0])
    spacing = 2 * RADIUS_M * (1 + 1e-12)
    expected = necked_pair_w_k(RADIUS_M * math.sqrt(state), spacing) / spacing
    hot = bed_conductivity_w_mk(simulator)
    # the operator lags the state by at most the tolerance
    assert hot == pytest.approx(expected, rel=2 * tolerance)
    assert hot > cold


def test_a_member_of_a_batch_heats_and_consolidates_as_it_would_alone():
    base = paper_scene(layers=3, absorbed_fraction=PA12.absorptance)
    scene = replace(base, effects=base.effects + ("gas_conduction", "consolidation"),
                    conductance=ContactConductance("geometric"), gas_gap=GasGap(), consolidation=Consolidation())
    powers = np.array([0.06, 0.1, 0.0])
    batch = Simulator(scene, batch_size=3)
    alone = [Simulator(scene) for _ in powers]
    for _ in range(40):
        batch.advance(5e-4, laser_power_w=powers)
        for simulator, power in zip(alone, powers):
            simulator.advance(5e-4, laser_power_w=power)
    rise = np.array([simulator.temperature_k.max() for simulator in alone]) - base.initial_temperature_k
    assert rise[1] > 150.0 and rise[2] < 1e-9
    for member, simulator in enumerate(alone):
        # a member shares the operator with the others and exchanges its own necks'
        # excess after each advance (first order in the advance): 0.2 % of the rise
        difference = np.abs(batch.temperature_k[member] - simulator.temperature_k).max()
        assert difference <= 2e-3 * rise[member] + 1e-9
        np.testing.assert_allclose(batch.consolidation[member], simulator.consolidation, atol=1e-3)
    assert batch.consolidation[1].max() > batch.consolidation[0].max() > 0.0 == batch.consolidation[2].max()
    # the books close with every member's necks exchanged on the side of the operator
    # (the unlit member moves no heat: its books are checked against its stored heat)
    moved = np.sum(np.abs(np.array(list(batch.ledger.entries_j.values()))), axis=0)
    stored = batch.heat_capacity_j_k @ batch.temperatures_k_view()
    assert np.all(np.abs(batch.energy_balance_error_j()[:2]) <= 1e-9 * moved[:2])
    assert abs(batch.energy_balance_error_j()[2]) <= 1e-13 * stored[2]
    for simulator in alone[:2]:
        moved = sum(abs(heat[0]) for heat in simulator.ledger.entries_j.values())
        assert abs(simulator.energy_balance_error_j()) <= 1e-9 * moved


def test_the_envs_deposit_path_consolidates_as_the_public_path_does():
    bed = lattice(6, 6, 3)
    scene = consolidating_scene(443.15, bed=bed, effects=("conduction", "gas_conduction", "consolidation", "laser"),
                                laser=Laser(radius_m=80e-6, center_m=(180e-6, 180e-6), power_w=0.05,
                                            absorbed_fraction=PA12.absorptance))
    public, deposited = Simulator(scene, batch_size=2), Simulator(scene, batch_size=2)
    powers = np.array([0.03, 0.05])
    center = np.asarray(scene.laser.center_m)
    particle, member, share = deposited.footprint.absorbed_share(np.stack([center, center]))
    for _ in range(20):
        public.advance(5e-4, laser_power_w=powers)
        deposited.advance_deposit(5e-4, LaserDeposit(particle, member, share, powers))
    assert public.consolidation.max() > 0.0
    np.testing.assert_array_equal(deposited.consolidation, public.consolidation)
    np.testing.assert_array_equal(deposited.temperature_k, public.temperature_k)


def test_each_members_conductances_stay_within_the_tolerance_of_its_state():
    tolerance = Consolidation().conductance_tolerance
    bed = lattice(6, 6, 3)
    scene = consolidating_scene(443.15, bed=bed, wall_temperature_k=443.15,
                                effects=("conduction", "gas_conduction", "consolidation", "laser"),
                                laser=Laser(radius_m=80e-6, center_m=(180e-6, 180e-6), power_w=0.0,
                                            absorbed_fraction=PA12.absorptance))
    simulator = Simulator(scene, batch_size=2)
    contacts = simulator.contact_pairs
    spacing = 2 * RADIUS_M * (1 + 1e-12)
    for _ in range(30):
        simulator.advance(5e-4, laser_power_w=np.array([0.03, 0.05]))
        smaller = np.minimum(simulator.consolidation[:, contacts[:, 0]], simulator.consolidation[:, contacts[:, 1]])
        in_use = simulator._consolidation.conductance_in_use_w_k()
        for member in range(2):
            necks = RADIUS_M * np.sqrt(smaller[member])
            hot = np.flatnonzero(necks > 0.0)
            true = np.array([necked_pair_w_k(neck, spacing) for neck in necks[hot]])
            assert np.all(np.abs(in_use[hot, member] - true) <= tolerance * true)
    assert simulator.consolidation.max() > 0.0


def test_necks_refreshed_only_where_due_stay_within_the_tolerance_on_the_physical_bed():
    # a scanning beam melts particles at every rate at once, so most refreshes recompute
    # only a few particles' contacts: each contact must still hold its state's value
    env = gym.make("sls_env/LayerScan-v0", difficulty="hard")
    env.reset(seed=3)
    state = env.unwrapped._batch.simulator._consolidation
    tolerance = state.params.conductance_tolerance
    refreshes, worst = state.refreshes, 0.0
    for _ in range(30):
        env.step(np.array([0.6], dtype=np.float32))
        truth = state.conductance_at_states_w_k()
        worst = max(worst, float(np.max(np.abs(state.conductance_in_use_w_k() - truth) / truth)))
    assert worst <= tolerance
    assert state.consolidation.max() > 0.5 and state.refreshes - refreshes >= 30


def test_an_advance_refreshes_the_due_particles_contacts_as_a_refresh_of_every_contact_would():
    """An advance refreshes only the contacts of the particles whose growth outgrew its
    allowance; the necks, conductances, active set, excess and allowances it leaves are
    those of the refresh that visits every contact, to the bit."""
    import copy

    env = gym.make_vec("sls_env/LayerScan-v1", num_envs=3, vectorization_mode="vector_entry_point",
                       difficulty="hard")
    env.reset(seed=5)
    for _ in range(30):
        env.step(np.full((3, 1), 0.7, dtype=np.float32))
    simulator = env.unwrapped._batch.simulator
    state = simulator._consolidation
    temperature_k = simulator._temperature_k + 40.0  # a hot substep: many particles outgrow their allowance
    scale, duration_s = np.ones(3), 2e-5
    fast, full = copy.deepcopy(state), copy.deepcopy(state)
    fast_temperature, full_temperature = temperature_k.copy(), temperature_k.copy()
    assert fast.advance(fast_temperature, duration_s, scale) in (True, False)
    module = consolidation_module
    module._exchange_excess(full._contacts, full._rows, full._active[0], full._excess, full._share, full._stale,
                            full._share_key, scale, full._inverse_capacity, duration_s, full_temperature)
    assert module._grow(full_temperature, duration_s, full._kinetics, full._radii, full.consolidation, full.melt,
                        full._melt_term, full._rate, full._root_at_refresh, full._allowance, full._due, full._melting,
                        full.melt, False, full._scratch)
    due = int(full._due.sum())
    assert 0 < due < len(full._due) // 2  # a refresh of some particles, not of all
    module._refresh_contacts(full._contacts, full._rows, full._active, full._excess, full._stale, full._radii,
                             full.consolidation, full._root_at_refresh, full._allowance, full._due,
                             *full._refresh_arguments())
    np.testing.assert_array_equal(fast_temperature, full_temperature)
    assert fast._active[0] == full._active[0] > 0
    for name in ("_neck_radius", "_conductance", "_lowest", "operator_w_k", "_excess", "_stale", "_above",
                 "_allowance", "_root_at_refresh", "_due", "consolidation", "melt"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name), err_msg=name)
    np.testing.assert_array_equal(fast._rows[:fast._active[0]], full._rows[:full._active[0]])
    assert not fast._touched.any()  # the marks of the contacts visited are cleared
    assert not np.array_equal(full._neck_radius, state._neck_radius)  # the refresh moved some necks


def test_a_reset_returns_members_to_loose_powder_and_the_operator_to_the_powders():
    simulator = Simulator(consolidating_scene(523.15, consolidation=Consolidation(rebuild_tolerance=0.0)), batch_size=2)
    cold = bed_conductivity_w_mk(simulator)
    simulator.advance(0.2)
    assert bed_conductivity_w_mk(simulator) > 1.2 * cold
    simulator.reset_temperatures(np.array([True, False]))
    assert np.all(simulator.consolidation[0] == 0.0) and np.all(simulator.consolidation[1] > 0.0)
    # the operator holds what every member shares: the powder's again
    assert bed_conductivity_w_mk(simulator) == pytest.approx(cold, rel=1e-12)
    assert simulator.energy_balance_error_j()[0] == 0.0


def test_a_particle_counts_as_consolidated_from_the_threshold():
    simulator = Simulator(consolidating_scene(573.15, consolidation=Consolidation(consolidated_threshold=0.5)))
    rate = childs_tontowi_rate_per_s(573.15)
    simulator.advance(0.9 * math.log(2.0) / rate)
    assert not np.any(simulator.consolidated)
    simulator.advance(0.2 * math.log(2.0) / rate)
    assert np.all(simulator.consolidated)


def test_a_scene_without_consolidation_never_runs_it(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("consolidation ran in a scene that does not name it")

    monkeypatch.setattr(simulator_module, "ConsolidationState", refuse)
    monkeypatch.setattr(consolidation_module, "_grow", refuse)
    monkeypatch.setattr(consolidation_module, "_exchange_excess", refuse)
    simulator = Simulator(paper_scene(), batch_size=2)
    for _ in range(3):
        simulator.advance(1e-3, laser_power_w=1.7)
    simulator.reset_temperatures()
    assert simulator.consolidation is None and simulator.consolidated is None


def test_describe_lists_consolidation():
    text = Simulator(consolidating_scene(443.15)).describe()
    assert "consolidation" in text.split("skips:")[0] and "melting 175–198 °C" in text


@pytest.mark.parametrize(
    "make, parts",
    [
        (lambda: Consolidation(melt_onset_k=480.0), ("melt_end_k", "melt_onset_k=480.0", "exceed")),
        (lambda: Consolidation(conductance_tolerance=0.0), ("conductance_tolerance", "0.0", "[1e-06, 1.0]")),
        (lambda: Consolidation(rate_constant_per_s=-1.0), ("rate_constant_per_s", "-1.0", "positive")),
        (lambda: consolidating_scene(443.15, consolidation=None),
         ("'consolidation'", "consolidation=Consolidation(...)")),
        (lambda: replace(consolidating_scene(443.15), conductance=ContactConductance("constant")),
         ("'consolidation'", "'geometric'", "'constant'")),
        (lambda: consolidating_scene(443.15, effects=("gas_conduction", "consolidation")),
         ("'consolidation'", "'conduction' in effects")),
        (lambda: consolidating_scene(443.15, effects=("conduction", "consolidation", "gravity")),
         ("'consolidation'", "static bed")),
    ],
)
def test_bad_consolidation_input_names_the_parameter_and_what_is_allowed(make, parts):
    with pytest.raises(ValueError) as error:
        make()
    assert_message_names(error, *parts)


# ---------------------------------------------------------------------- Frenkel's law
SURFACE_TENSION_N_M = 0.024  # PA12, 37.1 mJ/m² at 20 °C carried to 200 °C
VISCOSITY_200C_PA_S = 1.8e4
VISCOSITY_ACTIVATION_K = 12400.0
FRENKEL = Consolidation(law="frenkel")


def frenkel_viscosity_pa_s(temperature_k):
    return VISCOSITY_200C_PA_S * math.exp(VISCOSITY_ACTIVATION_K * (1.0 / temperature_k - 1.0 / 473.15))


def isothermal_pair(temperature_k, steps, duration_s, consolidation=FRENKEL):
    """C of a touching pair of 30 µm spheres held at ``temperature_k`` after each of
    ``steps`` equal advances over ``duration_s``."""
    bed = regular_bed_3d(PA12.density_kg_m3, 2, 1, 1, RADIUS_M)
    bed[0].positions_m[:] *= 1 + 1e-12
    simulator = Simulator(consolidating_scene(temperature_k, bed=bed, consolidation=consolidation))
    states = []
    for _ in range(steps):
        simulator.advance(duration_s / steps)
        states.append(simulator.consolidation.copy())
    return duration_s / steps * np.arange(1, steps + 1), np.array(states)


@pytest.mark.parametrize("temperature_c", [200.0, 230.0])
def test_an_isothermal_pair_grows_its_neck_by_frenkel_s_law(temperature_c):
    temperature = temperature_c + 273.15
    times, states = isothermal_pair(temperature, 40, 4.0)
    # x²/a = (3/2)·(γ/η(T))·t until the neck reaches the particle's radius
    frenkel_neck_m = np.minimum(
        np.sqrt(1.5 * SURFACE_TENSION_N_M * RADIUS_M * times / frenkel_viscosity_pa_s(temperature)), RADIUS_M)
    neck_m = RADIUS_M * np.sqrt(states.min(axis=1))  # x = a·√C, the neck the conductance takes
    np.testing.assert_allclose(neck_m, frenkel_neck_m, rtol=1e-12)
    assert FRENKEL.viscosity_pa_s(temperature) == pytest.approx(frenkel_viscosity_pa_s(temperature), rel=1e-14)


def test_frenkel_s_rates_at_two_temperatures_stand_as_their_viscosities():
    cool, hot = 473.15, 503.15
    (times, cool_states), (_, hot_states) = (isothermal_pair(t, 10, 0.5) for t in (cool, hot))
    cool_rate, hot_rate = (np.polyfit(times, states.min(axis=1), 1)[0] for states in (cool_states, hot_states))
    assert hot_rate / cool_rate == pytest.approx(frenkel_viscosity_pa_s(cool) / frenkel_viscosity_pa_s(hot), rel=1e-10)
    assert hot_rate / cool_rate == pytest.approx(4.77, rel=0.01)  # exp(12400 K · (1/473.15 − 1/503.15))


def test_frenkel_s_law_reproduces_the_coalescence_time_it_is_calibrated_on():
    # virgin PA12 pairs coalesce in 15 s at 200 °C (Polymers 16(5) 612, 2024): x reaches a
    times, states = isothermal_pair(473.15, 30, 30.0)
    reached = times[states.min(axis=1) >= 1.0 - 1e-12][0]
    assert reached == pytest.approx(15.0, abs=1.0)
    # and its early rate is that of the Childs–Tontowi calibration to within 30 %
    assert FRENKEL.frenkel_rate_per_s(473.15, RADIUS_M) == pytest.approx(childs_tontowi_rate_per_s(473.15), rel=0.3)


def test_frenkel_necks_raise_the_conduction_and_the_books_close():
    # a lattice at 250 °C cooling to walls at 200 °C while its necks grow and its operator is rebuilt
    scene = consolidating_scene(523.15, effects=("conduction", "wall_conduction", "gas_conduction", "consolidation"),
                                wall_temperature_k=473.15, consolidation=replace(FRENKEL, rebuild_tolerance=0.0))
    simulator = Simulator(scene)
    loose = bed_conductivity_w_mk(simulator)
    for _ in range(20):
        simulator.advance(2e-2)
    assert simulator.consolidation.min() > 0.02 and simulator._consolidation.rebuilds > 1
    moved = sum(np.abs(heat).sum() for heat in simulator.ledger.entries_j.values())
    assert abs(simulator.energy_balance_error_j()) <= 1e-9 * moved
    assert "Frenkel" in simulator.describe()
    assert bed_conductivity_w_mk(simulator) > loose


def test_an_unknown_consolidation_law_is_refused_by_name():
    with pytest.raises(ValueError) as error:
        Consolidation(law="sintering")
    assert_message_names(error, "consolidation law", "'sintering'", "'frenkel'")


def test_a_long_advance_is_taken_in_refresh_pieces():
    # with consolidation on, advance(50 ms) is 200 advances of 0.25 ms, refresh after refresh
    from sls_env.dem import physical_scene
    from sls_env.dem.simulator import Simulator

    whole, pieces = (Simulator(physical_scene(power_w=1.0), integrator="rkl2") for _ in range(2))
    whole.advance(5e-2)
    for _ in range(200):
        pieces.advance(2.5e-4)
    assert np.array_equal(whole.temperature_k, pieces.temperature_k)
    assert np.array_equal(whole.consolidation, pieces.consolidation)
    assert whole.consolidation.max() > 0.0  # the necks did grow over it


@pytest.mark.parametrize("interval", [0.0, -1e-3, float("nan"), "1 ms", True, 1e-15])
def test_the_refresh_interval_must_be_a_time_from_its_floor_up(interval):
    with pytest.raises(ValueError, match=r"consolidation refresh_interval_s must be a number of s "
                                         r"from 1e-07 up to inf"):
        Consolidation(refresh_interval_s=interval)


@pytest.mark.parametrize("interval", [float("inf"), np.float32(1e-4), 1e-7, 1])
def test_the_refresh_interval_takes_any_real_time_from_its_floor_to_inf(interval):
    assert Consolidation(refresh_interval_s=interval).refresh_interval_s == interval


@pytest.mark.parametrize("keywords", [{"viscosity_activation_k": 1e6}, {"reference_temperature_k": 1e-3}])
def test_a_viscosity_law_beyond_floating_point_is_refused_at_construction(keywords):
    with pytest.raises(ValueError) as error:
        Consolidation(law="frenkel", **keywords)
    assert_message_names(error, "viscosity_activation_k", "reference_temperature_k", "beyond floating point")


@pytest.mark.parametrize("law, follow", [("childs-tontowi", False), ("frenkel", False), ("childs-tontowi", True)])
def test_growing_only_the_runs_of_melting_rows_gives_what_growing_every_row_gives(law, follow):
    """An advance grows only the rows some member has melted, in runs; the rows between
    and beyond them would not have moved: the states it leaves are those of growing every
    row at once, to the bit, for melting rows scattered in runs near and far apart."""
    import copy

    rng = np.random.default_rng(11)
    count, members = 400, 3
    params = Consolidation(law=law)
    onset = params.melt_onset_k
    temperature = np.full((count, members), onset - 20.0) + rng.uniform(0.0, 5.0, (count, members))
    gap = consolidation_module.RUN_GAP_ROWS
    # runs of one row up to several, gaps either side of the merging bound, and the last row
    hot = np.r_[3:6, 9, 30:34, 34 + gap, 34 + 2 * gap + 1, 200:260:7, 399]
    temperature[hot, rng.integers(0, members, len(hot))] = onset + rng.uniform(1.0, 25.0, len(hot))
    radii = np.full(count, 30e-6)
    kinetics = params._kinetics()

    def states():
        consolidation = rng.uniform(0.0, 0.05, (count, members))
        return {"consolidation": consolidation, "melt": np.zeros((count, members)), "melt_term": np.full(
            (count, members), kinetics[2]), "rate": np.zeros((count, members)), "root_at_refresh": np.sqrt(
            consolidation), "allowance": np.full((count, members), 1e-9), "due": np.zeros(count, dtype=bool),
            "melting": np.zeros(count, dtype=bool), "scratch": np.zeros((3, count, members))}

    # a melt to follow (the latent-heat model's): some of it where T has dropped back below the onset
    melted = np.zeros((count, members))
    melted[hot] = rng.uniform(0.0, 0.5, (len(hot), members))
    melted[120, 1] = 0.2
    marked = np.zeros(count, dtype=bool)
    marked[hot] = True
    marked[120] = follow
    runs = states()
    whole = copy.deepcopy(runs)
    for step in range(3):
        heated = temperature + 2.0 * step
        for state, grow in ((runs, consolidation_module._grow), (whole, None)):
            arguments = (heated, 1e-4, kinetics, radii, state["consolidation"], state["melt"], state["melt_term"],
                         state["rate"], state["root_at_refresh"], state["allowance"], state["due"], state["melting"],
                         melted if follow else state["melt"], follow, state["scratch"])
            if grow is not None:
                grow(*arguments)
            else:  # mark as the advance does, then grow every row as one run
                state["melting"] |= marked
                consolidation_module._grow_rows(0, count - 1, *arguments)
    assert np.array_equal(runs["melting"], marked) and runs["due"].any()
    for name in ("consolidation", "melt", "melt_term", "rate", "due", "melting"):
        np.testing.assert_array_equal(runs[name], whole[name], err_msg=name)
