"""Gymnasium shells around :class:`~sls_env.envs.core.EpisodeBatch`: a single env and a
natively batched vector env that share every line of episode logic."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..tasks import randomization
from ..tasks.observation import observation_bounds
from ..tasks.protocol import Task
from ..tasks.reward import RewardWeights
from .core import EpisodeBatch, report_info
from .physics import EpisodePhysics
from .settings import DEFAULT_FIDELITY, EpisodeSettings, require_count
from .tracking import MAX_TEMPERATURE_ROW, POWER_ROW, REWARD_ROW, TERMINATED_ROW, TRUNCATED_ROW
from .validity import RangeWatch

Observation = np.ndarray
"""An observation: float32, ``(D,)`` for a single env and ``(num_envs, D)`` for a vector env."""

RENDER_MODES = ("human", "rgb_array")

RENDER_FPS = 20
"""Frames per second of a recording or a "human" window. One frame is one control step,
so a video plays in slow motion (× control_dt · RENDER_FPS: ×0.02 at 1 ms steps); every
frame says so, and shows the episode's time."""


def _describe(value):
    return f"{value!r} ({type(value).__name__}{f', dtype {value.dtype}' if isinstance(value, np.ndarray) else ''})"


def _seed_value(seed):
    """``seed`` as a Python int when it is a non-negative integer (numpy's included), else None.
    A bool is refused although Python counts it an int: ``seed=True`` is a slip, not seed 1."""
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)) and seed >= 0:
        return int(seed)
    return None


def check_seed(seed: Any) -> int | None:
    """A single env's reset seed: None (draw on from the env's generator) or a
    non-negative int. Anything else raises ValueError before anything changes."""
    if seed is None:
        return None
    value = _seed_value(seed)
    if value is None:
        raise ValueError(f"seed must be None or a non-negative int, got {_describe(seed)}")
    return value


def check_seeds(seed: Any, num_envs: int) -> list[int | None] | None:
    """A vector env's reset seeds, one per env: None (every env draws on), a non-negative
    int ``s`` (the envs get s, s + 1, …) or a list or tuple of ``num_envs`` entries, each
    None or a non-negative int. Anything else raises ValueError before anything changes."""
    if seed is None:
        return None
    allowed = f"None, a non-negative int or a list of {num_envs} entries each None or a non-negative int"
    value = _seed_value(seed)
    if value is not None:
        return [value + member for member in range(num_envs)]
    if not isinstance(seed, (list, tuple)):
        raise ValueError(f"seed must be {allowed}, got {_describe(seed)}")
    if len(seed) != num_envs:
        raise ValueError(f"seed must be {allowed}, got a {type(seed).__name__} of {len(seed)}: {seed!r}")
    seeds = [None if entry is None else _seed_value(entry) for entry in seed]
    bad = [entry for entry, value in zip(seed, seeds, strict=True) if entry is not None and value is None]
    if bad:
        raise ValueError(f"seed must be {allowed}, got {seed!r}, whose {_describe(bad[0])} is neither")
    return seeds


def check_reset_mask(options: Mapping[str, Any] | None, num_envs: int) -> np.ndarray | None:
    """A vector env's ``options["reset_mask"]`` (a copy), or None where the options hold
    none: a numpy bool array of shape ``(num_envs,)`` that masks at least one env.
    Anything else raises ValueError before anything changes."""
    if not options or "reset_mask" not in options:
        return None
    mask = options["reset_mask"]
    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (num_envs,):
        raise ValueError(f"options['reset_mask'] must be a numpy bool array of shape ({num_envs},), "
                         f"got {_describe(mask)}")
    if not mask.any():
        raise ValueError(f"options['reset_mask'] must mask at least one env, got {mask!r}")
    return mask.copy()


def ended_refusal(ended: np.ndarray) -> str:
    """Why a DISABLED-autoreset vector env whose envs ``ended`` (a mask) cannot step."""
    return (f"the episodes of envs {np.flatnonzero(ended).tolist()} have ended and autoreset_mode is "
            f"DISABLED: call reset(options={{'reset_mask': mask}}) for them first")


