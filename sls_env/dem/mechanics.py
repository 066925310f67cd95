"""Contact mechanics: normal, damping and friction forces, walls, gravity, and time stepping.

Laws (paper section 2.3.1 and 3.3): Hooke's linear spring (eq. 1) or Hertz (eq. 3) for
the normal force, Coulomb friction (eq. 4), boundary planes (eq. 10), gravity (eq. 6).
Damping is added so that beds come to rest: a normal dashpot whose coefficient gives a
chosen coefficient of restitution for the linear spring (Schäfer, Dippel & Wolf, J. Phys.
I France 6, 1996). Particles do not rotate, as in the paper.
"""

from dataclasses import dataclass

import numpy as np

from .validation import require_choice, require_in_range, require_positive

NORMAL_MODELS = ("hooke", "hertz")
MECHANICAL_INTEGRATORS = ("semi_implicit_euler", "forward_euler")

SLIP_ARREST_SHARE = 0.25
"""Largest share of a contact's tangential slip that friction may remove in one step
(dimensionless). A particle has several contacts; if each could stop the slip on its own
their sum would overshoot and chatter, pumping energy into a bed that should rest."""

RAYLEIGH_STEP_SAFETY = 0.2
"""Share of the Rayleigh step used for Hertz contacts (dimensionless; EDEM practice)."""

SPRING_STEP_SAFETY = 0.1
"""Share of √(m_min / k) used for linear springs (dimensionless): the paper asks for
Δτ ≪ √(m_min / k_n) (section 3.1, after Steuben et al. [7])."""


@dataclass(frozen=True)
class ContactMechanics:
    """Which force laws act at contacts and at the bounding planes.

    Hertz uses the material's Young's modulus and Poisson ratio with the standard
    effective modulus E* = E / (2(1 − ν²)) for two spheres of one material (Johnson,
    Contact Mechanics, 1985); the paper prints Ê = E / (1 − ν), which is not Hertz's.
    """

    normal_model: str = "hooke"
    normal_stiffness_n_m: float = 1.0
    wall_stiffness_n_m: float = 1.0
    restitution_coefficient: float = 0.5
    friction_coefficient: float = 0.3
    integrator: str = "semi_implicit_euler"
    background_damping_per_s: float = 0.0
    """Drag −m·γ·v on every particle, 1/s: the usual way to bring a DEM packing to rest
    quickly (a quasi-static device, not a physical law); 0 for dynamics."""

    def __post_init__(self):
        require_choice("normal_model", self.normal_model, NORMAL_MODELS)
        require_positive("normal_stiffness_n_m", self.normal_stiffness_n_m, "N/m")
        require_positive("wall_stiffness_n_m", self.wall_stiffness_n_m, "N/m")
        require_in_range("restitution_coefficient", self.restitution_coefficient, 1e-6, 1.0)
        require_in_range("friction_coefficient", self.friction_coefficient, 0.0, 10.0)
        require_choice("mechanics integrator", self.integrator, MECHANICAL_INTEGRATORS)
        if not np.isfinite(self.background_damping_per_s) or self.background_damping_per_s < 0:
            raise ValueError(
                f"background_damping_per_s must be a non-negative finite rate in 1/s, "
                f"got {self.background_damping_per_s!r}"
            )


def damping_ratio(restitution_coefficient):
    """ζ = −ln e / √(π² + ln² e): the critical-damping ratio of a linear spring–dashpot
    whose collisions rebound with restitution e."""
    log_e = np.log(restitution_coefficient)
    return -log_e / np.sqrt(np.pi**2 + log_e**2)


def hertz_effective_modulus_pa(material):
    return material.youngs_modulus_pa / (2.0 * (1.0 - material.poisson_ratio**2))


def rayleigh_step_s(material, radii_m):
    """Δt_R = π R √(ρ / G) / (0.1631 ν + 0.8766) for the smallest particle (Li, Xu &
    Thornton, Powder Technol. 160, 2005)."""
    nu = material.poisson_ratio
    return float(
        np.pi * np.min(radii_m) * np.sqrt(material.density_kg_m3 / material.shear_modulus_pa)
        / (0.1631 * nu + 0.8766)
    )


def spring_step_s(masses_kg, stiffness_n_m):
    """√(m_min / k): the period scale of the stiffest, lightest linear contact."""
    return float(np.sqrt(np.min(masses_kg) / stiffness_n_m))


def critical_step_s(law, material, masses_kg, radii_m):
    """The largest mechanical step this scene's contact laws allow."""
    stiffest = max(law.wall_stiffness_n_m, law.normal_stiffness_n_m if law.normal_model == "hooke" else 0.0)
    bound = SPRING_STEP_SAFETY * spring_step_s(masses_kg, stiffest)
    if law.normal_model == "hertz":
        bound = min(bound, RAYLEIGH_STEP_SAFETY * rayleigh_step_s(material, radii_m))
    return bound


