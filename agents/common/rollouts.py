"""Run an agent on a batch of seeded episodes and collect what a user wants to compare.

One natively batched env holds all evaluation episodes, so an evaluation over 20 seeds
costs about as much as one episode. An agent is anything with ``reset(num_envs)`` and
``act(observations) -> actions`` on ``(B, obs_dim)`` arrays
(:class:`sls_agents.common.protocol.Agent`). Episodes may end at
different steps (a randomised scan path has its own length): each member's first
episode is recorded, and its traces are NaN after it ended.
"""

from collections.abc import Iterable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import sls_env  # noqa: F401  (registers the env ids)
from sls_env.dem.bed_bank import bed_of_episode

from .protocol import Agent

SEVERITY_KEYS = ("severity_k_s", "peak_excess_k", "power_swing_w")
"""The episode summary's severity and smoothness entries that the records keep."""

TRACE_KEYS = ("time_s", "laser_power_w", "center_temperature_c", "max_temperature_c", "window_fraction", "cost")


@dataclass
class EpisodeRecords:
    """Per-episode results ``(E,)`` and per-step traces ``(E, T)`` of one agent (NaN
    after an episode's end); ``params`` holds each episode's draws.
    ``decomposed_per_target`` is damage by PA12's decomposition kinetics beside
    ``degraded_per_target``'s window edge (particles anywhere whose conversion passed
    :data:`sls_env.dem.decomposition.DECOMPOSED_CONVERSION`, per target), and
    ``max_target_conversion`` the largest conversion among the targets; both NaN where
    not measured. ``severity_k_s`` is the bed's degree-seconds above the window's upper
    edge (K·s), ``peak_excess_k`` the hottest peak's excess over it (K) and
    ``power_swing_w`` the mean |ΔP| between consecutive control steps (W), each episode's
    (:meth:`sls_env.envs.core.EpisodeBatch.severity_summary`); NaN where not measured."""

    seeds: np.ndarray
    returns: np.ndarray
    costs: np.ndarray
    steps: np.ndarray
    window_fraction: np.ndarray
    sintered_without_degradation: np.ndarray
    degraded_per_target: np.ndarray
    peak_temperature_c: np.ndarray
    energy_j: np.ndarray
    time_s: np.ndarray
    power_w: np.ndarray
    center_temperature_c: np.ndarray
    max_temperature_c: np.ndarray
    params: dict
    decomposed_per_target: np.ndarray | None = None
    max_target_conversion: np.ndarray | None = None
    severity_k_s: np.ndarray | None = None
    peak_excess_k: np.ndarray | None = None
    power_swing_w: np.ndarray | None = None

    def __post_init__(self):
        for name in ("decomposed_per_target", "max_target_conversion", *SEVERITY_KEYS):
            if getattr(self, name) is None:
                setattr(self, name, np.full(len(self.seeds), np.nan))

    SUMMARY_METRICS = ("sintered_without_degradation", "degraded_per_target", "decomposed_per_target",
                       "max_target_conversion", "energy_j", "returns", "window_fraction", "peak_temperature_c")

    def summary(self):
        """Mean and standard error of each per-episode metric."""
        def mean_se(values):
            error = float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
            return float(np.mean(values)), error

        return {name: mean_se(getattr(self, name)) for name in self.SUMMARY_METRICS}


def sintering_window_c(env_id):
    """The window of ``env_id``'s task, ``(low, high)`` °C, read from its registered class
    without building the env (180–300 °C; 198–300 °C on LayerScan)."""
    from gymnasium.envs.registration import load_env_creator

    entry_point = gym.spec(env_id).entry_point
    env_class = load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
    return tuple(float(value) for value in env_class.task_class.sintering_window_c)


def make_batch_env(env_id, num_envs, **env_kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs)


def run_episodes(agent: Agent, env_id: str, seeds: Iterable[int], env_kwargs: dict | None = None,
                 env: gym.vector.VectorEnv | None = None) -> EpisodeRecords:
    """One episode per seed, all in one batched env; returns :class:`EpisodeRecords`."""
    seeds = np.array([int(seed) for seed in seeds])
    count = len(seeds)
    env = env or make_batch_env(env_id, count, **(env_kwargs or {}))
    observations, reset_info = env.reset(seed=[int(seed) for seed in seeds])
    agent.reset(count)
    params = {name: np.asarray(values, dtype=float).copy() for name, values in reset_info["params"].items()}
    running = np.ones(count, dtype=bool)
    returns, costs, steps = np.zeros(count), np.zeros(count), np.zeros(count, dtype=np.int64)
    final = {key: np.zeros(count)
             for key in ("sintered_without_degradation", "degraded_per_target", "energy_delivered_j",
                         "decomposed_per_target", "max_target_conversion", *SEVERITY_KEYS)}
    traces = {key: [] for key in TRACE_KEYS}
    while running.any():
        actions = np.asarray(agent.act(observations), dtype=np.float32).reshape(count, -1)
        observations, rewards, terminated, truncated, info = env.step(actions)
        ended = (terminated | truncated) & running
        # an ended member's step is in final_info (its info row is already the next episode's)
        step_info = {key: np.where(ended, info["final_info"][key], info[key]) if ended.any() else info[key]
                     for key in TRACE_KEYS}
        for key in TRACE_KEYS:
            traces[key].append(np.where(running, np.asarray(step_info[key], dtype=float), np.nan))
        returns += np.where(running, rewards, 0.0)
        costs += np.where(running, step_info["cost"], 0.0)
        steps += running
        for key in final:
            if ended.any():
                final[key][ended] = np.asarray(info["final_info"][key], dtype=float)[ended]
        running &= ~ended
    stacked = {key: np.stack(values, axis=1) for key, values in traces.items()}
    return EpisodeRecords(
        seeds=seeds,
        returns=returns,
        costs=costs,
        steps=steps,
        window_fraction=np.nanmean(stacked["window_fraction"], axis=1),
        sintered_without_degradation=final["sintered_without_degradation"],
        degraded_per_target=final["degraded_per_target"],
        peak_temperature_c=np.nanmax(stacked["max_temperature_c"], axis=1),
        energy_j=final["energy_delivered_j"],
        time_s=stacked["time_s"],
        power_w=stacked["laser_power_w"],
        center_temperature_c=stacked["center_temperature_c"],
        max_temperature_c=stacked["max_temperature_c"],
        params=params,
        decomposed_per_target=final["decomposed_per_target"],
        max_target_conversion=final["max_target_conversion"],
        **{key: final[key] for key in SEVERITY_KEYS},
    )


def seed_groups(seeds, beds=()):
    """``[(bed, indices into seeds)]``: which of ``seeds`` each bed plays, each seed the
    bed it picks (:func:`~sls_env.dem.bed_bank.bed_of_episode`), leaving out a bed no seed
    picks; ``[(None, all)]`` without beds."""
    if not beds:
        return [(None, list(range(len(seeds))))]
    picks = [bed_of_episode(seed, len(beds)) for seed in seeds]
    groups = [(bed, [index for index, pick in enumerate(picks) if pick == which]) for which, bed in enumerate(beds)]
    return [(bed, indices) for bed, indices in groups if indices]
