"""PPO on a natively batched sls_env task, through the SB3 adapter: ``sls-train``; with
``--recurrent`` sb3-contrib's RecurrentPPO (:mod:`sls_agents.learning.algorithms`).

Reads top to bottom (the arguments live in :mod:`.arguments`): the envs, the model (new or resumed), the callbacks
(periodic evaluation on validation seeds, checkpoints), training, saving. Everything a
run writes lands in ``--out``: ``final_model.zip``, ``checkpoints/``, ``eval/``
(evaluations.npz and best_model.zip), TensorBoard logs in ``tensorboard/``, ``run.json``
(arguments, hyperparameters, steps, wall time, whether it finished) and the folder's
owner record (:mod:`sls_env.cli.run_folder`). Every evaluation runs the same
validation episodes and prints one line; no saved model stores the TensorBoard folder.
Ctrl-C stops at the next rollout's end with ``resume_state.pkl``
(:mod:`sls_agents.learning.resume`), from which the same command trains on.
"""

import io
import json
import math
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from sls_env.cli.checks import check_out_dir
from sls_env.cli.failures import is_interrupt, keep_interrupts
from sls_env.cli.run_folder import FolderRefused, claim_run_folder, clear_run_files

from ..common.atomic import write_bytes_atomically, write_text_atomically
from ..common.cli import needs_train_extra
from ..common.interrupts import StopRequest, report_interrupt, report_write_failure
from ..common.seeds import VALIDATION_SEED_BASE, train_env_seed
from .algorithms import algorithm_class, is_recurrent_model, policy_name, reads_image_model, saved_is_recurrent
from .arguments import (
    check_args,
    defining_settings,
    env_settings,
    net_arch_layers,
    parse_args,
)
from .callbacks import (
    RolloutBoundary,
    path_free_saves,
    reseeded_eval_callback,
    sintering_logger,
    stop_at_rollout_boundary,
)
from .residual import RESIDUAL_LOG_STD_INIT, augmented_names, base_of, build_base, residual_vec_env
from .resume import RESUME_FILE, load_resume_state, restore_callbacks, save_resume_state, set_rng_states
from .threads import one_torch_thread


def make_vec_env(env_id, num_envs, seed, env_kwargs=None, frame_stack=1, residual=False, member_blocks=1,
                 block_threads=None):
    """The native vector env behind SB3's VecEnv interface, with episode statistics: as
    ``member_blocks`` native vector envs on ``block_threads`` threads (one a block by default,
    :mod:`sls_env.envs.member_blocks`) where more than 1, and as single envs vectorised in this
    process where ``env_kwargs`` draws a bed per episode (``bed_bank``); if ``residual`` as a
    residual policy meets it (:func:`~sls_agents.learning.residual.residual_vec_env` on the
    tuned base of the env's difficulty) and, if ``frame_stack`` > 1, the last ``frame_stack``
    observations stacked."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor

    import sls_env  # noqa: F401

    from .sb3_vec_env import SB3VecEnv  # imported here: it imports SB3, of the train extra

    if int(frame_stack) != frame_stack or frame_stack < 1:
        raise ValueError(f"frame_stack must be a positive integer, got {frame_stack!r}")
    env_kwargs = dict(env_kwargs or {})
    bank = env_kwargs.get("bed_bank")
    if bank is not None:
        # a bed drawn per episode needs single envs (a native vector env's members share one bed)
        if member_blocks > 1:
            raise ValueError(f"member blocks are native vector envs, whose members share one bed; "
                             f"bed_bank={bank!r} draws a bed per episode in single envs: leave member_blocks at 1, "
                             f"got {member_blocks}")
        if residual:
            raise ValueError(f"a residual policy's base runs on the native vector env, whose members share one bed; "
                             f"bed_bank={bank!r} draws a bed per episode: train a plain policy on the bank, or a "
                             "residual on one bed_path")
        vector = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync",
                              vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}, **env_kwargs)
    elif member_blocks > 1:
        from sls_env.envs.member_blocks import make_member_blocks

        vector = make_member_blocks(env_id, num_envs, threads=block_threads or member_blocks, blocks=member_blocks,
                                    **env_kwargs)
    else:
        vector = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    venv = VecMonitor(SB3VecEnv(vector))
    if residual:
        venv = residual_vec_env(venv, build_base(env_id, env_kwargs.get("difficulty", "easy"), vector))
    if frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=int(frame_stack))
    venv.seed(seed)
    return venv


def load_model(path, env=None):
    """A saved PPO or RecurrentPPO model (as the file says), or a one-line ValueError saying what is wrong with the
    file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {str(path)!r} does not exist")
    try:
        model = algorithm_class(saved_is_recurrent(path)).load(path, env=env, device="cpu")
    except Exception as error:  # SB3 raises many kinds for a corrupt or foreign file
        raise ValueError(f"model file {str(path)!r} is not a loadable PPO model "
                         f"({type(error).__name__}: {error})") from None
    return model


