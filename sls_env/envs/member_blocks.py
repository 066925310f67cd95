"""A vector env made of native vector envs (member blocks), stepped side by side on threads.

A native vector env steps all its members in one batch on one core. On LayerScan a batch
of 16 members (the training recipe's) is slower than two batches of 8 stepped one after
the other, and those two batches, which share no state a step writes and whose compiled
kernels release the GIL, can run on two cores at once (docs/performance.md, "Member blocks on
threads"). :class:`MemberBlocksVectorEnv` is that: one Gymnasium vector env whose members
are the members of its blocks, in order, with the blocks stepped in a thread pool.

A member's episode is the one it would have as a member of its own block alone: the
same seeds give the same numbers to the bit, threads or not. It is not, in general, the
episode it has in one batch of all the members: on a bed that consolidates the members
of a batch share one conduction operator (see :class:`~sls_env.envs.base.SinterVectorEnv`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .base import SinterVectorEnv, batch_action_to_power_w, check_reset_mask, check_seeds, ended_refusal
from .settings import require_count


def block_sizes(num_envs: int, blocks: int) -> list[int]:
    """``num_envs`` members cut into ``blocks`` consecutive blocks as even as can be, the
    larger first (16 in 2: 8 and 8; 10 in 4: 3, 3, 2, 2)."""
    num_envs, blocks = require_count("num_envs", num_envs), require_count("blocks", blocks)
    if blocks > num_envs:
        raise ValueError(f"blocks must be at most num_envs ({num_envs}), one member a block at least, got {blocks}")
    small, larger = divmod(num_envs, blocks)
    return [small + 1] * larger + [small] * (blocks - larger)


def concatenate_infos(infos: Sequence[Mapping[str, Any]], sizes: Sequence[int], nested: bool = False
                      ) -> dict[str, Any]:
    """The blocks' vector-env infos (dicts of arrays over each block's members, nested
    dicts alike) as one over all the members, in block order. A key that some blocks do
    not report (an episode ended in another block only) is filled for them as Gymnasium
    fills an unreported entry: zeros, and False in its ``"_" + key`` mask, which is made
    where no block gave one (True for the members of the blocks that report the key). A
    nested dict's entries take no masks of their own (``nested``): its key's mask says
    where it is, as in Gymnasium's vector infos."""
    merged: dict[str, Any] = {}
    for key in dict.fromkeys(key for info in infos for key in info):
        values = [info.get(key) for info in infos]
        sample = next(value for value in values if value is not None)
        if isinstance(sample, Mapping):
            merged[key] = concatenate_infos([{} if value is None else value for value in values], sizes, nested=True)
            continue
        if not isinstance(sample, np.ndarray) or sample.ndim == 0:
            raise TypeError(f"info[{key!r}] must be an array over the block's members or a dict of such, got "
                            f"{type(sample).__name__}")
        merged[key] = np.concatenate([np.zeros((size, *sample.shape[1:]), dtype=sample.dtype) if value is None
                                      else value for value, size in zip(values, sizes, strict=True)])
    for key in [key for key in merged if not key.startswith("_") and not nested]:
        masks = [info.get("_" + key) for info in infos]
        if all(key in info for info in infos) and all(mask is None for mask in masks):
            continue  # reported by every member: no mask, as a native env gives none
        merged["_" + key] = np.concatenate([
            mask if mask is not None else np.full(size, key in info)
            for info, mask, size in zip(infos, masks, sizes, strict=True)])
    return merged


def _settings(block):
    return (f"{type(block).__name__} ({block.task.name}, {block.autoreset_mode.value}, "
            f"render_mode={block.render_mode!r}, max_power_w={block.max_power_w}, control_dt={block.control_dt})")