def contact_forces_n(positions_m, velocities_m_s, radii_m, masses_kg, pairs, law, material, step_s):
    """Net contact force on every particle, ``(N, d)`` in N, from the pairs that overlap."""
    forces = np.zeros_like(positions_m)
    if len(pairs) == 0:
        return forces
    i, j = pairs[:, 0], pairs[:, 1]
    separation = positions_m[j] - positions_m[i]
    distance = np.linalg.norm(separation, axis=1)
    overlap = radii_m[i] + radii_m[j] - distance
    touching = overlap > 0.0
    if not np.any(touching):
        return forces
    i, j, overlap, distance, separation = (i[touching], j[touching], overlap[touching], distance[touching],
                                           separation[touching])
    normal = separation / distance[:, None]  # from i towards j
    reduced_mass = masses_kg[i] * masses_kg[j] / (masses_kg[i] + masses_kg[j])

    if law.normal_model == "hooke":
        spring = law.normal_stiffness_n_m * overlap
        stiffness = np.full_like(overlap, law.normal_stiffness_n_m)
    else:
        effective_radius = radii_m[i] * radii_m[j] / (radii_m[i] + radii_m[j])
        modulus = hertz_effective_modulus_pa(material)
        spring = (4.0 / 3.0) * modulus * np.sqrt(effective_radius) * overlap**1.5
        stiffness = 2.0 * modulus * np.sqrt(effective_radius * overlap)  # dF/dδ
    dashpot = 2.0 * damping_ratio(law.restitution_coefficient) * np.sqrt(reduced_mass * stiffness)

    relative_velocity = velocities_m_s[i] - velocities_m_s[j]
    approach_speed = np.einsum("ed,ed->e", relative_velocity, normal)  # > 0 when closing
    # The dashpot may pull briefly while spheres separate (as LAMMPS' hooke without
    # limit_damping): that keeps the rebound at exactly the requested restitution.
    normal_magnitude = spring + dashpot * approach_speed
    force_on_i = -normal_magnitude[:, None] * normal

    if law.friction_coefficient > 0.0:
        tangential_velocity = relative_velocity - approach_speed[:, None] * normal
        slip_speed = np.linalg.norm(tangential_velocity, axis=1)
        # Coulomb's μ|F_n| (eq. 4), but never more than a share of what stops the slip within
        # one step: a plain sign function would chatter around zero slip.
        magnitude = np.minimum(law.friction_coefficient * np.abs(normal_magnitude),
                               SLIP_ARREST_SHARE * reduced_mass * slip_speed / step_s)
        direction = np.divide(tangential_velocity, slip_speed[:, None], out=np.zeros_like(tangential_velocity),
                              where=slip_speed[:, None] > 0)
        force_on_i -= magnitude[:, None] * direction

    np.add.at(forces, i, force_on_i)
    np.add.at(forces, j, -force_on_i)
    return forces


def wall_forces_n(positions_m, velocities_m_s, radii_m, masses_kg, box, law):
    """Force of the bounding planes (eq. 10): k_b·(r_i − δ_b) along the inward normal when
    a particle is closer to a plane than its radius, with a restitution dashpot."""
    forces = np.zeros_like(positions_m)
    zeta = damping_ratio(law.restitution_coefficient)
    for axis, sign, coordinate in box.planes():
        distance = sign * (positions_m[:, axis] - coordinate)
        penetration = radii_m - distance
        hit = penetration > 0.0
        if not np.any(hit):
            continue
        inward_speed = sign * velocities_m_s[hit, axis]
        dashpot = 2.0 * zeta * np.sqrt(masses_kg[hit] * law.wall_stiffness_n_m)
        push = np.maximum(law.wall_stiffness_n_m * penetration[hit] - dashpot * inward_speed, 0.0)
        forces[hit, axis] += sign * push
    return forces


def integrate_motion(particles, forces_n, step_s, integrator):
    """Advance velocities and positions in place by one step.

    ``semi_implicit_euler`` (default) updates the velocity first and moves with the new
    one: symplectic, so a spring contact keeps its energy. ``forward_euler`` is the
    paper's scheme (section 3.5), which moves with the old velocity and gains energy at
    every step of an undamped spring (restitution > 1).
    """
    acceleration = forces_n / particles.masses_kg[:, None]
    if integrator == "semi_implicit_euler":
        particles.velocities_m_s += step_s * acceleration
        particles.positions_m += step_s * particles.velocities_m_s
    else:
        particles.positions_m += step_s * particles.velocities_m_s
        particles.velocities_m_s += step_s * acceleration
