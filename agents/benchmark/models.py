"""The committed learned models: ``models/<EnvName>/<difficulty>/<algo>/seed<k>.zip``
(package data of ``sls_agents``), each with its ``seed<k>.run.json``."""

import re
from importlib import resources
from pathlib import Path

from ..common.names import ALGO_NAMES, ALGO_PATTERN
from .arguments import warn

MODELS_ROOT = Path(__file__).resolve().parent.parent / "models"
"""Committed models: ``<EnvName>/<difficulty>/<algo>/seed<k>.zip`` with ``seed<k>.run.json``."""


def committed_models(env_id, difficulty, root=MODELS_ROOT):
    """``{algo: {training_seed: path}}`` of the models committed for a task × difficulty."""
    folder = Path(root) / env_id.split("/")[-1] / difficulty
    found = {}
    if not folder.is_dir():
        return found
    for algo_dir in sorted(path for path in folder.iterdir() if path.is_dir()):
        if not ALGO_PATTERN.match(algo_dir.name):
            warn(f"ignoring {str(algo_dir)!r}: a learned agent's folder is {ALGO_NAMES}")
            continue
        seeds = {}
        for model in algo_dir.glob("seed*.zip"):
            match = re.fullmatch(r"seed(\d+)\.zip", model.name)
            if match:
                seeds[int(match.group(1))] = model
        if seeds:
            found[algo_dir.name] = dict(sorted(seeds.items()))
    return found


def committed_model_path(env_id, difficulty="hard", algo="ppo", training_seed=0):
    """Where a trained model shipped for ``env_id`` lies:
    ``models/<EnvName>/<difficulty>/<algo>/seed<k>.zip``."""
    return resources.files("sls_agents").joinpath("models", env_id.split("/")[-1], difficulty, algo,
                                                  f"seed{training_seed}.zip")


def display_path(path):
    path = Path(path).resolve()
    try:
        return str(path.relative_to(MODELS_ROOT.parent.parent))
    except ValueError:
        return str(path)
