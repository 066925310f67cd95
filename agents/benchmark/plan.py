"""What a benchmark run will do, before it does it: which agents, in which order, as
which cells (:mod:`sls_agents.benchmark.cells`), and what ``run`` must train first."""

import contextlib
import io
import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from ..common.names import BASELINE_NAMES, CONSTANT_REFERENCE, PRIVILEGED_REFERENCE, training_flags
from ..controllers.tuned import load_tuned
from ..learning.arguments import parse_args
from ..learning.hyperparams import read_hyperparams
from .arguments import UsageError, warn
from .cells import Cell, carried_beds, model_folder, parameters_digest, resumable_training, reusable_model
from .models import MODELS_ROOT, committed_models, display_path


def load_baselines():
    """The registered baselines, ``{name: builder(env_id, difficulty, env)}``."""
    try:
        # imported here: the MPC baselines solve with osqp, of the train extra, and learned
        # models can still be benchmarked without it
        from ..controllers.registry import BASELINES
    except ImportError as error:
        warn(f"no baselines: sls_agents.controllers.registry cannot be imported ({error})")
        return {}
    return dict(BASELINES)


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
    known = set(baselines) | set(models) | set(BASELINE_NAMES)
    unknown = [name for name in names or () if name not in known]
    if unknown:
        raise UsageError(f"unknown agent(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}")


def plan_entries(names, baselines, models):
    """The entries to evaluate, references first (their means define the normalised
    score of the others), then the rest in the benchmark's order. ``names`` None means
    everything available; unavailable expected baselines are warned about and skipped."""
    available = list(baselines) + list(models)
    if names is None:
        wanted = list(BASELINE_NAMES) + [name for name in baselines if name not in BASELINE_NAMES] + list(models)
    else:
        check_agent_names(names, baselines, models)
        wanted = list(dict.fromkeys(names))
        # the normalised score is defined by these two; evaluate them whatever was asked
        for reference in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE):
            if reference not in wanted:
                wanted.append(reference)
    missing = [name for name in wanted if name not in available]
    for name in missing:
        warn(f"agent {name!r} is not registered or committed for this task, or is left out by --without; skipping it")
    wanted = [name for name in wanted if name in available]
    wanted.sort(key=lambda name: (name not in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE),))
    entries = [Entry(name, builder=baselines.get(name), models=models.get(name, {})) for name in wanted]
    return entries, missing


def plan_cells(entries, env_id, difficulty, split, seeds, beds=(), tuned=None):
    """One :class:`~sls_agents.benchmark.cells.Cell` per baseline and per learned agent × training
    seed, in the entries' order, each playing ``beds`` (bed files; empty: the env's own),
    the baselines tuned as in ``tuned`` (a :class:`~sls_agents.controllers.tuned.TunedFile`;
    None: the shipped tuned files)."""
    seeds = tuple(int(seed) for seed in seeds)
    task = {"env_id": env_id, "difficulty": difficulty, "split": split, "seeds": seeds, "beds": carried_beds(beds)}
    cells = []
    for entry in entries:
        if not entry.learned:
            cells.append(Cell(**task, agent=entry.name, builder=entry.builder,
                              tuned_digest=tuned_digest(env_id, difficulty, entry.name, tuned),
                              tuned_file=None if tuned is None else tuned.data, tuned_shown=tuned and tuned.shown))
            continue
        for training_seed, source in entry.models.items():
            if isinstance(source, Training):
                earlier = reusable_model(source.folder, source.args)
                interrupted = None if earlier else resumable_training(source.folder, source.args)
                cells.append(Cell(**task, agent=entry.name, training_seed=training_seed, training=source.args,
                                  model=earlier.read_bytes() if earlier else None, model_source=str(source.folder),
                                  interrupted_run=interrupted))
            else:
                cells.append(Cell(**task, agent=entry.name, training_seed=training_seed,
                                  model=Path(source).read_bytes(), model_source=str(Path(source).resolve())))
    return cells


def tuned_digest(env_id, difficulty, name, tuned=None):
    """A digest of a baseline's tuned parameters (None for one without) in the shipped
    tuned file or ``tuned`` (a :class:`~sls_agents.controllers.tuned.TunedFile`), so that a
    finished cell is not taken for the same one after re-tuning."""
    try:
        table = load_tuned(env_id, difficulty) if tuned is None else tuned.table
        entry = table.get("baselines", {}).get(name)
    except (ValueError, OSError):
        return None
    return parameters_digest(entry["parameters"]) if entry else None


def announce(cell):
    """The line saying where a learned cell's model comes from, before it runs."""
    if not cell.learned:
        return None
    if cell.training is None:
        return f"{cell.label}: using the committed {display_path(cell.model_source)}"
    if cell.model is not None:
        return f"{cell.label}: using the one trained earlier, {Path(cell.model_source) / 'final_model.zip'}"
    if cell.interrupted_run is not None:
        try:
            step = json.loads((Path(cell.model_source) / "run.json").read_text())["num_timesteps"]
        except (OSError, ValueError, KeyError):
            step = "?"
        return (f"{cell.label}: resuming the training interrupted at step {step} of {cell.training.total_timesteps} "
                f"in {cell.model_source}")
    return f"{cell.label}: training {cell.training.total_timesteps} steps into {cell.model_source}"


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
                     "--recurrent", "--no-recurrent", "--image-policy", "--no-image-policy", "--total-timesteps",
                     "--out", "--hyperparams")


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
    # sls-train's parser reports on several lines; keep only its reason for ours
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured), contextlib.redirect_stdout(io.StringIO()):
            parse_args(arguments)
    except SystemExit:
        reason = (captured.getvalue().strip().splitlines() or ["see sls-train --help"])[-1]
        raise UsageError(f"--train-args {text!r} is not a valid sls-train command line ({reason})") from None
    return arguments
