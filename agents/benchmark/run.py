"""A benchmark run of one task × difficulty: its cells swept, their episodes scored, and
``results.csv`` and ``benchmark.json`` written.

The score of an episode is s = sintered_without_degradation − degraded_per_target;
``normalized_score`` rescales it so that the best constant power's mean is 0 and the
privileged MPC's mean is 1 on the same seeds."""

import csv
import io
import json
import math
import subprocess
from pathlib import Path

import numpy as np

from sls_env.dem.bed_bank import bed_name

from ..common.atomic import write_text_atomically
from ..common.names import CONSTANT_REFERENCE, PRIVILEGED_REFERENCE
from .arguments import warn
from .cells import RunFolder, file_digest
from .distribution import task_ranges
from .executors import InProcess, run_sweep
from .models import committed_models, display_path
from .plan import announce, load_baselines, plan_cells, plan_entries

COLUMNS = ("agent", "learned", "privileged", "seed", "sintered_without_degradation", "degraded_per_target",
           "energy_delivered_j", "normalized_score", "training_seed", "decomposed_per_target", "params",
           "severity_k_s", "peak_excess_k", "power_swing_w", "bed")
"""results.csv's columns; readers may rely on the first eight, in this order.
``decomposed_per_target`` (damage by PA12's decomposition kinetics, beside the window's
``degraded_per_target``; ``sls_env.dem.decomposition``) came later: runs written before
it lack the column, and a reader takes it as not measured there. ``params``, later still,
is the episode's drawn parameters (``info["params"]`` at its reset) as a JSON object:
what tells in- from out-of-distribution episodes; runs written before it lack it. Later
again: ``severity_k_s`` (the bed's degree-seconds above the window's upper edge, K·s),
``peak_excess_k`` (the hottest peak's excess over it, K) and ``power_swing_w`` (the
mean |ΔP| between consecutive control steps, W); runs written before them lack them.
Last, ``bed``: the bed file the episode played (its name without ``.npz``), where the run
was given beds (``--beds``, ``--bed-bank``), else empty: the env's own bed."""

REQUIRED_COLUMNS = COLUMNS[:8]
SEVERITY_COLUMNS = ("severity_k_s", "peak_excess_k", "power_swing_w")
"""The columns of how badly and how smoothly (see :data:`COLUMNS`)."""


def physical_score(sintered, degraded):
    return np.asarray(sintered, float) - np.asarray(degraded, float)


def normalized_scores(rows):
    """Fill each row's ``normalized_score`` from the two references' mean physical score.
    Returns ``(constant_mean, privileged_mean)``, or a string saying why there is none."""
    by_agent = {}
    for row in rows:
        by_agent.setdefault(row["agent"], []).append(physical_score(row["sintered_without_degradation"],
                                                                    row["degraded_per_target"]))
    absent = [name for name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE) if name not in by_agent]
    if absent:
        reason = f"normalized_score left empty: reference agent(s) {', '.join(absent)} not evaluated"
    else:
        constant, privileged = (float(np.mean(by_agent[name])) for name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE))
        if math.isclose(privileged, constant, abs_tol=1e-12):
            reason = (f"normalized_score left empty: {PRIVILEGED_REFERENCE} and {CONSTANT_REFERENCE} have the same "
                      f"mean score ({constant:.6g}), so the scale is undefined")
        else:
            for row in rows:
                score = physical_score(row["sintered_without_degradation"], row["degraded_per_target"])
                row["normalized_score"] = float((score - constant) / (privileged - constant))
            return constant, privileged
    for row in rows:
        row["normalized_score"] = None
    return reason


def collect(entries, cells, records, failures, out, seeds):
    """The rows, the agents' descriptions and the skipped agents of a finished sweep.
    An agent with a failed cell is left out whole (its other cells' records stay in the
    run folder, so that running again redoes only the failed one)."""
    folder = RunFolder(out)
    rows, meta, skipped = [], [], []
    for entry in entries:
        entry_cells = [cell for cell in cells if cell.agent == entry.name]
        broken = [cell for cell in entry_cells if cell.key not in records]
        if broken:
            reasons = "; ".join(
                f"{cell.label}: {failures[cell.key]['error'] if cell.key in failures else 'not run'}"
                + (f" (traceback in {_relative_to(folder.error_path(cell), out)})" if cell.key in failures else "")
                for cell in broken)
            skipped.append({"agent": entry.name, "reason": reasons})
            warn(f"agent {entry.name!r} failed and is skipped ({reasons})")
            continue
        entry_records = [records[cell.key] for cell in entry_cells]
        entry_rows = [dict(row) for record in entry_records for row in record["rows"]]
        rows += entry_rows
        description = {
            "agent": entry.name, "description": entry_records[0]["description"],
            "learned": entry_rows[0]["learned"], "privileged": entry_rows[0]["privileged"], "episodes": len(seeds),
            "training_seeds": sorted(cell.training_seed for cell in entry_cells) if entry.learned else [],
            "models": [display_path(record["model"]) for record in entry_records if record.get("model")],
            "wall_time_s": round(sum(record["evaluation_wall_time_s"] for record in entry_records), 1),
        }
        training = sum(record["training_wall_time_s"] for record in entry_records)
        if training:
            description["training_wall_time_s"] = round(training, 1)
        meta.append(description)
    return rows, meta, skipped


