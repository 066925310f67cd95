"""``sls-study``: measured studies of the engine. ``sls-study accuracy`` asks what accuracy
costs in time: it runs :mod:`sls_env.accuracy` over its three scenarios and writes a CSV of
every run, a log-log error-versus-time plot per scenario with the Pareto front marked, and
a Markdown report (table, presets, targets, recommendation). ``sls-study substeps`` asks
the same of LayerScan-v0's beam substeps (:mod:`sls_env.accuracy.beam_substeps`), and how
fast PPO could train at each.
"""

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from statistics import median

from tqdm import tqdm

from ..accuracy import beam_substeps, substeps_report
from ..accuracy.costs import MECHANICS_WINDOW_S, env_steps_per_s, mechanics_comparison
from ..accuracy.pareto import pareto_front
from ..accuracy.report import format_ms, plot, write_csv, write_report
from ..accuracy.runs import REFERENCE_STEP_S, ScenarioStudy
from ..accuracy.scenarios import scenarios
from ..accuracy.settings import QUICK_SWEEPS, SWEEPS, preset_setting, settings_matrix
from ..dem.fidelity import FIDELITY_PRESETS, LEGACY_EULER, fidelity_preset
from ..tasks.randomization import DIFFICULTIES
from .checks import refuse_unwritable
from .failures import one_line_stops
from .run_folder import FORCE_HELP, FolderRefused, claim_run_folder, doc_in, writes


def run_accuracy(out_dir, doc_path, repeats=3, quick=False, progress=True):
    """The whole study; returns the studies (for tests and callers that want numbers)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sweeps = QUICK_SWEEPS if quick else SWEEPS
    episode_s = 4e-3 if quick else None
    settings = settings_matrix(sweeps)
    chosen = scenarios(episode_s)
    total = len(chosen) * (len(settings) * repeats + 2) + 1 + 2 * (len(FIDELITY_PRESETS) + 1)
    bar = tqdm(total=total, desc="sls-study accuracy", unit="run", disable=not progress)
    studies, presets, checks = [], {}, []
    for scenario in chosen:
        bar.set_postfix_str(f"{scenario.name}: reference")
        study = ScenarioStudy(scenario)
        bar.update()
        checks.append(study.check_reference(2 * REFERENCE_STEP_S))
        bar.update()
        def report(setting, scenario=scenario):
            bar.set_postfix_str(f"{scenario.name}: {setting.label}")
            bar.update()

        study.run_interleaved(settings, repeats, report)
        # the front compares numerics of one model; the knobs that change the model are
        # plotted beside it, not on it
        pareto_front([run for run in study.runs if run.setting.same_physics])
        presets[scenario.name] = {name: study.run_of(preset_setting(p)) for name, p in FIDELITY_PRESETS.items()}
        studies.append(study)
    bar.set_postfix_str("mechanics on a static bed")
    mechanics = mechanics_comparison(MECHANICS_WINDOW_S / (10 if quick else 1))
    bar.update()
    throughput = {}
    for task, env_id, steps in (("StaticSpot", "sls_env/StaticSpot-v1", 200),
                                ("ScanTrack", "sls_env/ScanTrack-v1", 100)):
        throughput[task] = {}
        for name in (*FIDELITY_PRESETS, LEGACY_EULER):
            bar.set_postfix_str(f"env steps/s: {task} {name}")
            count = 5 if quick or name == "reference" else steps
            throughput[task][name] = env_steps_per_s(env_id, name, count)
            bar.update()
    bar.close()
    csv_path = out_dir / "accuracy.csv"
    figure_path = out_dir / "error_vs_time.png"
    write_csv(csv_path, studies)
    plot(figure_path, studies, presets)
    write_report(doc_path, studies, presets, throughput, mechanics, checks, figure_path, csv_path, repeats, quick,
                 command=shlex.join(["sls-study", "accuracy", *(["--quick"] if quick else []), "--repeats",
                                     str(repeats), "--out", Path(out_dir).as_posix(), "--doc",
                                     Path(doc_path).as_posix()]))
    return studies, presets, throughput, mechanics


SUBSTEPS_PPO_TIMESTEPS = 4096
"""Pendulum-v1 PPO steps per timed round of ``sls-study substeps``: row f's."""