class MemberBlocksVectorEnv(VectorEnv):
    """One Gymnasium vector env over ``blocks`` (native vector envs of one task and one
    autoreset mode, :class:`~sls_env.envs.base.SinterVectorEnv`), its members theirs in
    order, each block stepped on one of ``threads`` threads (1: one after the other, in
    the calling thread).

    ``reset(seed=s)`` gives member i the seed s + i, as a single batch of all the members
    would; a ``reset_mask`` resets the masked members of the blocks that hold any. Actions
    are checked whole before any block steps, so a refused action leaves every block as
    it was. The task, ``max_power_w`` and ``control_dt`` are the blocks' (the same for
    all); each block's bed and draws are ``blocks[k].physics``: the env has no one bed.
    A step or reset that fails in any block (an error, or an interrupt while the blocks
    step) leaves the blocks wherever each got to, so the env then asks for a full
    ``reset()``, as a native env asks after a failed physics step.
    """

    def __init__(self, blocks: Sequence[SinterVectorEnv], threads: int = 2) -> None:
        self.blocks = tuple(blocks)
        if not self.blocks:
            raise ValueError("blocks must hold at least one native vector env, got none")
        strangers = [type(block).__name__ for block in self.blocks if not isinstance(block, SinterVectorEnv)]
        if strangers:
            raise ValueError(f"blocks must be native sls_env vector envs (SinterVectorEnv), got {strangers[0]}")
        if len({id(block) for block in self.blocks}) != len(self.blocks):
            raise ValueError("blocks must be distinct envs: one env given twice would be stepped twice at once")
        first = self.blocks[0]
        for block in self.blocks[1:]:
            if (type(block) is not type(first) or block.autoreset_mode is not first.autoreset_mode
                    or block.single_observation_space != first.single_observation_space
                    or block.render_mode != first.render_mode or block.task.name != first.task.name
                    or block.max_power_w != first.max_power_w or block.control_dt != first.control_dt):
                raise ValueError(
                    f"blocks must share their env class, task, autoreset mode, observation space, render mode, "
                    f"max_power_w and control_dt, got {_settings(first)} and {_settings(block)}")
        if first.render_mode == "human":
            raise ValueError("render_mode 'human' opens one window a block: use render_mode='rgb_array' on member "
                             "blocks, or one native vector env")
        self.threads = require_count("threads", threads)
        self.sizes = [block.num_envs for block in self.blocks]
        self.num_envs = sum(self.sizes)
        bounds = np.cumsum([0, *self.sizes])
        self.slices = [slice(int(start), int(stop)) for start, stop in zip(bounds[:-1], bounds[1:])]
        self.autoreset_mode = first.autoreset_mode
        self.render_mode = first.render_mode
        self.metadata = dict(first.metadata)
        self.single_observation_space = first.single_observation_space
        self.single_action_space = first.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._observations = [None] * len(self.blocks)
        self._ended = np.zeros(self.num_envs, dtype=bool)  # DISABLED: ended, not yet reset
        self._needs_reset = True
        self._pool = None

    @property
    def task(self):
        """The task every block runs."""
        return self.blocks[0].task

    @property
    def max_power_w(self) -> float:
        """The commanded power at the action 1, W (every block's)."""
        return self.blocks[0].max_power_w

    @property
    def control_dt(self) -> float:
        """Physical time per step, s (every block's)."""
        return self.blocks[0].control_dt

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        self._require_open()
        mask = check_reset_mask(options, self.num_envs)
        if mask is not None and self._needs_reset:
            raise gym.error.ResetNeeded("reset(options={'reset_mask': ...}) needs a full reset() first")
        seeds = check_seeds(seed, self.num_envs)
        chosen = [index for index, part in enumerate(self.slices) if mask is None or mask[part].any()]

        def reset_block(index):
            part = self.slices[index]
            block_options = dict(options or {})
            if mask is not None:
                block_options["reset_mask"] = mask[part].copy()
            return self.blocks[index].reset(seed=None if seeds is None else seeds[part],
                                            options=block_options or None)

        results = dict(zip(chosen, self._each_or_reset_needed(reset_block, chosen), strict=True))
        for index, (observation, _) in results.items():
            self._observations[index] = observation
        infos = [results[index][1] if index in results else {} for index in range(len(self.blocks))]
        if mask is None:
            self._ended[:] = False
            self._needs_reset = False
        else:
            self._ended &= ~mask
        return np.concatenate(self._observations), concatenate_infos(infos, self.sizes)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        self._require_open()
        if self._needs_reset:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        batch_action_to_power_w(actions, self.max_power_w, self.num_envs)  # refused whole, before any block steps
        if self.autoreset_mode is AutoresetMode.DISABLED and self._ended.any():
            raise gym.error.ResetNeeded(ended_refusal(self._ended))
        actions = np.asarray(actions)
        results = self._each_or_reset_needed(lambda index: self.blocks[index].step(actions[self.slices[index]]),
                                             range(len(self.blocks)))
        observations, rewards, terminated, truncated, infos = zip(*results, strict=True)
        self._observations = list(observations)
        terminated, truncated = np.concatenate(terminated), np.concatenate(truncated)
        if self.autoreset_mode is AutoresetMode.DISABLED:
            self._ended |= terminated | truncated
        return (np.concatenate(observations), np.concatenate(rewards), terminated, truncated,
                concatenate_infos(infos, self.sizes))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per member in "rgb_array" mode, in member order."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(frame for block in self.blocks for frame in block.render())

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for block in self.blocks:
            block.close()

    def _require_open(self):
        if self.closed:
            raise gym.error.ClosedEnvironmentError("this member-blocks env is closed: make a new one")

    def _each_or_reset_needed(self, work: Callable[[int], Any], indices: Sequence[int]) -> list[Any]:
        """:meth:`_each`; where it raises, the blocks have not all done the same, so the env
        asks for a full reset before it steps again."""
        try:
            return self._each(work, indices)
        except BaseException:
            self._needs_reset = True
            raise

    def _each(self, work: Callable[[int], Any], indices: Sequence[int]) -> list[Any]:
        """``work(k)`` for every block index k of ``indices``, on the threads, each block's
        call made whatever another's did; every call has ended when this returns or
        raises: the first block's error, with the others' added as notes."""
        indices = list(indices)
        if self.threads == 1 or len(indices) < 2:
            outcomes = []
            for index in indices:
                try:
                    outcomes.append((work(index), None))
                except Exception as error:  # the other blocks still take their step, as on threads
                    outcomes.append((None, error))
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="sls-member-block")
            futures = [self._pool.submit(work, index) for index in indices]
            try:
                wait(futures)
            except BaseException:
                wait(futures)  # an interrupt while the blocks step: let them finish, so none is left mid-step
                raise
            outcomes = [(None, error) if (error := future.exception()) is not None else (future.result(), None)
                        for future in futures]
        errors = [(index, error) for index, (_, error) in zip(indices, outcomes, strict=True) if error is not None]
        if errors:
            first = errors[0][1]
            for index, error in errors[1:]:
                first.add_note(f"block {index} failed too: {type(error).__name__}: {error}")
            raise first
        return [result for result, _ in outcomes]

    def __getstate__(self) -> dict[str, Any]:
        # threads do not pickle; a new pool is made on the next step. A copy steps on exactly
        # through sls_agents' env_state pickler, which keeps the native envs' views of their
        # buffers (plain pickle does not, for native envs alike)
        state = dict(self.__dict__)
        state["_pool"] = None
        return state


