"""A controller that holds the laser at one constant power: the paper's experiment.

The paper runs every simulation at a fixed power (1.7, 0.9 and 0.6 W). Through the
public env API that is a constant action: the envs map an action a ∈ [−1, 1] to
P = max_power_w · (a + 1) / 2, whose inverse is :func:`sls_env.envs.base.power_to_action`.

It lives with the envs rather than with the agents because ``sls-reproduce`` runs the
paper's experiment with it, and the env package does not depend on the agents.
"""

import numpy as np

from .base import power_to_action


class FixedPowerAgent:
    """Answers every observation with the action that sets ``power_w`` watts.

    ``power_w`` is one power, or one per batch member (a whole sweep of constant powers
    in one batched episode). ``max_power_w`` must be the env's own
    (``env.unwrapped.max_power_w``); use :meth:`from_env` to read it from the env.
    """

    learned = False
    privileged = False

    def __init__(self, power_w, max_power_w):
        max_power_w = float(max_power_w)
        if not np.isfinite(max_power_w) or max_power_w <= 0.0:
            raise ValueError(f"max_power_w must be a positive number of W, got {max_power_w!r}")
        powers = np.asarray(power_w, dtype=float)
        # written so that NaN fails the check too
        if not np.all((powers >= 0.0) & (powers <= max_power_w)):
            raise ValueError(f"power_w must lie in [0, {max_power_w:g}] W (0 ≤ power_w ≤ max_power_w), got {power_w!r}")
        self.power_w = float(powers) if powers.ndim == 0 else powers.copy()
        self.max_power_w = max_power_w
        self._action = power_to_action(powers, max_power_w).astype(np.float32).reshape(-1, 1)

    @classmethod
    def from_env(cls, env, power_w):
        """The agent for ``env`` (wrapped or not) at ``power_w`` watts."""
        return cls(power_w, env.unwrapped.max_power_w)

    @property
    def action(self):
        """The constant action, float32 of shape (1,) (a copy; one power only)."""
        return self._action[0].copy()

    def reset(self, num_envs=1):
        """Nothing to forget: a fixed power has no state."""

    def act(self, observation=None):
        """The same action whatever is observed: a fixed power ignores feedback.

        A batch of observations ``(B, obs_dim)`` gets a batch of actions ``(B, 1)``: one
        power repeated, or each member's own."""
        if observation is not None and np.ndim(observation) == 2:
            if len(self._action) == 1:
                return np.tile(self._action, (len(observation), 1))
            if len(observation) != len(self._action):
                raise ValueError(f"this agent holds {len(self._action)} powers, one per env; "
                                 f"got {len(observation)} observations")
            return self._action.copy()
        return self._action[0].copy()

    def __repr__(self):
        return f"FixedPowerAgent(power_w={self.power_w!r}, max_power_w={self.max_power_w:g})"