def run_substeps(out_dir, doc_path, difficulty="easy", repeats=3, quick=False, progress=True,
                 command="sls-study substeps"):
    """The beam-substep study; returns it. The PPO baseline is timed where SB3 is installed."""
    from .bench import ppo_workload

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    seeds = (0,) if quick else (0, 1, 2)
    travels = beam_substeps.QUICK_TRAVELS_M if quick else beam_substeps.TRAVELS_M
    pendulum_ppo_training = ppo_workload("pendulum_ppo_training")
    pendulum_ppo = None if pendulum_ppo_training is None else pendulum_ppo_training(
        256 if quick else SUBSTEPS_PPO_TIMESTEPS)
    total = len(seeds) * len(beam_substeps.POLICIES) * (len(travels) + 1) + repeats
    with tqdm(total=total, desc="sls-study substeps", unit="run", disable=not progress) as bar:
        def report(label):
            bar.set_postfix_str(label)
            bar.update()

        study = beam_substeps.run_study(difficulty, seeds, travels, vector_steps=3 if quick else 102, repeats=repeats,
                                        pendulum_ppo=pendulum_ppo, progress=report)
    csv_path = out_dir / f"substeps_{difficulty}.csv"
    figure_path = out_dir / f"substeps_{difficulty}.png"
    substeps_report.write_csv(csv_path, study)
    substeps_report.plot(figure_path, study)
    substeps_report.write_report(doc_path, study, figure_path, csv_path, command)
    return study


def _add_outputs(command, name, files, repeats, quick):
    """The options every study takes: where its files and report go, its timed repeats,
    a smoke run, and the progress bar."""
    # runs/ is git-ignored: a study run in a checkout never rewrites its tracked page, which
    # takes an explicit --out docs/figures/<name> --doc docs/<name>.md
    command.add_argument("--out", default=f"runs/{name}/figures",
                         help=f"folder for {files} (default: %(default)s; the committed page's: docs/figures/{name})")
    command.add_argument("--doc", default=f"runs/{name}/{name}.md",
                         help=f"Markdown report to write (default: %(default)s; the committed page is docs/{name}.md, "
                         "rewritten only when named)")
    command.add_argument("--repeats", type=int, default=3, help=f"{repeats}; the median is kept (default: %(default)s)")
    command.add_argument("--quick", action="store_true", help=f"{quick}: a smoke run, not a measurement")
    command.add_argument("--no-progress", action="store_true", help="do not show the progress bar")
    command.add_argument("--force", action="store_true", help=FORCE_HELP)


def build_parser():
    parser = argparse.ArgumentParser(prog="sls-study", description="Measured studies of the sls_env engine.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    accuracy = commands.add_parser(
        "accuracy",
        help="error against the exponential reference versus wall time, for every integrator and fidelity knob",
        description=(
            "Run StaticSpot-v1 at 1.7 W, StaticSpot-v1 under a bang-bang schedule and ScanTrack-v1 under a fixed "
            "schedule with every temperature integrator, step and fidelity knob; measure each one's error "
            "(max |T − T_ref| over the target particles and the episode, K) and wall time (median of repeats); "
            "write a CSV, a log-log error-versus-time plot with the Pareto front, and a Markdown report."
        ),
    )
    _add_outputs(accuracy, "accuracy", "the CSV and the plot", "timed repeats per setting",
                 "4 ms episodes and a coarse matrix")
    substeps = commands.add_parser(
        "substeps",
        help="LayerScan-v0's beam substeps: deviation from a finer split versus time per step, and the bound "
             "this puts on PPO's speed",
        description=(
            "Run the same LayerScan-v0 episodes (three seeds, random power and a constant 15 W) with the beam "
            "moved 15, 30 (the env's), 60, 100 and 200 µm per substep, each against a 7.5 µm split: the largest "
            "temperature deviation over the bed and the episode, the change in the episode's outcome, and the "
            "wall time per step of the single and the vector env. Where SB3 is installed, SB3 PPO on Pendulum-v1 "
            "is timed in turns with the vector envs, and the vector env's env-steps/s over its training steps/s "
            "is reported as the most sls-bench's row f could reach at each split. Writes a CSV, a figure and a "
            "Markdown report."
        ),
    )
    _add_outputs(substeps, "substeps", "the CSV and the figure", "timed rounds of the vector envs and the PPO baseline",
                 "one seed and two splits")
    substeps.add_argument("--difficulty", choices=("easy", "medium", "hard"), default="easy",
                          help="the episodes' randomisation preset (default: %(default)s)")
    profile = commands.add_parser(
        "profile",
        help="where an env step's time goes: a vector env under cProfile, its time summed into the parts of the "
             "physics (prints a Markdown table; writes nothing)",
        description=(
            "Step the native vector env of --env-id with --num-envs members by random actions (episodes reset as "
            "they end), --steps steps under cProfile after 50 unprofiled ones (for a moving beam, after --steps "
            "plain steps and 50 more), and print how its time splits "
            "between conduction, latent heat, consolidation, beam-path lookups, the beam's deposit, peak tracking "
            "and decomposition, and the Python and numpy between the compiled calls, per env-step, beside the "
            "step's time without the profiler. cProfile cannot split one compiled call, so the profiled steps run "
            "a moving beam's substeps as separate calls (the same numbers); the heading gives the plain step's "
            "time both that way and as the env runs it, its substeps in one call."
        ),
    )
    profile.add_argument("--env-id", default="sls_env/LayerScan-v1", help="registered env (default: %(default)s)")
    profile.add_argument("--num-envs", type=int, default=8, help="vector env members (default: %(default)s)")
    profile.add_argument("--steps", type=int, default=300, help="profiled vector steps (default: %(default)s)")
    profile.add_argument("--seed", type=int, default=0, help="seed of the episodes and actions (default: %(default)s)")
    profile.add_argument("--difficulty", default=None,
                         help="randomisation preset: easy, medium or hard (default: the env's own, easy); hard "
                              "draws a new path every episode, so its resets look the beam up")
    profile.add_argument("--fidelity", default=None,
                         help="fidelity preset of the env (default: the env's own, 'fast'); 'multirate' adds a "
                              "table of the split step's phases: the split, the near set's substeps, the far "
                              "field's step and the rest")
    return parser


