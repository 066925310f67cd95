"""The training curves of the committed learned agents: ``python -m sls_agents.report``.

For each task × difficulty with committed models, the validation return (the train
split's validation seeds, 10000 onwards) against env steps of every training seed,
one panel per task × difficulty and one colour per algorithm; written to
``docs/figures/agents/training_curves.png``.
"""

import sys
from pathlib import Path

import numpy as np

from .benchmark import committed_models

TASKS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1")
DIFFICULTIES = ("easy", "medium", "hard")


def plot_training_curves(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(env_id, difficulty, models) for env_id in TASKS for difficulty in DIFFICULTIES
              if (models := committed_models(env_id, difficulty))]
    if not panels:
        raise ValueError("no committed models to plot")
    figure, axes = plt.subplots(1, len(panels), figsize=(4.8 * len(panels), 3.6), squeeze=False)
    for axis, (env_id, difficulty, models) in zip(axes[0], panels):
        for colour, (algo, seeds) in enumerate(sorted(models.items())):
            for index, (seed, path) in enumerate(sorted(seeds.items())):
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


def main(argv=None):
    out = Path(argv[0]) if argv else Path("docs/figures/agents")
    print(f"wrote {plot_training_curves(out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
