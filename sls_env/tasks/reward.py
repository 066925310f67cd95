"""The sintering reward and the damage cost, counted once per event and normalised per
episode so that a return does not depend on the control rate.

Per control step, for one episode with ``n`` targets, ``S`` steps and weights ``w``:

    reward = (w.sintered · newly sintered targets − w.degraded · newly degraded particles) / n
             − w.energy · (commanded power / max power) / S
    cost   = newly degraded particles / n

A target is sintered the first time it reaches 180 °C; a particle (any particle of the
bed, target or not) is degraded the first time it exceeds 300 °C. Both are tracked at
every integration substep, not only at control-step ends, so heat that overshoots
between two observations is charged (:mod:`sls_env.envs.tracking`). Summed over an
episode the cost is ``degraded_per_target`` and the return is

    w.sintered · (share of targets sintered) − w.degraded · degraded_per_target
    − w.energy · (mean power share),

the same for the same behaviour at any ``control_dt``. With the default weights a
degraded target nets −1 against 0 for one left unsintered: damage never pays. The cost
is kept apart from the reward as Safety-Gymnasium does, for constrained RL
(``info["cost"]``); the reward already charges it once, with weight ``degraded``.
"""

from dataclasses import dataclass, fields

from ..dem.validation import require_non_negative

SINTERING_WINDOW_C = (180.0, 300.0)
"""PA12's sintering window: sintering temperature 180 °C to liquidus 300 °C (paper Table 1, §4)."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the module docstring): ``sintered`` per target
    sintered, ``degraded`` per particle degraded (both per target of the episode), and
    ``energy`` on the episode's mean power share."""

    sintered: float = 1.0
    degraded: float = 2.0
    energy: float = 0.05

    def __post_init__(self):
        for spec in fields(self):
            require_non_negative(f"reward weight {spec.name}", getattr(self, spec.name))

    @classmethod
    def from_mapping(cls, weights):
        """Weights from a dict such as ``{"degraded": 5.0}``; the other terms keep their defaults."""
        if isinstance(weights, cls):
            return weights
        known = [spec.name for spec in fields(cls)]
        try:
            items = dict(weights)
        except (TypeError, ValueError):
            raise ValueError(f"reward_weights must be a mapping of term names to weights, got {weights!r}") from None
        for key in items:
            if key not in known:
                raise ValueError(f"reward_weights has unknown term {key!r}; known terms are {', '.join(known)}")
        return cls(**items)

    def as_tuple(self):
        return tuple(getattr(self, spec.name) for spec in fields(self))


REWARD_TERMS = tuple(spec.name for spec in fields(RewardWeights))
"""Names of the signed reward terms in ``info["reward_terms"]``, in weight order."""
