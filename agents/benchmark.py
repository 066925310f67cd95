"""``sls-benchmark``: every committed controller on the same test seeds, and the report.

Three subcommands:

- ``evaluate`` runs every registered baseline (:data:`sls_agents.registry.BASELINES`)
  and every committed learned model of one task × difficulty, each training seed
  apart, on test seeds nothing was trained or tuned on, and writes ``results.csv`` (one
  row per agent × training seed × episode) and ``benchmark.json`` (what was run and
  skipped, and the references of the normalised score).
- ``report`` turns one or more such directories into a markdown page with a table and a
  figure per task × difficulty, 95 % bootstrap intervals, and plain statements of who
  beats whom and whether the scan task needs feedback at all.
- ``run`` trains the learned agents a directory lacks (``sls-train``'s own ``train``),
  using committed models where they exist, and then evaluates as ``evaluate`` does.

``evaluate`` and ``run`` work in cells (:mod:`sls_agents.cells`): one per baseline and
one per learned agent × training seed, each trained (where ``run`` must) and evaluated
on its own. They run in this process, or as Ray tasks with ``--ray`` or
``--ray-address`` (:mod:`sls_agents.distributed`), to the same results bit for bit;
each finished cell is kept under ``--out/cells/`` at once, and a command run again
skips the cells it finished.

The score of an episode is s = sintered_without_degradation − degraded_fraction: what
was sintered cleanly minus what was burnt (per target; burnt particles outside the
targets count too, so s can fall below −1). ``normalized_score`` rescales it so that the
best constant power's mean is 0 and the privileged MPC's mean is 1 on the same seeds:
a controller's share of the gap between doing nothing clever and knowing everything.
"""

import argparse
import contextlib
import csv
import json
import math
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sls_env.cli.checks import check_out_dir as shared_check_out_dir

from .cli import needs_train_extra
from .seeds import TEST_SEED_BASE

PROG = "sls-benchmark"

COLUMNS = ("agent", "learned", "privileged", "seed", "sintered_without_degradation", "degraded_fraction",
           "energy_delivered_j", "normalized_score", "training_seed")
"""results.csv's columns; readers may rely on the first eight, in this order."""

REQUIRED_COLUMNS = COLUMNS[:8]

EXPECTED_BASELINES = ("best-constant", "feedforward", "pid", "pid+feedforward", "open-loop-cem", "mpc", "mpc-privileged")
"""The baselines the benchmark is defined with, in the order tables list them."""

CONSTANT_REFERENCE = "best-constant"
PRIVILEGED_REFERENCE = "mpc-privileged"

OPEN_LOOP_AGENTS = ("best-constant", "feedforward", "open-loop-cem")
"""Agents whose power never depends on a measured temperature (the feedforward follows the
beam's speed, which the scan path fixes in advance): a task they solve needs no feedback."""

FEEDBACK_TASK = ("sls_env/ScanTrack-v1", "hard")
FEEDBACK_THRESHOLD = 0.80
"""The 'task needs feedback' check: no open-loop agent reaches this mean share sintered
without degradation on ScanTrack hard."""

BEHAVIOUR_FIGURE = "behaviour_ScanTrack-v1_hard.png"
"""The behaviour figure (:mod:`sls_agents.behaviour`) the report shows when it is there."""

LEARNED_ALGOS = ("ppo", "ppo-stack4", "ppo-residual")
"""What ``run`` trains by default: PPO on single observations, on the last four, and as
a residual on the tuned pid+feedforward (:mod:`sls_agents.residual`)."""

_ALGO_PATTERN = re.compile(r"^ppo(-residual)?(?:-stack([1-9][0-9]*))?$")
ALGO_NAMES = "'ppo', 'ppo-residual', 'ppo-stack<N>' or 'ppo-residual-stack<N>'"

MODELS_ROOT = Path(__file__).resolve().with_name("models")
"""Committed models: ``<EnvName>/<difficulty>/<algo>/seed<k>.zip`` with ``seed<k>.run.json``."""

BOOTSTRAP_RESAMPLES = 5000
BOOTSTRAP_SEED = 20_250
"""Fixed, so that the same runs give the same report to the last digit."""

CONFIDENCE = 0.95

TASK_ORDER = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1")
DIFFICULTY_ORDER = ("easy", "medium", "hard")


class UsageError(Exception):
    """A bad command line: reported as one line and exit status 2, before any work."""


# ---------------------------------------------------------------------------- arguments

def parse_seed_range(text, option="--seeds", minimum=TEST_SEED_BASE):
    """``"A:B"`` → ``range(A, B)`` (half-open), with ``minimum ≤ A < B``."""
    allowed = f"A:B with integers {minimum} ≤ A < B (half-open: seeds A … B−1)"
    match = re.fullmatch(r"\s*(-?\d+)\s*:\s*(-?\d+)\s*", str(text))
    if not match:
        raise UsageError(f"{option} must be {allowed}, got {text!r}")
    start, stop = int(match.group(1)), int(match.group(2))
    if start < minimum or stop <= start:
        raise UsageError(f"{option} must be {allowed}, got {text!r}")
    return range(start, stop)


def check_env_id(env_id):
    from .cli import sls_env_ids

    known = sls_env_ids()
    if env_id not in known:
        raise UsageError(f"unknown env id {env_id!r}; known ids are {', '.join(known)}")
    return env_id


def check_out_dir(path, option="--out"):
    """``path`` is, or can be made, a writable directory (the commands' shared check), as
    a usage error."""
    try:
        return shared_check_out_dir(path, option)
    except ValueError as error:
        raise UsageError(str(error)) from None


def check_out_file(path, option="--out"):
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} {str(path)!r} is a directory; give the markdown file to write")
    check_out_dir(path.parent, option)
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{option} {str(path)!r} is not writable")
    return path


