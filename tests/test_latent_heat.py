"""Latent heat of melting: the melting curve against its own DSC peak, the enthalpy
correction against the closed-form melting plateau of a particle heated at constant
power, the energy books with the melt stored, and a scene without the effect untouched."""

from dataclasses import replace

import numpy as np
import pytest
from helpers import assert_message_names
from scipy.integrate import quad
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq
from test_stability import ENERGY_TOLERANCE, heat_then_cool, relative_energy_error

from sls_env.dem import latent_heat, melt_lanes
from sls_env.dem.domain import Box
from sls_env.dem.effects import STATIC_BED_EFFECTS
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.integrators import INTEGRATORS
from sls_env.dem.laser import Laser, LaserDeposit
from sls_env.dem.latent_heat import PA12_MELTING, LatentHeat, MeltState, enthalpy_inverse_table
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator
from sls_env.dem.units import celsius_to_kelvin

MELT = PA12_MELTING
SPECIFIC_HEAT = PA12.specific_heat_j_kgk
LATENT_OVER_SPECIFIC_HEAT_K = MELT.latent_heat_j_kg / SPECIFIC_HEAT  # λ = mL/C = L/c_p ≈ 58.8 K


def melting_paper_scene(**keywords):
    """The paper scene with latent heat of melting on, PA12's melting curve."""
    base = paper_scene(**keywords)
    return replace(base, effects=base.effects + ("latent_heat",), latent_heat=MELT)


def lone_particle_scene(power_w, radius_m=25e-6):
    """One 25 µm particle under a top-hat beam twice its radius, nothing else: it absorbs a
    constant (r/r_l)² = 1/4 of the power and loses none."""
    centre = 4 * radius_m
    return Scene(
        particles=Particles.spheres([[centre, centre]], radius_m, PA12.density_kg_m3),
        box=Box((0.0, 0.0), (2 * centre, 2 * centre)),
        material=PA12,
        surroundings=ThermalSurroundings(433.15, 433.15),
        initial_temperature_k=433.15,  # 160 °C, 15 K below the onset
        effects=("laser", "latent_heat"),
        laser=Laser(radius_m=2 * radius_m, center_m=(centre, centre), power_w=power_w, absorbed_fraction=1.0),
        latent_heat=MELT,
        name="lone particle",
    )


def settled(raw_k, front_k):
    """The correction applied to a copy of ``(N, B)`` raw temperatures of PA12 particles
    whose melt has reached ``front_k`` (their fraction F(front)): the corrected
    temperatures and fractions."""
    temperature = np.array(raw_k, dtype=float, ndmin=2)
    state = MeltState(MELT, np.ones(temperature.shape[0]), SPECIFIC_HEAT, np.array(front_k, dtype=float, ndmin=2))
    state.settle(temperature)
    return temperature, state.fraction


# ---------------------------------------------------------------------- the melting curve
def test_apparent_specific_heat_is_the_slope_of_the_enthalpy():
    # central differences of c_p T + L F(T) against c_p + L F'(T), two separate codes; the
    # grid keeps clear of the curve's kinks at the onset and the end
    step = 1e-3
    temperature = np.linspace(MELT.onset_k - 5.0, MELT.end_k + 5.0, 2001)
    temperature = temperature[(np.abs(temperature - MELT.onset_k) > 2 * step)
                              & (np.abs(temperature - MELT.end_k) > 2 * step)]
    enthalpy = MELT.specific_enthalpy_j_kg
    slope = (enthalpy(temperature + step, SPECIFIC_HEAT) - enthalpy(temperature - step, SPECIFIC_HEAT)) / (2 * step)
    np.testing.assert_allclose(slope, MELT.apparent_specific_heat_j_kgk(temperature, SPECIFIC_HEAT), rtol=1e-6)


def test_apparent_specific_heat_above_the_sensible_one_integrates_to_the_latent_heat():
    excess, _ = quad(lambda t: MELT.apparent_specific_heat_j_kgk(t, SPECIFIC_HEAT) - SPECIFIC_HEAT,
                     MELT.onset_k, MELT.end_k, points=[MELT.peak_k], epsabs=1e-4, epsrel=1e-9, limit=200)
    assert excess == pytest.approx(MELT.latent_heat_j_kg, rel=1e-6)
    # and nothing melts outside the range
    np.testing.assert_array_equal(
        MELT.melted_fraction([MELT.onset_k - 30.0, MELT.onset_k, MELT.end_k, MELT.end_k + 30.0]), [0.0, 0.0, 1.0, 1.0])


