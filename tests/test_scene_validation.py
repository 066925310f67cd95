"""Bad scene, bed and simulator input fails at the boundary with a ValueError naming the
parameter (and, where checked, the value and what is allowed); a refused call leaves the
simulator usable. What the envs refuse is in test_input_validation."""

from dataclasses import replace

import numpy as np
import pytest
from helpers import assert_message_names

from sls_env.dem.beds import regular_bed_3d, square_lattice_2d
from sls_env.dem.conductance import ContactConductance
from sls_env.dem.effects import KNOWN_EFFECTS
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.laser import Laser
from sls_env.dem.material import PA12
from sls_env.dem.paper import paper_scene
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator


@pytest.mark.parametrize(
    "make, parameter",
    [
        (lambda: paper_scene(beam_center_m=(5e-3, 0.5e-3)), "outside the bed"),
        (lambda: paper_scene(beam_radius_m=0.0), "radius_m"),
        (lambda: paper_scene(power_w=-1.0), "power_w"),
        (lambda: paper_scene(power_w=float("nan")), "power_w"),
        (lambda: paper_scene(material=replace(PA12, specific_heat_j_kgk=0.0)), "specific_heat_j_kgk"),
        (lambda: paper_scene(material=replace(PA12, density_kg_m3=-5.0)), "density_kg_m3"),
        (lambda: paper_scene(footprint="gaussian"), "footprint"),
        (lambda: paper_scene(contact_search="octree"), "contact_search"),
        (lambda: Laser(radius_m=1e-4, center_m=(0.0, np.inf)), "center_m"),
    ],
)
def test_bad_scene_input_names_the_parameter(make, parameter):
    with pytest.raises(ValueError, match=parameter):
        make()


@pytest.mark.parametrize(
    "make, parts",
    [
        (lambda: square_lattice_2d(4, 4, 0.0), ("radius_m", "0.0", "positive")),
        (lambda: Particles.spheres([[0.0, 0.0]], -1e-6, 1000.0), ("radius_m", "-1e-06", "positive")),
        (lambda: Laser(radius_m=-1e-4, center_m=(0.0, 0.0)), ("radius_m", "-0.0001", "positive")),
        (lambda: paper_scene(effects=("conduction", "plasma")),
         ("effects", "'plasma'", "conduction, wall_conduction", *KNOWN_EFFECTS)),
        (lambda: ContactConductance("sintered"), ("conductance model", "'sintered'", "'necked'")),
        (lambda: Simulator(paper_scene(), integrator="rk4"),
         ("integrator must be one of", "'rk4'", "substepped_euler")),
    ],
)
def test_bad_scene_and_simulator_input_names_parameter_value_and_what_is_allowed(make, parts):
    with pytest.raises(ValueError) as error:
        make()
    assert_message_names(error, *parts)


def test_non_positive_mechanical_step_names_the_value():
    particles, box = regular_bed_3d(PA12.density_kg_m3, 2, 2, 1)
    scene = Scene(particles=particles, box=box, material=PA12, surroundings=ThermalSurroundings(300.0, 300.0),
                  initial_temperature_k=300.0, effects=("contact_forces",))
    with pytest.raises(ValueError) as error:
        Simulator(scene, mechanical_step_s=-1e-9)
    assert_message_names(error, "mechanical_step_s", "-1e-09", "positive")


def test_packing_refuses_a_footprint_narrower_than_its_largest_particle():
    from sls_env.dem.packing import packed_bed_3d

    with pytest.raises(ValueError) as error:
        packed_bed_3d(PA12, 2, 2, 1, seed=0, polydisperse=True, geometric_std=3.0, max_ratio=10.0)
    assert_message_names(error, "columns=2", "rows=2", "largest radius")


@pytest.mark.parametrize("duration", [0.0, -1e-3, float("nan"), float("inf")])
def test_non_positive_or_non_finite_time_step_is_refused(duration):
    simulator = Simulator(paper_scene())
    with pytest.raises(ValueError) as error:
        simulator.advance(duration)
    assert_message_names(error, "duration_s", repr(duration), "positive finite")
    simulator.advance(1e-3)  # still usable


@pytest.mark.parametrize("power", [-0.1, float("nan")])
def test_bad_laser_power_is_refused_and_the_simulator_stays_usable(power):
    simulator = Simulator(paper_scene())
    with pytest.raises(ValueError, match="power_w"):
        simulator.advance(1e-3, laser_power_w=power)
    simulator.advance(1e-3, laser_power_w=1.0)
    assert np.all(np.isfinite(simulator.temperature_k))
