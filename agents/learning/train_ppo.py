"""PPO on a natively batched sls_env task, through the SB3 adapter: ``sls-train``.

Reads top to bottom: the arguments, the envs, the model (new or resumed), the callbacks
(periodic evaluation on validation seeds, checkpoints), training, saving. Everything a
run writes lands in ``--out``: ``final_model.zip``, ``checkpoints/``, ``eval/``
(evaluations.npz and best_model.zip), TensorBoard logs in ``tensorboard/``, ``run.json``
(arguments, hyperparameters, steps, wall time, whether it finished) and the folder's
owner record (:mod:`sls_agents.common.run_folder`). Every evaluation runs the same
validation episodes and prints one line; no saved model stores the TensorBoard folder.
Ctrl-C stops at the next rollout's end with ``resume_state.pkl``
(:mod:`sls_agents.learning.resume`), from which the same command trains on.
"""

import argparse
import ast
import inspect
import io
import json
import math
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from sls_env.cli.checks import check_out_dir
from sls_env.tasks.randomization import DIFFICULTIES

from ..common.atomic import write_bytes_atomically, write_text_atomically
from ..common.cli import OneLineParser, check_env_id, check_number, needs_train_extra
from ..common.interrupts import StopRequest, report_interrupt, report_write_failure
from ..common.names import frame_stack_of, is_residual
from ..common.run_folder import FolderRefused, claim_run_folder
from ..common.seeds import TRAIN_SEED_BASE, VALIDATION_SEED_BASE
from .callbacks import (
    RolloutBoundary,
    path_free_saves,
    reseeded_eval_callback,
    sintering_logger,
    stop_at_rollout_boundary,
)
from .hyperparams import read_hyperparams
from .residual import RESIDUAL_LOG_STD_INIT, build_base, residual_vec_env
from .resume import RESUME_FILE, load_resume_state, restore_callbacks, save_resume_state, set_rng_states
from .threads import one_torch_thread


@dataclass
class Args:
    env_id: str = "sls_env/StaticSpot-v1"
    """Registered sls_env id to train on."""
    difficulty: str = "easy"
    """Randomisation preset of the env (easy, medium or hard); training and its periodic evaluation use the train
    split."""
    env_kwargs: str = ""
    """Any further env keywords as a JSON object, e.g. '{"max_power_w": 3.0, "randomize": {"sensor_delay_steps": [0,
    2]}}'."""
    frame_stack: int = 1
    """Observations the policy sees at once (the last N, stacked): more than 1 lets it infer the sensor's delay and
    the drift of the physics."""
    residual: bool = False
    """Learn a residual on the tuned pid+feedforward of the same task and difficulty (sls_agents.learning.residual):
    the policy sees the observation and that controller's action, and adds up to 0.5 action units to it."""
    log_std_init: float = None
    """Initial log standard deviation of the policy's actions (default: SB3's 0, or -1 with --residual, so that
    exploration starts near the base controller)."""
    total_timesteps: int = 200_000
    """Environment steps to train for (summed over the parallel envs); with --resume-from, the steps trained on top
    of the checkpoint's."""
    seed: int = 0
    """Seed of the policy and of the training envs (env i uses seed + i)."""
    num_envs: int = 16
    """Episodes stepped together in the native vector env."""
    n_steps: int = 128
    """Rollout length per env between updates."""
    batch_size: int = 256
    """Minibatch size of the PPO update."""
    n_epochs: int = 10
    """Passes over each rollout."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE smoothing."""
    clip_range: float = 0.2
    """PPO ratio clip."""
    ent_coef: float = 0.0
    """Entropy bonus."""
    net_arch: str = "64,64"
    """Hidden layer sizes of the policy and value networks, comma separated."""
    hyperparams: str = ""
    """A hyperparameter file (JSON, as sls-tune writes): its settings, and its task, difficulty and agent (frame
    stack, residual), replace the defaults; flags given on the command line still win."""
    eval_every_steps: int = 20_000
    """Evaluate on validation seeds, the same episodes each time, every this many env steps (0: never)."""
    eval_episodes: int = 16
    """Validation episodes per evaluation, all run in one batch."""
    checkpoint_every_steps: int = 50_000
    """Save a checkpoint every this many env steps (0: never)."""
    out: str = "runs/ppo"
    """Directory the run writes to."""
    resume_from: str = ""
    """Checkpoint (.zip) to continue from: its step count carries on, --total-timesteps more are trained, and its own
    hyperparameters are kept, whatever --n-steps, --batch-size, --n-epochs, --learning-rate, --gamma, --gae-lambda,
    --clip-range, --ent-coef and --net-arch say; the run prints the ones it uses."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    force: bool = False
    """Replace what --out holds if it is another run's (another task, agent or setting, or files of no run); a
    folder holding this very run is resumed without it."""


def field_help(cls):
    """Each field's docstring, read from the class source, for ``--help``."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    helps = {}
    for node, following in zip(body, body[1:]):
        documented = isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
        if isinstance(node, ast.AnnAssign) and documented:
            helps[node.target.id] = following.value.value
    return helps