def check_same_kind(model, recurrent, path, image_policy=False):
    """A checkpoint to train on is of the kind the run asks for: recurrent with ``--recurrent``, else not; reading
    the image with ``--image-policy``, else not."""
    if reads_image_model(model) != bool(image_policy):
        kind = "an image-reading (CNN)" if reads_image_model(model) else "a flat-observation (MLP)"
        wanted = "with" if reads_image_model(model) else "without"
        raise ValueError(f"--resume-from {str(path)!r} holds {kind} policy, but the run is "
                         f"{'--image-policy' if image_policy else 'not --image-policy'}: resume it {wanted} "
                         "--image-policy")
    if is_recurrent_model(model) != bool(recurrent):
        kind = "a recurrent (RecurrentPPO)" if is_recurrent_model(model) else "a feed-forward (PPO)"
        wanted = "with" if is_recurrent_model(model) else "without"
        raise ValueError(f"--resume-from {str(path)!r} holds {kind} model, but the run is "
                         f"{'--recurrent' if recurrent else 'not --recurrent'}: resume it {wanted} --recurrent")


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
    """The settings a PPO model trains with, under sls-train's argument names; a recurrent one's LSTM size too."""
    learning_rate = model.lr_schedule(1.0) if callable(model.learning_rate) else model.learning_rate
    clip_range = model.clip_range(1.0) if callable(model.clip_range) else model.clip_range
    net_arch = model.policy.net_arch
    return {
        "n_steps": int(model.n_steps), "batch_size": int(model.batch_size), "n_epochs": int(model.n_epochs),
        "learning_rate": float(learning_rate), "gamma": float(model.gamma), "gae_lambda": float(model.gae_lambda),
        "clip_range": float(clip_range), "ent_coef": float(model.ent_coef),
        "net_arch": ",".join(str(size) for size in net_arch) if isinstance(net_arch, list) else str(net_arch),
    } | ({"lstm_hidden_size": int(model.policy.lstm_actor.hidden_size)} if is_recurrent_model(model) else {})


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


def policy_observation_names(venv, residual):
    """The names of one frame of what the policy on ``venv`` (from :func:`make_vec_env`) sees: the
    env's observation names, and a residual policy's base action after them."""
    from sls_env.tasks.observation import observation_names

    vector = venv.unwrapped.vector_env
    # a native vector env holds the task; single envs vectorised (a bed drawn per episode) each hold one
    task = getattr(vector.unwrapped, "task", None) or vector.envs[0].unwrapped.task
    names = observation_names(task)
    return augmented_names(names) if residual else names


