"""How much LayerScan's outcome depends on which packing of its powder the beam scans:
the same episodes at fixed powers on the shipped process bed and on other packings of
the same recipe (``python -m sls_env.dem.process_bed --seed S --out FILE``, ten minutes
each, or the shipped bank's, :mod:`sls_env.dem.bed_bank`). For the benchmark's agents
rather than constant powers, ``sls-benchmark evaluate --bed-bank`` plays a run's episodes
on the bank and its report takes each claim on both.

``python -m sls_env.accuracy.bed_variation --beds FILE [FILE ...]`` runs LayerScan-v1's
task (:class:`~sls_env.tasks.layer_scan.MachineLayerScanTask`) at a difficulty, each
episode under a constant power, on each bed with the same seeds (so the same drawn path,
field and noise on each), and prints per bed and power the mean and standard deviation
over the episodes of s = sintered without degradation − degraded per target, and each
other bed's paired difference from the shipped one with its 95 % interval (the normal
approximation over the episodes). A bed's difference beside the episodes' own spread on
one bed says whether the packing is a source of variation the task should draw. A second
table takes each power against the first on the same episodes, a paired difference
between two constant controllers as the benchmark's claims are, and how much it moves
from one bed to another: a level shift that every controller shares cancels in such a
difference, a change of that difference does not.

Run with two packings of seeds 2027 and 2028 (solid fractions 0.548 and 0.553, the
shipped bed's 0.540) and 16 episodes (2026-12-25), when each packing's hatch was still
centred and fitted on its own box (it is now laid out on the shipped bed's area, so a run
now gives slightly other figures): at "easy", whose episodes share one
path and differ by little else, the beds moved s by −0.014 to +0.001 at 13, 16 and 19 W
(5 of 6 intervals excluding 0), up to seven times the episodes' own spread on one bed
(sd 0.0012–0.0027): there the packing is the larger source of variation. At "hard", where
the drawn paths spread s by 0.12, the beds moved it by −0.008 to +0.002 (1 of 6 intervals
excluding 0). The paired difference between two constant powers (16 and 19 W against
13 W) moved with the packing by −0.0086 to +0.0094 (4 of 8 intervals excluding 0, 2 at
each difficulty): as large as some of the paired differences between agents that the
benchmark reports on the one shipped bed, which may then not hold on another packing.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

DEFAULT_POWERS_W = (13.0, 16.0, 19.0)
"""Constant powers, W: about the best constant on the nominal hatch and 3 W either side."""

FIRST_SEED = 40000
"""The episodes' seeds count up from here (outside the benchmark's train, validation and
test ranges)."""


def scores(path, powers_w, seeds, difficulty):
    """``{power: s per episode}`` of the episodes ``seeds`` on the bed at ``path``, each
    at a constant power, one batch of ``len(seeds)`` members."""
    from ..envs.core import EpisodeBatch
    from ..tasks.layer_scan import MachineLayerScanTask

    batch = EpisodeBatch.for_task(MachineLayerScanTask(bed_path=path), len(seeds), difficulty=difficulty)
    result = {}
    for power in powers_w:
        batch.reset(np.ones(len(seeds), dtype=bool), [np.random.default_rng(seed) for seed in seeds])
        done = np.zeros(len(seeds), dtype=bool)
        score = np.zeros(len(seeds))
        while not done.all():
            _, _, terminated, truncated = batch.step(np.full(len(seeds), float(power)))
            ended = (terminated | truncated) & ~done
            if ended.any():  # read before the member's next reset: a batch does not reset itself
                summary = batch.episode_summary()
                now = summary["sintered_without_degradation"] - summary["degraded_per_target"]
                score[ended] = now[ended]
                done |= ended
        result[power] = score
    return result


def _mean_and_interval(values):
    half = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    return f"{values.mean():+.4f} [{values.mean() - half:+.4f}, {values.mean() + half:+.4f}]"


def report(names, results, powers_w, difficulty):
    """The Markdown tables of :func:`scores` per bed (``names[0]`` the reference): each
    bed's s and its paired difference from the reference, then each power's contrast
    with the first power (two controllers' paired difference, as the benchmark's claims
    are) and how much that contrast moves from the reference bed."""
    lines = [f"LayerScan-v1 at {difficulty}, {len(results[0][powers_w[0]])} episodes a bed, the same seeds on each:",
             "", "| power (W) | bed | s, mean | s, sd over episodes | paired difference from the first, mean "
             "[95 %] |", "|---|---|---|---|---|"]
    for power in powers_w:
        base = results[0][power]
        for name, result in zip(names, results, strict=True):
            s = result[power]
            paired = "–" if result is results[0] else _mean_and_interval(s - base)
            lines.append(f"| {power:g} | {name} | {s.mean():.4f} | {s.std(ddof=1):.4f} | {paired} |")
    first = powers_w[0]
    lines += ["", f"Each power against {first:g} W on the same episodes (a paired difference between two constant "
              "controllers), and how that difference moves from the first bed's:", "",
              f"| power (W) | bed | s − s at {first:g} W [95 %] | its change from the first bed's [95 %] |",
              "|---|---|---|---|"]
    for power in powers_w[1:]:
        base = results[0][power] - results[0][first]
        for name, result in zip(names, results, strict=True):
            contrast = result[power] - result[first]
            moved = "–" if result is results[0] else _mean_and_interval(contrast - base)
            lines.append(f"| {power:g} | {name} | {_mean_and_interval(contrast)} | {moved} |")
    return "\n".join(lines)


def main(argv=None):
    from ..tasks.randomization import DIFFICULTIES

    parser = argparse.ArgumentParser(
        prog="python -m sls_env.accuracy.bed_variation",
        description="Run the same LayerScan-v1 episodes at constant powers on the shipped process bed and on other "
                    "packings of its recipe (written by python -m sls_env.dem.process_bed --seed S --out FILE), and "
                    "print each bed's s = clean - degraded and its paired difference from the shipped bed.")
    parser.add_argument("--beds", nargs="+", type=Path, required=True, metavar="FILE",
                        help="the other packings' .npz files")
    parser.add_argument("--powers", nargs="+", type=float, default=list(DEFAULT_POWERS_W), metavar="W",
                        help="constant powers, W (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=8, help="episodes a bed and power (default: %(default)s)")
    parser.add_argument("--difficulty", default="easy", help=f"one of {', '.join(DIFFICULTIES)} (default: easy)")
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be at least 2 (a spread needs two), got {args.episodes}")
    if args.difficulty not in DIFFICULTIES:
        parser.error(f"--difficulty must be one of {', '.join(DIFFICULTIES)}, got {args.difficulty!r}")
    from ..tasks.layer_scan import MachineLayerScanTask

    highest = MachineLayerScanTask.default_max_power_w
    for power in args.powers:
        if not 0.0 <= power <= highest:
            parser.error(f"--powers must lie in [0, {highest:g}] W (the task's largest power), got {power:g}")
    for path in args.beds:
        if not path.is_file():
            parser.error(f"--beds: no file {path}")
    seeds = list(range(FIRST_SEED, FIRST_SEED + args.episodes))
    names = ["shipped", *(str(path) for path in args.beds)]
    results = []
    for path in (None, *args.beds):
        try:
            results.append(scores(path, args.powers, seeds, args.difficulty))
        except (OSError, KeyError, ValueError) as error:
            parser.error(f"--beds: could not use {path} as a bed: {error}")
    print(report(names, results, args.powers, args.difficulty))
    return 0


if __name__ == "__main__":
    sys.exit(main())