def _algo_match(algo):
    match = _ALGO_PATTERN.match(algo)
    if not match:
        raise ValueError(f"learned agent name must be {ALGO_NAMES} with N ≥ 1, got {algo!r}")
    return match


def frame_stack_of(algo):
    """The frame stack a learned agent's name implies: ``ppo`` 1, ``ppo-stack<N>`` N."""
    return int(_algo_match(algo).group(2) or 1)


def is_residual(algo):
    """Whether a learned agent's name says it is a residual policy (``ppo-residual…``)."""
    return bool(_algo_match(algo).group(1))


def training_flags(algo):
    """The sls-train flags a learned agent's name implies."""
    return ["--frame-stack", str(frame_stack_of(algo))] + (["--residual"] if is_residual(algo) else [])


# ---------------------------------------------------------------------------- agents

def load_baselines():
    """The registered baselines, ``{name: builder(env_id, difficulty, env)}``."""
    try:
        from .registry import BASELINES
    except ImportError as error:
        # learned models can still be benchmarked without it
        warn(f"no baselines: sls_agents.registry cannot be imported ({error})")
        return {}
    return dict(BASELINES)


def committed_models(env_id, difficulty, root=MODELS_ROOT):
    """``{algo: {training_seed: path}}`` of the models committed for a task × difficulty."""
    folder = Path(root) / env_id.split("/")[-1] / difficulty
    found = {}
    if not folder.is_dir():
        return found
    for algo_dir in sorted(path for path in folder.iterdir() if path.is_dir()):
        if not _ALGO_PATTERN.match(algo_dir.name):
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


def load_learned_agent(path, algo, env, env_id, difficulty):
    """The committed model at ``path`` as an agent on ``env``; a residual one (by its
    folder's name) on the tuned base of ``env_id`` at ``difficulty``."""
    from .evaluate import load_ppo_agent
    from .residual import augmented_space

    seen = augmented_space(env.single_observation_space) if is_residual(algo) else None
    agent = load_ppo_agent(path, algo, env, seen)
    expected = frame_stack_of(algo)
    if agent.frame_stack != expected:
        raise ValueError(f"model {str(path)!r} stacks {agent.frame_stack} observations, but its folder {algo!r} "
                         f"says {expected}")
    return on_its_base(agent, algo, env, env_id, difficulty)


def on_its_base(agent, algo, env, env_id, difficulty):
    """A learned ``agent`` as the benchmark runs it: a residual one (by its algo's name) on
    the tuned base of ``env_id`` at ``difficulty``, any other as it is."""
    from .residual import ResidualPPOAgent, build_base

    return ResidualPPOAgent(agent, build_base(env_id, difficulty, env), algo) if is_residual(algo) else agent


@dataclass
class Entry:
    """One agent of a benchmark: a baseline, or a learned algo with its training seeds."""

    name: str
    builder: object = None
    models: dict = field(default_factory=dict)

    @property
    def learned(self):
        return bool(self.models)


def check_agent_names(names, baselines, models):
    """Every name is a baseline of the benchmark, a registered one or a learned algo."""
    known = set(baselines) | set(models) | set(EXPECTED_BASELINES)
    unknown = [name for name in names or () if name not in known]
    if unknown:
        raise UsageError(f"unknown agent(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}")


def plan_entries(names, baselines, models):
    """The entries to evaluate, references first (their means define the normalised
    score of the others), then the rest in the benchmark's order. ``names`` None means
    everything available; unavailable expected baselines are warned about and skipped."""
    available = list(baselines) + list(models)
    if names is None:
        wanted = list(EXPECTED_BASELINES) + [name for name in baselines if name not in EXPECTED_BASELINES] + list(models)
    else:
        check_agent_names(names, baselines, models)
        wanted = list(dict.fromkeys(names))
        # the normalised score is defined by these two; evaluate them whatever was asked
        for reference in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE):
            if reference not in wanted:
                wanted.append(reference)
    missing = [name for name in wanted if name not in available]
    for name in missing:
        warn(f"agent {name!r} is not registered or committed for this task; skipping it")
    wanted = [name for name in wanted if name in available]
    wanted.sort(key=lambda name: (name not in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE),))
    entries = [Entry(name, builder=baselines.get(name), models=models.get(name, {})) for name in wanted]
    return entries, missing


# ---------------------------------------------------------------------------- evaluation

def physical_score(sintered, degraded):
    return np.asarray(sintered, float) - np.asarray(degraded, float)


def normalized_scores(rows):
    """Fill each row's ``normalized_score`` from the two references' mean physical score.
    Returns ``(constant_mean, privileged_mean)``, or a string saying why there is none."""
    by_agent = {}
    for row in rows:
        by_agent.setdefault(row["agent"], []).append(physical_score(row["sintered_without_degradation"],
                                                                    row["degraded_fraction"]))
    absent = [name for name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE) if name not in by_agent]
    if absent:
        reason = f"normalized_score left empty: reference agent(s) {', '.join(absent)} not evaluated"
    else:
        constant, privileged = (float(np.mean(by_agent[name])) for name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE))
        if math.isclose(privileged, constant, abs_tol=1e-12):
            reason = (f"normalized_score left empty: {PRIVILEGED_REFERENCE} and {CONSTANT_REFERENCE} have the same mean "
                      f"score ({constant:.6g}), so the scale is undefined")
        else:
            for row in rows:
                score = physical_score(row["sintered_without_degradation"], row["degraded_fraction"])
                row["normalized_score"] = float((score - constant) / (privileged - constant))
            return constant, privileged
    for row in rows:
        row["normalized_score"] = None
    return reason