def make_member_blocks(env_id: str, num_envs: int, threads: int = 2, blocks: int | None = None,
                       **env_kwargs: Any) -> MemberBlocksVectorEnv:
    """``num_envs`` members of the registered ``env_id`` as ``blocks`` native vector envs
    (default: one a thread) built with ``env_kwargs``, stepped on ``threads`` threads:
    ``make_member_blocks("sls_env/LayerScan-v1", 16, threads=2)`` is two blocks of 8, which
    step 1.5–2.2× as fast as one batch of 16 on two cores. Keep LayerScan's blocks at 8
    members: its kernels run eight members in vector lanes, and 8 members in two blocks of
    4 step slower than one batch of 8 (docs/performance.md, "Member blocks on threads")."""
    threads = require_count("threads", threads)
    if blocks is None and threads > num_envs:
        raise ValueError(f"threads must be at most num_envs ({num_envs}) where blocks is not given (one block a "
                         f"thread, one member a block at least), got {threads}")
    sizes = block_sizes(num_envs, threads if blocks is None else blocks)
    made = []
    try:
        for size in sizes:
            made.append(gym.make_vec(env_id, num_envs=size, vectorization_mode="vector_entry_point", **env_kwargs))
        return MemberBlocksVectorEnv(made, threads=threads)
    except BaseException:
        for block in made:
            block.close()
        raise