def parse_args(argv=None):
    parser = OneLineParser(
        prog="sls-train",
        description="Train a PPO controller (stable-baselines3) on an sls_env task, natively batched.",
    )
    helps = field_help(Args)
    for spec in fields(Args):
        flag = "--" + spec.name.replace("_", "-")
        if spec.type is bool or spec.type == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=spec.default,
                                help=helps[spec.name])
        else:
            kind = ({"int": int, "float": float, "str": str}.get(spec.type, spec.type) if isinstance(spec.type, str)
                    else spec.type)
            parser.add_argument(flag, type=kind, default=spec.default,
                                help=f"{helps[spec.name]} (default: %(default)s)")
    namespace = parser.parse_args(argv)
    if namespace.hyperparams:
        try:
            from_file = hyperparams_defaults(namespace.hyperparams)
        except ValueError as error:
            parser.error(f"--hyperparams: {error}")
        parser.set_defaults(**from_file)
        namespace = parser.parse_args(argv)  # again: what the command line sets wins over the file
        warn_if_retargeted(namespace, from_file)
    args = Args(**vars(namespace))
    try:
        check_args(args)
    except ValueError as error:
        parser.error(str(error))
    return args


def hyperparams_defaults(path):
    """The sls-train settings a hyperparameter file stands for: its hyperparameters, and
    the task, difficulty, frame stack and residual flag of the agent it was tuned for.
    Checked as a run of their own, so that a bad value names the file."""
    header, values = read_hyperparams(path)
    settings = {"env_id": header["env_id"], "difficulty": header["difficulty"],
                "frame_stack": frame_stack_of(header["algo"]), "residual": is_residual(header["algo"]), **values}
    try:
        check_args(Args(**settings))
    except ValueError as error:
        raise ValueError(f"{str(path)!r}: {error}") from None
    return settings


def warn_if_retargeted(namespace, from_file):
    """A warning when the command line trains another task or agent than the file's
    hyperparameters were tuned for: allowed, but rarely meant."""
    changed = [f"--{name.replace('_', '-')} {getattr(namespace, name)} (the file's: {from_file[name]})"
               for name in ("env_id", "difficulty", "frame_stack", "residual")
               if getattr(namespace, name) != from_file[name]]
    if changed:
        print(f"sls-train: warning: the hyperparameters in {namespace.hyperparams} were tuned for another run than "
              f"this one: {', '.join(changed)}", file=sys.stderr)


def command_line(args):
    """The sls-train command that makes ``args``: the flags that differ from the defaults."""
    words = ["sls-train"]
    for spec in fields(Args):
        value = getattr(args, spec.name)
        if value == spec.default:
            continue
        flag = "--" + spec.name.replace("_", "-")
        if spec.type is bool or spec.type == "bool":
            words.append(flag if value else "--no-" + flag[2:])
        else:
            words += [flag, shlex.quote(str(value))]
    return " ".join(words)


