"""Beam-centre temperature histories and the fit of the paper scene's one calibration scalar."""

import numpy as np

from .paper import (
    PAPER_CENTER_TEMPERATURE_C,
    PAPER_EXPOSURE_S,
    PAPER_POWER_W,
    paper_scene,
    with_laser,
)
from .simulator import Simulator

CONVERGED_STEP_S = 1e-5
"""Explicit-Euler step at which the paper scene's centre temperature has converged: halving
it changes the 6 ms value by less than 0.01 K (checked in tests/test_paper_scene.py)."""


def center_temperature_history_c(scene, duration_s, step_s, power_w=None, integrator="explicit_euler",
                                 record_every_s=None):
    """Times (s) and beam-centre temperatures (°C) of a fixed-power run, starting at t = 0."""
    simulator = Simulator(scene, integrator=integrator)
    center = simulator.center_particle()
    power = scene.laser.power_w if power_w is None else power_w
    steps = int(round(duration_s / step_s))
    every = 1 if record_every_s is None else max(1, int(round(record_every_s / step_s)))
    times, temperatures = [0.0], [float(simulator.temperature_c[center])]
    for n in range(1, steps + 1):
        simulator.advance(step_s, laser_power_w=power)
        if n % every == 0 or n == steps:
            times.append(simulator.time_s)
            temperatures.append(float(simulator.temperature_c[center]))
    return np.array(times), np.array(temperatures)


def fit_absorbed_fraction(
    target_c=PAPER_CENTER_TEMPERATURE_C,
    power_w=PAPER_POWER_W,
    exposure_s=PAPER_EXPOSURE_S,
    step_s=CONVERGED_STEP_S,
    scene=None,
    tolerance_k=1e-3,
):
    """The absorbed fraction η at which the beam centre reads ``target_c`` after
    ``exposure_s`` at ``power_w``: secant iteration on the scene's own simulation (the
    response is linear in η but for the small radiative term, so two or three runs do)."""
    scene = paper_scene() if scene is None else scene

    def final_temperature(fraction):
        trial = with_laser(scene, absorbed_fraction=fraction, power_w=power_w)
        return center_temperature_history_c(trial, exposure_s, step_s)[1][-1]

    low, high = 0.05, 0.2
    t_low, t_high = final_temperature(low), final_temperature(high)
    for _ in range(20):
        fraction = low + (target_c - t_low) * (high - low) / (t_high - t_low)
        reading = final_temperature(fraction)
        if abs(reading - target_c) < tolerance_k:
            return float(fraction)
        low, t_low, high, t_high = high, t_high, fraction, reading
    raise RuntimeError(f"absorbed fraction fit did not converge (last reading {reading:.4f} °C)")
