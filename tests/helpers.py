"""Small scenes built by hand for the analytic-oracle tests, and the check that a refusal's
message names what it must."""

import numpy as np

from sls_env.dem.conductance import ContactConductance, plate_conductivity_w_mk
from sls_env.dem.domain import Box
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.material import PA12
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene

RADIUS_M = 25e-6


def chain_scene(count, initial_temperature_k, effects=("conduction", "wall_conduction"), conductance_w_k=1e-5,
                wall_temperature_k=400.0, wall_conductance_w_k=None, ambient_temperature_k=400.0,
                convection_w_m2k=10.0):
    """``count`` touching spheres on a line along x; only the two end ones touch a plane
    (the box is taller than a particle, so the y planes are out of reach)."""
    positions = np.stack([RADIUS_M + 2 * RADIUS_M * np.arange(count), np.full(count, 2 * RADIUS_M)], axis=1)
    box = Box((0.0, 0.0), (2 * RADIUS_M * count, 4 * RADIUS_M))
    return Scene(
        particles=Particles.spheres(positions, RADIUS_M, PA12.density_kg_m3),
        box=box,
        material=PA12,
        surroundings=ThermalSurroundings(
            wall_temperature_k=wall_temperature_k,
            ambient_temperature_k=ambient_temperature_k,
            wall_conductance_w_k=conductance_w_k if wall_conductance_w_k is None else wall_conductance_w_k,
            convection_coefficient_w_m2k=convection_w_m2k,
        ),
        initial_temperature_k=initial_temperature_k,
        effects=effects,
        conductance=ContactConductance("constant", conductance_w_k),
        name="chain",
    )


def heat_capacity_j_k(radius_m=RADIUS_M):
    return PA12.density_kg_m3 * 4.0 / 3.0 * np.pi * radius_m**3 * PA12.specific_heat_j_kgk


def assert_message_names(error, *parts):
    """Every one of ``parts`` is in the message of the caught ``error`` (a
    ``pytest.raises`` result)."""
    message = str(error.value)
    for part in parts:
        assert part in message, f"{part!r} missing from {message!r}"


def bed_conductivity_w_mk(simulator):
    """A simulated bed's effective conductivity, W/(m·K): the steady state of its
    conduction operator between two plates on its x–y faces."""
    box = simulator.scene.box
    return plate_conductivity_w_mk(simulator.heat_model.laplacian, simulator.particles.positions_m,
                                   box.size_m[0] * box.size_m[1])


def physical_spot_task():
    """StaticSpot's hold, its beam still at the paper's (1.5, 0.5) mm, on the physical PA12
    bed (every effect of :func:`~sls_env.dem.physical_scene` on)."""
    from sls_env.dem import physical_scene
    from sls_env.dem.paper import PAPER_BEAM_CENTER_M
    from sls_env.dem.physical import PHYSICAL_BEAM_RADIUS_M
    from sls_env.tasks.static_spot import StaticSpotTask

    class PhysicalSpotTask(StaticSpotTask):
        name = "PhysicalSpot"
        beam_radius_m = PHYSICAL_BEAM_RADIUS_M
        default_preheat_c = 172.0

        def build_scene(self, preheat_c):
            return physical_scene(power_w=0.0, preheat_c=preheat_c, beam_center_m=PAPER_BEAM_CENTER_M)

    return PhysicalSpotTask()


def mirrored_process_bed(path):
    """The shipped process bed mirrored in x, written to ``path`` as
    ``python -m sls_env.dem.process_bed`` writes a packing: every sphere moved, the same
    box and radii. Returns ``(mirrored positions, shipped particles, box)``."""
    from sls_env.dem.material import PA12
    from sls_env.dem.particles import Particles
    from sls_env.dem.process_bed import process_bed, save_bed

    particles, box = process_bed()
    mirrored = particles.positions_m.copy()
    mirrored[:, 0] = box.lower_m[0] + box.upper_m[0] - mirrored[:, 0]
    save_bed(path, Particles.spheres(mirrored, particles.radii_m, PA12.density_kg_m3), box)
    return mirrored, particles, box
