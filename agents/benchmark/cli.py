"""``sls-benchmark``: every committed controller on the same test seeds, and the report.

Three subcommands:

- ``evaluate`` runs every registered baseline (:data:`sls_agents.controllers.registry.BASELINES`)
  and every committed learned model of one task × difficulty, each training seed
  apart, on test seeds nothing was trained or tuned on, and writes ``results.csv`` (one
  row per agent × training seed × episode) and ``benchmark.json`` (what was run and
  skipped, and the references of the normalised score).
- ``report`` turns one or more such directories into a markdown page: first the paired
  differences of each agent against the best non-learned one on the same episodes (95 %
  paired bootstrap intervals), also by in- and out-of-distribution episodes where the
  runs record them, then a table and a figure per task × difficulty, the claims in words
  and whether the scan task needs feedback at all.
- ``run`` trains the learned agents a directory lacks (``sls-train``'s own ``train``),
  using committed models where they exist, and then evaluates as ``evaluate`` does.

``evaluate`` and ``run`` work in cells (:mod:`sls_agents.benchmark.cells`): one per baseline and
one per learned agent × training seed, each trained (where ``run`` must) and evaluated
on its own. They run in this process, or as Ray tasks with ``--ray`` or
``--ray-address`` (:mod:`sls_agents.benchmark.executors`), to the same results bit for bit;
each finished cell is kept under ``--out/cells/`` at once, and a command run again
skips the cells it finished.

The score of an episode is s = sintered_without_degradation − degraded_per_target: what
was sintered cleanly minus what was burnt (per target; burnt particles outside the
targets count too, so s can fall below −1). ``normalized_score`` rescales it so that the
best constant power's mean is 0 and the privileged MPC's mean is 1 on the same seeds:
a controller's share of the gap between doing nothing clever and knowing everything.
"""

import argparse
import contextlib
import shlex
import sys
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from sls_env.cli.failures import is_interrupt, keep_interrupts
from sls_env.cli.run_folder import FolderRefused, claim_run_folder, clear_run_files
from sls_env.dem.bed_bank import BANK_SEEDS, bank_bed_paths, bed_name
from sls_env.dem.process_bed import process_bed_box
from sls_env.tasks.randomization import DIFFICULTIES, SPLITS

from ..common.cli import check_env_id, needs_train_extra, sls_env_ids, takes_bed
from ..common.interrupts import report_interrupt, report_write_failure
from ..common.names import (
    ALGO_NAMES,
    ALGO_PATTERN,
    BASELINE_NAMES,
    CONSTANT_REFERENCE,
    IMAGE_ALGOS,
    LEARNED_ALGOS,
    PRIVILEGED_REFERENCE,
    TUNED_BASELINES,
    default_algos,
    reads_image,
)
from ..common.ray_session import NothingListening, RayMissing, import_ray, ray_session
from ..common.seeds import TEST_SEED_BASE
from ..controllers.tuned import TUNED_FOLDER, TunedFile
from ..learning.image_columns import observes_image
from .arguments import PROG, UsageError, check_out_dir, check_out_file, parse_seed_range, warn
from .bootstrap import BOOTSTRAP_RESAMPLES
from .cells import CellInterrupted, file_digest
from .executors import InProcess, OnRay
from .models import MODELS_ROOT, committed_models
from .plan import check_agent_names, check_hyperparams, check_train_args, load_baselines, plan_training
from .report import build_report, report_figures_dir
from .retrained import ModelsFolder
from .run import run_benchmark

