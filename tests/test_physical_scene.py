"""The physical scene: every new effect on, no fitted absorbed fraction, the paper scene
untouched, and its books closing."""

import numpy as np
import pytest
from helpers import mirrored_process_bed

from sls_env.dem import physical_scene
from sls_env.dem.paper import CALIBRATED_ABSORBED_FRACTION, paper_scene
from sls_env.dem.physical import PHYSICAL_EFFECTS
from sls_env.dem.process_bed import process_bed_box
from sls_env.dem.simulator import Simulator

NEW_EFFECTS = ("latent_heat", "gas_conduction", "consolidation", "depth_absorption")


@pytest.fixture(scope="module")
def simulator():
    return Simulator(physical_scene(), integrator="rkl2")


def test_the_physical_scene_runs_every_new_effect_and_fits_nothing(simulator):
    scene = simulator.scene
    assert set(NEW_EFFECTS) <= set(scene.effects) and scene.effects == tuple(
        name for name in scene.effects if name in PHYSICAL_EFFECTS)
    assert scene.laser.absorbed_fraction == 1.0  # absorptance and depth decide what is absorbed
    assert scene.particles.dimension == 3 and scene.particles.count == 5000
    diameters = 2 * scene.particles.radii_m
    assert np.median(diameters) == pytest.approx(60e-6, rel=0.05) and diameters.max() / diameters.min() > 1.5
    text = simulator.describe()
    for name in NEW_EFFECTS:
        assert f"  {name}" in text
    paper = Simulator(paper_scene()).describe()
    assert paper_scene().laser.absorbed_fraction == CALIBRATED_ABSORBED_FRACTION
    for name in NEW_EFFECTS:
        assert f"  {name}" not in paper and name in paper.split("skips: ")[1]


def test_a_spot_on_the_physical_bed_melts_it_and_the_books_close(simulator):
    simulator.reset_temperatures()
    for _ in range(10):
        simulator.advance(1e-4, laser_power_w=15.0)
    assert np.all(np.isfinite(simulator.temperature_k))
    assert simulator.melted_fraction.max() == 1.0  # 1 ms of 15 W melts the spot through
    moved = sum(np.abs(heat).sum() for heat in simulator.ledger.entries_j.values())
    assert abs(simulator.energy_balance_error_j()) <= 1e-9 * moved
    absorbed = float(np.sum(simulator.ledger.entries_j["laser"]) + np.sum(simulator.ledger.substrate_j))
    assert 0.85 <= absorbed / (15.0 * 1e-3) <= 0.97  # reflected 5 %; below the bed, the substrate absorbs


def test_ten_kilowatts_on_the_physical_bed_stays_finite_and_the_books_close():
    simulator = Simulator(physical_scene(power_w=10_000.0), integrator="rkl2")  # the top of the hard-case grid
    for _ in range(10):
        simulator.advance(1e-4)
    assert np.all(np.isfinite(simulator.temperature_k)) and simulator.melted_fraction.max() == 1.0
    moved = sum(np.abs(heat).sum() for heat in simulator.ledger.entries_j.values())
    assert abs(simulator.energy_balance_error_j()) <= 1e-9 * moved


@pytest.mark.parametrize("max_power_w, action", [(10_000.0, 1.0), (30.0, -1.0)])
def test_layer_scan_at_the_extremes_of_power_keeps_every_observation_in_its_space(max_power_w, action):
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make("sls_env/LayerScan-v0", max_power_w=max_power_w, difficulty="hard")
    observation, _ = env.reset(seed=4)
    done = False
    while not done:
        observation, reward, terminated, truncated, info = env.step(np.array([action], np.float32))
        assert env.observation_space.contains(observation) and np.isfinite(reward)
        done = terminated or truncated
    if action < 0:  # the laser off: nothing melts, nothing degrades
        assert info["sintered_without_degradation"] == 0.0 and info["degraded_per_target"] == 0.0
    else:
        assert info["degraded_per_target"] > 0.0


def test_the_scene_stands_on_another_packing_when_given_its_file(tmp_path):
    # another packing of the recipe, as `python -m sls_env.dem.process_bed --seed S` writes
    # it: here the shipped one mirrored in x, so that every sphere moves but the box stays
    path = tmp_path / "other_bed.npz"
    mirrored, particles, box = mirrored_process_bed(path)
    assert process_bed_box(path) == box
    scene = physical_scene(bed_path=path)
    np.testing.assert_array_equal(scene.particles.positions_m, mirrored)
    np.testing.assert_array_equal(scene.particles.radii_m, particles.radii_m)
    # the bulk density is kept by the particles' own density, as on the shipped bed
    shipped = physical_scene()
    assert scene.particles.masses_kg.sum() == pytest.approx(shipped.particles.masses_kg.sum(), rel=1e-12)