def test_the_tabulated_curve_is_the_truncated_gaussian_integral():
    # the correction's cubic Hermite table against Φ itself (scipy), between and on its nodes
    temperature = np.linspace(MELT.onset_k - 1.0, MELT.end_k + 1.0, 100_003)
    np.testing.assert_allclose(MELT.melted_fraction(temperature), MELT.closed_form_melted_fraction(temperature),
                               rtol=0, atol=1e-12)
    peak_rate = MELT.closed_form_melting_rate_per_k(MELT.peak_k)
    np.testing.assert_allclose(MELT.melting_rate_per_k(temperature), MELT.closed_form_melting_rate_per_k(temperature),
                               rtol=0, atol=1e-7 * peak_rate)


def test_pa12_peak_sits_where_the_dsc_table_has_it_with_its_half_maximum_width():
    # the COMSOL PA12 model's DSC-derived apparent c_p peaks at 186.6 °C and is ≈ 6.3 K wide
    # at half its height above the baseline; a 5 % tolerance on the width
    temperature = np.linspace(MELT.onset_k, MELT.end_k, 200_001)
    excess = MELT.apparent_specific_heat_j_kgk(temperature, SPECIFIC_HEAT) - SPECIFIC_HEAT
    assert temperature[np.argmax(excess)] == pytest.approx(float(celsius_to_kelvin(186.6)), abs=0.01)
    above_half = temperature[excess >= 0.5 * excess.max()]
    assert above_half[-1] - above_half[0] == pytest.approx(6.3, rel=0.05)


# ---------------------------------------------------------------------- the correction
def test_the_inverse_table_guesses_the_root_within_what_one_newton_step_finishes():
    # the table of T against Ψ = T + λF(T), read by scipy's own cubic Hermite spline: its
    # guess solves Ψ(T) = level to 1e-9 K, far inside the one-step limit of 1e-6 K
    start, per_k, temperature, slopes = enthalpy_inverse_table(LATENT_OVER_SPECIFIC_HEAT_K, *MELT.curve)
    levels = start + np.arange(len(temperature)) / per_k
    spline = CubicHermiteSpline(levels, temperature, slopes * per_k)
    fine = np.linspace(levels[0], levels[-1], 200_001)
    guess = spline(fine)
    error_k = (guess + LATENT_OVER_SPECIFIC_HEAT_K * MELT.melted_fraction(guess) - fine) / (
        1.0 + LATENT_OVER_SPECIFIC_HEAT_K * MELT.melting_rate_per_k(guess))
    assert np.abs(error_k).max() < 1e-9 < latent_heat.POLISH_LIMIT_K


def test_correction_lands_on_the_enthalpy_of_the_raw_state():
    # a state on the melting curve at T whose heat the integrator put in sensibly reads
    # T_raw = T + λ(F(T) − f_old); the correction must give T back, from a solid start and
    # from a partly melted one
    rng = np.random.default_rng(0)
    target = rng.uniform(MELT.onset_k - 3.0, MELT.end_k + 30.0, size=(400, 3))
    solid = np.full_like(target, MELT.onset_k)
    temperature, fraction = settled(target + LATENT_OVER_SPECIFIC_HEAT_K * MELT.melted_fraction(target), solid)
    np.testing.assert_allclose(temperature, target, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fraction, MELT.melted_fraction(target), rtol=0, atol=1e-11)

    earlier = rng.uniform(MELT.onset_k, MELT.end_k, size=target.shape)
    later = earlier + rng.uniform(0.0, 25.0, size=target.shape)
    before = MELT.melted_fraction(earlier)
    raw = later + LATENT_OVER_SPECIFIC_HEAT_K * (MELT.melted_fraction(later) - before)
    temperature, fraction = settled(raw, earlier)
    np.testing.assert_allclose(temperature, later, rtol=0, atol=1e-9)
    # the enthalpy is conserved to round-off, not to the iteration's tolerance
    np.testing.assert_allclose(temperature + LATENT_OVER_SPECIFIC_HEAT_K * fraction,
                               raw + LATENT_OVER_SPECIFIC_HEAT_K * before, rtol=1e-15, atol=0)


