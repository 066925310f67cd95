"""What ``sls-benchmark report`` reads of a run folder, and the checks that it adds up.

A run folder holds ``results.csv`` (one row per agent × training seed × episode) and
``benchmark.json`` (what was run: the agents, each one's training seeds, the test seeds).
The report believes neither alone: every agent the record lists must have exactly its
rows (one per training seed × test seed, no more, no fewer), no row may belong to an
agent it does not list, and every value must be one an episode can give. A folder that
fails is refused in one line naming the folder, the file and what does not add up.

Older runs wrote the damage column as ``degraded_fraction``; it is read as
``degraded_per_target``, the same number under the name that says what it counts.
Runs written before the kinetic damage column ``decomposed_per_target`` lack it (or
leave it empty): it is read as not measured (None), never as 0. Runs written before the
``params`` column (each episode's drawn parameters, a JSON object) read None there too;
where it is given, every row of a test seed must give the same draws: the agents and
training seeds of a run play the same episodes, which is what the paired comparison
rests on. Runs written before the severity and smoothness columns
(:data:`~sls_agents.benchmark.run.SEVERITY_COLUMNS`) read None there.
"""

import csv
import json
import math
from pathlib import Path
from typing import Any

from sls_env.dem.bed_bank import bed_of_episode

from .arguments import PROG, UsageError
from .run import REQUIRED_COLUMNS, SEVERITY_COLUMNS

LEGACY_COLUMNS = {"degraded_fraction": "degraded_per_target"}
"""Old results.csv column names → the names they are read under."""

FEW_EPISODES = 100
"""Fewer test episodes than this per agent and training seed, and the report warns that
its intervals and claims rest on too few (and marks each claim so): a difference of a few
thousandths in s, the size the learned agents' gains have, needs about this many paired
episodes to show."""

Row = dict[str, Any]


def read_run(directory: str | Path) -> tuple[dict[str, Any], list[Row]]:
    """A folder written by ``evaluate`` or ``run``: ``(header, rows)``, checked against
    each other (:func:`check_run`); a :class:`UsageError` if anything does not add up."""
    directory = Path(directory)
    csv_path, json_path = directory / "results.csv", directory / "benchmark.json"
    for path in (csv_path, json_path):
        if not path.is_file():
            raise UsageError(f"--runs {str(directory)!r} holds no {path.name}; give directories written by "
                             f"'{PROG} evaluate' or '{PROG} run'")
    try:
        header = json.loads(json_path.read_text())
    except json.JSONDecodeError as error:
        raise UsageError(f"{str(json_path)!r} is not valid JSON ({error})") from None
    with open(csv_path, newline="") as handle:
        reader = csv.DictReader(handle)
        reader.fieldnames = [LEGACY_COLUMNS.get(name, name) for name in reader.fieldnames or ()]
        if tuple(reader.fieldnames)[:8] != REQUIRED_COLUMNS:
            raise UsageError(f"{str(csv_path)!r} has columns {reader.fieldnames}; the first eight must be "
                             f"{', '.join(REQUIRED_COLUMNS)}")
        rows = []
        for line, raw in enumerate(reader, start=2):
            try:
                rows.append(_parse_row(raw))
            except ValueError as error:
                raise UsageError(f"{str(csv_path)!r} line {line}: {error}") from None
    if not rows:
        raise UsageError(f"{str(csv_path)!r} holds no episodes")
    problem = check_run(header, rows)
    if problem:
        raise UsageError(f"--runs {str(directory)!r}: results.csv does not match benchmark.json: {problem}")
    return header, rows


def _parse_row(raw: dict[str, str]) -> Row:
    def boolean(name):
        if raw[name] not in ("true", "false"):
            raise ValueError(f"{name} must be true or false, got {raw[name]!r}")
        return raw[name] == "true"

    def number(name, low=None, high=None):
        value = float(raw[name])
        if not math.isfinite(value) or (low is not None and value < low) or (high is not None and value > high):
            bounds = f"in [{low:g}, {high:g}]" if high is not None else f"≥ {low:g}" if low is not None else "finite"
            raise ValueError(f"{name} must be a finite number {bounds}, got {raw[name]!r}")
        return value

    training = raw.get("training_seed") or ""
    return {
        "agent": raw["agent"], "learned": boolean("learned"), "privileged": boolean("privileged"),
        "seed": int(raw["seed"]),
        "sintered_without_degradation": number("sintered_without_degradation", 0.0, 1.0),
        # degraded particles anywhere per target: may exceed 1, never below 0
        "degraded_per_target": number("degraded_per_target", 0.0),
        "energy_delivered_j": number("energy_delivered_j", 0.0),
        "normalized_score": number("normalized_score") if raw["normalized_score"] else None,
        # particles anywhere past the kinetic conversion mark per target: may exceed 1, never below 0
        "decomposed_per_target": number("decomposed_per_target", 0.0) if raw.get("decomposed_per_target") else None,
        "training_seed": int(training) if training else None,
        # the severity and smoothness of the episode, K·s, K and W: never below 0
        **{name: number(name, 0.0) if raw.get(name) else None for name in SEVERITY_COLUMNS},
        "params": _params(raw["params"]) if raw.get("params") else None,
        "bed": raw.get("bed") or None,
    }


