"""The sintering reward: bounded per step, built from named terms with keyword weights."""

from dataclasses import dataclass, fields

from ..dem.validation import require_non_negative

SINTERING_WINDOW_C = (180.0, 300.0)
"""PA12's sintering window: sintering temperature 180 °C to liquidus 300 °C (paper Table 1, §4)."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (each term lies in [0, 1]):

    r = window · (share of active targets inside 180–300 °C)
      − overheat · (share of active targets above 300 °C)
      − unsintered · (share of targets still below 180 °C)
      − energy · (applied power / max power)
    """

    window: float = 1.0
    overheat: float = 2.0
    unsintered: float = 0.5
    energy: float = 0.05

    def __post_init__(self):
        for spec in fields(self):
            require_non_negative(f"reward weight {spec.name}", getattr(self, spec.name))

    @classmethod
    def from_mapping(cls, weights):
        """Weights from a dict such as ``{"overheat": 5.0}``; the other terms keep their defaults."""
        known = [spec.name for spec in fields(cls)]
        try:
            items = dict(weights)
        except (TypeError, ValueError):
            raise ValueError(f"reward_weights must be a mapping of term names to weights, got {weights!r}") from None
        for key in items:
            if key not in known:
                raise ValueError(f"reward_weights has unknown term {key!r}; known terms are {', '.join(known)}")
        return cls(**items)

    @property
    def bounds(self):
        return -(self.overheat + self.unsintered + self.energy), self.window
