"""The committed learned models: ``models/<EnvName>/<difficulty>/<algo>/seed<k>.zip``
(package data of ``sls_agents``), each with its ``seed<k>.run.json``."""

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from sls_env.tasks.randomization import DEFAULT_DIFFICULTY

from ..common.names import ALGO_NAMES, ALGO_PATTERN
from ..learning.run_records import read_run_record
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


@dataclass(frozen=True)
class TrainedFor:
    """The task and difficulty a model was trained on, as its run record says."""

    env_id: str
    difficulty: str
    record: Path
    """The run record they were read from."""


def trained_for(model: str | Path) -> TrainedFor | None:
    """What ``model`` was trained on, from the first run record
    (:func:`~sls_agents.learning.run_records.run_record_paths`) that names its ``env_id``
    and ``difficulty``; None where there is none."""
    found = read_run_record(model)
    if found is None:
        return None
    record, path = found
    return TrainedFor(*trained_on(record), path)


def trained_on(record):
    """``(env_id, difficulty)`` a run record's training played: the difficulty its env
    keywords set, else its arguments', else sls-train's default."""
    args = record["args"]
    env_kwargs = record.get("env_kwargs") if isinstance(record.get("env_kwargs"), dict) else {}
    return str(args["env_id"]), str(env_kwargs.get("difficulty", args.get("difficulty", DEFAULT_DIFFICULTY)))