def _relative_to(path, out):
    try:
        return str(Path(path).relative_to(out))
    except ValueError:
        return str(path)


def write_results(out, rows, header):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    columns = COLUMNS
    table = io.StringIO(newline="")
    writer = csv.writer(table)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_value(row.get(column)) for column in columns])
    # whole or not at all, as the cells' records: a full disk leaves no half table to be read as a whole one
    write_text_atomically(out / "results.csv", table.getvalue())
    write_text_atomically(out / "benchmark.json", json.dumps(header, indent=2) + "\n")
    return out / "results.csv"


def _csv_value(value):
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True)
    return str(value)


def run_benchmark(env_id, difficulty, split, seeds, out, names=None, models=None, baselines=None, progress=True,
                  command=None, executor=None, beds=(), tuned=None, trained=None):
    """Run every cell (each baseline, each learned agent × training seed) with
    ``executor`` (default: in this process), keeping each cell's record under ``out`` as
    it finishes and skipping those an earlier run finished; then write
    ``out/results.csv`` and ``out/benchmark.json``. With ``beds`` (bed files), each
    episode plays the one its seed picks; with ``tuned`` (a
    :class:`~sls_agents.controllers.tuned.TunedFile`), the baselines are those it tunes;
    with ``trained`` (a :class:`~sls_agents.benchmark.retrained.ModelsFolder`), ``models``
    are its models, and the run records what they were trained on.
    Returns ``(rows, failures)``, the failed cells' outcomes by cell key."""
    commit = _commit()  # before the work: a colleague's commit during a long run is not what ran
    baselines = load_baselines() if baselines is None else baselines
    models = committed_models(env_id, difficulty) if models is None else models
    entries, missing = plan_entries(names, baselines, models)
    cells = plan_cells(entries, env_id, difficulty, split, seeds, beds, tuned)
    executor = executor or InProcess()
    records, failures = run_sweep(cells, out, executor, progress=progress, announce=announce)
    rows, meta, skipped = collect(entries, cells, records, failures, out, seeds)
    if any(row.get("params") is None for row in rows) and any(row.get("params") is not None for row in rows):
        # cells finished before their rows recorded the draws: a column half filled would read as a broken run
        warn("some cells' records predate the params column; results.csv leaves it empty for every row")
        for row in rows:
            row["params"] = None
    reference = normalized_scores(rows)
    if isinstance(reference, str):
        warn(reference)
        normalization = {"available": False, "reason": reference}
    else:
        normalization = {"available": True, "constant_mean_score": reference[0], "privileged_mean_score": reference[1]}
    header = {
        "env_id": env_id, "difficulty": difficulty, "split": split, "seeds": [seeds.start, seeds.stop],
        "agents": meta, "not_available": missing, "skipped": skipped, "normalized_score": normalization,
        "command": command, "commit": commit, "executor": executor.description,
        "train_ranges": task_ranges(env_id, difficulty, "train"),
    }
    if beds:  # a run on the env's own bed records no beds, as before they could be given
        header["beds"] = [{"name": bed_name(path), "sha256": file_digest(path)} for path in beds]
    if tuned is not None:  # and one of the shipped tuning records none
        header["tuned"] = tuned_record(tuned)
    if trained is not None:  # and one of the committed models records none
        header["models"] = trained.record(_shown(trained.folder))
    path = write_results(out, rows, header)
    print(f"wrote {path} ({len(rows)} rows) and {Path(out) / 'benchmark.json'}")
    if failures:
        failed = ", ".join(cell.label for cell in cells if cell.key in failures)
        warn(f"{len(failures)} of {len(cells)} cells failed: {failed}; "
             f"run the same command again to redo only them")
    return rows, failures


def tuned_record(tuned):
    """What a run of the baselines of ``tuned`` (a :class:`~sls_agents.controllers.tuned.TunedFile`)
    records of that tuning: the file, its digest, and each validated baseline's validation
    score and the beds it was tuned on (empty: the env's own), which the report chooses its
    reference by and names."""
    baselines = tuned.table.get("baselines", {})
    return {"file": _shown(tuned.shown), "sha256": tuned.sha256,
            "baselines": {name: {"validation_score": float(record["validation"]["score"]),
                                 "beds": list(record["validation"].get("beds", []))}
                          for name, record in baselines.items()
                          if isinstance(record, dict) and "score" in record.get("validation", {})}}


def _shown(path):
    """``path`` as a run records it: relative to the working folder where it lies under it
    (a checkout's ``agents/tuned/train-bank/…``), else its file name alone, so that a
    record names no folder of the machine it ran on."""
    path = Path(path)
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.name


def _commit():
    """The commit the code ran at, ``-dirty`` if a tracked file outside docs/ differs from
    it: the reports and figures under docs/ are what a run writes, not what it runs."""
    folder = Path(__file__).parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short=7", "HEAD"], cwd=folder, capture_output=True, text=True,
                              timeout=10)
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ":(top)",
                                  ":(top,exclude)docs"], cwd=folder, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0 or not head.stdout.strip():
        return None
    return head.stdout.strip() + ("-dirty" if changed.stdout.strip() else "")
