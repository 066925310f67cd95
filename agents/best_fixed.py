"""The best constant power for a task: a sweep on validation seeds, all powers at once."""

import numpy as np

from .fixed_power import FixedPowerAgent
from .rollouts import make_batch_env, run_episodes
from .seeds import VALIDATION_SEED_BASE

SWEEP_POINTS = 41
"""Powers tried, evenly spaced from 0 to the env's max_power_w."""


def sweep_constant_powers(env_id, seeds_per_power=4, points=SWEEP_POINTS, env_kwargs=None):
    """Mean return of each constant power, ``(powers_w, mean_returns)``, on validation seeds."""
    env_kwargs = env_kwargs or {}
    max_power_w = make_batch_env(env_id, 1, **env_kwargs).max_power_w
    powers = np.linspace(0.0, max_power_w, points)
    agent = FixedPowerAgent(np.repeat(powers, seeds_per_power), max_power_w)
    seeds = [VALIDATION_SEED_BASE + i for i in range(seeds_per_power)] * points
    records = run_episodes(agent, env_id, seeds, env_kwargs=env_kwargs)
    return powers, records.returns.reshape(points, seeds_per_power).mean(axis=1)


def best_fixed_power_agent(env_id, env_kwargs=None):
    """The :class:`FixedPowerAgent` at the power with the best mean validation return."""
    powers, returns = sweep_constant_powers(env_id, env_kwargs=env_kwargs)
    return FixedPowerAgent(float(powers[int(np.argmax(returns))]), powers[-1])
