"""The linear thermal model against the engine, and the model-predictive controllers.

Tolerances of the model (measured against ``Simulator.advance`` with the exponential
integrator, re-linearised every 0.1 ms: the "reference" preset's scheme, within 1e-3 K
of the exact solution), on the paper's bed with the laser at 0.5–2 W and radiation on,
temperatures up to ≈ 360 °C:

- one control step from the engine's true state: ≤ ONE_STEP_TOLERANCE_K (measured
  ≤ 0.005 K on the static spot, ≤ 0.007 K on a beam moving at 0.1 m/s in 4 substeps);
- ten control steps predicted at once from the start, the radiative remainder frozen
  there: ≤ HORIZON_TOLERANCE_K (measured 0.035 K static, 0.084 K moving).
"""

from dataclasses import replace

import numpy as np
import pytest

from sls_agents.linear_model import LinearThermalModel
from sls_env.dem.conductance import ContactConductance
from sls_env.dem.paper import paper_scene, with_laser
from sls_env.dem.simulator import Simulator

ONE_STEP_TOLERANCE_K = 0.02
HORIZON_TOLERANCE_K = 0.2
CONTROL_DT_S = 1e-3
STEPS = 10


def _beam_plan(moving):
    """``(STEPS, K, 2)`` beam centres: the paper's static spot (K = 1), or a beam moving
    along +x at 0.1 m/s in K = 4 substeps per step (ScanTrack's top speed)."""
    if not moving:
        return np.full((STEPS, 1, 2), [1.5e-3, 0.5e-3])
    substeps = 4
    times_s = (np.arange(STEPS * substeps) + 0.5) * CONTROL_DT_S / substeps
    return np.stack([1.0e-3 + 0.1 * times_s, np.full_like(times_s, 0.5e-3)], axis=1).reshape(STEPS, substeps, 2)


def _engine_run(scene, centers, powers_w):
    """The engine's temperatures (K) at the start and after every control step."""
    simulator = Simulator(scene, integrator="exponential")
    substeps = centers.shape[1]
    states = [simulator.temperature_k]
    for step, power_w in enumerate(powers_w):
        for substep in range(substeps):
            simulator.advance(CONTROL_DT_S / substeps, power_w, centers[step, substep])
        states.append(simulator.temperature_k)
    return np.array(states)


@pytest.mark.parametrize("moving", [False, True], ids=["static spot", "moving beam"])
def test_linear_model_predicts_the_engine_one_step_and_a_horizon_ahead(moving):
    radius_m = 100e-6 if moving else 200e-6
    scene = paper_scene(preheat_c=150.0 if moving else 170.0, power_w=0.0, beam_radius_m=radius_m)
    centers = _beam_plan(moving)
    powers_w = np.random.default_rng(7).uniform(0.5, 2.0, STEPS)
    states = _engine_run(scene, centers, powers_w)
    assert states.max() > 573.15  # the test reaches the degradation range, where radiation is largest
    model = LinearThermalModel(scene, CONTROL_DT_S)
    for step in range(STEPS):
        predicted = model.step(states[step], powers_w[step], centers[step])
        assert np.abs(predicted - states[step + 1]).max() < ONE_STEP_TOLERANCE_K
    rows = np.arange(model.count)
    response = model.horizon_response(states[0], centers, rows)
    horizon = response.temperatures_k(powers_w)  # (STEPS·K, N), every substep end
    substeps = centers.shape[1]
    assert np.abs(horizon[substeps - 1::substeps] - states[1:]).max() < HORIZON_TOLERANCE_K


def test_linear_model_follows_conductivity_and_laser_scales():
    """conductivity_scale multiplies the contact conductances only (the walls keep
    theirs), laser_scale the absorbed share: as the envs draw them."""
    nominal = paper_scene(preheat_c=170.0, power_w=0.0)
    conductivity, absorption = 1.3, 1.25
    drawn = replace(nominal, conductance=ContactConductance("constant", nominal.conductance.constant_w_k * conductivity))
    drawn = with_laser(drawn, absorbed_fraction=nominal.laser.absorbed_fraction * absorption)
    centers = _beam_plan(False)[:4]
    powers_w = np.array([1.5, 1.0, 0.5, 2.0])
    states = _engine_run(drawn, centers, powers_w)
    model = LinearThermalModel(nominal, CONTROL_DT_S, conductivity_scale=conductivity)
    predicted = model.step(states[0], powers_w, centers, laser_scale=absorption, steps=4)
    assert np.abs(predicted - states[-1]).max() < 4 * ONE_STEP_TOLERANCE_K
    unscaled = LinearThermalModel(nominal, CONTROL_DT_S).step(states[0], powers_w, centers, laser_scale=absorption, steps=4)
    assert np.abs(unscaled - states[-1]).max() > 1.0  # the scale matters at this size


def test_linear_model_gains_are_causal_and_non_negative():
    scene = paper_scene(preheat_c=150.0, power_w=0.0, beam_radius_m=100e-6)
    model = LinearThermalModel(scene, CONTROL_DT_S)
    centers = _beam_plan(True)[:6]
    rows = np.arange(0, model.count, 7)
    gain = model.horizon_response(np.full(model.count, 423.15), centers, rows).gain_k_w
    substeps = centers.shape[1]
    step_of_sample = np.arange(gain.shape[0]) // substeps
    later = step_of_sample[:, None] < np.arange(gain.shape[2])[None, :]
    assert np.all(gain.transpose(0, 2, 1)[later] == 0.0)  # no step's power acts before the step
    assert gain.min() > -1e-9  # heat added never cools anything


def test_linear_model_refuses_what_it_cannot_model():
    scene = paper_scene(power_w=0.0)
    with pytest.raises(ValueError, match="control_dt_s"):
        LinearThermalModel(scene, 0.0)
    with pytest.raises(ValueError, match="conductivity_scale"):
        LinearThermalModel(scene, CONTROL_DT_S, conductivity_scale=-1.0)
    with pytest.raises(ValueError, match="no laser"):
        LinearThermalModel(scene.with_effects("conduction", "wall_conduction"), CONTROL_DT_S)
    model = LinearThermalModel(scene, CONTROL_DT_S)
    with pytest.raises(ValueError, match="beam_centers_m"):
        model.horizon_response(np.full(model.count, 443.15), np.zeros((3, 2)), [0])