def single_action_to_power_w(action: np.ndarray, max_power_w: float) -> np.ndarray:
    """P = max_power_w · (a + 1) / 2 with a clipped to [−1, 1], for a single env's action:
    a floating-point array of shape (1,). Anything else, and a NaN or infinite action,
    is refused before anything changes."""
    if isinstance(action, np.ndarray) and action.shape == (1,) and action.dtype.kind == "f":
        value = float(action[0])  # the env's path: plain floats are cheaper than array maths
        if not math.isfinite(value):
            raise ValueError(f"action must be finite (a value in [-1, 1]), got {action!r}")
        return np.array([max_power_w * (min(max(value, -1.0), 1.0) + 1.0) / 2.0])
    array = _as_array(action)
    _require_float_actions(array, action, "(1,)")
    raise ValueError(f"action must be a float array of shape (1,), got shape {array.shape}: {_describe(action)}")


def batch_action_to_power_w(actions: np.ndarray, max_power_w: float, num_envs: int) -> np.ndarray:
    """:func:`single_action_to_power_w` for ``num_envs`` envs: a floating-point array of
    shape ``(num_envs, 1)`` or ``(num_envs,)``, one action per env."""
    array = _as_array(actions)
    shapes = f"({num_envs}, 1) or ({num_envs},)"
    _require_float_actions(array, actions, shapes)
    if array.shape != (num_envs, 1) and array.shape != (num_envs,):
        raise ValueError(f"actions must be a float array of shape {shapes}, one per env, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite (a value in [-1, 1]), got {actions!r}")
    power = array.reshape(num_envs).astype(np.float64)  # a copy, turned into watts in place
    np.maximum(power, -1.0, out=power)  # np.clip's wrapper costs more
    np.minimum(power, 1.0, out=power)
    power += 1.0
    power *= max_power_w / 2.0
    return power


def _as_array(value):
    try:
        return np.asarray(value)
    except (TypeError, ValueError):  # ragged nestings
        return np.asarray(None, dtype=object)


def _require_float_actions(array, given, shapes):
    # an integer, a bool or a string would be taken at face value: a uint8 255 or a True
    # as full power, "0.5" as whatever float() makes of it
    if array.dtype.kind != "f":
        raise ValueError(f"action must be a floating-point array (float16, float32 or float64) of shape {shapes}, "
                         f"got {_describe(given)}; integers, bools, strings and complex numbers are refused")


def power_to_action(power_w: SupportsFloat | np.ndarray, max_power_w: float) -> np.ndarray:
    """The action that commands ``power_w`` W (scalar or array): the inverse of
    :func:`single_action_to_power_w`, a = 2·P / max_power_w − 1."""
    return 2.0 * np.asarray(power_w, dtype=float) / float(max_power_w) - 1.0


def _check_render_mode(render_mode):
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")


def _autoreset_mode(mode):
    if isinstance(mode, AutoresetMode):
        return mode
    values = [member.value for member in AutoresetMode]
    if isinstance(mode, str) and mode in values:
        return AutoresetMode(mode)
    raise ValueError(f"autoreset_mode must be a gymnasium.vector.AutoresetMode or one of {values}, got {mode!r}")


def _build_batch(env, batch_size, render_mode, **keywords):
    """Validate the shared keywords and set the task, render mode and metadata on ``env``."""
    _check_render_mode(render_mode)
    env.task = env.task_class(**env.task_keywords)
    env.render_mode = render_mode
    batch = EpisodeBatch(EpisodeSettings.from_keywords(env.task, **keywords), batch_size)
    env.metadata = dict(type(env).metadata)
    return batch


def single_observation_space(task: Task) -> spaces.Box:
    """One env's observation space: every entry of :mod:`~sls_env.tasks.observation`
    between its bounds, float32."""
    low, high = observation_bounds(task)
    return spaces.Box(low, high, dtype=np.float32)


