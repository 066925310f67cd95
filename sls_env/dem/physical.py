"""The physical scene: PA12 powder at process scale, with no fitted absorbed fraction.

Where the paper scene is a monolayer whose one fitted scalar (η = 0.10254) stands for
everything it leaves out, this scene lets each part of the physics carry its own
measured value:

- a settled, polydisperse 3D bed of d50 = 60 µm spheres 0.35 mm deep below its mean surface
  (:mod:`.process_bed`), on a powder substrate and among powder at the sides, all held
  at the preheat temperature;
- the beam absorbed through the bed's depth, absorptance 0.95 and optical penetration
  140 µm below the bed's mean surface (:mod:`.absorption`, :mod:`.attenuation`);
- conduction through the contacts (2·k·a) and the gas around them, which together give
  loose powder its measured 0.08–0.12 W/(m·K) (:mod:`.gas_gap`);
- the latent heat of melting over PA12's DSC peak (:mod:`.latent_heat`), with the melt's
  own specific heat, and the consolidation of molten powder, whose necks raise the
  conductance (:mod:`.consolidation`);
- PA 2200's material records with their sources (:mod:`.pa2200`), the particles' density
  set so that the bed holds the bulk density measured in the machine (463 kg/m³);
- convection and radiation to the chamber above.

:func:`first_release_scene` is the scene as LayerScan-v0 was released with it.

The process is a production machine's: a CO₂ beam of 0.4 mm diameter at tens of W,
scanned at metres per second over a bed held just below melting.
"""

from dataclasses import replace

import numpy as np

from .absorption import DepthAbsorption
from .beds import PA12_MEDIAN_DIAMETER_M
from .conductance import ContactConductance
from .consolidation import Consolidation
from .gas_gap import GasGap
from .heat import ThermalSurroundings
from .laser import Laser
from .latent_heat import PA12_MELTING
from .material import PA12
from .pa2200 import PA2200_MELTING, PA2200_PARTICLES, PA2200_POWDER
from .paper import CONVECTION_COEFFICIENT_W_M2K
from .process_bed import bulk_solid_fraction, process_bed
from .scene import Scene
from .units import celsius_to_kelvin
from .validation import require_positive

PHYSICAL_EFFECTS = ("conduction", "wall_conduction", "convection", "radiation", "laser", "latent_heat",
                    "gas_conduction", "consolidation", "depth_absorption")
"""Everything the physical scene runs; the paper scene runs none of the last four."""

PHYSICAL_BEAM_RADIUS_M = 200e-6
"""Beam radius, m: CO₂ SLS machines focus to a 0.3–0.5 mm diameter spot (e.g. the EOS P
series' ≈ 0.4 mm; Goodridge, Tuck & Hague 2012, Prog. Mater. Sci. 57, 229)."""

PHYSICAL_POWER_W = 15.0
"""Laser power, W: machines run 10–60 W (Goodridge et al. 2012). At 2 m/s and a
0.25 mm hatch this is an energy density P/(v·h) of 0.03 J/mm², the middle of PA12's
usual 0.02–0.04 J/mm² window (the Andrew number; Starr, Gornet & Usher 2011, Rapid
Prototyping J. 17, 418)."""

PHYSICAL_SCAN_SPEED_M_S = 2.0
"""Scan speed, m/s: PA12 is marked at about 1–10 m/s (Goodridge et al. 2012)."""

PHYSICAL_HATCH_SPACING_M = 250e-6
"""Hatch spacing, m: 0.1–0.3 mm on SLS machines (Goodridge et al. 2012); 0.25 mm with a
0.4 mm spot overlaps neighbouring vectors by 0.15 mm."""

PHYSICAL_PREHEAT_C = 172.0
"""Bed temperature, °C: PA12 beds are held 5–15 K below melting (Goodridge et al. 2012),
here 14.6 K below the 186.6 °C DSC peak of :data:`~.latent_heat.PA12_MELTING` and 3 K
below its onset."""

POWDER_CONDUCTIVITY_W_MK = 0.10
"""Effective conductivity of the loose powder around the bed, W/(m·K): 0.08–0.12 below
170 °C (Yuan 2014; Rietzel 2011, via HSSSimulations.jl)."""

SUBSTRATE_CONDUCTANCE_W_K = POWDER_CONDUCTIVITY_W_MK * PA12_MEDIAN_DIAMETER_M
"""Conductance from a particle touching the bed's bounding planes to the powder beyond
them, W/K: the powder below (the substrate of earlier layers) and at the sides conducts
like a lattice of the median particle at the powder's conductivity (G = k·d, as
:func:`~.conductance.lattice_conductance_w_k`), 6e-6 W/K."""


FIRST_RELEASE_OPTICS = DepthAbsorption(absorptance=PA12.absorptance, penetration_reference="first_surface")
"""The optics LayerScan-v0 was released with: δ_bed measured from each ray's own first
surface (δ_s = φ_ray·δ_bed), which on the shipped bed realises about 176 µm below its mean
surface where 140 µm is declared (:mod:`.attenuation`). Kept so that v0 reproduces."""