DEFAULT_REPORT = Path("runs/benchmark/benchmark.md")
"""Where ``report`` writes without ``--out``: a scratch page, never the tracked docs/benchmark.md."""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are the project's one line, ``sls-benchmark: error: …``."""

    def error(self, message):
        print(f"{PROG}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser():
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
                         help=f"evaluate only these (baselines: {', '.join(BASELINE_NAMES)}; learned: the algo "
                         f"folder names, e.g. ppo, ppo-stack4, ppo-lstm); {CONSTANT_REFERENCE} and "
                         f"{PRIVILEGED_REFERENCE} are evaluated whenever available, since the normalized score is "
                         "defined by them (default: every registered baseline and every committed model)")
        sub.add_argument("--without", nargs="+", metavar="NAME", default=[],
                         help="baselines to leave out, the references too: e.g. the MPCs, which solve a QP per member "
                         "and step (about a minute an episode on LayerScan); without "
                         f"{PRIVILEGED_REFERENCE} the normalized score is left empty")
        beds = sub.add_mutually_exclusive_group()
        beds.add_argument("--beds", nargs="+", type=Path, metavar="FILE",
                          help="play the test episodes on these beds, each episode on the one its seed picks (seed "
                          "modulo their count, so that consecutive seeds share them out evenly and every agent plays "
                          "an episode on the same bed): .npz packings of 'python -m sls_env.dem.process_bed --seed S', "
                          "for envs that take a bed_path (LayerScan-v1, -v2); results.csv names each row's bed "
                          "(default: the env's own bed)")
        test_seeds = ", ".join(map(str, BANK_SEEDS["test"]))
        beds.add_argument("--bed-bank", action="store_true",
                          help="--beds with the shipped bank's test beds, packings no agent was trained or tuned on "
                          f"(seeds {test_seeds}: sls_env.dem.bed_bank)")
        sub.add_argument("--out", required=True, type=Path, help="directory for results.csv and benchmark.json")
        sub.add_argument("--models-root", type=Path, default=MODELS_ROOT, help=argparse.SUPPRESS)
        sub.add_argument("--force", action="store_true",
                         help="replace what DIR holds if it is another run's (another task, difficulty, seeds, agents "
                         "or command, or files of no run); DIR holding this very run is resumed without it, and "
                         "run again from nothing with it")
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
                           help="CPUs of the local instance --ray starts, one cell each at a time "
                           "(default: every core)")

    evaluate = commands.add_parser(
        "evaluate", help="evaluate the committed agents of one task × difficulty",
        description="Evaluate every registered baseline and every committed learned model (each training seed "
        "apart) of one task × difficulty on test seeds, and write DIR/results.csv (one row per agent × training seed "
        "× episode: agent, learned, privileged, seed, sintered_without_degradation, degraded_per_target, "
        "energy_delivered_j, normalized_score, training_seed) and DIR/benchmark.json. The normalized score is 0 "
        f"at {CONSTANT_REFERENCE}'s mean and 1 at {PRIVILEGED_REFERENCE}'s mean of s = sintered_without_degradation "
        "− degraded_per_target; it is empty when either is missing. Nothing is trained.")
    task_arguments(evaluate)
    elsewhere = evaluate.add_mutually_exclusive_group()
    elsewhere.add_argument("--tuned", type=Path, metavar="TUNED_DIR",
                          help="play the tuned baselines with the parameters of TUNED_DIR/<EnvName>-<difficulty>.json "
                          "instead of the shipped tuned file: e.g. the package's tuned/train-bank folder "
                          "(agents/tuned/train-bank in a checkout; tuned on the bed bank's train beds) or a "
                          "re-tuning's runs/tuned. Only the tuned baselines are evaluated: the MPCs tune nothing, and "
                          "a learned residual was trained on the shipped tuning's base (default: the shipped tuned "
                          "files)")
    elsewhere.add_argument("--models", type=Path, metavar="MODELS_DIR",
                           help="play the learned agents of MODELS_DIR/<EnvName>/<difficulty>/<algo>/seed<k>.zip, each "
                           "with the seed<k>.run.json its training wrote, instead of the committed models: e.g. the "
                           "package's models/train-bank folder (agents/models/train-bank in a checkout; trained on the "
                           "bed bank's train beds). Only those learned agents are evaluated: the baselines play as "
                           "they do without it (default: the committed models)")

    run = commands.add_parser(
        "run", help="train the learned agents that are missing, then evaluate",
        description="For each learned agent and training seed: use the committed model if there is one, else the "
        "one an earlier run left in DIR/models/, else train it with sls-train into DIR/models/<Env>/<difficulty>/"
        "<algo>/seed<k>/. Then evaluate everything as 'evaluate' does, learned agents on the requested training "
        "seeds only.")
    task_arguments(run)
    run.add_argument("--train-seeds", default="0:5",
                     help="training seeds as A:B, half-open, with 0 ≤ A < B (default: %(default)s)")
    run.add_argument("--algos", nargs="+", metavar="ALGO",
                     help="learned agents: ppo, ppo-stack<N> for a policy on the last N observations, "
                     "ppo-residual (or ppo-residual-stack<N>) for a residual on the tuned feedback baseline with "
                     "the best validation score (pid+feedforward, pid or ilc), ppo-lstm "
                     "(or ppo-lstm-residual) for recurrent PPO, whose LSTM remembers earlier observations, ppo-cnn "
                     "(or ppo-cnn-residual, ppo-cnn-stack<N>, ppo-cnn-residual-stack<N>) for a policy that reads the "
                     "thermal image of a machine-sensor version through a CNN (default: "
                     f"{' '.join(LEARNED_ALGOS)}, and {' '.join(IMAGE_ALGOS)} on a task that observes an image)")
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
        "first a table of each agent's score minus the best non-learned observation-only agent's on the same "
        "episodes, with its 95 % paired bootstrap interval (episodes resampled once for every agent and training "
        "seed, training seeds nested) and the claim it makes, marked where it rests on fewer than 100 episodes, "
        "and the same for in- and out-of-distribution episodes where the runs record each episode's draws; then "
        "per task × difficulty a table of sintered without degradation, degraded per target, energy and normalized "
        "score, each as mean and 95 % interval from the same bootstrap, the claims in words and (ScanTrack hard) "
        "whether the task needs feedback, and a figure of sintered "
        "without degradation against degraded per target. Each DIR's results.csv is checked against its "
        "benchmark.json first (every agent listed, one row per training seed × test seed, values an episode can "
        "give); one that does not add up is refused.")
    report.add_argument("--runs", nargs="+", required=True, type=Path, metavar="DIR", help="run directories")
    report.add_argument("--out", type=Path, default=DEFAULT_REPORT,
                        help="markdown file to write (default: %(default)s; the tracked page is regenerated with "
                        "--out docs/benchmark.md, as that page says)")
    report.add_argument("--figures", type=Path,
                        help="directory for the figures (default: figures/benchmark beside --out)")
    report.add_argument("--resamples", type=int, default=BOOTSTRAP_RESAMPLES,
                        help="bootstrap resamples, at least 2000 (default: %(default)s)")
    return parser


