"""Randomly packed 3D beds, settled under gravity by the engine's own mechanics."""

from dataclasses import dataclass

import numpy as np

from .beds import PA12_GEOMETRIC_STD, PAPER_PARTICLE_RADIUS_M, polydisperse_radii_m
from .constants import STANDARD_GRAVITY_M_S2
from .contacts import neighbour_candidates, overlaps_m
from .domain import Box
from .heat import ThermalSurroundings
from .mechanics import ContactMechanics
from .ordering import sort_by_cell
from .particles import Particles
from .scene import Scene
from .simulator import Simulator
from .validation import require_positive

SETTLING_OVERLAP_FRACTION = 0.004
"""Overlap under the weight of the whole column that sets the packing stiffness, as a
share of the smallest radius (dimensionless). Real PA12 (E ≈ 1.7 GPa) would need steps
of 10⁻⁸ s; a spring this soft settles in thousands of steps yet keeps overlaps far below
1 % of the radius, which is all a static bed's geometry needs."""


@dataclass
class PackingReport:
    """How a packing run ended: simulated time, steps, final kinetic energy and overlaps."""

    settled: bool
    time_s: float
    mechanical_steps: int
    kinetic_energy_j: float
    kinetic_energy_threshold_j: float
    max_overlap_fraction: float


def packed_bed_3d(
    material,
    columns,
    rows,
    layers,
    seed,
    radius_m=PAPER_PARTICLE_RADIUS_M,
    polydisperse=False,
    max_settling_time_s=0.1,
    check_interval_s=1e-3,
    rest_fraction=1e-5,
    background_damping_per_s=300.0,
    max_ratio=2.0,
    geometric_std=PA12_GEOMETRIC_STD,
):
    """Drop ``columns × rows × layers`` spheres from a jittered loose lattice and let them
    settle in a box with walls and an open top.

    The bed counts as settled when its kinetic energy falls below ``rest_fraction`` of
    m·g·r summed over the particles (the energy of lifting each by its own radius).
    ``polydisperse`` draws log-normal radii (``geometric_std``, PA12's by default)
    truncated to r_max / r_min ≤ ``max_ratio``; the stiffness and the step then follow
    the smallest particle, so a wide ratio settles in proportionally more steps.
    Returns ``(particles, box, report)``, particles in cell order (see
    :mod:`sls_env.dem.ordering`: touching particles sit close in memory); velocities are
    zeroed in the returned bed.
    """
    count = int(columns) * int(rows) * int(layers)
    if count < 1:
        raise ValueError(f"columns, rows and layers must be positive integers, got {columns!r}, {rows!r}, {layers!r}")
    radius_m = require_positive("radius_m", radius_m, "m")
    rng = np.random.default_rng(seed)
    if polydisperse:
        radii = polydisperse_radii_m(count, seed=rng.integers(2**63), geometric_std=geometric_std, max_ratio=max_ratio)
    else:
        radii = np.full(count, radius_m)
    # Largest first, so that each loose start layer is spaced by its own largest particle:
    # a wide size ratio then starts in a short column instead of one spaced for the
    # largest sphere throughout (which took ten times longer to fall and settle).
    radii = np.sort(radii)[::-1].copy()
    largest = float(radii[0])
    # The bed's footprint is that of a square lattice of the median size; particles start
    # in a loose, jittered lattice above it (none overlapping, odd layers shifted by half a
    # cell) and fall into a random packing.
    median = float(np.median(radii))
    width, depth = 2.0 * median * int(columns), 2.0 * median * int(rows)
    if 2.4 * largest > min(width, depth):
        raise ValueError(
            f"columns={columns!r} and rows={rows!r} give a {width * 1e6:.4g} × {depth * 1e6:.4g} µm footprint; "
            f"it must be wider than 2.4 × the largest radius ({2.4 * largest * 1e6:.4g} µm): "
            "ask for more columns and rows"
        )
    jitter = rng.uniform(-0.5, 0.5, size=(count, 3))
    positions = np.empty((count, 3))
    start, layer, bottom = 0, 0, 0.0
    while start < count:
        spacing = 2.4 * float(radii[start])
        per_x, per_y = max(1, int(width // spacing)), max(1, int(depth // spacing))
        stop = min(count, start + per_x * per_y)
        ix, iy = np.meshgrid(np.arange(per_x), np.arange(per_y), indexing="ij")
        cells = np.stack([ix.ravel(), iy.ravel()], axis=1)[: stop - start].astype(float)
        cells += 0.25 if layer % 2 == 1 else -0.25
        slack = (spacing - 2.0 * float(radii[start])) / spacing
        cells += jitter[start:stop, :2] * slack
        positions[start:stop, :2] = (cells + 0.5) * np.array([width / per_x, depth / per_y])
        positions[start:stop, 2] = bottom + (0.5 + jitter[start:stop, 2] * slack) * spacing
        start, layer, bottom = stop, layer + 1, bottom + spacing
    positions[:, :2] = np.clip(positions[:, :2], radii[:, None], np.array([width, depth]) - radii[:, None])
    box = Box((0.0, 0.0, 0.0), (width, depth, bottom + 2.4 * largest))

    particles = Particles.spheres(positions, radii, material.density_kg_m3)
    gravity = STANDARD_GRAVITY_M_S2
    column_weight = int(layers) * float(np.mean(particles.masses_kg)) * gravity
    stiffness = column_weight / (SETTLING_OVERLAP_FRACTION * float(radii.min()))

    scene = Scene(
        particles=particles,
        box=box,
        material=material,
        surroundings=ThermalSurroundings(300.0, 300.0),
        initial_temperature_k=300.0,
        effects=("contact_forces", "wall_forces", "gravity"),
        mechanics=ContactMechanics(
            normal_model="hooke",
            normal_stiffness_n_m=stiffness,
            wall_stiffness_n_m=stiffness,
            restitution_coefficient=0.3,
            friction_coefficient=material.friction_coefficient,
            background_damping_per_s=background_damping_per_s,
        ),
        name="settling bed",
    )
    simulator = Simulator(scene)
    threshold = rest_fraction * float(np.sum(simulator.particles.masses_kg * gravity * radii))
    settled = False
    # at least a free-fall time through one layer before testing for rest
    simulator.advance(np.sqrt(2.0 * 2.4 * largest / gravity))
    while simulator.time_s < max_settling_time_s:
        simulator.advance(check_interval_s)
        if simulator.particles.kinetic_energy_j() < threshold:
            settled = True
            break
    steps = int(round(simulator.time_s / simulator.mechanical_step_s))
    settled_particles, _ = sort_by_cell(simulator.particles)
    radii = settled_particles.radii_m
    kinetic = settled_particles.kinetic_energy_j()
    settled_particles.velocities_m_s[:] = 0.0
    pairs = neighbour_candidates(settled_particles.positions_m, radii)
    overlap = overlaps_m(settled_particles.positions_m, radii, pairs) if len(pairs) else np.zeros(1)
    smaller = np.minimum(radii[pairs[:, 0]], radii[pairs[:, 1]]) if len(pairs) else np.ones(1)
    top = float(np.max(settled_particles.positions_m[:, 2] + radii))
    settled_box = Box(box.lower_m, (box.upper_m[0], box.upper_m[1], top))
    report = PackingReport(
        settled=settled,
        time_s=simulator.time_s,
        mechanical_steps=steps,
        kinetic_energy_j=kinetic,
        kinetic_energy_threshold_j=threshold,
        max_overlap_fraction=float(np.max(overlap / smaller)),
    )
    return settled_particles, settled_box, report
