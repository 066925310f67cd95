"""The named physical effects a scene may call for.

A scene lists effects by name; the simulator assembles and evaluates only those. Heat
effects add to a particle's heat rate, mechanical ones to its force. A scene with no
mechanical effect is a static bed: its contact graph and conduction operator are built
once and no force is ever computed.
"""

HEAT_EFFECTS = {
    "conduction": "particle–particle conduction through contacts (eqs. 7, 9)",
    "wall_conduction": "conduction to the bounding planes (eq. 11)",
    "convection": "convection from the upper surface to the chamber (eq. 12, first term)",
    "radiation": "radiation from the upper surface to the chamber (eq. 12, second term)",
    "laser": "absorbed laser power on the beam's footprint (eq. 13)",
    "latent_heat": "latent heat of melting over the DSC peak, an enthalpy correction after each advance",
    "gas_conduction": "conduction through the gas gap between neighbouring particles, in parallel with the contacts",
    "consolidation": "consolidation of molten powder (Childs–Tontowi density rate or Frenkel neck growth), "
                     "whose necks raise the contact conductance",
    "depth_absorption": "the laser absorbed through the bed's depth (Beer–Lambert along vertical rays), "
                        "not on its surface",
}

MECHANICAL_EFFECTS = {
    "contact_forces": "normal (Hooke eq. 1 or Hertz eq. 3), damping and Coulomb friction (eq. 4) at contacts",
    "wall_forces": "normal force of the bounding planes (eq. 10)",
    "gravity": "weight m·g (eq. 6)",
}

KNOWN_EFFECTS = {**HEAT_EFFECTS, **MECHANICAL_EFFECTS}

STATIC_BED_EFFECTS = ("conduction", "wall_conduction", "convection", "radiation", "laser")
"""The paper's physics for a bed that does not move."""


def validate_effects(effects):
    """Effect names in canonical order, or a ValueError listing the known ones."""
    if isinstance(effects, str):
        raise ValueError(f"effects must be a sequence of effect names, got the string {effects!r}")
    names = list(effects)
    unknown = [name for name in names if name not in KNOWN_EFFECTS]
    if unknown:
        known = ", ".join(KNOWN_EFFECTS)
        raise ValueError(f"unknown effect {unknown[0]!r} in effects; known effects are: {known}")
    return tuple(name for name in KNOWN_EFFECTS if name in names)


def is_static(effects):
    return not any(name in MECHANICAL_EFFECTS for name in effects)