NUMERIC_LIMITS = {
    # field: (low, high, low excluded, high excluded)
    "total_timesteps": (1, None, False, False),
    "seed": (0, None, False, False),
    "num_envs": (1, None, False, False),
    "n_steps": (1, None, False, False),
    "batch_size": (2, None, False, False),  # SB3 normalises advantages over the minibatch
    "n_epochs": (1, None, False, False),
    "learning_rate": (0.0, None, True, False),
    "gamma": (0.0, 1.0, True, False),
    "gae_lambda": (0.0, 1.0, False, False),
    "clip_range": (0.0, None, True, False),
    "ent_coef": (0.0, None, False, False),
    "eval_every_steps": (0, None, False, False),
    "eval_episodes": (1, None, False, False),
    "checkpoint_every_steps": (0, None, False, False),
    "frame_stack": (1, None, False, False),
    "log_std_init": (-10.0, 2.0, False, False),  # None: the default of the policy kind
}
"""What each numeric flag of sls-train allows."""


def net_arch_layers(text):
    """``--net-arch`` as a list of layer sizes: one or more positive integers, comma separated."""
    parts = [part.strip() for part in str(text).split(",")]
    if not all(part.isascii() and part.isdigit() and int(part) > 0 for part in parts):
        raise ValueError(f"--net-arch must be one or more positive integers separated by commas, e.g. 64,64; "
                         f"got {text!r}")
    return [int(part) for part in parts]


def check_args(args):
    """Every argument of a run is one sls-train accepts, else a ValueError naming the
    flag, its value and what is allowed. Checks only: nothing is built or written."""
    for name, (low, high, low_open, high_open) in NUMERIC_LIMITS.items():
        value = getattr(args, name)
        if value is None:
            continue
        integer = isinstance(low, int)
        flag = "--" + name.replace("_", "-")
        if integer and (isinstance(value, bool) or int(value) != value):
            raise ValueError(f"{flag} must be an integer, got {value!r}")
        check_number(flag, value, low, high, low_open, high_open, integer=integer)

    if args.n_steps * args.num_envs < 2:
        raise ValueError(f"--n-steps × --num-envs must be at least 2 (one rollout's transitions), got "
                         f"{args.n_steps} × {args.num_envs}")
    net_arch_layers(args.net_arch)
    check_env_id(args.env_id)
    if args.difficulty not in DIFFICULTIES:
        raise ValueError(f"--difficulty must be one of {', '.join(DIFFICULTIES)}, got {args.difficulty!r}")
    env_settings(args)
    return args


_JSON_KINDS = {list: "array", str: "string", int: "number", float: "number", bool: "boolean", type(None): "null"}


def env_settings(args):
    """The env keywords of a run: its difficulty, the train split and ``--env-kwargs``."""
    example = 'e.g. \'{"max_power_w": 3.0}\''
    try:
        extra = json.loads(args.env_kwargs) if args.env_kwargs else {}
    except json.JSONDecodeError as error:
        raise ValueError(f"--env-kwargs must be a JSON object, {example}, got {args.env_kwargs!r} "
                         f"(not JSON: {error})") from None
    if not isinstance(extra, dict):
        kind = _JSON_KINDS.get(type(extra), type(extra).__name__)
        raise ValueError(f"--env-kwargs must be a JSON object, {example}, got {args.env_kwargs!r} (a JSON {kind})")
    for reserved in ("difficulty", "split", "num_envs"):
        if reserved in extra:
            raise ValueError(f"--env-kwargs may not set {reserved!r}, got {args.env_kwargs!r}: it has its own flag "
                             "or is fixed by training")
    return {"difficulty": args.difficulty, "split": "train", **extra}


