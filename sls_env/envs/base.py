"""Gymnasium shells around :class:`~sls_env.envs.core.EpisodeBatch`: a single env and a
natively batched vector env that share every line of episode logic."""

import math

import numpy as np
import gymnasium as gym
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..tasks import randomization
from ..tasks.observation import observation_bounds
from .core import DEFAULT_FIDELITY, EpisodeBatch
from .physics import EpisodePhysics

RENDER_MODES = ("rgb_array",)


def action_to_power_w(action, max_power_w, batch_size):
    """P = max_power_w · (a + 1) / 2 with a clipped to [−1, 1]; a NaN or infinite action
    is refused before anything changes."""
    if batch_size == 1 and isinstance(action, np.ndarray) and action.size == 1:
        value = float(action.flat[0])  # the single env's path: plain floats are cheaper
        if not math.isfinite(value):
            raise ValueError(f"action must be finite (a value in [-1, 1]), got {action!r}")
        return np.array([max_power_w * (min(max(value, -1.0), 1.0) + 1.0) / 2.0])
    array = np.asarray(action, dtype=np.float64)
    if array.size != batch_size:
        raise ValueError(f"action must hold {batch_size} value(s), one per env, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite (a value in [-1, 1]), got {action!r}")
    clipped = np.minimum(np.maximum(array.reshape(batch_size), -1.0), 1.0)  # np.clip's wrapper costs more
    clipped += 1.0
    clipped *= max_power_w / 2.0
    return clipped


def power_to_action(power_w, max_power_w):
    """The action that commands ``power_w`` W (scalar or array): the inverse of
    :func:`action_to_power_w`, a = 2·P / max_power_w − 1."""
    return 2.0 * np.asarray(power_w, dtype=float) / float(max_power_w) - 1.0


def _check_render_mode(render_mode):
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")


def _build_batch(env, batch_size, render_mode, **keywords):
    """Validate the shared keywords and set the task, render mode and metadata on ``env``."""
    _check_render_mode(render_mode)
    env.task = env.task_class()
    env.render_mode = render_mode
    batch = EpisodeBatch(env.task, batch_size, **keywords)
    env.metadata = {**type(env).metadata, "render_fps": batch.render_fps}
    return batch


def _single_observation_space(task):
    low, high = observation_bounds(task)
    return spaces.Box(low, high, dtype=np.float32)


class _BatchBacked:
    """What both shells read from their :class:`EpisodeBatch`."""

    @property
    def max_power_w(self):
        return self._batch.max_power_w

    @property
    def control_dt(self):
        return self._batch.control_dt

    @property
    def physics(self):
        """A read-only view of the bed, the temperatures and the episodes' draws
        (:class:`~sls_env.envs.physics.EpisodePhysics`)."""
        return EpisodePhysics(self._batch)

    def _frame(self, member):
        if self._renderer is None:
            from .rendering import BedRenderer

            box = self._batch.simulator.scene.box
            self._renderer = BedRenderer(
                self._batch.positions_m, self._batch.simulator.particles.radii_m,
                ((box.lower_m[0], box.upper_m[0]), (box.lower_m[1], box.upper_m[1])),
            )
        return self._renderer.render(self._batch.temperature_c[member], self._batch.beam_centers()[member], self.task.beam_radius_m)


class SinterEnv(_BatchBacked, gym.Env):
    """One episode at a time; the public keywords are documented on each task's class."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 1000}
    task_class = None

    def __init__(self, max_power_w=None, control_dt=None, episode_time=None, preheat_c=None,
                 render_mode=None, reward_weights=None, integration_step_s=None, max_episode_steps=None,
                 fidelity=DEFAULT_FIDELITY, difficulty=randomization.DEFAULT_DIFFICULTY, split="train",
                 randomize=None):
        self._batch = _build_batch(
            self, 1, render_mode, max_power_w=max_power_w, control_dt=control_dt, episode_time=episode_time,
            preheat_c=preheat_c, integration_step_s=integration_step_s, reward_weights=reward_weights,
            max_episode_steps=max_episode_steps, fidelity=fidelity, difficulty=difficulty, split=split,
            randomize=randomize,
        )
        self.observation_space = _single_observation_space(self.task)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._renderer = None
        self._needs_reset = True

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        observation = self._batch.reset(np.ones(1, dtype=bool), [self.np_random])[0]
        self._needs_reset = False
        info = self._batch.member_info(0, with_terms=False)
        info["params"] = self._batch.member_params(0)
        return observation, info

    def step(self, action):
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        power = action_to_power_w(action, self._batch.max_power_w, 1)
        reward, _, terminated, truncated = self._batch.step(power)
        observation = self._batch.observation(0)
        info = self._batch.member_info(0)
        if terminated[0] or truncated[0]:
            info.update({key: float(value[0]) for key, value in self._batch.episode_summary().items()})
            info["params"] = self._batch.member_params(0)
            self._needs_reset = True
        return observation, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._frame(0)

    def close(self):
        self._renderer = None


class SinterVectorEnv(_BatchBacked, VectorEnv):
    """``num_envs`` episodes stepped as array operations on one shared bed.

    Autoreset is ``SAME_STEP``: when an episode is truncated the returned observation is
    already the first of the next episode; the last one is in ``info["final_obs"]`` and
    the last info, episode summary included, in ``info["final_info"]`` (masks
    ``info["_final_obs"]``, ``info["_final_info"]``).
    """

    metadata = {"render_modes": list(RENDER_MODES), "autoreset_mode": AutoresetMode.SAME_STEP, "render_fps": 1000}
    task_class = None

    def __init__(self, num_envs=1, max_power_w=None, control_dt=None, episode_time=None, preheat_c=None,
                 render_mode=None, reward_weights=None, integration_step_s=None, max_episode_steps=None,
                 fidelity=DEFAULT_FIDELITY, difficulty=randomization.DEFAULT_DIFFICULTY, split="train",
                 randomize=None):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self._batch = _build_batch(
            self, self.num_envs, render_mode, max_power_w=max_power_w, control_dt=control_dt,
            episode_time=episode_time, preheat_c=preheat_c, integration_step_s=integration_step_s,
            reward_weights=reward_weights, max_episode_steps=max_episode_steps, fidelity=fidelity,
            difficulty=difficulty, split=split, randomize=randomize,
        )
        self.single_observation_space = _single_observation_space(self.task)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._generators = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._renderer = None
        self._needs_reset = True

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}")
            self._generators = [seeding.np_random(s)[0] for s in seeds]
        observation = self._batch.reset(np.ones(self.num_envs, dtype=bool), self._generators)
        self._needs_reset = False
        info = self._batch.info({})
        info["params"] = {name: values.copy() for name, values in self._batch.params.items()}
        return observation, info

    def step(self, actions):
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        power = action_to_power_w(actions, self._batch.max_power_w, self.num_envs)
        reward, _, terminated, truncated = self._batch.step(power)
        observation = self._batch.observation()
        info = self._batch.info(self._batch.reward_terms())
        ended = terminated | truncated
        if ended.any():
            final_info = {**info, **self._batch.episode_summary(),
                          "params": {name: values.copy() for name, values in self._batch.params.items()}}
            info["final_obs"] = np.where(ended[:, None], observation, 0.0).astype(np.float32)
            info["_final_obs"] = ended.copy()
            info["final_info"] = final_info
            info["_final_info"] = ended.copy()
            fresh = self._batch.reset(ended, self._generators)
            observation = np.where(ended[:, None], fresh, observation)
        return observation, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._frame(member) for member in range(self.num_envs))


    def close_extras(self, **kwargs):
        self._renderer = None
