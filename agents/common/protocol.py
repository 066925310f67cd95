"""The interface every agent of this package follows, baseline or learned."""

from typing import Protocol

import numpy as np


class Agent(Protocol):
    """A controller acting on a batch of envs at once.

    ``act`` takes the observations ``(B, D)`` of the batch and returns the actions
    ``(B, 1)`` in [−1, 1] (``sls_env.envs.base.power_to_action`` maps a power to one);
    ``reset(num_envs)`` starts the episodes of a batch of ``num_envs``. ``learned`` and
    ``privileged`` say what the agent is (a trained policy; one that reads the
    simulator's true state and parameters), ``name`` what tables call it.
    """

    name: str
    learned: bool
    privileged: bool

    def reset(self, num_envs: int = 1) -> None: ...

    def act(self, observations: np.ndarray) -> np.ndarray: ...