def make_vec_env(env_id, num_envs, seed, env_kwargs=None, frame_stack=1, residual=False):
    """The native vector env behind SB3's VecEnv interface, with episode statistics,
    if ``residual`` as a residual policy meets it (:func:`~sls_agents.learning.residual.residual_vec_env`
    on the tuned base of the env's difficulty) and, if ``frame_stack`` > 1, the last
    ``frame_stack`` observations stacked."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor

    import sls_env  # noqa: F401

    from .sb3_vec_env import SB3VecEnv  # imported here: it imports SB3, of the train extra

    if int(frame_stack) != frame_stack or frame_stack < 1:
        raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
    vector = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **(env_kwargs or {}))
    venv = VecMonitor(SB3VecEnv(vector))
    if residual:
        venv = residual_vec_env(venv, build_base(env_id, (env_kwargs or {}).get("difficulty", "easy"), vector))
    if frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=int(frame_stack))
    venv.seed(seed)
    return venv


def load_model(path, env=None):
    """A saved PPO model, or a one-line ValueError saying what is wrong with the file."""
    from stable_baselines3 import PPO

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {str(path)!r} does not exist")
    try:
        model = PPO.load(path, env=env, device="cpu")
    except Exception as error:  # SB3 raises many kinds for a corrupt or foreign file
        raise ValueError(f"model file {str(path)!r} is not a loadable PPO model "
                         f"({type(error).__name__}: {error})") from None
    return model


def check_matches(model, env, path):
    """The model's spaces fit the env's: the same action, and the env's observation or a
    whole number of them stacked (a frame-stacked policy)."""
    model_size, env_size = model.observation_space.shape, env.observation_space.shape
    stacked = len(model_size) == len(env_size) == 1 and model_size[0] % env_size[0] == 0
    if not stacked or model.action_space.shape != env.action_space.shape:
        raise ValueError(
            f"model {str(path)!r} expects observations {model.observation_space.shape} and actions "
            f"{model.action_space.shape}, but the env gives {env.observation_space.shape} and {env.action_space.shape}"
        )


def model_hyperparameters(model):
    """The settings a PPO model trains with, under sls-train's argument names."""
    learning_rate = model.lr_schedule(1.0) if callable(model.learning_rate) else model.learning_rate
    clip_range = model.clip_range(1.0) if callable(model.clip_range) else model.clip_range
    net_arch = model.policy.net_arch
    return {
        "n_steps": int(model.n_steps), "batch_size": int(model.batch_size), "n_epochs": int(model.n_epochs),
        "learning_rate": float(learning_rate), "gamma": float(model.gamma), "gae_lambda": float(model.gae_lambda),
        "clip_range": float(clip_range), "ent_coef": float(model.ent_coef),
        "net_arch": ",".join(str(size) for size in net_arch) if isinstance(net_arch, list) else str(net_arch),
    }


def _same_setting(name, given, used):
    if name == "net_arch":
        try:
            return net_arch_layers(given) == net_arch_layers(used)
        except ValueError:  # a checkpoint with separate policy and value networks
            return False
    return math.isclose(float(given), used, rel_tol=1e-9)


def resume_message(args, model):
    """What a resumed run trains with: the checkpoint's hyperparameters, not the flags'."""
    used = model_hyperparameters(model)
    ignored = [f"--{name.replace('_', '-')} {getattr(args, name)}" for name, value in used.items()
               if not _same_setting(name, getattr(args, name), value)]
    message = (f"resuming from {args.resume_from} at step {model.num_timesteps}: training {args.total_timesteps} "
               f"more steps (--total-timesteps) with the checkpoint's hyperparameters, "
               + ", ".join(f"{name}={value}" for name, value in used.items()))
    if ignored:
        message += f"\nignored, the checkpoint's values are used instead: {', '.join(ignored)}"
    return message


def log_std_init(args):
    """The policy's initial log standard deviation: the flag's, else SB3's default (0),
    or :data:`sls_agents.learning.residual.RESIDUAL_LOG_STD_INIT` for a residual policy."""
    if args.log_std_init is not None:
        return float(args.log_std_init)
    if args.residual:
        return RESIDUAL_LOG_STD_INIT
    return 0.0