def test_correction_never_increases_a_temperature_change_and_never_unmelts():
    rng = np.random.default_rng(1)
    old = rng.uniform(MELT.onset_k - 10.0, MELT.end_k + 10.0, size=(2000, 2))
    # a melt front at the particle's temperature, or beyond it (melted earlier, hotter)
    reached = np.clip(old, MELT.onset_k, MELT.end_k)
    front = np.where(rng.random(old.shape) < 0.3, rng.uniform(reached, MELT.end_k), reached)
    before = MELT.melted_fraction(front)
    change = rng.normal(0.0, 20.0, size=old.shape) * rng.choice([1e-6, 1e-2, 1.0], size=old.shape)
    temperature, fraction = settled(old + change, front)
    corrected = temperature - old
    assert np.all(np.abs(corrected) <= np.abs(change) + 1e-12)
    assert np.all(corrected * np.sign(change) >= -1e-9)  # same direction, or none
    assert np.all(fraction >= before) and np.all(fraction <= 1.0)
    cooling = change < 0
    np.testing.assert_array_equal(temperature[cooling], (old + change)[cooling])  # one-way: the melt stays
    np.testing.assert_array_equal(fraction[cooling], before[cooling])


def test_a_particle_heated_at_constant_power_stalls_for_mL_over_P_in_the_melting_range():
    simulator = Simulator(lone_particle_scene(power_w=4e-3))
    step_s = 1e-4
    times = step_s * np.arange(1, 151)
    temperature = np.empty(len(times))
    for n in range(len(times)):
        simulator.advance(step_s)
        temperature[n] = simulator.temperature_k[0]
    capacity = simulator.heat_capacity_j_k[0]
    latent_j = simulator.particles.masses_kg[0] * MELT.latent_heat_j_kg
    power = simulator.ledger.entries_j["laser"][0] / simulator.time_s
    assert power == pytest.approx(1e-3, rel=1e-12)  # a quarter of 4 mW

    # solid and molten, T rises at P/C along two parallel lines
    solid, molten = temperature < MELT.onset_k, temperature > MELT.end_k
    assert solid.sum() > 10 and molten.sum() > 10
    solid_slope, solid_start = np.polyfit(times[solid], temperature[solid], 1)
    molten_slope, molten_start = np.polyfit(times[molten], temperature[molten], 1)
    assert solid_slope == pytest.approx(power / capacity, rel=1e-9)
    assert molten_slope == pytest.approx(power / capacity, rel=1e-9)
    # in between it stalls: the time at the melting temperatures exceeds what heating them
    # sensibly takes by mL/P, the energy of the plateau is mL
    reaches_onset = (MELT.onset_k - solid_start) / solid_slope
    reaches_end = (MELT.end_k - molten_start) / molten_slope
    stall_s = reaches_end - reaches_onset - capacity * (MELT.end_k - MELT.onset_k) / power
    assert stall_s == pytest.approx(latent_j / power, rel=1e-8)
    assert power * stall_s == pytest.approx(latent_j, rel=1e-8)
    assert simulator.melted_fraction[0] == 1.0
    # at the peak the particle heats at c_p / (c_p + L F'(T_p)) ≈ 0.1 of the solid's rate
    melting = np.abs(temperature - MELT.peak_k) < 0.5
    assert melting.sum() >= 2
    assert np.all(np.diff(temperature)[melting[1:]] < 0.11 * power / capacity * step_s)
    # and every sample lies on the enthalpy curve C T + mL F(T) = C T_0 + P t, solved by brentq
    start = simulator.scene.initial_temperature_k
    expected = [brentq(lambda t, heat=power * time: capacity * (t - start) + latent_j * MELT.melted_fraction(t) - heat,
                       start, start + power * time / capacity + 1.0, xtol=1e-13) for time in times]
    np.testing.assert_allclose(temperature, expected, rtol=0, atol=1e-9)
    assert relative_energy_error(simulator) <= 1e-12