def plan_cells(entries, env_id, difficulty, split, seeds):
    """One :class:`~sls_agents.cells.Cell` per baseline and per learned agent × training
    seed, in the entries' order."""
    from .cells import Cell, reusable_model

    seeds = tuple(int(seed) for seed in seeds)
    task = {"env_id": env_id, "difficulty": difficulty, "split": split, "seeds": seeds}
    cells = []
    for entry in entries:
        if not entry.learned:
            cells.append(Cell(**task, agent=entry.name, builder=entry.builder,
                              tuned_digest=tuned_digest(env_id, difficulty, entry.name)))
            continue
        for training_seed, source in entry.models.items():
            if isinstance(source, Training):
                earlier = reusable_model(source.folder, source.args)
                cells.append(Cell(**task, agent=entry.name, training_seed=training_seed, training=source.args,
                                  model=earlier.read_bytes() if earlier else None, model_source=str(source.folder)))
            else:
                cells.append(Cell(**task, agent=entry.name, training_seed=training_seed,
                                  model=Path(source).read_bytes(), model_source=str(Path(source).resolve())))
    return cells


def tuned_digest(env_id, difficulty, name):
    """A digest of a baseline's tuned parameters (None for one without), so that a
    finished cell is not taken for the same one after re-tuning."""
    from .cells import parameters_digest

    try:
        from .registry import load_tuned

        entry = load_tuned(env_id, difficulty).get("baselines", {}).get(name)
    except (ImportError, ValueError, OSError):
        return None
    return parameters_digest(entry["parameters"]) if entry else None


def announce(cell):
    """The line saying where a learned cell's model comes from, before it runs."""
    if not cell.learned:
        return None
    if cell.training is None:
        return f"{cell.label}: using the committed {_display_path(cell.model_source)}"
    if cell.model is not None:
        return f"{cell.label}: using the one trained earlier, {Path(cell.model_source) / 'final_model.zip'}"
    return f"{cell.label}: training {cell.training.total_timesteps} steps into {cell.model_source}"


def collect(entries, cells, records, failures, out, seeds):
    """The rows, the agents' descriptions and the skipped agents of a finished sweep.
    An agent with a failed cell is left out whole (its other cells' records stay in the
    run folder, so that running again redoes only the failed one)."""
    from .cells import RunFolder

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
            "models": [_display_path(record["model"]) for record in entry_records if record.get("model")],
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
    with open(out / "results.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_value(row[column]) for column in columns])
    (out / "benchmark.json").write_text(json.dumps(header, indent=2) + "\n")
    return out / "results.csv"


def _csv_value(value):
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def run_benchmark(env_id, difficulty, split, seeds, out, names=None, models=None, baselines=None, progress=True,
                  command=None, executor=None):
    """Run every cell (each baseline, each learned agent × training seed) with
    ``executor`` (default: in this process), keeping each cell's record under ``out`` as
    it finishes and skipping those an earlier run finished; then write
    ``out/results.csv`` and ``out/benchmark.json``. Returns ``(rows, failures)``, the
    failed cells' outcomes by cell key."""
    from .distributed import InProcess, run_sweep

    commit = _commit()  # before the work: a colleague's commit during a long run is not what ran
    baselines = load_baselines() if baselines is None else baselines
    models = committed_models(env_id, difficulty) if models is None else models
    entries, missing = plan_entries(names, baselines, models)
    cells = plan_cells(entries, env_id, difficulty, split, seeds)
    executor = executor or InProcess()
    records, failures = run_sweep(cells, out, executor, progress=progress, announce=announce)
    rows, meta, skipped = collect(entries, cells, records, failures, out, seeds)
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
    }
    path = write_results(out, rows, header)
    print(f"wrote {path} ({len(rows)} rows) and {Path(out) / 'benchmark.json'}")
    if failures:
        warn(f"{len(failures)} of {len(cells)} cells failed: {', '.join(cell.label for cell in cells if cell.key in failures)}; "
             f"run the same command again to redo only them")
    return rows, failures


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


def _display_path(path):
    path = Path(path).resolve()
    try:
        return str(path.relative_to(MODELS_ROOT.parent.parent))
    except ValueError:
        return str(path)


def warn(message):
    print(f"{PROG}: warning: {message}", file=sys.stderr)


# ---------------------------------------------------------------------------- training

@dataclass
class Training:
    """A learned agent's model to be trained by the sweep: sls-train's arguments and the
    folder the finished run is kept in."""

    args: object
    folder: Path


def plan_training(env_id, difficulty, algos, train_seeds, total_timesteps, out, extra_args=(), root=MODELS_ROOT,
                  hyperparams=None):
    """``{algo: {seed: committed model path or Training}}``: the committed model where
    there is one, else a :class:`Training` into ``out/models/<Env>/<difficulty>/<algo>/seed<k>``
    (whose cell takes up the model an earlier run left there, if trained alike).
    ``hyperparams`` maps an algo to its hyperparameter file."""
    from .cells import model_folder
    from .train_ppo import parse_args

    committed = committed_models(env_id, difficulty, root)
    found = {}
    for algo in algos:
        found[algo] = {}
        for seed in train_seeds:
            if seed in committed.get(algo, {}):
                found[algo][seed] = committed[algo][seed]
                continue
            folder = model_folder(out, env_id, difficulty, algo, seed)
            file_flags = ["--hyperparams", str(hyperparams[algo])] if hyperparams and algo in hyperparams else []
            args = parse_args(["--env-id", env_id, "--difficulty", difficulty, "--seed", str(seed),
                               *training_flags(algo), "--total-timesteps", str(total_timesteps), "--out", str(folder),
                               *file_flags, *extra_args])
            found[algo][seed] = Training(args, folder)
    return found


