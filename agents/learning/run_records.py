"""Where a trained model's run record lies, and reading it: the record that ``sls-train``
writes (``run.json``) and a committed model keeps beside it (``seed<k>.run.json``)."""

import json
from pathlib import Path


def run_record_paths(model: Path) -> tuple[Path, ...]:
    """Where a model's run record may lie: ``seed<k>.run.json`` beside a committed
    ``seed<k>.zip``, ``run.json`` beside ``final_model.zip``, or one folder up for what
    a run keeps below its own (``eval/best_model.zip``, ``checkpoints/``)."""
    model = Path(model)
    return model.with_name(f"{model.stem}.run.json"), model.parent / "run.json", model.parent.parent / "run.json"


def read_run_record(model) -> tuple[dict, Path] | None:
    """The first run record of :func:`run_record_paths` that is a training run's (a JSON
    object whose ``args`` name an ``env_id``), with its path; None where there is none."""
    for path in run_record_paths(Path(model)):
        try:
            record = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        args = record.get("args") if isinstance(record, dict) else None
        if isinstance(args, dict) and "env_id" in args:
            return record, path
    return None
