"""The bank of settled beds: other packings of the shipped process bed's recipe
(:mod:`.process_bed`), each settled by the engine's own mechanics from a seed of its
own, shipped so that test episodes can play geometry no agent was trained or tuned on,
and agents can be fitted on more than one packing.

The committed learned agents and the shipped tuned baselines were fitted on the shipped
bed (seed 2026); ``sls_agents``' ``tuned/train-bank`` files and ``models/train-bank``
folder fit baselines and PPO on the train half instead. The bank's test beds are held
out from all of that. An episode's bed is chosen by its seed
(:func:`bed_of_episode`), so a benchmark run on the bank spreads its episodes evenly
over the beds and every agent plays each episode on the same one. The packings differ
in their solid fraction (0.540 shipped, 0.548–0.559 the test beds, 0.535–0.554 the train beds),
their surface and every particle's place, and that moves an episode's score by as much
as some claims between agents (``python -m sls_env.accuracy.bed_variation``).
"""

from importlib import resources
from pathlib import Path

BANK_SEEDS = {"test": (2027, 2028, 2029, 2030), "train": (2031, 2032, 2033, 2034)}
"""Packing seeds of the bank's beds (``python -m sls_env.dem.process_bed --seed S``), each
a 5000-sphere bed of the shipped recipe, in two halves: "test", the beds a benchmark run
plays with ``--bed-bank`` (held out from every fit), and "train", beds to train or tune
on when an agent should see more than one packing (``bed_bank="train"`` of LayerScan's
single envs). The shipped bed's own seed, 2026, is in neither."""


def bank_bed_path(seed):
    """The shipped file of the bank's bed packed from ``seed`` (one of :data:`BANK_SEEDS`),
    for ``bed_path`` of LayerScan-v1 and -v2."""
    known = BANK_SEEDS["test"] + BANK_SEEDS["train"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed not in known:
        raise ValueError(f"seed must be one of the bank's packing seeds {known}, got {seed!r}")
    return Path(str(resources.files(__package__).joinpath("data", "bank", f"process_bed_{seed}.npz")))


def bank_bed_paths(half="test"):
    """Every bed of one half of the bank ("test" or "train"), in the order of :data:`BANK_SEEDS`."""
    if half not in BANK_SEEDS:
        raise ValueError(f"half must be one of {tuple(BANK_SEEDS)}, got {half!r}")
    return tuple(bank_bed_path(seed) for seed in BANK_SEEDS[half])


def bed_name(path):
    """How a bed is named where an episode records which it played: its file's name
    without the extension (``process_bed_2027``)."""
    return Path(path).stem


def bed_of_episode(seed, bed_count):
    """The index of the bed the episode of ``seed`` plays among ``bed_count``: its seed
    modulo the count, so that consecutive test seeds share the beds out evenly and an
    episode's bed does not depend on which other episodes run beside it."""
    if isinstance(bed_count, bool) or not isinstance(bed_count, int) or bed_count < 1:
        raise ValueError(f"bed_count must be a whole number ≥ 1, got {bed_count!r}")
    return int(seed) % bed_count