def new_model(args, venv, tensorboard_log=None):
    """A fresh PPO model with the run's hyperparameters and seed, on ``venv``."""
    from stable_baselines3 import PPO

    return PPO(
        "MlpPolicy", venv, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs,
        learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=args.gae_lambda,
        clip_range=args.clip_range, ent_coef=args.ent_coef,
        policy_kwargs={"net_arch": net_arch_layers(args.net_arch), "log_std_init": log_std_init(args)},
        tensorboard_log=tensorboard_log, seed=args.seed, device="cpu", verbose=0,
    )


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run at a rollout's boundary, with everything kept to resume it. A KeyboardInterrupt still,
    so that code around a training (a benchmark's cell) stops as for any Ctrl-C."""

    def __init__(self, step, total, out):
        super().__init__(f"interrupted at step {step} of {total}; kept a checkpoint and run.json in {out}")
        self.step, self.total, self.out = step, total, out


def run_settings(args):
    """What defines an sls-train run in its folder: every setting but where it is written, whether a bar is shown,
    which file the hyperparameters came from and --force."""
    settings = asdict(args)
    for incidental in ("out", "progress_bar", "hyperparams", "force"):
        settings.pop(incidental)
    return settings


def finished_run(out):
    """The record of the finished run in ``out`` if its final model loads, else None (with a warning naming the file
    that does not)."""
    try:
        record = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return None
    if not record.get("finished", False):
        return None
    try:
        load_model(out / "final_model.zip")
    except ValueError as error:
        print(f"sls-train: warning: {error}; training the run again", file=sys.stderr)
        return None
    return record


def resumable_state(out):
    """The state an interrupted run kept in ``out``, or None (with a warning naming the file if it does not load)."""
    try:
        return load_resume_state(out)
    except ValueError as error:
        print(f"sls-train: warning: {error}; training from step 0", file=sys.stderr)
        return None


def train(args, command=None):
    """Train as ``args`` say and write the run into ``args.out``; returns the final
    model's path and the run's record. ``command`` is the command line recorded in
    run.json (default: this process's own, as sls-train).

    ``args.out`` is claimed for this run (:func:`~sls_agents.common.run_folder.claim_run_folder`):
    another run's folder is refused (a :class:`~sls_agents.common.run_folder.FolderRefused`)
    unless ``args.force``; a folder holding this run finished is left as it is, one
    holding it interrupted is resumed. Ctrl-C stops at the next rollout's boundary, keeps
    what resuming needs and raises :class:`TrainingInterrupted`."""
    import tensorboard  # noqa: F401  (SB3 needs it for the logs in --out; checked before any work)

    check_args(args)
    out = check_out_dir(args.out)
    one_torch_thread()  # small MLPs: threads cost more than they give
    settings = env_settings(args)
    command = command or "sls-train " + " ".join(shlex.quote(argument) for argument in sys.argv[1:])
    with claim_run_folder(out, "sls-train", run_settings(args), force=args.force) as claim:
        if claim.resumed and (record := finished_run(out)) is not None:
            print(f"{out} holds this run finished at step {record['num_timesteps']}: nothing to train "
                  "(--force trains it again)")
            return out / "final_model.zip", record
        state = resumable_state(out) if claim.resumed else None
        return _train(args, out, settings, state, command)


def _train(args, out, settings, state, command):
    """Train the run in the claimed folder ``out``, from ``state`` if an interrupted one kept it."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    venv, eval_venv = state["envs"] if state is not None else _new_envs(args, settings)
    if state is not None:
        model = _resumed_model(state, venv)
        target = state["target_timesteps"]
        print(f"resuming the interrupted run in {out} at step {model.num_timesteps} of {target}")
    elif args.resume_from:
        # the spaces first, so that a model for another task gets that plain message
        check_matches(load_model(args.resume_from), venv, args.resume_from)
        model = load_model(args.resume_from, env=venv)
        print(resume_message(args, model))
        target = model.num_timesteps + args.total_timesteps
    else:
        model = new_model(args, venv)
        target = args.total_timesteps
    model.tensorboard_log = str(out / "tensorboard")

    # SB3 callbacks count calls, and each call is one step of every parallel env
    callbacks = [path_free_saves(), sintering_logger()]
    if args.eval_every_steps > 0:
        callbacks.append(reseeded_eval_callback(
            eval_venv, VALIDATION_SEED_BASE, print_lines=True, n_eval_episodes=args.eval_episodes,
            eval_freq=max(1, args.eval_every_steps // args.num_envs), log_path=str(out / "eval"),
            best_model_save_path=str(out / "eval"), deterministic=True, verbose=0,
        ))
    if args.checkpoint_every_steps > 0:
        callbacks.append(CheckpointCallback(
            save_freq=max(1, args.checkpoint_every_steps // args.num_envs), save_path=str(out / "checkpoints"),
            name_prefix="ppo",
        ))
    earlier_wall_s = 0.0
    if state is not None:
        restore_callbacks(callbacks, state)
        set_rng_states(state["rng"])
        earlier_wall_s = state.get("wall_time_s", 0.0)

    started = time.perf_counter()
    with StopRequest() as stop:
        try:
            model.learn(total_timesteps=target - model.num_timesteps,
                        callback=CallbackList([*callbacks, stop_at_rollout_boundary(stop)]),
                        progress_bar=args.progress_bar, reset_num_timesteps=model.num_timesteps == 0,
                        tb_log_name="ppo")
        except RolloutBoundary:
            wall_s = earlier_wall_s + time.perf_counter() - started
            save_resume_state(out, model, (venv, eval_venv), callbacks, target, wall_s)
            write_record(out, args, settings, model, wall_s, command, finished=False, target=target)
            raise TrainingInterrupted(int(model.num_timesteps), target, out) from None
        finally:
            venv.close()
            eval_venv.close()
    wall_s = earlier_wall_s + time.perf_counter() - started
    # whole or not at all: a run killed while saving leaves no final model to be taken for one
    archive = io.BytesIO()
    model.save(archive)
    write_bytes_atomically(out / "final_model.zip", archive.getvalue())
    record = write_record(out, args, settings, model, wall_s, command, finished=True, target=target)
    (out / RESUME_FILE).unlink(missing_ok=True)
    return out / "final_model.zip", record


def _new_envs(args, settings):
    """A run's training and evaluation vector envs."""
    try:
        venv = make_vec_env(args.env_id, args.num_envs, TRAIN_SEED_BASE + args.seed, settings, args.frame_stack,
                            args.residual)
    except TypeError as error:  # a keyword the env does not take
        if not args.env_kwargs:
            raise
        raise ValueError(f"--env-kwargs {args.env_kwargs!r} is not accepted by {args.env_id} ({error})") from None
    eval_venv = make_vec_env(args.env_id, args.eval_episodes, VALIDATION_SEED_BASE, settings, args.frame_stack,
                             args.residual)
    return venv, eval_venv


def _resumed_model(state, venv):
    """The interrupted run's model on its training envs as they were, mid-episode: loaded without an env (SB3 would
    reseed it) and given it without a reset, so that its last observations still hold."""
    from stable_baselines3 import PPO

    model = PPO.load(io.BytesIO(state["model"]), device="cpu")
    model.set_env(venv, force_reset=False)
    return model


def write_record(out, args, settings, model, wall_s, command, finished, target):
    """run.json: the run's arguments, hyperparameters and steps, and whether it finished (if not, the command that
    resumes it)."""
    record = {"args": asdict(args), "env_kwargs": settings, "frame_stack": args.frame_stack,
              "hyperparameters": model_hyperparameters(model),
              "num_timesteps": int(model.num_timesteps), "wall_time_s": wall_s, "command": command,
              "finished": finished}
    if not finished:
        record["total_timesteps"] = int(target)
        record["resume_command"] = command
    write_text_atomically(out / "run.json", json.dumps(record, indent=2) + "\n")
    return record


@needs_train_extra("sls-train")
def main(argv: Sequence[str] | None = None) -> int:
    import gymnasium as gym

    args = parse_args(argv)
    command = "sls-train " + " ".join(shlex.quote(argument) for argument in (sys.argv[1:] if argv is None else argv))
    try:
        path, record = train(args, command=command)
    except FolderRefused as error:
        print(f"sls-train: error: {error}", file=sys.stderr)
        return 2
    except (ValueError, gym.error.Error) as error:
        print(f"sls-train: error: {error}", file=sys.stderr)
        return 2
    except TrainingInterrupted as stop:
        return report_interrupt("sls-train", f"stopped at step {stop.step} of {stop.total}; kept a checkpoint and "
                                f"run.json in {stop.out}; resume with: {command}")
    except KeyboardInterrupt:
        return report_interrupt("sls-train", f"stopped before a rollout's end; {args.out} keeps what an earlier "
                                "interruption kept, if any; run the same command to resume")
    except OSError as error:
        return report_write_failure("sls-train", args.out, error)
    print(f"trained {record['num_timesteps']} steps in {record['wall_time_s']:.0f} s; model: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