def check_hyperparams(paths, env_id, difficulty, algos):
    """``{algo: path}`` of ``--hyperparams`` files, each for this task × difficulty and an
    algo of ``--algos``, at most one per algo."""
    from .hyperparams import read_hyperparams

    chosen = {}
    for path in paths or ():
        try:
            header, _ = read_hyperparams(path)
        except ValueError as error:
            raise UsageError(f"--hyperparams: {error}") from None
        if (header["env_id"], header["difficulty"]) != (env_id, difficulty):
            raise UsageError(f"--hyperparams {str(path)!r} was tuned for {header['env_id']} {header['difficulty']}, "
                             f"not {env_id} {difficulty}")
        if header["algo"] not in algos:
            raise UsageError(f"--hyperparams {str(path)!r} is for {header['algo']!r}, which --algos does not train "
                             f"({', '.join(algos)})")
        if header["algo"] in chosen:
            raise UsageError(f"--hyperparams: {str(chosen[header['algo']])!r} and {str(path)!r} are both for "
                             f"{header['algo']!r}")
        chosen[header["algo"]] = Path(path)
    return chosen


_TRAIN_ARGS_OWNED = ("--env-id", "--difficulty", "--seed", "--frame-stack", "--residual", "--no-residual",
                     "--total-timesteps", "--out", "--hyperparams")


def check_train_args(text):
    try:
        arguments = shlex.split(text or "")
    except ValueError as error:
        raise UsageError(f"--train-args {text!r} does not parse as a command line ({error})") from None
    owned = [argument for argument in arguments if argument.split("=")[0] in _TRAIN_ARGS_OWNED]
    if owned:
        hint = (" (give hyperparameter files to its own --hyperparams)"
                if any(argument.split("=")[0] == "--hyperparams" for argument in owned) else "")
        raise UsageError(f"--train-args may not set {', '.join(owned)}: sls-benchmark run sets them itself{hint}")
    import io

    from .train_ppo import parse_args

    # sls-train's parser reports on several lines; keep only its reason for ours
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured), contextlib.redirect_stdout(io.StringIO()):
            parse_args(arguments)
    except SystemExit:
        reason = (captured.getvalue().strip().splitlines() or ["see sls-train --help"])[-1]
        raise UsageError(f"--train-args {text!r} is not a valid sls-train command line ({reason})") from None
    return arguments


# ---------------------------------------------------------------------------- statistics

def bootstrap_interval(groups, resamples=BOOTSTRAP_RESAMPLES, seed=BOOTSTRAP_SEED, confidence=CONFIDENCE):
    """Mean of all values and its percentile bootstrap interval, ``(mean, low, high)``.

    ``groups`` holds one 1-D sample per training seed (one group for an agent without
    training seeds). Each resample draws the groups with replacement and then, within
    each drawn group, its episodes with replacement, and takes the mean over every drawn
    episode: the spread between training runs and the spread between episodes both
    widen the interval, which resampling the pooled episodes would hide."""
    groups = [np.asarray(group, dtype=float).ravel() for group in groups]
    if not groups or any(len(group) == 0 for group in groups):
        raise ValueError(f"groups must be one or more non-empty samples, got sizes {[len(g) for g in groups]}")
    if int(resamples) != resamples or resamples < 1:
        raise ValueError(f"resamples must be a positive integer, got {resamples!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    resamples = int(resamples)
    counts = np.array([len(group) for group in groups])
    padded = np.zeros((len(groups), counts.max()))
    for index, group in enumerate(groups):
        padded[index, :len(group)] = group
    rng = np.random.default_rng(seed)
    chosen = rng.integers(len(groups), size=(resamples, len(groups)))
    drawn_counts = counts[chosen]
    picks = np.floor(rng.random((resamples, len(groups), counts.max())) * drawn_counts[..., None]).astype(np.int64)
    # a drawn group only contributes as many episodes as it has
    valid = np.arange(counts.max()) < drawn_counts[..., None]
    values = padded[chosen[..., None], picks]
    means = np.where(valid, values, 0.0).sum(axis=(1, 2)) / valid.sum(axis=(1, 2))
    low, high = np.quantile(means, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return float(np.concatenate(groups).mean()), float(low), float(high)


# ---------------------------------------------------------------------------- report

REPORT_METRICS = (
    ("sintered_without_degradation", "sintered without degradation", 1.0, "{:.3f}"),
    ("degraded_fraction", "degraded fraction", 1.0, "{:.3f}"),
    ("energy_delivered_j", "energy (mJ)", 1e3, "{:.1f}"),
    ("normalized_score", "normalized score", 1.0, "{:.2f}"),
)


def read_run(directory):
    """A directory written by ``evaluate``/``run``: ``(header, rows)``."""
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
        if tuple(reader.fieldnames or ())[:8] != REQUIRED_COLUMNS:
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
    return header, rows


def _parse_row(raw):
    def boolean(name):
        if raw[name] not in ("true", "false"):
            raise ValueError(f"{name} must be true or false, got {raw[name]!r}")
        return raw[name] == "true"

    training = raw.get("training_seed") or ""
    return {
        "agent": raw["agent"], "learned": boolean("learned"), "privileged": boolean("privileged"),
        "seed": int(raw["seed"]),
        **{name: float(raw[name]) for name in ("sintered_without_degradation", "degraded_fraction", "energy_delivered_j")},
        "normalized_score": float(raw["normalized_score"]) if raw["normalized_score"] else None,
        "training_seed": int(training) if training else None,
    }


@dataclass
class AgentSummary:
    name: str
    learned: bool
    privileged: bool
    training_seeds: int
    episodes: int
    intervals: dict
    """metric → (mean, low, high), or None where a value is missing."""


def summarise(rows, resamples=BOOTSTRAP_RESAMPLES):
    """One :class:`AgentSummary` per agent, in the benchmark's order."""
    agents = {}
    for row in rows:
        agents.setdefault(row["agent"], []).append(row)
    order = {name: index for index, name in enumerate(EXPECTED_BASELINES)}
    names = sorted(agents, key=lambda name: (agents[name][0]["learned"], order.get(name, len(order)), name))
    summaries = []
    for name in names:
        agent_rows = agents[name]
        by_seed = {}
        for row in agent_rows:
            by_seed.setdefault(row["training_seed"], []).append(row)
        intervals = {}
        for metric in [key for key, *_ in REPORT_METRICS] + ["score"]:
            if metric == "score":
                groups = [physical_score([r["sintered_without_degradation"] for r in group],
                                         [r["degraded_fraction"] for r in group]) for group in by_seed.values()]
            else:
                groups = [[r[metric] for r in group] for group in by_seed.values()]
            missing = any(value is None for group in groups for value in group)
            intervals[metric] = None if missing else bootstrap_interval(groups, resamples=resamples)
        summaries.append(AgentSummary(
            name=name, learned=agent_rows[0]["learned"], privileged=agent_rows[0]["privileged"],
            training_seeds=len(by_seed) if agent_rows[0]["learned"] else 0,
            episodes=len({row["seed"] for row in agent_rows}), intervals=intervals,
        ))
    return summaries


def format_interval(interval, scale=1.0, form="{:.3f}"):
    if interval is None:
        return "—"
    def text(value):
        written = form.format(value * scale)
        # a mean that is zero by construction must not print as −0.00
        return written[1:] if written.startswith("-") and float(written) == 0.0 else written

    mean, low, high = interval
    return f"{text(mean)} [{text(low)}, {text(high)}]"


def markdown_table(summaries):
    header = ["agent", "learned", "privileged", "training seeds × episodes"] + [title for _, title, _, _ in REPORT_METRICS]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 4 + ["--:"] * len(REPORT_METRICS)) + "|"]
    for summary in summaries:
        count = f"{summary.training_seeds} × {summary.episodes}" if summary.learned else f"{summary.episodes}"
        cells = [f"`{summary.name}`", "yes" if summary.learned else "no", "yes" if summary.privileged else "no", count]
        cells += [format_interval(summary.intervals[key], scale, form) for key, _, scale, form in REPORT_METRICS]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines)