def new_model(args, venv, tensorboard_log=None):
    """A fresh PPO model (RecurrentPPO with ``args.recurrent``) with the run's hyperparameters and seed, on
    ``venv``; with ``args.image_policy`` its policy reads the thermal image through
    :class:`~sls_agents.learning.image_policy.ImageFeaturesExtractor`."""
    policy_kwargs = {"net_arch": net_arch_layers(args.net_arch), "log_std_init": log_std_init(args)}
    if args.recurrent:
        policy_kwargs["lstm_hidden_size"] = int(args.lstm_hidden_size)
    if args.image_policy:
        from .image_policy import image_policy_kwargs  # imported here: it imports torch

        policy_kwargs |= image_policy_kwargs(policy_observation_names(venv, args.residual))
    return algorithm_class(args.recurrent)(
        policy_name(args.recurrent), venv, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs,
        learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=args.gae_lambda,
        clip_range=args.clip_range, ent_coef=args.ent_coef, policy_kwargs=policy_kwargs,
        tensorboard_log=tensorboard_log, seed=args.seed, device="cpu", verbose=0,
    )


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run at a rollout's boundary, with everything kept to resume it. A KeyboardInterrupt still,
    so that code around a training (a benchmark's cell) stops as for any Ctrl-C."""

    def __init__(self, step, total, out):
        super().__init__(f"interrupted at step {step} of {total}; kept a checkpoint and run.json in {out}")
        self.step, self.total, self.out = step, total, out


def run_settings(args):
    """What defines an sls-train run in its folder (:func:`~sls_agents.learning.arguments.defining_settings`)."""
    return defining_settings(args)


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

    ``args.out`` is claimed for this run (:func:`~sls_env.cli.run_folder.claim_run_folder`):
    another run's folder is refused (a :class:`~sls_env.cli.run_folder.FolderRefused`)
    unless ``args.force``; a folder holding this run finished is left as it is, one
    holding it interrupted is resumed, and with ``args.force`` either is trained again from
    step 0. Ctrl-C stops at the next rollout's boundary, keeps
    what resuming needs and raises :class:`TrainingInterrupted`."""
    import tensorboard  # noqa: F401  (SB3 needs it for the logs in --out; checked before any work)

    check_args(args)
    out = check_out_dir(args.out)
    one_torch_thread()  # small MLPs: threads cost more than they give
    settings = env_settings(args)
    command = command or "sls-train " + " ".join(shlex.quote(argument) for argument in sys.argv[1:])
    with claim_run_folder(out, "sls-train", run_settings(args), force=args.force) as claim:
        if claim.resumed and args.force:  # this very run, to be trained again from step 0
            clear_run_files(out)
            return _train(args, out, settings, None, command)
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
        checkpoint = load_model(args.resume_from)
        check_same_kind(checkpoint, args.recurrent, args.resume_from, args.image_policy)
        check_matches(checkpoint, venv, args.resume_from)
        model = load_model(args.resume_from, env=venv)
        print(resume_message(args, model))
        target = model.num_timesteps + args.total_timesteps
    else:
        model = new_model(args, venv)
        target = args.total_timesteps
    if state is None:
        seed_training_envs(venv, args)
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
            write_record(out, args, settings, model, wall_s, command, finished=False, target=target,
                         residual_base=base_of(venv))
            raise TrainingInterrupted(int(model.num_timesteps), target, out) from None
        finally:
            venv.close()
            eval_venv.close()
    wall_s = earlier_wall_s + time.perf_counter() - started
    # whole or not at all: a run killed while saving leaves no final model to be taken for one
    archive = io.BytesIO()
    model.save(archive)
    write_bytes_atomically(out / "final_model.zip", archive.getvalue())
    record = write_record(out, args, settings, model, wall_s, command, finished=True, target=target,
                          residual_base=base_of(venv))
    (out / RESUME_FILE).unlink(missing_ok=True)
    return out / "final_model.zip", record


def seed_training_envs(venv, args):
    """Seed the training envs of a model just built or loaded on them with the run's own
    streams (:func:`~sls_agents.common.seeds.train_env_seed`), from their next reset.
    SB3 seeds them with the policy's seed when it builds or loads a model (env i:
    seed + i), which is the overlapping streams': those are left as SB3 set them, as the
    committed models were trained."""
    if args.env_streams != "overlapping":
        venv.seed(train_env_seed(args.seed, args.env_streams))


def _new_envs(args, settings):
    """A run's training and evaluation vector envs."""
    try:
        venv = make_vec_env(args.env_id, args.num_envs, train_env_seed(args.seed, args.env_streams), settings,
                            args.frame_stack, args.residual, args.member_blocks, args.block_threads)
    except TypeError as error:  # a keyword the env does not take
        if not args.env_kwargs:
            raise
        raise ValueError(f"--env-kwargs {args.env_kwargs!r} is not accepted by {args.env_id} ({error})") from None
    eval_venv = make_vec_env(args.env_id, args.eval_episodes, VALIDATION_SEED_BASE, settings, args.frame_stack,
                             args.residual, args.member_blocks, args.block_threads)
    return venv, eval_venv


def _resumed_model(state, venv):
    """The interrupted run's model on its training envs as they were, mid-episode: loaded without an env (SB3 would
    reseed it) and given it without a reset, so that its last observations, and a recurrent model's LSTM states of
    them, still hold."""
    model = algorithm_class(saved_is_recurrent(state["model"])).load(io.BytesIO(state["model"]), device="cpu")
    model.set_env(venv, force_reset=False)
    if state.get("lstm_states") is not None:
        model._last_lstm_states = state["lstm_states"]
    return model


def write_record(out, args, settings, model, wall_s, command, finished, target, residual_base=None):
    """run.json: the run's arguments, hyperparameters and steps, whether it finished (if not, the command that
    resumes it), and a residual policy's base (``residual_base``: its name, and the rule and validation scores it
    was chosen by)."""
    record = {"args": asdict(args), "env_kwargs": settings, "frame_stack": args.frame_stack,
              "algorithm": type(model).__name__, "features_extractor": type(model.policy.features_extractor).__name__,
              "hyperparameters": model_hyperparameters(model),
              "num_timesteps": int(model.num_timesteps), "wall_time_s": wall_s, "command": command,
              "finished": finished,
              "train_env_seeds": [train_env_seed(args.seed, args.env_streams),
                                  train_env_seed(args.seed, args.env_streams) + args.num_envs]}
    if residual_base is not None:
        record["residual_base"] = residual_base
    if not finished:
        record["total_timesteps"] = int(target)
        record["resume_command"] = command
    write_text_atomically(out / "run.json", json.dumps(record, indent=2) + "\n")
    return record


@needs_train_extra("sls-train")
def main(argv: Sequence[str] | None = None) -> int:
    keep_interrupts()  # a Ctrl-C that lands in a ctypes callback is raised again, not lost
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
    except (KeyboardInterrupt, SystemError) as error:
        if not is_interrupt(error):  # numba raises an interrupt inside a kernel as a SystemError
            raise
        return report_interrupt("sls-train", f"stopped before a rollout's end; {args.out} keeps what an earlier "
                                "interruption kept, if any; run the same command to resume")
    except OSError as error:
        return report_write_failure("sls-train", args.out, error)
    print(f"trained {record['num_timesteps']} steps in {record['wall_time_s']:.0f} s; model: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
