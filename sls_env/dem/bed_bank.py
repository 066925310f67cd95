"""The bank of settled beds: other packings of the shipped process bed's recipe
(:mod:`.process_bed`), each settled by the engine's own mechanics from a seed of its
own, shipped so that test episodes can play geometry no agent was trained or tuned on.

Every learned agent and every tuned baseline was fitted on the shipped bed (seed 2026);
the bank's beds are held out from all of that. An episode's bed is chosen by its seed
(:func:`bed_of_episode`), so a benchmark run on the bank spreads its episodes evenly
over the beds and every agent plays each episode on the same one. The packings differ
in their solid fraction (0.540 shipped; the bank's are in :data:`BANK_SEEDS`' files),
their surface and every particle's place, and that moves an episode's score by as much
as some claims between agents (``python -m sls_env.accuracy.bed_variation``).
"""

from importlib import resources
from pathlib import Path

BANK_SEEDS = (2027, 2028, 2029, 2030)
"""Packing seeds of the bank's beds (``python -m sls_env.dem.process_bed --seed S``),
each a 5000-sphere bed of the shipped recipe; the shipped bed's own seed, 2026, is not
one of them."""


def bank_bed_path(seed):
    """The shipped file of the bank's bed packed from ``seed`` (one of :data:`BANK_SEEDS`),
    for ``bed_path`` of LayerScan-v1 and -v2."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed not in BANK_SEEDS:
        raise ValueError(f"seed must be one of the bank's packing seeds {BANK_SEEDS}, got {seed!r}")
    return Path(str(resources.files(__package__).joinpath("data", "bank", f"process_bed_{seed}.npz")))


def bank_bed_paths():
    """Every bed of the bank, in the order of :data:`BANK_SEEDS`."""
    return tuple(bank_bed_path(seed) for seed in BANK_SEEDS)


def bed_of_episode(seed, bed_count):
    """The index of the bed the episode of ``seed`` plays among ``bed_count``: its seed
    modulo the count, so that consecutive test seeds share the beds out evenly and an
    episode's bed does not depend on which other episodes run beside it."""
    if isinstance(bed_count, bool) or not isinstance(bed_count, int) or bed_count < 1:
        raise ValueError(f"bed_count must be a whole number ≥ 1, got {bed_count!r}")
    return int(seed) % bed_count