def _score(summary):
    return summary.intervals["score"]


def comparison_statement(summaries):
    """Who, among the agents that see only the observation (learned or not), beats all
    the others on the score s with non-overlapping 95 % intervals."""
    contenders = sorted((s for s in summaries if not s.privileged), key=lambda s: -_score(s)[0])
    if len(contenders) < 2:
        return "Fewer than two observation-only agents were evaluated, so there is nothing to compare."

    def quote(summary):
        mean, low, high = _score(summary)
        kind = "learned" if summary.learned else "non-learned"
        return f"`{summary.name}` ({kind}, s = {mean:.3f} [{low:.3f}, {high:.3f}])"

    best, rest = contenders[0], contenders[1:]
    tied = [other for other in rest if np.allclose(_score(other), _score(best), rtol=0.0, atol=1e-12)]
    overlapping = [other for other in rest if other not in tied and _score(other)[2] >= _score(best)[1]]
    if tied and _score(best)[1] == _score(best)[2]:
        names = ", ".join(f"`{summary.name}`" for summary in [best] + tied)
        text = (f"**No observation-only agent beats all the others: {names} tie at s = {_score(best)[0]:.3f} on every "
                f"episode**, so this task × difficulty does not separate them.")
        if overlapping:
            text += f" Not separated from them either: {', '.join(quote(other) for other in overlapping)}."
    elif tied or overlapping:
        text = (f"**No observation-only agent beats all the others with non-overlapping intervals.** The best by mean "
                f"score, {quote(best)}, overlaps {', '.join(quote(other) for other in tied + overlapping)}.")
    else:
        text = (f"**{quote(best)} beats every other observation-only agent with non-overlapping intervals**; "
                f"the next best is {quote(rest[0])}.")
    learned = [s for s in contenders if s.learned]
    fixed = [s for s in contenders if not s.learned]
    if learned and fixed:
        top_learned, top_fixed = learned[0], fixed[0]
        (_, learned_low, learned_high), (_, fixed_low, fixed_high) = _score(top_learned), _score(top_fixed)
        if learned_low > fixed_high:
            verdict = "the learned one is better, intervals apart"
        elif fixed_low > learned_high:
            verdict = "the non-learned one is better, intervals apart"
        else:
            verdict = "their intervals overlap, so neither is shown better"
        text += (f" Best learned against best non-learned: `{top_learned.name}` against `{top_fixed.name}`: "
                 f"{verdict}.")
    privileged = [s for s in summaries if s.privileged]
    if privileged:
        reference = max(privileged, key=lambda s: _score(s)[0])
        (best_mean, best_low, best_high), (reference_mean, reference_low, reference_high) = _score(best), _score(reference)
        if best_high < reference_low:
            relation = "stays above all of them, intervals apart"
        elif best_low > reference_high:
            relation = f"is below `{best.name}`, intervals apart"
        elif best_mean > reference_mean:
            relation = f"is below `{best.name}` by mean, with overlapping intervals"
        else:
            relation = f"is not shown better than `{best.name}`: the intervals overlap"
        text += f" The privileged `{reference.name}` ({format_interval(_score(reference))}) {relation}."
    return text


def scale_note(summaries):
    """A warning where the two references are so close that the normalized score
    magnifies differences the physical columns show to be small."""
    means = {s.name: _score(s)[0] for s in summaries if s.name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE)}
    if len(means) < 2:
        return ""
    gap = means[PRIVILEGED_REFERENCE] - means[CONSTANT_REFERENCE]
    if gap == 0.0 or abs(gap) >= 0.05:
        return ""
    return (f"The references are only Δs = {gap:.3f} apart here, so one unit of normalized score is a small "
            "physical difference: read the physical columns first.")