def run_profile(args):
    """``sls-study profile``: print the table, or refuse its arguments in one line."""
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the envs)

    from ..accuracy.step_profile import format_profile, profile_steps

    prog = "sls-study profile"
    if args.env_id not in gym.registry or not args.env_id.startswith("sls_env/"):
        known = ", ".join(sorted(name for name in gym.registry if name.startswith("sls_env/")))
        print(f"{prog}: error: --env-id must be a registered sls_env env ({known}), got {args.env_id!r}",
              file=sys.stderr)
        return 2
    for flag, value in (("--num-envs", args.num_envs), ("--steps", args.steps)):
        if value < 1:
            print(f"{prog}: error: {flag} must be at least 1, got {value}", file=sys.stderr)
            return 2
    if args.difficulty not in (None, *DIFFICULTIES):
        print(f"{prog}: error: --difficulty must be one of {', '.join(DIFFICULTIES)}, got {args.difficulty!r}",
              file=sys.stderr)
        return 2
    try:
        fidelity_preset(args.fidelity if args.fidelity is not None else "fast")
    except ValueError as refusal:
        print(f"{prog}: error: --{refusal}", file=sys.stderr)
        return 2
    with one_line_stops(prog, []) as stop:
        print(format_profile(profile_steps(args.env_id, args.num_envs, args.steps, seed=args.seed,
                                           difficulty=args.difficulty, fidelity=args.fidelity)))
        return 0
    return stop.status


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "profile":
        return run_profile(args)
    if args.repeats < 1:
        print(f"sls-study {args.command}: error: --repeats must be at least 1, got {args.repeats}", file=sys.stderr)
        return 2
    doc = Path(args.doc)
    refuse_unwritable(f"sls-study {args.command}", [(args.out, "--out"), (doc.parent, "--doc's folder")])
    prog = f"sls-study {args.command}"
    claim = claim_run_folder(args.out, prog, run_settings(args), force=args.force,
                             merges_into=writes(*STUDY_FILES[args.command], *doc_in(args.out, doc)))
    try:
        with one_line_stops(prog, [("--out", args.out), ("--doc", doc.parent)]) as stop, claim:
            return _study(args, argv)
    except FolderRefused as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 2
    return stop.status


STUDY_FILES = {"accuracy": ("accuracy.csv", "error_vs_time.png"), "substeps": ("substeps_*.csv", "substeps_*.png")}
"""The files each study writes into --out (:func:`run_accuracy`, :func:`run_substeps`): a
folder of only these (the committed docs/figures/<study>) is the study's own output."""


def run_settings(args):
    """What makes two runs into one folder the same run: a smoke run's files are not a
    measurement's, and the substeps' episodes are the difficulty's."""
    settings = {"quick": args.quick}
    if args.command == "substeps":
        settings["difficulty"] = args.difficulty
    return settings


def _study(args, argv):
    if args.command == "accuracy":
        studies, presets, _, _ = run_accuracy(args.out, args.doc, args.repeats, args.quick,
                                              progress=not args.no_progress)
        for study in studies:
            run = presets[study.scenario.name]["balanced"]
            print(f"{study.scenario.name}: balanced {run.error_k:.3g} K in {format_ms(run.median_wall_s)} ms")
    elif args.command == "substeps":
        # the page names the command that regenerates it, which needs no --force
        words = [word for word in (argv if argv is not None else sys.argv[1:]) if word != "--force"]
        command = "sls-study " + " ".join(words)
        study = run_substeps(args.out, args.doc, args.difficulty, args.repeats, args.quick,
                             progress=not args.no_progress, command=command)
        for split in study.splits:
            bound = study.bound_on_row_f(split)
            print(f"{split.travel_m * 1e6:g} µm ({split.substeps} substeps): "
                  f"max |ΔT| {max(split.deviation_k):.2f} K, {median(split.step_s) * 1e3:.2f} ms/step"
                  + ("" if bound is None else f", bound on row f {bound:.3f}"))
    print(f"wrote {args.doc} and {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