def _params(text):
    try:
        params = json.loads(text)
    except json.JSONDecodeError:
        raise ValueError(f"params must be a JSON object, got {text!r}") from None
    if not isinstance(params, dict) or not all(
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            for value in params.values()):
        raise ValueError(f"params must be a JSON object of finite numbers, got {text!r}")
    return {str(name): float(value) for name, value in params.items()}


def check_run(header: dict[str, Any], rows: list[Row]) -> str:
    """What does not add up between a run's record and its rows, or ``""``: every agent
    the record lists has one row per training seed (one for an agent not learned) × test
    seed of the record, no row is missing, doubled or of an agent it does not list, and
    each row's flags are its agent's."""
    listed = {entry["agent"]: entry for entry in header.get("agents", [])}
    seeds = header.get("seeds")
    if not listed or not seeds:
        return "benchmark.json lists no agents or no test seeds"
    test_seeds = range(*seeds)
    present: dict[str, list[tuple]] = {}
    for row in rows:
        present.setdefault(row["agent"], []).append((row["training_seed"], row["seed"]))
    extra = sorted(set(present) - set(listed))
    if extra:
        return f"rows of agent(s) {', '.join(extra)}, which it does not list"
    absent = [name for name in listed if name not in present]
    if absent:
        return f"it lists agent(s) {', '.join(absent)}, which have no rows"
    for name, entry in listed.items():
        training_seeds = entry.get("training_seeds") or [None]
        expected = {(training, seed) for training in training_seeds for seed in test_seeds}
        found = present[name]
        if len(found) != len(set(found)):
            return f"agent {name!r} has {len(found) - len(set(found))} doubled row(s)"
        missing, unexpected = expected - set(found), set(found) - expected
        if missing or unexpected:
            return (f"agent {name!r} has {len(found)} rows where {len(expected)} are due "
                    f"({len(test_seeds)} test seeds × {len(training_seeds)} training seed(s))"
                    + (f"; missing {_cells(missing)}" if missing else "")
                    + (f"; not due {_cells(unexpected)}" if unexpected else ""))
        flags = {(row["learned"], row["privileged"]) for row in rows if row["agent"] == name}
        if flags != {(bool(entry.get("learned")), bool(entry.get("privileged")))}:
            return f"agent {name!r}'s learned/privileged columns are not those it records"
    given = [row for row in rows if row.get("params") is not None]
    if given and len(given) != len(rows):
        return f"{len(given)} of {len(rows)} rows give the episode's params; all or none must"
    draws = {}
    for row in given:
        first = draws.setdefault(row["seed"], row)
        if row["params"] != first["params"]:
            return (f"seed {row['seed']} drew other params for agent {row['agent']!r} than for "
                    f"{first['agent']!r}: its rows are not of the same episode")
    return _check_beds(header, rows)


def _check_beds(header: dict[str, Any], rows: list[Row]) -> str:
    """Every row plays the bed its seed picks among those the record lists, or none if it lists none."""
    names = [bed["name"] for bed in header.get("beds") or ()]
    listed = ", ".join(names) if names else "none, so the env's own"
    for row in rows:
        due = names[bed_of_episode(row["seed"], len(names))] if names else None
        if row.get("bed") != due:
            return (f"seed {row['seed']} of agent {row['agent']!r} played bed {row.get('bed')!r}, where the beds the "
                    f"record lists ({listed}) give it {due!r}")
    return ""


def _cells(cells: set[tuple]) -> str:
    def text(cell):
        training, seed = cell
        return f"seed {seed}" if training is None else f"training seed {training} × seed {seed}"

    shown = sorted(cells, key=lambda cell: (cell[0] is not None, cell[0] or 0, cell[1]))
    return ", ".join(text(cell) for cell in shown[:3]) + (f" and {len(shown) - 3} more" if len(shown) > 3 else "")


def episodes_per_seed(header: dict[str, Any]) -> int:
    """Test episodes each agent (and each learned agent's training seed) had in a run."""
    start, stop = header["seeds"]
    return stop - start