def feedback_statement(summaries):
    """Whether a constant power or an open-loop schedule reaches the feedback threshold."""
    open_loop = [s for s in summaries if s.name in OPEN_LOOP_AGENTS]
    if not open_loop:
        return (f"The 'task needs feedback' check cannot be made: none of {', '.join(OPEN_LOOP_AGENTS)} was evaluated.")
    quoted = ", ".join(f"`{s.name}` {format_interval(s.intervals['sintered_without_degradation'])}" for s in open_loop)
    reaching = [s for s in open_loop if s.intervals["sintered_without_degradation"][0] >= FEEDBACK_THRESHOLD]
    threshold = f"{FEEDBACK_THRESHOLD * 100:.0f} %"
    if reaching:
        return (f"**Task needs feedback: not shown.** {', '.join(f'`{s.name}`' for s in reaching)} reaches a mean of "
                f"≥ {threshold} sintered without degradation without looking at the camera ({quoted}).")
    return (f"**Task needs feedback: yes.** No constant power or open-loop schedule (no agent whose power ignores "
            f"the measured temperatures) reaches a mean of {threshold} sintered without degradation ({quoted}).")


def plot_summaries(summaries, title, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8.0, 4.4))
    for index, summary in enumerate(summaries):
        sintered = summary.intervals["sintered_without_degradation"]
        degraded = summary.intervals["degraded_fraction"]
        marker = "s" if summary.privileged else ("^" if summary.learned else "o")
        axes.errorbar(degraded[0], sintered[0], xerr=[[degraded[0] - degraded[1]], [degraded[2] - degraded[0]]],
                      yerr=[[sintered[0] - sintered[1]], [sintered[2] - sintered[0]]], fmt=marker, color=f"C{index % 10}",
                      capsize=3, label=summary.name)
    axes.set(xlabel="degraded fraction (per target; lower is better)", ylabel="sintered without degradation",
             title=f"{title}: means and 95 % bootstrap intervals")
    axes.grid(alpha=0.3)
    # outside the axes: inside, it hides whichever agents sit in the emptiest corner
    axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="○ non-learned\n△ learned\n□ privileged",
                title_fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(figure)


def build_report(run_dirs, out, figures_dir=None, resamples=BOOTSTRAP_RESAMPLES, command=None):
    """Write the markdown report and its figures; returns the markdown text."""
    out = Path(out)
    figures_dir = Path(figures_dir) if figures_dir else out.parent / "figures" / "benchmark"
    runs = {}
    for directory in run_dirs:
        header, rows = read_run(directory)
        key = (header.get("env_id"), header.get("difficulty"))
        if key in runs:
            raise UsageError(f"runs {str(runs[key][0])!r} and {str(directory)!r} both hold {key[0]} {key[1]}; "
                             f"give one run per task × difficulty")
        runs[key] = (Path(directory), header, rows)
    order = sorted(runs, key=lambda key: (_rank(TASK_ORDER, key[0]), _rank(DIFFICULTY_ORDER, key[1]), str(key)))
    lines = [
        "# Benchmark: every committed controller on the test seeds",
        "",
        "Generated by `sls-benchmark report`" + (f" (`{command}`)" if command else "") + " from the runs listed under "
        "each table; do not edit by hand. Each episode's score is s = sintered without degradation − degraded "
        "fraction; the normalized score puts the best constant power's mean s at 0 and the privileged MPC's at 1 "
        "on the same seeds (those two means are held fixed, so its interval leaves out their own uncertainty).",
        "",
        f"Every cell is the mean over episodes and its 95 % bootstrap interval ({resamples} resamples, RNG seed "
        f"{BOOTSTRAP_SEED}): for a learned agent the resampling is hierarchical, training seeds first and then the "
        "episodes of each drawn seed, so the interval also covers how much training runs differ; for the others it "
        "resamples episodes. Energy is the laser energy delivered to the bed per episode. 'Privileged' agents read "
        "the simulator's true state and parameters: references, not deployable controllers. Intervals that do not "
        "overlap are the claims below; overlapping ones are not evidence of a difference.",
    ]
    for key in order:
        directory, header, rows = runs[key]
        env_id, difficulty = key
        summaries = summarise(rows, resamples)
        name = str(env_id).split("/")[-1]
        figure = figures_dir / f"{name}-{difficulty}.png"
        plot_summaries(summaries, f"{name} {difficulty}", figure)
        seeds = header.get("seeds") or [min(r["seed"] for r in rows), max(r["seed"] for r in rows) + 1]
        lines += ["", f"## {name}, {difficulty}", "",
                  f"Split `{header.get('split', '?')}`, test seeds {seeds[0]}–{seeds[1] - 1} "
                  f"({seeds[1] - seeds[0]} episodes per agent and training seed); run `{_relative(directory, out)}`"
                  + (f", evaluated at commit `{header['commit']}`" if header.get("commit") else "")
                  + (f" by `{header['command']}`" if header.get("command") else "") + ".", ""]
        lines.append(markdown_table(summaries))
        lines += ["", comparison_statement(summaries)]
        if scale_note(summaries):
            lines += ["", scale_note(summaries)]
        if key == FEEDBACK_TASK:
            lines += ["", feedback_statement(summaries)]
        notes = _run_notes(header)
        if notes:
            lines += ["", notes]
        lines += ["", f"![{name} {difficulty}: sintered without degradation against degraded fraction]"
                      f"({_relative(figure, out)})"]
    behaviour = figures_dir / BEHAVIOUR_FIGURE
    if behaviour.is_file():
        lines += ["", "## What the agents do", "",
                  "The scores say how well; what each agent actually does on one hard ScanTrack test episode (its "
                  "power, the hottest particle, and what it sintered, missed and burnt), and what the reward lets "
                  "the learned ones get away with, is in [agents.md](agents.md#what-the-agents-actually-do), drawn by "
                  "`python -m sls_agents.behaviour`:", "",
                  f"![Every agent on the same hard ScanTrack test episode]({_relative(behaviour, out)})"]
    missing = [f"{task.split('/')[-1]} {difficulty}" for task in TASK_ORDER for difficulty in DIFFICULTY_ORDER
               if (task, difficulty) not in runs]
    if missing:
        lines += ["", "## Not in this report", "", f"No run was given for: {', '.join(missing)}."]
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