@needs_train_extra(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    keep_interrupts()  # a Ctrl-C that lands in a ctypes callback is raised again, not lost
    import gymnasium as gym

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
            print(f"wrote {args.out} and its figures in {report_figures_dir(args.out, args.figures)}")
            return 0
        check_env_id(args.env_id)
        args.beds = check_beds(args.env_id, bank_bed_paths("test") if args.bed_bank else args.beds or (),
                               "--bed-bank" if args.bed_bank else "--beds")
        seeds = parse_seed_range(args.seeds)
        check_ray_arguments(args)
        check_out_dir(args.out)
        baselines = load_baselines()
        unknown = [name for name in args.without if name not in baselines]
        if unknown:
            raise UsageError(f"--without: unknown baseline(s) {', '.join(map(repr, unknown))}; baselines are "
                             f"{', '.join(baselines)}")
        baselines = {name: builder for name, builder in baselines.items() if name not in args.without}
        if args.command == "evaluate":
            models = committed_models(args.env_id, args.difficulty, args.models_root)
            if args.models is not None:
                models, baselines, args.trained = check_models(args, baselines)
            check_agent_names(args.agents, baselines, models)
            if args.tuned is not None:
                models, baselines, args.tuned_file = check_tuned(args, models, baselines)
            if models and (args.agents is None or set(args.agents) & set(models)):
                import stable_baselines3  # noqa: F401  (the learned agents need the train extra: fail before any work)
        else:
            train_seeds = parse_seed_range(args.train_seeds, "--train-seeds", minimum=0)
            has_image = observes_image(args.env_id)
            args.algos = list(default_algos(has_image)) if args.algos is None else args.algos
            for algo in args.algos:
                if not ALGO_PATTERN.match(algo):
                    raise UsageError(f"--algos: learned agent names are {ALGO_NAMES} with N ≥ 1, got {algo!r}")
                if reads_image(algo) and not has_image:
                    raise UsageError(f"--algos: {algo!r} reads the thermal image, which {args.env_id} does not "
                                     "observe (only the machine-sensor versions ScanTrack-v2 and LayerScan-v2 do)")
            if args.total_timesteps < 1:
                raise UsageError(f"--total-timesteps must be a positive number of env steps, "
                                 f"got {args.total_timesteps}")
            extra = check_train_args(args.train_args)
            hyperparams = check_hyperparams(args.hyperparams, args.env_id, args.difficulty, args.algos)
            check_agent_names(args.agents, baselines, dict.fromkeys(args.algos))
            import stable_baselines3  # noqa: F401  (training needs the train extra: fail before any work)
            models = plan_training(args.env_id, args.difficulty, args.algos, train_seeds, args.total_timesteps,
                                   args.out, extra, args.models_root, hyperparams)
        with claim_run_folder(args.out, f"{PROG} {args.command}", run_settings(args), force=args.force) as claim, \
                executor_for(args) as executor:
            if claim.resumed and args.force:  # this very run, every cell to be run again
                clear_run_files(args.out)
            _, failures = run_benchmark(args.env_id, args.difficulty, args.split, seeds, args.out, names=args.agents,
                                        models=models, baselines=baselines, progress=not args.no_progress,
                                        command=command, executor=executor, beds=args.beds,
                                        tuned=getattr(args, "tuned_file", None),
                                        trained=getattr(args, "trained", None))
    except (KeyboardInterrupt, SystemError) as error:
        if not is_interrupt(error):  # numba raises an interrupt inside a kernel as a SystemError
            raise
        if args.command == "report":  # a report keeps no cells: it is redone whole
            return report_interrupt(PROG, f"the report {args.out} was not finished; run the same command again")
        kept = len(list((args.out / "cells").glob("*/*.json")))
        training = ""
        if isinstance(error, CellInterrupted) and error.trained:
            training = f" and the trained model of {error.cell.label}, not yet evaluated, in {error.out}"
        elif isinstance(error, CellInterrupted):
            training = (f" and the training of {error.cell.label}, stopped at step {error.step} of {error.total}, in "
                        f"{error.out}")
        return report_interrupt(PROG, f"kept the {kept} finished cell(s) in {args.out / 'cells'}{training}; run the "
                                "same command to resume")
    except OSError as error:
        return report_write_failure(PROG, args.out, error)
    except (UsageError, RayMissing, FolderRefused, ValueError, gym.error.Error) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    return 1 if failures else 0


def run_settings(args):
    """What defines an evaluate or run in its folder: the task, seeds, split and agents, and for run what it trains."""
    settings = {"env_id": args.env_id, "difficulty": args.difficulty, "seeds": args.seeds, "split": args.split,
                "agents": sorted(args.agents) if args.agents else None}
    if args.without:  # a run without it is identified as before
        settings["without"] = sorted(args.without)
    if args.beds:  # so is a run on the env's own bed
        settings["beds"] = [[bed_name(path), file_digest(path)] for path in args.beds]
    if getattr(args, "tuned_file", None) is not None:  # and one of the shipped tuning
        settings["tuned"] = args.tuned_file.sha256
    if getattr(args, "trained", None) is not None:  # and one of the committed models
        settings["models"] = {algo: {str(seed): [file_digest(path), args.trained.records[algo][seed]]
                                     for seed, path in seeds.items()}
                              for algo, seeds in args.trained.models.items()}
    if args.command == "run":
        settings.update(train_seeds=args.train_seeds, algos=sorted(args.algos), total_timesteps=args.total_timesteps,
                        train_args=args.train_args,
                        hyperparams=[str(path) for path in args.hyperparams] if args.hyperparams else None)
    return settings


def check_tuned(args, models, baselines):
    """``--tuned TUNED_DIR`` holds a tuned file of the task × difficulty that tunes every
    tuned baseline asked for, and no learned or untuned agent is asked for; returns
    ``(models, baselines, tuned file)`` to evaluate: no models, the tuned baselines of
    ``baselines``, the :class:`~sls_agents.controllers.tuned.TunedFile`. Else a UsageError
    naming what is wrong."""
    try:
        tuned = TunedFile.read(args.env_id, args.difficulty, args.tuned)
    except ValueError as error:
        raise UsageError(f"--tuned: {error}") from None
    asked = set(args.agents or ())
    learned = sorted(asked & set(models))
    if learned:
        raise UsageError(f"--tuned evaluates tuned baselines only (a learned residual was trained on the shipped "
                         f"tuning's base), but --agents names the learned agent(s) {', '.join(learned)}")
    untuned = sorted(asked & set(baselines) - set(TUNED_BASELINES))
    if untuned:
        raise UsageError(f"--tuned evaluates tuned baselines only ({', '.join(TUNED_BASELINES)}), but --agents names "
                         f"{', '.join(untuned)}, which tune nothing")
    tuned_here = {name: builder for name, builder in baselines.items() if name in TUNED_BASELINES}
    tunes = tuned.table.get("baselines") or {}
    missing = [name for name in (asked or tuned_here) if name in tuned_here and name not in tunes]
    if missing:
        raise UsageError(f"--tuned: {tuned.shown} tunes no {', '.join(missing)} (it tunes "
                         f"{', '.join(tunes) or 'nothing'}); leave them out with --without or --agents, or tune them "
                         "into it")
    try:
        shipped = TunedFile.read(args.env_id, args.difficulty, resources.files("sls_agents").joinpath(TUNED_FOLDER))
    except ValueError:
        shipped = None
    if shipped is not None and shipped.data == tuned.data:
        warn(f"--tuned: {tuned.shown} is the shipped tuned file itself; its baselines play as they do without --tuned")
    return {}, tuned_here, tuned


def check_models(args, baselines):
    """``--models MODELS_DIR`` holds models of the task × difficulty, each with a run record
    of a training on it, and no baseline is asked for; returns ``(models, baselines,
    trained)`` to evaluate: those models, no baselines, the
    :class:`~sls_agents.benchmark.retrained.ModelsFolder`. Else a UsageError naming what is
    wrong."""
    folder = args.models
    if args.without:
        raise UsageError(f"--without leaves out baselines, and --models evaluates learned agents only; give "
                         f"--agents to choose among the agents of {str(folder)!r}, not --without "
                         f"{' '.join(args.without)}")
    if not folder.is_dir():
        raise UsageError(f"--models {str(folder)!r} is not a directory")
    models = committed_models(args.env_id, args.difficulty, folder)
    where = folder / args.env_id.split("/")[-1] / args.difficulty
    if not models:
        raise UsageError(f"--models: {str(folder)!r} holds no model of {args.env_id} {args.difficulty} (they lie at "
                         f"{str(where)}/<algo>/seed<k>.zip)")
    asked = set(args.agents or ())
    named = sorted(asked & (set(baselines) | set(BASELINE_NAMES)))
    if named:
        raise UsageError(f"--models evaluates the learned agents of {str(folder)!r} only (the baselines play as "
                         f"they do without it), but --agents names the baseline(s) {', '.join(named)}")
    models = {algo: seeds for algo, seeds in models.items() if not asked or algo in asked}
    if not models:
        raise UsageError(f"--models: {str(where)!r} holds none of the agents --agents names ({', '.join(sorted(asked))}"
                         f"); it holds {', '.join(committed_models(args.env_id, args.difficulty, folder))}")
    try:
        trained = ModelsFolder.read(folder, args.env_id, args.difficulty, models)
    except ValueError as error:
        raise UsageError(f"--models: {error}") from None
    played = sorted(set(trained.beds) & {bed_name(path) for path in args.beds})
    if played:
        raise UsageError(f"--models: the agents of {str(folder)!r} were trained on {', '.join(played)}, which this run "
                         "plays: test episodes are played on beds no agent was trained on (the bank's test beds are "
                         "held out from training: train on bed_bank='train')")
    if folder.resolve() == Path(args.models_root).resolve():
        warn(f"--models: {str(folder)!r} is the committed models' folder itself; its agents play as they do without "
             "--models")
    return models, {}, trained


def check_beds(env_id, beds, flag="--beds"):
    """``beds`` as paths, each a readable packing with a name of its own, for an env that
    takes a ``bed_path``; else a UsageError (or the ValueError naming a file that is not one)."""
    beds = tuple(Path(path) for path in beds)
    if not beds:
        return beds
    if not takes_bed(env_id):
        raise UsageError(f"{flag}: {env_id} plays only its own bed; the envs that take another (a bed_path) are "
                         f"{', '.join(name for name in sls_env_ids() if takes_bed(name))}")
    names = [bed_name(path) for path in beds]
    doubled = sorted({name for name in names if names.count(name) > 1})
    if doubled:
        raise UsageError(f"{flag}: results.csv names a bed by its file's name, and {', '.join(doubled)} is given "
                         "more than once")
    for path in beds:
        try:
            process_bed_box(path)
        except ValueError as error:  # it names the file and what a packing holds
            raise UsageError(f"{flag}: {error}") from None
    return beds


def check_ray_arguments(args):
    """``--num-cpus`` sizes only a local instance; Ray itself must import if asked for."""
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
    if not (args.ray or args.ray_address):
        yield InProcess()
        return
    flag = "--ray" if args.ray else "--ray-address"
    with contextlib.ExitStack() as stack:
        try:
            ray = stack.enter_context(ray_session(address=args.ray_address, num_cpus=args.num_cpus, flag=flag))
        except NothingListening as error:
            raise UsageError(f"{flag}: {error}") from None
        except (ConnectionError, RuntimeError, ValueError) as error:  # no cluster there, or a local start that failed
            first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise UsageError(f"{flag}: cannot connect to Ray ({first})") from None
        yield OnRay(ray)


if __name__ == "__main__":
    sys.exit(main())
