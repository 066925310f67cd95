"""The training curves and training times of the committed learned agents:
``python -m sls_agents.benchmark.training_curves [--out FIGURES_DIR]``.

For each task × difficulty with committed models, the validation return (the train
split's validation seeds, 10000 onwards) against env steps of every training seed, one
panel per task × difficulty and one colour per algorithm, written to
``docs/figures/agents/training_curves.png``; and a markdown table of each algorithm's
training wall time per seed (median and range over its seeds, from the run records).
"""

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .models import committed_models

TASKS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1", "sls_env/ScanTrack-v2", "sls_env/LayerScan-v0",
         "sls_env/LayerScan-v1")
DIFFICULTIES = ("easy", "medium", "hard")


def plot_training_curves(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(env_id, difficulty, models) for env_id in TASKS for difficulty in DIFFICULTIES
              if (models := committed_models(env_id, difficulty))]
    if not panels:
        raise ValueError("no committed models to plot")
    columns = min(3, len(panels))
    rows = -(-len(panels) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.8 * columns, 3.6 * rows), squeeze=False)
    for axis in axes.flat[len(panels):]:
        axis.set_visible(False)
    for axis, (env_id, difficulty, models) in zip(axes.flat, panels):
        for colour, (algo, seeds) in enumerate(sorted(models.items())):
            for index, (_, path) in enumerate(sorted(seeds.items())):
                record = Path(str(path)).with_suffix(".evaluations.npz")
                if not record.is_file():
                    continue
                data = np.load(record)
                axis.plot(data["timesteps"], data["results"].mean(axis=1), marker="o", markersize=3, lw=1,
                          color=f"C{colour}", alpha=0.8, label=algo if index == 0 else None)
        axis.set(title=f"{env_id.split('/')[-1]}, {difficulty}", xlabel="env steps", ylabel="validation return")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    figure.savefig(out / "training_curves.png", dpi=120)
    plt.close(figure)
    return out / "training_curves.png"


def training_times():
    """``[(task, difficulty, algo, steps, wall times in s)]`` of the committed models whose
    run records hold a wall time (a run continued past its first end holds none)."""
    table = []
    for env_id in TASKS:
        for difficulty in DIFFICULTIES:
            for algo, seeds in sorted(committed_models(env_id, difficulty).items()):
                records = [json.loads(Path(str(path)).with_suffix(".run.json").read_text()) for path in seeds.values()
                           if Path(str(path)).with_suffix(".run.json").is_file()]
                walls = [record["wall_time_s"] for record in records if record.get("wall_time_s")]
                steps = sorted({record["args"]["total_timesteps"] for record in records})
                if walls:
                    table.append((env_id.split("/")[-1], difficulty, algo, steps, walls))
    return table


def training_time_table(table):
    lines = ["| task | difficulty | agent | steps | seeds timed | wall time per seed, median [min, max] (s) |",
             "|---|---|---|--:|--:|--:|"]
    for task, difficulty, algo, steps, walls in table:
        lines.append(f"| {task} | {difficulty} | {algo} | {', '.join(f'{s:,}' for s in steps)} | {len(walls)} | "
                     f"{np.median(walls):.0f} [{min(walls):.0f}, {max(walls):.0f}] |")
    return "\n".join(lines)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="python -m sls_agents.benchmark.training_curves",
        description="Draw the validation return against env steps of every committed learned model (one panel per "
                    "task × difficulty) and print a Markdown table of their training wall times per seed, from the "
                    "run records beside the models.")
    parser.add_argument("--out", type=Path, default=Path("runs/training_curves"),
                        help="folder for training_curves.png (default: %(default)s; docs/agents.md's figure is "
                        "redrawn with --out docs/figures/agents)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    print(f"wrote {plot_training_curves(args.out)}")
    print(training_time_table(training_times()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