def single_action_space() -> spaces.Box:
    """One env's action space: a share of the power range in [−1, 1], float32 ``(1,)``."""
    return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def _tile(frames, columns):
    """Frames of one shape in a grid, row by row, the empty cells black."""
    rows = -(-len(frames) // columns)
    height, width, depth = frames[0].shape
    grid = np.zeros((rows * height, columns * width, depth), dtype=frames[0].dtype)
    for index, frame in enumerate(frames):
        row, column = divmod(index, columns)
        grid[row * height:(row + 1) * height, column * width:(column + 1) * width] = frame
    return grid


class _BatchBacked:
    """What both shells read from their :class:`EpisodeBatch`."""

    @property
    def max_power_w(self) -> float:
        """The commanded power at the action 1, W."""
        return self._batch.max_power_w

    @property
    def control_dt(self) -> float:
        """Physical time per step, s."""
        return self._batch.control_dt

    @property
    def physics(self) -> EpisodePhysics:
        """A read-only view of the bed, the temperatures and the episodes' draws
        (:class:`~sls_env.envs.physics.EpisodePhysics`)."""
        return EpisodePhysics(self._batch)

    @property
    def spec(self) -> EnvSpec | None:
        """The spec that ``gym.make`` or ``gym.make_vec`` gave, with ``max_episode_steps``
        the most steps an episode of this env takes (the env's own clock)."""
        spec = self.__dict__.get("_spec")
        if spec is None:
            return None
        longest = self._batch.longest_episode
        if spec.max_episode_steps != longest:
            spec = self._spec = dataclasses.replace(spec, max_episode_steps=longest)
        return spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = value

    def _frame(self, member):
        if self._renderer is None:
            from .rendering import BedRenderer

            box = self._batch.simulator.scene.box
            self._renderer = BedRenderer(
                self._batch.positions_m, self._batch.simulator.particles.radii_m,
                ((box.lower_m[0], box.upper_m[0]), (box.lower_m[1], box.upper_m[1])), caption_height_px=18,
                label_height_px=14, window_c=self._batch.task.sintering_window_c,
            )
        time_ms = self._batch.step_count[member] * self._batch.control_dt * 1e3
        speed = self._batch.control_dt * RENDER_FPS
        caption = f"t = {time_ms:.4g} ms    playback ×{speed:.3g} (1 frame = {self._batch.control_dt * 1e3:.3g} ms)"
        return self._renderer.render(self._batch.temperature_c[member], self._batch.beam_centers()[member],
                                     self.task.beam_radius_m, caption=caption)

    def _show(self, frame):
        """Draw ``frame`` in this env's matplotlib window without blocking, at RENDER_FPS
        (a non-interactive backend keeps the figure and opens nothing)."""
        import matplotlib.pyplot as plt

        image = self._window
        if image is None or not plt.fignum_exists(image.figure.number):
            figure = plt.figure(figsize=(frame.shape[1] / 100, frame.shape[0] / 100), dpi=100)
            axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
            axes.set_axis_off()
            image = self._window = axes.imshow(frame, interpolation="nearest")
            if figure.canvas.required_interactive_framework:
                plt.show(block=False)
        else:
            image.set_data(frame)
        canvas = image.figure.canvas
        if canvas.required_interactive_framework:
            canvas.draw_idle()
            canvas.start_event_loop(1.0 / RENDER_FPS)

    def _close_window(self):
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window.figure)
            self._window = None