def physical_scene(power_w=PHYSICAL_POWER_W, preheat_c=PHYSICAL_PREHEAT_C, chamber_c=None, beam_center_m=None,
                   beam_radius_m=PHYSICAL_BEAM_RADIUS_M, effects=PHYSICAL_EFFECTS, material=PA2200_PARTICLES,
                   depth_absorption=None, gas_gap=None, consolidation=None, latent_heat=PA2200_MELTING,
                   bulk_density_kg_m3=PA2200_POWDER.bulk_density_kg_m3, bed_path=None):
    """The process-scale PA12 scene (see the module docstring); every keyword defaults
    to the documented process value: PA 2200's records (:mod:`.pa2200`: solid PA12
    particles, the melt's own specific heat, the bulk density measured in the machine)
    and optics whose penetration depth is realised below the bed's mean surface. ``effects`` may drop any of
    :data:`PHYSICAL_EFFECTS` (e.g. latent heat and consolidation, for the linear regime
    the continuum check compares against); the records of the new effects default to
    their modules' PA12 values. The beam starts at the bed's centre.

    ``bulk_density_kg_m3`` (kg/m³; None: the particles have the material's density)
    sets the bed's bulk density φ·ρ_p: the particles take the density
    ρ_p = ``bulk_density_kg_m3``/φ, φ the shipped bed's solid fraction
    (:func:`~.process_bed.bulk_solid_fraction`), so that the bed holds the heat capacity
    per volume of a powder of that bulk density (e.g. the 463 kg/m³ measured in the
    machine, :data:`~.pa2200.PA2200_POWDER`) while keeping its packing, and with it its
    conductivity. The scene's material then carries that density. ``bed_path`` (an .npz
    of ``python -m sls_env.dem.process_bed --seed S``) puts the scene on another packing
    of the same recipe instead of the shipped one."""
    particles, box = process_bed(material.density_kg_m3, bed_path)
    if bulk_density_kg_m3 is not None:
        material = bulk_density_material(material, bulk_density_kg_m3, bulk_solid_fraction(particles, box))
        particles, box = process_bed(material.density_kg_m3, bed_path)
    chamber_c = preheat_c if chamber_c is None else chamber_c
    lower, upper = np.asarray(box.lower_m), np.asarray(box.upper_m)
    center = 0.5 * (lower[:2] + upper[:2]) if beam_center_m is None else np.asarray(beam_center_m, dtype=float)
    preheat_k = float(celsius_to_kelvin(preheat_c))
    depth = (depth_absorption if depth_absorption is not None
             else DepthAbsorption(absorptance=material.absorptance, penetration_reference="mean_surface"))
    return Scene(
        particles=particles,
        box=box,
        material=material,
        surroundings=ThermalSurroundings(
            wall_temperature_k=preheat_k,
            ambient_temperature_k=float(celsius_to_kelvin(chamber_c)),
            wall_conductance_w_k=SUBSTRATE_CONDUCTANCE_W_K,
            convection_coefficient_w_m2k=CONVECTION_COEFFICIENT_W_M2K,
        ),
        initial_temperature_k=preheat_k,
        effects=effects,
        laser=Laser(radius_m=beam_radius_m, center_m=tuple(center), power_w=power_w,
                    absorbed_fraction=1.0 if "depth_absorption" in effects else material.absorptance),
        conductance=ContactConductance("geometric"),
        latent_heat=latent_heat,
        gas_gap=gas_gap if gas_gap is not None else GasGap(),
        consolidation=consolidation if consolidation is not None else Consolidation(),
        depth_absorption=depth,
        name="physical PA12 bed",
    )


def first_release_scene(**keywords):
    """The physical scene as LayerScan-v0 was released with it: the paper's PA12 record
    (1000 kg/m³ particles, c_p = 1700 J/(kg·K) in the melt too), the particles' own
    density (a bulk density of φ·1000 = 540 kg/m³) and :data:`FIRST_RELEASE_OPTICS`.
    Every other keyword is :func:`physical_scene`'s."""
    keywords.setdefault("material", PA12)
    keywords.setdefault("latent_heat", PA12_MELTING)
    keywords.setdefault("bulk_density_kg_m3", None)
    keywords.setdefault("depth_absorption", FIRST_RELEASE_OPTICS)
    return physical_scene(**keywords)


def bulk_density_material(material, bulk_density_kg_m3, solid_fraction):
    """``material`` with the particle density ρ_p = ``bulk_density_kg_m3``/φ (kg/m³) that
    gives a bed of solid fraction φ = ``solid_fraction`` the bulk density asked, its
    source saying so."""
    require_positive("bulk_density_kg_m3", bulk_density_kg_m3, "kg/m³")
    density = bulk_density_kg_m3 / solid_fraction
    sources = dict(material.sources)
    sources["density_kg_m3"] = (
        f"{density:.4g} kg/m³, so that the bed's φ = {solid_fraction:.4f} of spheres holds a bulk density of "
        f"{bulk_density_kg_m3:g} kg/m³; the material's own: " + str(material.sources.get("density_kg_m3", "")))
    return replace(material, name=f"{material.name}, bed at {bulk_density_kg_m3:g} kg/m³",
                   density_kg_m3=density, sources=sources)
