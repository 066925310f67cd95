"""The calibrated paper scene reproduces the paper's 1.7 W point and predicts the others."""

import numpy as np
import pytest

from sls_env.dem.calibration import CONVERGED_STEP_S, center_temperature_history_c, fit_absorbed_fraction
from sls_env.dem.paper import CALIBRATED_ABSORBED_FRACTION, PAPER_TIME_STEP_S, paper_scene
from sls_env.dem.simulator import Simulator


def centre_at_6_ms(power_w, step_s=CONVERGED_STEP_S):
    return center_temperature_history_c(paper_scene(), 6e-3, step_s, power_w=power_w)


def test_bed_and_beam_are_the_papers():
    simulator = Simulator(paper_scene())
    assert simulator.particles.count == 1200
    np.testing.assert_allclose(simulator.scene.box.size_m, [3e-3, 1e-3])
    centre = simulator.particles.positions_m[simulator.center_particle()]
    assert np.linalg.norm(centre - [1.5e-3, 0.5e-3]) <= np.sqrt(2) * 25e-6 + 1e-12


def test_stored_calibration_is_what_the_fit_gives():
    assert fit_absorbed_fraction() == pytest.approx(CALIBRATED_ABSORBED_FRACTION, abs=5e-5)


def test_one_point_seven_watts_reads_316_c_at_6_ms_and_rises_nearly_linearly():
    times, temperatures = centre_at_6_ms(1.7)
    assert temperatures[-1] == pytest.approx(316.0, abs=8.0)
    slope, intercept = np.polyfit(times, temperatures, 1)
    residual = temperatures - (slope * times + intercept)
    r_squared = 1.0 - residual.var() / temperatures.var()
    assert r_squared >= 0.98


def test_converged_step_is_converged():
    assert centre_at_6_ms(1.7)[1][-1] == pytest.approx(centre_at_6_ms(1.7, CONVERGED_STEP_S / 2)[1][-1], abs=0.01)


def test_papers_own_numerics_stay_within_one_kelvin_of_the_converged_run():
    paper = centre_at_6_ms(1.7, PAPER_TIME_STEP_S)[1][-1]
    converged = centre_at_6_ms(1.7)[1][-1]
    assert 0.0 < paper - converged < 1.0


def test_lower_powers_are_predictions_with_the_same_parameters():
    assert centre_at_6_ms(0.9)[1][-1] == pytest.approx(250.0, abs=15.0)
    # a linear model predicts ≈ 222 °C at 0.6 W after 6 ms, not the paper's 200 °C (the
    # rise scales with the power: 146 K × 0.6/1.7 + 170 °C ≈ 222 °C); the paper's 200 °C
    # belongs to a shorter exposure
    assert centre_at_6_ms(0.6)[1][-1] == pytest.approx(221.5, abs=1.0)
