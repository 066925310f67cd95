"""A scene: what is simulated, declared as data (bed, material, laser, boundaries, effects)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .absorption import DepthAbsorption
from .absorption import check_scene as check_depth_absorption
from .conductance import ContactConductance
from .consolidation import Consolidation
from .constants import STANDARD_GRAVITY_M_S2
from .contacts import SEARCH_METHODS
from .domain import Box
from .effects import is_static, validate_effects
from .gas_gap import GasGap
from .heat import ThermalSurroundings
from .laser import Laser
from .latent_heat import LatentHeat
from .material import Material
from .mechanics import ContactMechanics
from .particles import Particles
from .validation import require_choice, require_positive_array


@dataclass(frozen=True)
class Scene:
    """Everything a :class:`~sls_env.dem.simulator.Simulator` needs, and nothing it computes.

    ``initial_temperature_k`` is a scalar or one value per particle. ``gravity_m_s2``
    defaults to −g along the last axis (z in 3D; y in a 2D bed seen from the side).
    ``latent_heat`` describes the material's melting; the ``latent_heat`` effect needs it.
    ``depth_absorption`` holds the parameters of the effect of that name (needed when
    the effects name it, unused otherwise).
    """

    particles: Particles
    box: Box
    material: Material
    surroundings: ThermalSurroundings
    initial_temperature_k: float | np.ndarray
    effects: tuple[str, ...]
    laser: Laser | None = None
    conductance: ContactConductance = field(default_factory=ContactConductance)
    mechanics: ContactMechanics = field(default_factory=ContactMechanics)
    contact_search: str = "neighbour"
    max_contacts_per_particle: int | None = None
    gravity_m_s2: tuple[float, ...] | None = None
    name: str = "scene"
    latent_heat: LatentHeat | None = None
    gas_gap: GasGap | None = None
    consolidation: Consolidation | None = None
    depth_absorption: DepthAbsorption | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "effects", validate_effects(self.effects))
        if not isinstance(self.particles, Particles):
            raise ValueError(f"particles must be a Particles record, got {type(self.particles).__name__}")
        if not isinstance(self.material, Material):
            raise ValueError(f"material must be a Material record, got {type(self.material).__name__}")
        if self.box.dimension != self.particles.dimension:
            raise ValueError(
                f"box is {self.box.dimension}D but particle positions are {self.particles.dimension}D"
            )
        require_choice("contact_search", self.contact_search, SEARCH_METHODS)
        if self.max_contacts_per_particle is not None and (
            int(self.max_contacts_per_particle) != self.max_contacts_per_particle
            or self.max_contacts_per_particle < 1
        ):
            raise ValueError(
                f"max_contacts_per_particle must be a positive integer or None, got {self.max_contacts_per_particle!r}"
            )
        require_positive_array("initial_temperature_k", np.atleast_1d(self.initial_temperature_k), "K")
        if "laser" in self.effects:
            if self.laser is None:
                raise ValueError("effects name 'laser' but the scene has no laser; pass laser=Laser(...)")
            if not self.box.contains(self.laser.center_m):
                raise ValueError(
                    f"laser center_m {tuple(self.laser.center_m)!r} lies outside the bed "
                    f"{tuple(self.box.lower_m[:2])!r}–{tuple(self.box.upper_m[:2])!r} m"
                )
        if self.latent_heat is not None and not isinstance(self.latent_heat, LatentHeat):
            raise ValueError(f"latent_heat must be a LatentHeat record or None, got {type(self.latent_heat).__name__}")
        if "latent_heat" in self.effects and self.latent_heat is None:
            raise ValueError(
                "effects name 'latent_heat' but the scene has no latent_heat; pass "
                "latent_heat=LatentHeat(...) (PA12_MELTING for PA2200 powder)"
            )
        _require_record(self, "gas_conduction", "gas_gap", GasGap)
        _require_record(self, "consolidation", "consolidation", Consolidation)
        geometric = "conduction" in self.effects and self.conductance.model == "geometric"
        if "consolidation" in self.effects and not geometric:
            raise ValueError(
                "effects name 'consolidation', which grows the contact radius of the 'geometric' conductance "
                f"model: it needs 'conduction' in effects and conductance=ContactConductance('geometric'); got "
                f"effects {self.effects!r} and conductance model {self.conductance.model!r}"
            )
        if "depth_absorption" in self.effects:
            check_depth_absorption(self)
        if self.gravity_m_s2 is None:
            gravity = np.zeros(self.box.dimension)
            gravity[-1] = -STANDARD_GRAVITY_M_S2
            object.__setattr__(self, "gravity_m_s2", tuple(gravity))

    @property
    def is_static(self) -> bool:
        """Whether no mechanical effect moves the bed."""
        return is_static(self.effects)

    def with_effects(self, *effects: str) -> Scene:
        """The same scene calling for other effects."""
        return replace(self, effects=tuple(effects))


def _require_record(scene: Scene, effect: str, field_name: str, kind: type) -> None:
    """The parameters of ``effect`` are a ``kind`` record in ``field_name``, present when
    the effect is named; the effect runs on static beds only."""
    value = getattr(scene, field_name)
    if value is not None and not isinstance(value, kind):
        raise ValueError(f"{field_name} must be a {kind.__name__} record or None, got {type(value).__name__}")
    if effect not in scene.effects:
        return
    if value is None:
        raise ValueError(f"effects name {effect!r} but the scene has no {field_name}; "
                         f"pass {field_name}={kind.__name__}(...)")
    if not is_static(scene.effects):
        raise ValueError(f"effects name {effect!r}, which needs a static bed (no mechanical effect); "
                         f"got {scene.effects!r}")