def test_the_envs_deposit_path_and_a_moving_bed_melt_as_advance_does():
    # advance_deposit with the deposit advance looks up itself: the same numbers
    powers = np.array([1.7, 3.0])
    public, deposited = (Simulator(melting_paper_scene(), batch_size=2) for _ in range(2))
    deposit = LaserDeposit(*deposited.footprint.absorbed_share(np.tile(deposited.scene.laser.center_m, (2, 1))), powers)
    for _ in range(6):
        public.advance(1e-3, laser_power_w=powers)
        deposited.advance_deposit(1e-3, deposit)
    assert public.melted_fraction.max() == 1.0
    np.testing.assert_array_equal(deposited.temperature_k, public.temperature_k)
    np.testing.assert_array_equal(deposited.melted_fraction, public.melted_fraction)
    # a falling particle (a moving bed: one heat advance per mechanical step) under 1 W
    # melts as the static one does in a single advance: constant power makes both exact
    start = float(celsius_to_kelvin(186.0))
    static_scene = replace(lone_particle_scene(power_w=4.0), initial_temperature_k=start)
    for duration_s in (2e-6, 2e-5):  # into the peak, then past its end
        static, falling = (Simulator(static_scene),
                           Simulator(replace(static_scene, effects=static_scene.effects + ("gravity",))))
        static.advance(duration_s)
        falling.advance(duration_s)
        assert falling.moves and duration_s > 2 * falling.mechanical_step_s
        assert falling.temperature_k[0] == pytest.approx(static.temperature_k[0], abs=1e-9)
        assert falling.melted_fraction[0] == pytest.approx(static.melted_fraction[0], abs=1e-11)
        assert relative_energy_error(falling) <= 1e-12
    assert static.melted_fraction[0] == 1.0


# ---------------------------------------------------------------------- energy books
@pytest.mark.parametrize("batch_size", [None, 3])
@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
def test_books_close_with_the_melt_stored(integrator, batch_size):
    simulator = Simulator(melting_paper_scene(), integrator=integrator, batch_size=batch_size)
    members = 1 if batch_size is None else batch_size
    powers = np.array([1.7, 3.0, 0.9][:members])
    for _ in range(4):
        simulator.advance(1e-3, laser_power_w=powers)
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE
    # the envs' path: a deposit looked up by the caller
    centres = np.tile(simulator.scene.laser.center_m, (members, 1))
    deposit = LaserDeposit(*simulator.footprint.absorbed_share(centres), powers)
    for _ in range(3):
        simulator.advance_deposit(1e-3, deposit)
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE
    # melting happened, and its heat is too large for a ledger blind to it to close
    fraction = np.atleast_2d(simulator.melted_fraction)
    assert np.all(fraction.max(axis=1) == 1.0)
    latent = simulator.particles.masses_kg * MELT.latent_heat_j_kg @ fraction.T
    throughput = sum(np.abs(heat) for heat in simulator.ledger.entries_j.values())
    assert np.all(latent > 0.05 * throughput)
    if batch_size is not None:
        before = simulator.melted_fraction
        simulator.reset_temperatures(np.array([False, True, False]))
        after = simulator.melted_fraction
        np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
        assert np.all(after[1] == 0.0)  # 170 °C is below the onset: the reset member is powder again
    for _ in range(3):
        simulator.advance(1e-3, laser_power_w=0.0)
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE


def test_a_reset_puts_members_on_the_melting_curve_of_their_new_temperature():
    simulator = Simulator(melting_paper_scene(), batch_size=2)
    simulator.advance(3e-3, laser_power_w=[1.7, 1.7])
    hot = float(celsius_to_kelvin(188.0))
    simulator.reset_temperatures(np.array([False, True]), temperature_k=hot)
    np.testing.assert_array_equal(simulator.melted_fraction[1], MELT.melted_fraction(np.full(1200, hot)))
    assert np.all(simulator.energy_balance_error_j()[1] == 0.0)
    simulator.advance(2e-3, laser_power_w=[1.7, 1.7])
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE


def test_ten_kilowatts_with_latent_heat_stays_finite_and_closes_the_books():
    simulator = Simulator(melting_paper_scene())
    hottest = heat_then_cool(simulator, 1e-3, [1e4] * 3, cooling_steps=3)
    assert hottest > 3000.0  # an extreme case: radiation matters
    centre = simulator.center_particle()
    assert simulator.melted_fraction[centre] == 1.0
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE


# ---------------------------------------------------------------------- effect off
def test_a_scene_without_latent_heat_never_runs_its_code(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("latent heat code ran")

    for module, kernel in ((latent_heat, "settle_melting"), (melt_lanes, "settle_plain_in_lanes")):
        monkeypatch.setattr(module, kernel, refuse)
    simulator = Simulator(paper_scene(), batch_size=2)
    simulator.advance(2e-3, laser_power_w=[1.7, 3.0])
    deposit = LaserDeposit(*simulator.footprint.absorbed_share(np.tile(simulator.scene.laser.center_m, (2, 1))),
                           np.array([1.7, 3.0]))
    simulator.advance_deposit(1e-3, deposit)
    simulator.reset_temperatures(np.array([True, False]))
    assert simulator.melted_fraction is None
    # the same patch stops a scene that does call for it
    with pytest.raises(AssertionError, match="latent heat code ran"):
        Simulator(melting_paper_scene()).advance(1e-3)
    monkeypatch.setattr(MeltState, "__init__", refuse)
    Simulator(paper_scene())
    with pytest.raises(AssertionError, match="latent heat code ran"):
        Simulator(melting_paper_scene())


def test_results_are_bit_for_bit_those_of_the_bed_without_latent_heat_where_it_is_off_or_never_reached():
    plain = Simulator(paper_scene(), batch_size=2)
    with_parameters = Simulator(replace(paper_scene(), latent_heat=MELT), batch_size=2)  # named nowhere
    below_onset = Simulator(melting_paper_scene(), batch_size=2)  # on, but nothing reaches 175 °C
    for simulator in (plain, with_parameters):
        simulator.advance(6e-3, laser_power_w=[1.7, 0.9])
    below_onset.advance(6e-3, laser_power_w=[0.0, 0.0])
    cold = Simulator(paper_scene(), batch_size=2)
    cold.advance(6e-3, laser_power_w=[0.0, 0.0])
    np.testing.assert_array_equal(with_parameters.temperature_k, plain.temperature_k)
    np.testing.assert_array_equal(with_parameters.energy_balance_error_j(), plain.energy_balance_error_j())
    np.testing.assert_array_equal(below_onset.temperature_k, cold.temperature_k)
    np.testing.assert_array_equal(below_onset.energy_balance_error_j(), cold.energy_balance_error_j())
    assert np.all(below_onset.melted_fraction == 0.0)


# ---------------------------------------------------------------------- the scene's contract
def test_describe_lists_latent_heat_with_its_melting_range():
    runs, skips = Simulator(melting_paper_scene()).describe().split("skips:")
    assert "latent_heat" in runs and "L = 100 kJ/kg over 175–198 °C, peak 186.6 °C" in runs
    assert "latent_heat" in Simulator(paper_scene()).describe().split("skips:")[1]
    assert "melt c_p" not in runs
    mixed = Simulator(replace(melting_paper_scene(), latent_heat=MIXTURE)).describe()
    assert "one-way melt, melt c_p 2300 J/(kg·K)" in mixed


@pytest.mark.parametrize(
    "change, parts",
    [
        ({"latent_heat_j_kg": -1.0}, ("latent_heat_j_kg", "-1.0", "positive")),
        ({"width_k": 0.0}, ("width_k", "0.0", "positive")),
        ({"onset_k": float("nan")}, ("onset_k", "nan", "finite")),
        ({"peak_k": 440.0}, ("onset_k < peak_k < end_k", "peak_k=440.0", "onset_k=448.15")),
        ({"end_k": 450.0}, ("onset_k < peak_k < end_k", "end_k=450.0")),
        ({"source": 3}, ("source", "3", "string")),
    ],
)
def test_bad_melting_parameters_name_the_parameter_value_and_what_is_allowed(change, parts):
    with pytest.raises(ValueError) as error:
        replace(MELT, **change)
    assert_message_names(error, *parts)


def test_the_effect_needs_its_parameters_and_they_must_be_a_latent_heat_record():
    with pytest.raises(ValueError) as error:
        paper_scene(effects=STATIC_BED_EFFECTS + ("latent_heat",))
    assert_message_names(error, "'latent_heat'", "latent_heat=LatentHeat(")
    with pytest.raises(ValueError) as error:
        replace(paper_scene(), latent_heat={"latent_heat_j_kg": 1e5})
    assert_message_names(error, "latent_heat must be a LatentHeat record", "dict")
    assert isinstance(MELT, LatentHeat)


# ---------------------------------------------------------------------- melt heat capacity
MELT_SPECIFIC_HEAT = 2300.0  # J/(kg·K), of the order DSC gives PA12's melt
MIXTURE = replace(MELT, melt_specific_heat_j_kgk=MELT_SPECIFIC_HEAT)


def mixture_enthalpy_j(mass_kg, temperature_k, fraction):
    """m [c_s T + f (L + (c_m − c_s)(T − T_p))], J: the option's enthalpy in closed form."""
    return mass_kg * (SPECIFIC_HEAT * temperature_k + fraction * (
        MELT.latent_heat_j_kg + (MELT_SPECIFIC_HEAT - SPECIFIC_HEAT) * (temperature_k - MELT.peak_k)))


def test_with_a_melt_specific_heat_a_particle_takes_the_enthalpy_difference_over_P_to_cross_the_melt():
    simulator = Simulator(replace(lone_particle_scene(power_w=4e-3), latent_heat=MIXTURE))
    step_s = 1e-4
    times = step_s * np.arange(1, 201)
    temperature, fraction = np.empty(len(times)), np.empty(len(times))
    for n in range(len(times)):
        simulator.advance(step_s)
        temperature[n], fraction[n] = simulator.temperature_k[0], simulator.melted_fraction[0]
    mass = simulator.particles.masses_kg[0]
    power = simulator.ledger.entries_j["laser"][0] / simulator.time_s
    assert power == pytest.approx(1e-3, rel=1e-12)
    solid, molten = temperature < MELT.onset_k, temperature > MELT.end_k
    assert solid.sum() > 10 and molten.sum() > 10 and fraction[-1] == 1.0
    solid_slope, solid_start = np.polyfit(times[solid], temperature[solid], 1)
    molten_slope, molten_start = np.polyfit(times[molten], temperature[molten], 1)
    # the solid heats at P/(m c_s), the melt at P/(m c_m)
    assert solid_slope == pytest.approx(power / (mass * SPECIFIC_HEAT), rel=1e-9)
    assert molten_slope == pytest.approx(power / (mass * MELT_SPECIFIC_HEAT), rel=1e-9)
    # the time from T1 (solid) to T2 (molten) is H(T2, 1) − H(T1, 0) over P
    low, high = float(celsius_to_kelvin(170.0)), float(celsius_to_kelvin(205.0))
    crossing = (high - molten_start) / molten_slope - (low - solid_start) / solid_slope
    expected = (mixture_enthalpy_j(mass, high, 1.0) - mixture_enthalpy_j(mass, low, 0.0)) / power
    assert crossing == pytest.approx(expected, rel=1e-9)
    # ... and without the melt specific heat the melt's 35 % more heat capacity is missed
    assert crossing > 1.05 * (mass * SPECIFIC_HEAT * (high - low) + mass * MELT.latent_heat_j_kg) / power
    # every sample lies on H(T, F(T)) = H(T_0, 0) + P t, solved by brentq
    start = simulator.scene.initial_temperature_k

    def curve(t, heat):
        return mixture_enthalpy_j(mass, t, MELT.melted_fraction(t)) - mixture_enthalpy_j(mass, start, 0.0) - heat

    expected_t = [brentq(curve, start, start + power * time / (mass * SPECIFIC_HEAT) + 1.0, args=(power * time,),
                         xtol=1e-13) for time in times]
    np.testing.assert_allclose(temperature, expected_t, rtol=0, atol=1e-9)
    assert relative_energy_error(simulator) <= 1e-12


@pytest.mark.parametrize("batch_size", [None, 3])
def test_with_a_melt_specific_heat_the_books_close_and_sensible_plus_latent_is_the_stored_heat(batch_size):
    simulator = Simulator(replace(melting_paper_scene(), latent_heat=MIXTURE), integrator="rkl2",
                          batch_size=batch_size)
    members = 1 if batch_size is None else batch_size
    powers = np.array([1.7, 3.0, 0.9][:members])
    for _ in range(4):
        simulator.advance(1e-3, laser_power_w=powers)
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE
    if batch_size is not None:
        simulator.reset_temperatures(np.array([False, True, False]))
    for _ in range(3):  # cooling: the melt gives back heat at c_m, and never unmelts
        simulator.advance(1e-3, laser_power_w=0.0)
    assert relative_energy_error(simulator) <= ENERGY_TOLERANCE
    fraction = np.atleast_2d(simulator.melted_fraction)
    assert fraction.max() == 1.0
    # stored = Σ C T + Σ m L f + Σ m (c_m − c_s) f (T − T_p), each part in closed form
    temperature = np.atleast_2d(simulator.temperature_k)
    masses = simulator.particles.masses_kg
    closed = np.array([np.sum(mixture_enthalpy_j(masses, t, f)) for t, f in zip(temperature, fraction)])
    stored = simulator.ledger.stored_heat_j(temperature.T)
    np.testing.assert_allclose(stored, closed, rtol=1e-12)
    # the latent part alone is Σ m L f
    np.testing.assert_allclose(simulator._melt.latent_heat_j(), masses * MELT.latent_heat_j_kg @ fraction.T,
                               rtol=1e-12)


def test_a_melt_specific_heat_leaves_the_model_without_it_bit_for_bit():
    plain, unset = (Simulator(melting_paper_scene()),
                    Simulator(replace(melting_paper_scene(), latent_heat=replace(MELT, melt_specific_heat_j_kgk=None))))
    for _ in range(5):
        plain.advance(1e-3, laser_power_w=3.0)
        unset.advance(1e-3, laser_power_w=3.0)
    np.testing.assert_array_equal(plain.temperature_k, unset.temperature_k)
    mixed = Simulator(replace(melting_paper_scene(), latent_heat=MIXTURE))
    for _ in range(5):
        mixed.advance(1e-3, laser_power_w=3.0)
    # with it, the melt is cooler for the same heat (its heat capacity is larger)
    molten = plain.melted_fraction == 1.0
    assert molten.any() and mixed.temperature_k.max() < plain.temperature_k.max()


def test_a_melt_specific_heat_must_keep_the_latent_heat_positive_over_the_range():
    with pytest.raises(ValueError, match="melt_specific_heat_j_kgk"):
        replace(MELT, melt_specific_heat_j_kgk=-1.0)
    # L(T_on) = L + (c_m − c_s)(T_on − T_p) < 0 for c_m ≫ c_s
    with pytest.raises(ValueError, match="positive over the melting range"):
        MeltState(replace(MELT, melt_specific_heat_j_kgk=20000.0), np.ones(1), SPECIFIC_HEAT, np.full((1, 1), 400.0))


def test_with_a_melt_specific_heat_the_apparent_heat_capacity_integrates_to_the_enthalpy():
    low, high = float(celsius_to_kelvin(170.0)), float(celsius_to_kelvin(205.0))
    area, _ = quad(lambda t: float(MIXTURE.apparent_specific_heat_j_kgk(t, SPECIFIC_HEAT)), low, high,
                   points=[MELT.onset_k, MELT.peak_k, MELT.end_k], limit=200, epsabs=1e-6)
    enthalpy = MIXTURE.specific_enthalpy_j_kg(np.array([low, high]), SPECIFIC_HEAT)
    assert area == pytest.approx(enthalpy[1] - enthalpy[0], rel=1e-7)
    closed = mixture_enthalpy_j(1.0, high, 1.0) - mixture_enthalpy_j(1.0, low, 0.0)
    assert enthalpy[1] - enthalpy[0] == pytest.approx(closed, rel=1e-12)
    # below the onset the solid's, above the end the melt's
    assert MIXTURE.apparent_specific_heat_j_kgk(low, SPECIFIC_HEAT) == SPECIFIC_HEAT
    assert MIXTURE.apparent_specific_heat_j_kgk(high, SPECIFIC_HEAT) == MELT_SPECIFIC_HEAT
