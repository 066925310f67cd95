"""Adapter that lets Stable-Baselines3 train on a natively batched Gymnasium vector env.

Why this exists: SB3 only vectorises single environments itself (``DummyVecEnv``,
``SubprocVecEnv``), stepping each copy separately. Our DEM sintering model steps all
of its copies in one batched computation (compiled kernels over a shared bed), exposed as a
:class:`gymnasium.vector.VectorEnv`. Wrapping each copy in its own ``gym.Env`` would
throw that batching away, so instead this module translates the Gymnasium vector API
into SB3's :class:`~stable_baselines3.common.vec_env.VecEnv` API directly.

The two APIs disagree in three places, and each is handled here:

* **Autoreset.** SB3 expects that on the step an episode ends, the returned
  observation already belongs to the next episode and the last one is in
  ``info["terminal_observation"]``. That is Gymnasium's ``AutoresetMode.SAME_STEP``,
  which reports the last observation in ``infos["final_obs"]``. Under ``NEXT_STEP``
  the vector env would spend one extra step on the reset, which SB3 would record as a
  real transition, so other modes are refused rather than silently mis-learned.
* **Infos.** Gymnasium gives one dict of arrays (``infos[key][i]``, present where
  ``infos["_" + key][i]`` is True, recursively for nested dicts); SB3 wants a list of
  one plain dict per env. In SAME_STEP mode the info of the step that ended an
  episode lives under ``infos["final_info"]``, while the top-level entries of a done
  env describe the reset; both are merged so episode summaries reach SB3 callbacks.
* **Done flags.** SB3 has one ``done`` flag plus ``info["TimeLimit.truncated"]``,
  which its off-policy algorithms use to bootstrap through time-limit ends.

It sits with the agents, not in ``sls_env``, because it imports SB3 (and therefore
torch) at import time: the env itself needs neither.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    tile_images,
)

__all__ = ["SB3VecEnv", "split_batched_info"]

SUPPORTED_AUTORESET_MODE = AutoresetMode.SAME_STEP

# Keys Gymnasium's SAME_STEP autoreset adds to the step infos. They are consumed by
# the adapter (turned into SB3's terminal_observation / merged infos) instead of being
# passed through as ordinary info entries.
_FINAL_OBSERVATION_KEY = "final_obs"
_FINAL_INFO_KEY = "final_info"
_EPISODE_END_KEYS = (_FINAL_OBSERVATION_KEY, f"_{_FINAL_OBSERVATION_KEY}", _FINAL_INFO_KEY, f"_{_FINAL_INFO_KEY}")


def split_batched_info(
    batched_info: Mapping[str, Any],
    num_envs: int,
    present_in: np.ndarray | None = None,
) -> list[dict[str, Any]]:
    """Turn Gymnasium's dict-of-arrays info into one plain dict per sub-environment.

    Gymnasium stores ``info[key]`` as an array over envs and marks which envs actually
    reported the key in ``info["_" + key]``; envs that did not report it hold a filler
    zero, which is why the mask, not the value, decides membership. Nested dicts (e.g.
    ``info["reward_terms"] = {name: array}``) carry their own masks and are split
    recursively into per-env dicts of scalars.

    Args:
        batched_info: The vector env's info dict.
        num_envs: Number of sub-environments.
        present_in: Mask of envs for which this (possibly nested) dict exists. Used
            for entries that have no ``_key`` mask of their own: Gymnasium's vector
            ``RecordEpisodeStatistics``, for instance, masks ``"episode"`` but not its
            inner ``"r"``/``"l"``/``"t"`` arrays. ``None`` means every env.

    Returns:
        A list of ``num_envs`` dicts. Array rows are copied, so the result stays valid
        if the env reuses its info buffers on the next step.
    """
    masked = any(_is_presence_mask(key, batched_info) for key in batched_info)
    if not masked and (present_in is None or present_in.all()):
        return _split_unmasked(batched_info, num_envs)  # the common step: nothing masked
    if present_in is None:
        present_in = np.ones(num_envs, dtype=bool)
    everyone = range(num_envs)
    present_everywhere = bool(present_in.all())
    per_env: list[dict[str, Any]] = [{} for _ in everyone]
    for key, value in batched_info.items():
        if _is_presence_mask(key, batched_info):
            continue
        own_mask = batched_info.get(f"_{key}")
        if own_mask is None:
            reported_by, all_report = present_in, present_everywhere
        else:
            reported_by = present_in & np.asarray(own_mask, dtype=bool)
            all_report = bool(reported_by.all())
        reporters = everyone if all_report else np.flatnonzero(reported_by).tolist()
        # arrays first: an isinstance test against Mapping (an ABC) is the slow one
        if isinstance(value, np.ndarray) and value.ndim == 1 and value.shape[0] == num_envs:
            # one conversion for the whole row: the per-env entries become Python scalars
            entries = value.tolist()
            for env_index in reporters:
                per_env[env_index][key] = entries[env_index]
        elif isinstance(value, Mapping):
            nested_per_env = split_batched_info(value, num_envs, reported_by)
            for env_index in reporters:
                per_env[env_index][key] = nested_per_env[env_index]
        else:
            for env_index in reporters:
                per_env[env_index][key] = _entry_for_env(value, env_index, num_envs)
    return per_env


def _split_unmasked(batched_info: Mapping[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """:func:`split_batched_info` when every env reports every key (the common step):
    one column per key, then one dict per env built from a row of the columns."""
    names, columns = [], []
    for key, value in batched_info.items():
        names.append(key)
        if isinstance(value, np.ndarray) and value.ndim == 1 and value.shape[0] == num_envs:
            columns.append(value.tolist())
        elif isinstance(value, Mapping):
            columns.append(split_batched_info(value, num_envs))
        else:
            columns.append([_entry_for_env(value, env_index, num_envs) for env_index in range(num_envs)])
    if not names:
        return [{} for _ in range(num_envs)]
    return [dict(zip(names, row)) for row in zip(*columns)]


def _is_presence_mask(key: str, batched_info: Mapping[str, Any]) -> bool:
    """A key ``_k`` is Gymnasium's presence mask exactly when ``k`` is also a key.

    Checking for the partner key (rather than just a leading underscore) keeps genuine
    info entries whose names happen to start with ``_`` (their mask is then ``__k``).
    """
    return key.startswith("_") and key[1:] in batched_info


def _entry_for_env(value: Any, env_index: int, num_envs: int) -> Any:
    """Pick one env's entry out of a batched info value.

    Values batched over envs (an array or list whose leading length is ``num_envs``)
    are indexed; anything else (a plain scalar a native env reports once for the whole
    batch) is shared by every env.
    """
    if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == num_envs:
        entry = value[env_index]
        return entry.copy() if isinstance(entry, np.ndarray) else entry
    if isinstance(value, (list, tuple)) and len(value) == num_envs:
        return value[env_index]
    return value


def _copy_observation(observation: Any) -> Any:
    """Return an independent NumPy copy of an observation (array, dict or tuple).

    SB3 keeps the previous observation across ``step`` calls (``_last_obs``); a native
    env that refills the same observation buffer in place would otherwise overwrite
    it before SB3 has stored it.
    """
    if isinstance(observation, Mapping):
        return {key: _copy_observation(part) for key, part in observation.items()}
    if isinstance(observation, tuple):
        return tuple(_copy_observation(part) for part in observation)
    return np.array(observation, copy=True)


class SB3VecEnv(VecEnv):
    """Present a batched ``gymnasium.vector.VectorEnv`` as an SB3 ``VecEnv``.

    The wrapped env must autoreset in ``AutoresetMode.SAME_STEP`` (declared in
    ``vector_env.metadata["autoreset_mode"]``); see the module docstring for why.

    ``observation_space`` and ``action_space`` are the *single-env* spaces, as SB3
    sizes its policy from them and adds the batch dimension itself.

    Attribute access (``get_attr``/``set_attr``/``env_method``) goes to the vector env
    object itself: a natively batched env is one object with no per-copy sub-envs to
    ask, so each requested index receives the same (shared) value.

    Example::

        vector_env = gym.vector.SyncVectorEnv(
            [lambda: gym.make("CartPole-v1")] * 4,
            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
        )
        model = PPO("MlpPolicy", SB3VecEnv(vector_env)).learn(10_000)
    """

    def __init__(self, vector_env: gym.vector.VectorEnv) -> None:
        if not hasattr(vector_env, "single_observation_space") or not hasattr(vector_env, "num_envs"):
            raise TypeError(
                f"SB3VecEnv wraps a batched gymnasium.vector.VectorEnv, got {type(vector_env).__name__}. "
                "For a single gymnasium.Env use stable_baselines3's DummyVecEnv instead."
            )
        _require_same_step_autoreset(vector_env)
        # Must be set before VecEnv.__init__, which already queries get_attr("render_mode").
        self.vector_env = vector_env
        self._pending_actions: np.ndarray | None = None
        super().__init__(
            num_envs=vector_env.num_envs,
            observation_space=vector_env.single_observation_space,
            action_space=vector_env.single_action_space,
        )
        # Keep the env's own metadata (render_fps, autoreset_mode, ...) for tools such
        # as VecVideoRecorder, on top of the render_modes SB3's base class derived.
        self.metadata = {**self.metadata, **dict(vector_env.metadata)}

    # ------------------------------------------------------------------ reset / step

    def reset(self) -> VecEnvObs:
        """Reset every sub-env, applying seeds/options stored by ``seed``/``set_options``.

        As in SB3's own VecEnvs the stored seeds and options are used for this one
        reset only and then cleared, so later resets (including autoresets) are not
        re-seeded to the same episode.
        """
        observations, batched_info = self.vector_env.reset(
            seed=self._seeds_for_next_reset(), options=self._options_for_next_reset()
        )
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = split_batched_info(batched_info, self.num_envs)
        return _copy_observation(observations)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions; the batched env is stepped synchronously in ``step_wait``."""
        self._pending_actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step the vector env and translate the result to SB3's conventions.

        Returns ``(observations, rewards float32, dones bool, infos list)``. For every
        env whose episode ended, its info holds ``terminal_observation`` (the last
        observation of the finished episode; the returned observation is already the
        first of the next), ``TimeLimit.truncated`` and the entries of Gymnasium's
        ``final_info`` for that env.
        """
        if self._pending_actions is None:
            raise RuntimeError("step_wait() called without a preceding step_async(actions).")
        actions, self._pending_actions = self._pending_actions, None
        observations, rewards, terminated, truncated, batched_info = self.vector_env.step(actions)

        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        dones = terminated | truncated

        if dones.any():
            ordinary_info = {key: value for key, value in batched_info.items() if key not in _EPISODE_END_KEYS}
            infos = split_batched_info(ordinary_info, self.num_envs)
            self._attach_episode_ends(infos, batched_info, dones, terminated, truncated)
            for env_index in np.flatnonzero(~dones):
                infos[env_index]["TimeLimit.truncated"] = False
        else:  # no episode ended: the info holds no episode-end entries to leave out
            infos = split_batched_info(batched_info, self.num_envs)
            for info in infos:
                info["TimeLimit.truncated"] = False

        return (
            _copy_observation(observations),
            np.array(rewards, dtype=np.float32),
            dones,
            infos,
        )

    def _attach_episode_ends(
        self,
        infos: list[dict[str, Any]],
        batched_info: Mapping[str, Any],
        dones: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> None:
        """Add SB3's end-of-episode entries to the infos of the envs that just finished.

        In SAME_STEP mode a done env's top-level info entries come from its reset, and
        the info of the step that ended the episode is only in ``final_info``. Both are
        kept: top-level entries first (vector-level wrappers such as Gymnasium's
        ``RecordEpisodeStatistics`` put their episode summary there), then
        ``final_info`` on top, since SB3 expects a done env's info to describe the
        finished episode. The top-level entries are also stored in ``reset_infos``,
        mirroring what SB3's DummyVecEnv does with the info of an autoreset.
        """
        final_observations = batched_info.get(_FINAL_OBSERVATION_KEY)
        final_observation_reported = np.asarray(
            batched_info.get(f"_{_FINAL_OBSERVATION_KEY}", dones), dtype=bool
        )
        final_infos = split_batched_info(
            batched_info.get(_FINAL_INFO_KEY, {}),
            self.num_envs,
            np.asarray(batched_info.get(f"_{_FINAL_INFO_KEY}", dones), dtype=bool),
        )
        for env_index in np.flatnonzero(dones):
            if final_observations is None or not final_observation_reported[env_index]:
                # Bootstrapping from the reset observation instead would silently corrupt
                # value targets, so a broken SAME_STEP contract is an error.
                raise RuntimeError(
                    f"Sub-env {env_index} ended its episode but the vector env reported no "
                    f"infos['{_FINAL_OBSERVATION_KEY}'] for it, as AutoresetMode.SAME_STEP requires."
                )
            self.reset_infos[env_index] = dict(infos[env_index])
            infos[env_index].update(final_infos[env_index])
            infos[env_index]["terminal_observation"] = _copy_observation(final_observations[env_index])
            infos[env_index]["TimeLimit.truncated"] = bool(truncated[env_index] and not terminated[env_index])

    def _seeds_for_next_reset(self) -> list[int | None] | None:
        """The per-env seeds stored by ``seed()``, or None when none are pending."""
        if all(seed is None for seed in self._seeds):
            return None
        return list(self._seeds)

    def _options_for_next_reset(self) -> dict[str, Any] | None:
        """Collapse SB3's per-env reset options into the one dict a vector reset takes.

        ``VectorEnv.reset`` applies a single ``options`` dict to every sub-env, so
        per-env options can only be honoured when they agree.
        """
        if not any(self._options):
            return None
        first = self._options[0]
        if all(options is first or options == first for options in self._options[1:]):
            return dict(first)
        raise ValueError(
            "SB3VecEnv can only pass one reset-options dict to the whole vector env, "
            f"but set_options() stored different options per env: {self._options}."
        )

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Close the wrapped vector env."""
        self.vector_env.close()

    # ------------------------------------------------------------------ attributes

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Return the vector env's attribute once per requested env index.

        Raises AttributeError when the vector env lacks the attribute, which SB3's
        ``has_attr`` relies on.
        """
        value = getattr(self.vector_env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on the vector env, which is shared by all its sub-envs.

        A strict subset of indices cannot be honoured (the batch has one attribute, not
        one per env), so it raises instead of changing every env behind the caller's back.
        """
        self._require_all_indices(indices, f"set_attr({attr_name!r})")
        setattr(self.vector_env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of the vector env once and return its result per requested index.

        The method acts on the whole batch, so calling it once per index would repeat
        its side effects; its single result is shared by every requested index.
        """
        method = getattr(self.vector_env, method_name)
        result = method(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Always False: a batched vector env has no per-env ``gym.Wrapper`` chain.

        SB3 asks this mainly to find a ``Monitor``; without one, wrap this adapter in
        ``VecMonitor`` (or report ``"episode"`` from the env) to get episode statistics.
        """
        return [False for _ in self._get_indices(indices)]

    def _require_all_indices(self, indices: VecEnvIndices, operation: str) -> None:
        requested = sorted(set(int(index) for index in self._get_indices(indices)))
        if requested != list(range(self.num_envs)):
            raise ValueError(
                f"{operation} with indices={indices!r}: the vector env's attributes are shared by all "
                f"{self.num_envs} envs, so they can only be changed for all of them at once."
            )

    # ------------------------------------------------------------------ rendering

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Per-env RGB frames, as SB3's base ``render`` tiles them (``rgb_array`` mode only)."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"get_images() needs render_mode='rgb_array', but the vector env's render_mode is "
                f"{self.render_mode!r}.",
                stacklevel=2,
            )
            return [None for _ in range(self.num_envs)]
        frames = self._render_vector_env()
        if frames is None:
            return [None for _ in range(self.num_envs)]
        if isinstance(frames, np.ndarray) and frames.ndim == 3:
            # A native env that draws the whole batch as one picture.
            return [frames]
        return list(frames)

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """Render through the vector env's own ``render``; None if it has none.

        Returns None without rendering when the env was built with no render mode.

        In ``rgb_array`` mode the per-env frames are tiled into one image, the single
        frame SB3 tools such as ``VecVideoRecorder`` expect. Other modes render as a side
        effect and return None. As in SB3, the mode is fixed when the env is built; a
        different ``mode`` argument only produces a warning.
        """
        if mode is not None and mode != self.render_mode:
            warnings.warn(
                f"render(mode={mode!r}) ignored: the render mode is fixed when the env is built "
                f"and this vector env's is {self.render_mode!r}.",
                stacklevel=2,
            )
            return None
        if self.render_mode is None:
            # The env was built to render nothing; calling it would only log warnings.
            return None
        if self.render_mode == "rgb_array":
            images = [image for image in self.get_images() if image is not None]
            if not images:
                return None
            return images[0] if len(images) == 1 else tile_images(images)
        self._render_vector_env()
        return None

    def _render_vector_env(self) -> Any:
        """Call ``vector_env.render()``; None when the env does not implement rendering."""
        render = getattr(self.vector_env, "render", None)
        if not callable(render):
            return None
        try:
            return render()
        except NotImplementedError:
            # gymnasium.vector.VectorEnv.render raises this when a subclass renders nothing.
            return None


def _require_same_step_autoreset(vector_env: gym.vector.VectorEnv) -> None:
    """Refuse vector envs whose autoreset mode SB3 would misinterpret.

    Gymnasium treats a missing ``autoreset_mode`` as NEXT_STEP, so a missing key is
    refused too, with the same explanation.
    """
    declared_mode = vector_env.metadata.get("autoreset_mode")
    try:
        mode = declared_mode if isinstance(declared_mode, AutoresetMode) else AutoresetMode(declared_mode)
    except ValueError:
        mode = declared_mode
    if mode == SUPPORTED_AUTORESET_MODE:
        return
    described = (
        "no metadata['autoreset_mode'] (Gymnasium then assumes AutoresetMode.NEXT_STEP)"
        if declared_mode is None
        else f"autoreset mode {mode!r}"
    )
    raise ValueError(
        f"SB3VecEnv supports only {SUPPORTED_AUTORESET_MODE!r} (reset obs returned on the step an episode "
        f"ends, last obs in infos['final_obs']), but {type(vector_env).__name__} declares {described}. "
        "Build the vector env with autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP."
    )
