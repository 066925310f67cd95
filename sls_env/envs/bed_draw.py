"""LayerScan's bed drawn per episode from a bank of settled packings (single envs).

A single env given ``bed_bank`` builds its scene on every bed of the bank once, and each
reset plays the next episode on one of them, drawn from a stream spawned off the env's
seed: the bed is the only thing the draw changes, so an episode of seed s plays what the
env made with ``bed_path`` of that bed plays at seed s, to the bit. A native vector env's
members share one bed (one particle set and operator), so it takes one ``bed_path`` and
refuses a bank; a bank is trained on through vector envs of single envs (Gymnasium's
``vectorization_mode="sync"`` or ``"async"``, SB3's ``DummyVecEnv``/``SubprocVecEnv``).
"""

import os
from collections.abc import Sequence

import numpy as np

from ..dem.bed_bank import BANK_SEEDS, bank_bed_paths, bed_name
from ..dem.process_bed import process_bed_box
from .base import single_observation_space
from .core import EpisodeBatch
from .settings import EpisodeSettings

BedBank = str | Sequence[str | os.PathLike] | None
"""``bed_bank``: None, a half of the shipped bank ("train" or "test",
:data:`~sls_env.dem.bed_bank.BANK_SEEDS`), or bed files."""


def bank_files(bed_bank: BedBank, bed_path) -> tuple:
    """The bed files ``bed_bank`` names, checked to be packings (empty for None); a
    ValueError naming ``bed_bank`` and what is allowed otherwise, or if ``bed_path`` is
    given too."""
    if bed_bank is None:
        return ()
    if bed_path is not None:
        raise ValueError(f"bed_path and bed_bank are one bed and a bed per episode: give one of them, got "
                         f"bed_path={str(bed_path)!r} and bed_bank={bed_bank!r}")
    if isinstance(bed_bank, str):
        if bed_bank not in BANK_SEEDS:
            raise ValueError(f"bed_bank must be a half of the shipped bank ({', '.join(map(repr, BANK_SEEDS))}) or a "
                             f"sequence of bed files, got {bed_bank!r}")
        return bank_bed_paths(bed_bank)
    try:
        files = tuple(os.fspath(path) for path in bed_bank)
    except TypeError:
        files = ()
    if not files:
        raise ValueError(f"bed_bank must be a half of the shipped bank ({', '.join(map(repr, BANK_SEEDS))}) or a "
                         f"non-empty sequence of bed files, got {bed_bank!r}")
    for path in files:
        try:
            process_bed_box(path)
        except ValueError as error:
            raise ValueError(f"bed_bank: {error}") from None
    return files


class DrawsBed:
    """What a single LayerScan env needs to draw its bed per episode; mixed in before
    :class:`~.base.SinterEnv`, whose reset calls :meth:`_start_episode`."""

    _bed_files = ()
    """The bank's files; empty: the env plays one bed."""

    def _build_bank(self, files):
        """One task and episode batch per bed of ``files``; the env's own (built on the
        first) is kept as the first."""
        self._bed_files = files
        self._scenes = [(self.task, self._batch)]
        for path in files[1:]:
            task = self.task_class(**{**self.task_keywords, "bed_path": path})
            batch = EpisodeBatch(EpisodeSettings.from_keywords(task, **self._batch_keywords), 1)
            if single_observation_space(task) != self.observation_space:
                raise ValueError(f"bed_bank: the bed {str(path)!r} gives another observation space than "
                                 f"{str(files[0])!r}; a bank's beds must share one")
            self._scenes.append((task, batch))
        self._bed_index = 0

    def _start_episode(self):
        if not self._bed_files:
            return
        # a stream of its own, spawned off the env's: the episode's draws are left as they are
        stream = np.random.default_rng(self.np_random.bit_generator.seed_seq.spawn(1)[0])
        index = int(stream.integers(len(self._scenes)))
        if index != self._bed_index:
            self.task, self._batch = self._scenes[index]
            self._bed_index = index
            self._renderer = None  # drawn for the other bed's particles
            self._close_window()  # its frame may be another size

    def _episode_info(self):
        """The bed the episode plays, in the reset's info and the last step's."""
        if not self._bed_files:
            return {}
        return {"bed": bed_name(self._bed_files[self._bed_index])}


def refuse_bank(bed_bank):
    """A native vector env's refusal of a bank: its members share one bed."""
    if bed_bank is not None:
        raise ValueError(f"bed_bank draws a bed per episode, which a native vector env cannot: its members share "
                         f"one bed. Got bed_bank={bed_bank!r}; give bed_path for one bed, or vectorise single envs "
                         "(gym.make_vec(..., vectorization_mode='sync'), SB3's SubprocVecEnv)")