class SinterEnv(_BatchBacked, gym.Env):
    """One episode at a time; the public keywords are documented on each task's class.

    An action is a floating-point array (float16, 32 or 64) of shape (1,), as
    ``action_space.sample()`` gives; anything else (an integer, bool, string or complex
    array, a bare number, another shape) and NaN or infinite values raise ValueError
    before anything changes. Integers are refused too: an action is a share of the power
    range, and a uint8 255 or a True taken as one would command full power.

    The keyword ``max_episode_steps`` cuts the episode short: the env truncates it itself,
    so the observation's share of the episode left reaches 0 and the last info holds the
    episode summary (the routes that hand it to the env are each env's Episode End).
    ``spec.max_episode_steps`` is the most steps an episode takes. Keywords that would
    give more than ``settings.MAX_EPISODE_STEPS`` (10⁶) steps are refused.

    ``render_mode``: "rgb_array" frames (even-sized, captioned with the episode's time and
    the playback speed: :data:`RENDER_FPS` frames per second, one per control step), or
    "human", a matplotlib window updated at every step and reset without blocking."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}
    task_class = None
    task_keywords = MappingProxyType({})
    """What the env's task is built with (an env's own keywords for its task set it)."""

    def __init__(self, max_power_w: float | None = None, control_dt: float | None = None,
                 episode_time: float | None = None, preheat_c: float | None = None, render_mode: str | None = None,
                 reward_weights: RewardWeights | Mapping[str, float] | None = None,
                 integration_step_s: float | None = None, max_episode_steps: int | None = None,
                 fidelity: str | None = DEFAULT_FIDELITY, difficulty: str = randomization.DEFAULT_DIFFICULTY,
                 split: str = "train", randomize: Mapping[str, float | tuple[float, float]] | None = None) -> None:
        self._batch_keywords = dict(
            max_power_w=max_power_w, control_dt=control_dt, episode_time=episode_time, preheat_c=preheat_c,
            integration_step_s=integration_step_s, reward_weights=reward_weights, max_episode_steps=max_episode_steps,
            fidelity=fidelity, difficulty=difficulty, split=split, randomize=randomize,
        )
        self._batch = _build_batch(self, 1, render_mode, **self._batch_keywords)
        self.observation_space = single_observation_space(self.task)
        self.action_space = single_action_space()
        self._watch = RangeWatch(self.task, 1)
        self._renderer = None
        self._window = None
        self._needs_reset = True

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=check_seed(seed))
        self._start_episode()
        observation = self._batch.reset(np.ones(1, dtype=bool), [self.np_random])[0]
        self._watch.restart()
        self._needs_reset = False
        info = self._batch.member_info(0, with_terms=False)
        info["params"] = self._batch.member_params(0)
        info.update(self._episode_info())
        if self.render_mode == "human":
            self._show(self._frame(0))
        return observation, info

    def _start_episode(self) -> None:
        """What a reset does between seeding the env and resetting the episode: nothing here;
        an env whose scene is drawn per episode draws it (:mod:`.bed_draw`)."""

    def _episode_info(self) -> dict[str, Any]:
        """Entries a reset's info adds about the scene drawn: none here."""
        return {}

    def step(self, action: np.ndarray) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        batch = self._batch
        power = single_action_to_power_w(action, batch.max_power_w)
        batch.advance(power)
        observation = batch.observation(0)
        # every number of the step in one read, the info a fresh dict of plain floats
        values = batch.member_report(0)
        info = report_info(values)
        self._watch.check_one(values[POWER_ROW], values[MAX_TEMPERATURE_ROW])
        terminated, truncated = values[TERMINATED_ROW] > 0.0, values[TRUNCATED_ROW] > 0.0
        if terminated or truncated:
            info.update({key: float(value[0]) for key, value in batch.episode_summary().items()})
            info["params"] = batch.member_params(0)
            info.update(self._episode_info())
            self._needs_reset = True
        if self.render_mode == "human":
            self._show(self._frame(0))
        return observation, values[REWARD_ROW], terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3)`` uint8 frame in "rgb_array" mode (H and W even, as video
        encoders need); None in "human" mode, whose window steps and resets update."""
        if self.render_mode != "rgb_array":
            return None
        return self._frame(0)

    def close(self):
        self._close_window()
        self._renderer = None


class SinterVectorEnv(_BatchBacked, VectorEnv):
    """``num_envs`` episodes stepped as array operations on one shared bed.

    A member has the temperatures of the single env of its seed on the paper's monolayer
    (bit for bit at "easy", to round-off where the physics is randomised); on a bed that
    consolidates (LayerScan) the members share one conduction operator whose split
    depends on its neighbours, which moves a member's temperatures by up to 2 K over an
    episode (the README says how this was measured).

    ``autoreset_mode`` (a ``gymnasium.vector.AutoresetMode`` or its value) says what
    happens after an episode ends, as in Gymnasium's own vector envs:

    - ``SAME_STEP`` (the default, which SB3's adapter needs): the observation returned on
      the step an episode ends is already the first of the next; the last one is in
      ``info["final_obs"]`` and the last info, episode summary and ``params`` included,
      in ``info["final_info"]`` (masks ``info["_final_obs"]``, ``info["_final_info"]``).
      Unlike Gymnasium's SyncVectorEnv, whose top-level info of such an env is its
      reset's, the top-level entries describe that last step too (they are the
      step's, batched; ``env.unwrapped.physics`` has the new episode's draws).
    - ``NEXT_STEP``: the step an episode ends returns its last observation, with the
      summary and ``params`` in the info (each masked by ``info["_" + key]``); the next
      step resets that env instead of stepping it (its action is ignored), returning
      the first observation, reward 0, not terminated nor truncated, and the reset's
      info.
    - ``DISABLED``: nothing resets by itself; ``reset(options={"reset_mask": mask})``
      starts new episodes for the masked envs, and stepping an env whose episode has
      ended before then is an error.

    ``reset(seed=..., options={"reset_mask": mask})`` in any mode resets only the masked
    envs (a boolean array of shape ``(num_envs,)``), with the seeds given for them; the
    others go on where they were. Its info holds the masked envs' entries, each masked
    by ``info["_" + key]``.

    Actions are a floating-point array of shape ``(num_envs, 1)`` or ``(num_envs,)``
    (see :class:`SinterEnv`); "human" rendering shows the first 16 envs in a grid.
    """

    metadata = {"render_modes": list(RENDER_MODES), "autoreset_mode": AutoresetMode.SAME_STEP,
                "render_fps": RENDER_FPS}
    task_class = None
    task_keywords = MappingProxyType({})
    """What the env's task is built with (an env's own keywords for its task set it)."""

    def __init__(self, num_envs: int = 1, max_power_w: float | None = None, control_dt: float | None = None,
                 episode_time: float | None = None, preheat_c: float | None = None, render_mode: str | None = None,
                 reward_weights: RewardWeights | Mapping[str, float] | None = None,
                 integration_step_s: float | None = None, max_episode_steps: int | None = None,
                 fidelity: str | None = DEFAULT_FIDELITY, difficulty: str = randomization.DEFAULT_DIFFICULTY,
                 split: str = "train", randomize: Mapping[str, float | tuple[float, float]] | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP) -> None:
        self.num_envs = require_count("num_envs", num_envs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self._batch = _build_batch(
            self, self.num_envs, render_mode, max_power_w=max_power_w, control_dt=control_dt,
            episode_time=episode_time, preheat_c=preheat_c, integration_step_s=integration_step_s,
            reward_weights=reward_weights, max_episode_steps=max_episode_steps, fidelity=fidelity,
            difficulty=difficulty, split=split, randomize=randomize,
        )
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.single_observation_space = single_observation_space(self.task)
        self.single_action_space = single_action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._generators = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._watch = RangeWatch(self.task, self.num_envs)
        self._renderer = None
        self._window = None
        self._needs_reset = True
        # NEXT_STEP: ended on the last step, reset on this one; DISABLED: ended, not yet reset
        self._ended = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Observation, dict[str, Any]]:
        mask = check_reset_mask(options, self.num_envs)
        if mask is not None and self._needs_reset:
            raise gym.error.ResetNeeded("reset(options={'reset_mask': ...}) needs a full reset() first")
        seeds = check_seeds(seed, self.num_envs)
        if seeds is not None:
            chosen = np.ones(self.num_envs, dtype=bool) if mask is None else mask
            # an unseeded env keeps drawing from its own generator, as a single env does
            for member in np.flatnonzero(chosen):
                if seeds[member] is not None:
                    self._generators[member] = seeding.np_random(seeds[member])[0]
        if mask is None:
            observation = self._batch.reset(np.ones(self.num_envs, dtype=bool), self._generators)
            self._watch.restart()
            self._ended[:] = False
            self._needs_reset = False
            info = self._batch.info({})
            info["params"] = {name: values.copy() for name, values in self._batch.params.items()}
        else:
            kept = self._batch.observation()
            fresh = self._batch.reset(mask, self._generators)
            self._watch.restart(mask)
            observation = np.where(mask[:, None], fresh, kept)
            self._ended &= ~mask
            info = self._batch.info({})
            info["params"] = {name: values.copy() for name, values in self._batch.params.items()}
            info.update({f"_{key}": mask.copy() for key in list(info)})
        if self.render_mode == "human":
            self._show_all()
        return observation, info

    def step(self, actions: np.ndarray) -> tuple[Observation, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        power = batch_action_to_power_w(actions, self._batch.max_power_w, self.num_envs)
        mode = self.autoreset_mode
        pending = self._ended if mode is AutoresetMode.NEXT_STEP and self._ended.any() else None
        if mode is AutoresetMode.DISABLED and self._ended.any():
            raise gym.error.ResetNeeded(ended_refusal(self._ended))
        if pending is not None:
            power[pending] = 0.0  # they are reset below, not stepped: their action does nothing
        reward, _, terminated, truncated = self._batch.step(power)
        observation = self._batch.observation()
        info = self._batch.info(self._batch.reward_terms())
        self._watch.check(power, info["max_temperature_c"])
        if pending is not None:
            reward[pending] = 0.0
            terminated[pending] = truncated[pending] = False
        ended = terminated | truncated
        if mode is AutoresetMode.SAME_STEP:
            if ended.any():
                final_info = {**info, **self._batch.episode_summary(), "params": self._params()}
                info["final_obs"] = np.where(ended[:, None], observation, 0.0).astype(np.float32)
                info["_final_obs"] = ended.copy()
                info["final_info"] = final_info
                info["_final_info"] = ended.copy()
                fresh = self._batch.reset(ended, self._generators)
                self._watch.restart(ended)
                observation = np.where(ended[:, None], fresh, observation)
        else:
            if ended.any():
                for key, values in self._batch.episode_summary().items():
                    info[key] = np.where(ended, values, 0.0)
                    info[f"_{key}"] = ended.copy()
                info["params"] = self._params()
                info["_params"] = ended.copy()
            if pending is not None:
                fresh = self._batch.reset(pending, self._generators)
                self._watch.restart(pending)
                observation = np.where(pending[:, None], fresh, observation)
                # their info is the reset's, as a single env's reset would give it
                for key, values in self._batch.info({}).items():
                    if key != "reward_terms":
                        info[key][pending] = values[pending]
                for values in info["reward_terms"].values():
                    values[pending] = 0.0
                info["params"] = self._params()
                info["_params"] = ended | pending
            self._ended = ended
        if self.render_mode == "human":
            self._show_all()
        return observation, reward, terminated, truncated, info

    def _params(self):
        return {name: values.copy() for name, values in self._batch.params.items()}

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per env in "rgb_array" mode; None in "human" mode, whose window
        (the first 16 envs' frames in a grid) steps and resets update."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._frame(member) for member in range(self.num_envs))

    def _show_all(self):
        shown = min(self.num_envs, 16)
        self._show(_tile([self._frame(member) for member in range(shown)], math.ceil(math.sqrt(shown))))

    def close_extras(self, **kwargs):
        self._close_window()
        self._renderer = None