def _run_notes(header):
    notes = []
    if header.get("not_available"):
        notes.append(f"not registered or committed when this ran: {', '.join(header['not_available'])}")
    for skipped in header.get("skipped", []):
        notes.append(f"`{skipped['agent']}` failed and is not in the table ({skipped['reason']})")
    normalization = header.get("normalized_score", {})
    if normalization and not normalization.get("available", True):
        notes.append(normalization.get("reason", "normalized score not available"))
    return ("Notes: " + "; ".join(notes) + ".") if notes else ""


def _rank(order, value):
    return order.index(value) if value in order else len(order)


def _relative(path, markdown):
    return Path(os.path.relpath(Path(path).resolve(), Path(markdown).resolve().parent)).as_posix()


# ---------------------------------------------------------------------------- command line

class _Parser(argparse.ArgumentParser):
    """argparse whose errors are the project's one line, ``sls-benchmark: error: …``."""

    def error(self, message):
        print(f"{PROG}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser():
    from sls_env.tasks.randomization import DIFFICULTIES, SPLITS

    parser = _Parser(
        prog=PROG,
        description="Benchmark the committed controllers of an sls_env task on test seeds, and report the results "
        "with bootstrap intervals. Run '%(prog)s <command> --help' for each command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="{evaluate,report,run}", required=True)

    def task_arguments(sub):
        sub.add_argument("--env-id", required=True, help="registered sls_env id, e.g. sls_env/ScanTrack-v1")
        sub.add_argument("--difficulty", required=True, choices=DIFFICULTIES, help="randomisation preset")
        sub.add_argument("--seeds", default=f"{TEST_SEED_BASE}:{TEST_SEED_BASE + 20}",
                         help=f"test seeds as A:B, half-open (A … B−1), with {TEST_SEED_BASE} ≤ A < B; seeds below "
                         f"{TEST_SEED_BASE} train and tune the agents (default: %(default)s)")
        sub.add_argument("--split", default="test", choices=SPLITS,
                         help="the env's randomisation split; 'test' has the wider ranges (default: %(default)s)")
        sub.add_argument("--agents", nargs="+", metavar="NAME",
                         help=f"evaluate only these (baselines: {', '.join(EXPECTED_BASELINES)}; learned: the algo "
                         f"folder names, e.g. ppo, ppo-stack4); {CONSTANT_REFERENCE} and {PRIVILEGED_REFERENCE} are "
                         "evaluated whenever available, since the normalized score is defined by them "
                         "(default: every registered baseline and every committed model)")
        sub.add_argument("--out", required=True, type=Path, help="directory for results.csv and benchmark.json")
        sub.add_argument("--models-root", type=Path, default=MODELS_ROOT, help=argparse.SUPPRESS)
        sub.add_argument("--no-progress", action="store_true",
                         help="no progress bar (there is none either where stderr is not a terminal, or with CI=true); "
                         "the line of each finished cell is printed all the same")
        where = sub.add_argument_group(
            "where the cells run",
            "A cell is one baseline, or one learned agent at one training seed (trained first where 'run' must), "
            "evaluated on the test seeds. Without these options the cells run one after the other in this process; "
            "with them, each is a Ray task of one CPU (pip install 'sls_env[ray]'). Either way each cell is seeded "
            "by the protocol's seeds alone, so the results are the same to the last bit; each finished cell is "
            "kept in DIR/cells/ at once, a command run again skips the cells it finished, and a failed cell "
            "(its traceback in DIR/cells/) leaves the others running and the exit status 1.")
        ray = where.add_mutually_exclusive_group()
        ray.add_argument("--ray", action="store_true", help="run the cells on a new local Ray instance")
        ray.add_argument("--ray-address", metavar="ADDR",
                         help="run the cells on the Ray cluster at ADDR (host:port of its head, as 'ray start --head' "
                         "prints, or 'auto'); every node needs this package installed alike")
        where.add_argument("--num-cpus", type=int, metavar="N",
                           help="CPUs of the local instance --ray starts, one cell each at a time (default: every core)")

    evaluate = commands.add_parser(
        "evaluate", help="evaluate the committed agents of one task × difficulty",
        description="Evaluate every registered baseline and every committed learned model (each training seed "
        "apart) of one task × difficulty on test seeds, and write DIR/results.csv (one row per agent × training seed "
        "× episode: agent, learned, privileged, seed, sintered_without_degradation, degraded_fraction, "
        "energy_delivered_j, normalized_score, training_seed) and DIR/benchmark.json. The normalized score is 0 "
        f"at {CONSTANT_REFERENCE}'s mean and 1 at {PRIVILEGED_REFERENCE}'s mean of s = sintered_without_degradation "
        "− degraded_fraction; it is empty when either is missing. Nothing is trained.")
    task_arguments(evaluate)

    run = commands.add_parser(
        "run", help="train the learned agents that are missing, then evaluate",
        description="For each learned agent and training seed: use the committed model if there is one, else the "
        "one an earlier run left in DIR/models/, else train it with sls-train into DIR/models/<Env>/<difficulty>/"
        "<algo>/seed<k>/. Then evaluate everything as 'evaluate' does, learned agents on the requested training "
        "seeds only.")
    task_arguments(run)
    run.add_argument("--train-seeds", default="0:5",
                     help="training seeds as A:B, half-open, with 0 ≤ A < B (default: %(default)s)")
    run.add_argument("--algos", nargs="+", default=list(LEARNED_ALGOS), metavar="ALGO",
                     help="learned agents: ppo, ppo-stack<N> for a policy on the last N observations, "
                     "ppo-residual (or ppo-residual-stack<N>) for a residual on the tuned pid+feedforward "
                     "(default: %(default)s)")
    run.add_argument("--total-timesteps", type=int, default=200_000,
                     help="env steps per training run (default: %(default)s)")
    run.add_argument("--train-args", default="",
                     help="further sls-train options for every training run, as one string, e.g. "
                     "'--num-envs 8 --no-progress-bar' (not those this command sets itself)")
    run.add_argument("--hyperparams", nargs="+", type=Path, metavar="FILE",
                     help="hyperparameter files as sls-tune writes them, at most one per algo of --algos and each for "
                     "this task × difficulty: that algo trains with its settings (--train-args still win)")

    report = commands.add_parser(
        "report", help="write the markdown report of one or more runs",
        description="Read DIRs written by 'evaluate' or 'run' (one per task × difficulty) and write a markdown page: "
        "per task × difficulty a table of sintered without degradation, degraded fraction, energy and normalized "
        "score, each as mean and 95 % hierarchical bootstrap interval, statements of which agent beats which with "
        "non-overlapping intervals and (ScanTrack hard) whether the task needs feedback, and a figure of sintered "
        "without degradation against degraded fraction.")
    report.add_argument("--runs", nargs="+", required=True, type=Path, metavar="DIR", help="run directories")
    report.add_argument("--out", type=Path, default=Path("docs/benchmark.md"),
                        help="markdown file to write (default: %(default)s)")
    report.add_argument("--figures", type=Path,
                        help="directory for the figures (default: figures/benchmark beside --out)")
    report.add_argument("--resamples", type=int, default=BOOTSTRAP_RESAMPLES,
                        help="bootstrap resamples, at least 2000 (default: %(default)s)")
    return parser


@needs_train_extra(PROG)
def main(argv=None):
    import gymnasium as gym

    from .distributed import RayMissing

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit:  # --help, or a usage error already reported on one line
        return exit.code
    command = " ".join([PROG] + [shlex.quote(argument) for argument in argv])
    try:
        if args.command == "report":
            if args.resamples < 2000:
                raise UsageError(f"--resamples must be at least 2000, got {args.resamples}")
            for directory in args.runs:
                if not directory.is_dir():
                    raise UsageError(f"--runs {str(directory)!r} is not a directory")
            check_out_file(args.out)
            if args.figures:
                check_out_dir(args.figures, "--figures")
            build_report(args.runs, args.out, args.figures, args.resamples, command=command)
            print(f"wrote {args.out}")
            return 0
        check_env_id(args.env_id)
        seeds = parse_seed_range(args.seeds)
        check_ray_arguments(args)
        check_out_dir(args.out)
        baselines = load_baselines()
        if args.command == "evaluate":
            models = committed_models(args.env_id, args.difficulty, args.models_root)
            check_agent_names(args.agents, baselines, models)
            if models and (args.agents is None or set(args.agents) & set(models)):
                import stable_baselines3  # noqa: F401  (the learned agents need the train extra: fail before any work)
        else:
            train_seeds = parse_seed_range(args.train_seeds, "--train-seeds", minimum=0)
            for algo in args.algos:
                if not _ALGO_PATTERN.match(algo):
                    raise UsageError(f"--algos: learned agent names are {ALGO_NAMES} with N ≥ 1, got {algo!r}")
            if args.total_timesteps < 1:
                raise UsageError(f"--total-timesteps must be a positive number of env steps, got {args.total_timesteps}")
            extra = check_train_args(args.train_args)
            hyperparams = check_hyperparams(args.hyperparams, args.env_id, args.difficulty, args.algos)
            check_agent_names(args.agents, baselines, dict.fromkeys(args.algos))
            import stable_baselines3  # noqa: F401  (training needs the train extra: fail before any work)
            models = plan_training(args.env_id, args.difficulty, args.algos, train_seeds, args.total_timesteps,
                                   args.out, extra, args.models_root, hyperparams)
        with executor_for(args) as executor:
            _, failures = run_benchmark(args.env_id, args.difficulty, args.split, seeds, args.out, names=args.agents,
                                        models=models, baselines=baselines, progress=not args.no_progress,
                                        command=command, executor=executor)
    except (UsageError, RayMissing) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    except (ValueError, gym.error.Error) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    return 1 if failures else 0


def check_ray_arguments(args):
    """``--num-cpus`` sizes only a local instance; Ray itself must import if asked for."""
    from .distributed import import_ray

    if args.num_cpus is not None:
        if not args.ray:
            raise UsageError("--num-cpus sizes the local Ray instance of --ray; without --ray the cells run in this "
                             "process, and a cluster (--ray-address) has the CPUs its nodes bring")
        if args.num_cpus < 1:
            raise UsageError(f"--num-cpus must be a positive number of CPUs, got {args.num_cpus}")
    if args.ray or args.ray_address:
        import_ray("--ray" if args.ray else "--ray-address")


@contextlib.contextmanager
def executor_for(args):
    """Where the command's cells run: here, or on Ray as its options say."""
    from .distributed import InProcess, OnRay, ray_session

    if not (args.ray or args.ray_address):
        yield InProcess()
        return
    flag = "--ray" if args.ray else "--ray-address"
    with contextlib.ExitStack() as stack:
        try:
            ray = stack.enter_context(ray_session(address=args.ray_address, num_cpus=args.num_cpus, flag=flag))
        except (ConnectionError, RuntimeError, ValueError) as error:  # no cluster there, or a local start that failed
            first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise UsageError(f"{flag}: cannot connect to Ray ({first})") from None
        yield OnRay(ray)


if __name__ == "__main__":
    sys.exit(main())
