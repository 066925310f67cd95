"""sls-train's command line: the run's arguments as one dataclass, a docstring per field
(CleanRL's way), read from the flags and a hyperparameter file, checked before any work,
and the command that reproduces a run."""

import argparse
import ast
import inspect
import json
import shlex
import sys
from dataclasses import asdict, dataclass, fields

from sls_env.tasks.randomization import DIFFICULTIES

from ..common.cli import OneLineParser, check_env_id, check_number
from ..common.names import frame_stack_of, is_recurrent, is_residual, reads_image
from ..common.seeds import ENV_STREAMS, LEGACY_ENV_STREAMS, TRAIN_SEED_STRIDE
from .hyperparams import read_hyperparams
from .image_columns import image_columns, registered_observation_names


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
    recurrent: bool = False
    """Recurrent PPO (sb3-contrib's RecurrentPPO, an LSTM before the policy and value networks): the policy carries
    what earlier observations showed in the LSTM's state, reset at each episode's start. Takes no --frame-stack."""
    lstm_hidden_size: int = 64
    """Hidden units of each LSTM of a --recurrent policy (one for the policy, one for the value)."""
    residual: bool = False
    """Learn a residual on the tuned feedback baseline (pid+feedforward, pid or ilc: the best validation score of the
    tuned file) of the same task and difficulty (sls_agents.learning.residual):
    the policy sees the observation and that controller's action, and adds up to 0.5 action units to it."""
    image_policy: bool = False
    """Read the thermal image of a machine-sensor version (ScanTrack-v2, LayerScan-v2) through a small CNN
    (sls_agents.learning.image_policy: two 3×3 convolutions of 16 and 32 channels, then 64 features, beside 64 of the
    other entries) before the policy and value networks; with --frame-stack each frame's image is one channel.
    Takes no --recurrent."""
    log_std_init: float = None
    """Initial log standard deviation of the policy's actions (default: SB3's 0, or -1 with --residual, so that
    exploration starts near the base controller)."""
    total_timesteps: int = 200_000
    """Environment steps to train for (summed over the parallel envs); with --resume-from, the steps trained on top
    of the checkpoint's."""
    seed: int = 0
    """Seed of the policy and of the training envs (see --env-streams)."""
    env_streams: str = "disjoint"
    """Seeds of the training envs: disjoint (env i of --seed k uses 1000000 + 1000 k + i, so that no two training
    seeds share an episode stream) or overlapping (k + i, as runs recorded without this setting were trained: seeds k
    and k + 1 then share all but one stream)."""
    num_envs: int = 16
    """Episodes stepped together in the native vector env."""
    member_blocks: int = 1
    """Native vector envs the --num-envs training envs (and the --eval-episodes) are cut into, each block stepped on
    a thread of its own (sls_env.envs.member_blocks): 2 trains LayerScan on its 16 envs 1.7× as fast on two cores
    (blocks of 8; blocks of 4 are slower than one batch of 8; docs/performance.md, "Member blocks on threads"); 1 is
    one batch, as the committed models were trained. The members of a block share its bed's conduction operator, so
    another cut trains another (equally valid) run; threads never change it."""
    block_threads: int = None
    """Threads that step the --member-blocks (default: one a block). 1 steps them one after the other, which still
    pays at LayerScan's hard level where two seeds train side by side on the two cores: two blocks of 8 on one thread
    step 1.4–1.6× as fast as one batch of 16, but not at easy (docs/performance.md). Threads never change the run."""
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
    --clip-range, --ent-coef, --net-arch and --lstm-hidden-size say; the run prints the ones it uses. A recurrent
    checkpoint resumes with --recurrent only, a feed-forward one without."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    force: bool = False
    """Replace what --out holds if it is another run's (another task, agent or setting, or files of no run); a
    folder holding this very run is resumed without it."""


RECURRENT_FIELDS = ("recurrent", "lstm_hidden_size")
"""The arguments that exist since sls-train trains recurrent policies."""

IMAGE_FIELDS = ("image_policy",)
"""The arguments that exist since sls-train trains policies that read the thermal image."""

MEMBER_BLOCK_FIELDS = ("member_blocks",)
"""The arguments that exist since sls-train steps its envs in member blocks."""


def defining_settings(args):
    """What decides the model a run trains: every argument but where it is written, whether a bar is shown, which
    file the hyperparameters came from, --force and --block-threads; and of a feed-forward run not
    :data:`RECURRENT_FIELDS`, nor of a run on the flat observation :data:`IMAGE_FIELDS`, nor of a run in one batch
    :data:`MEMBER_BLOCK_FIELDS`, which decide nothing of it, so that a folder or a benchmark cell of such a run kept
    before they existed reads as the same run."""
    settings = asdict(args)
    for incidental in ("out", "progress_bar", "hyperparams", "force", "block_threads"):
        settings.pop(incidental, None)
    if not settings["recurrent"]:
        for name in RECURRENT_FIELDS:
            settings.pop(name)
    if not settings["image_policy"]:
        for name in IMAGE_FIELDS:
            settings.pop(name)
    if settings["member_blocks"] == 1:
        for name in MEMBER_BLOCK_FIELDS:
            settings.pop(name)
    return settings


def recorded_args(recorded):
    """The :class:`Args` of a run from its run.json's ``args``: a run recorded before
    ``env_streams`` was trained on the overlapping streams, not today's default (one recorded
    before ``image_policy`` read the flat observation, today's default)."""
    return Args(**{"env_streams": LEGACY_ENV_STREAMS, **recorded})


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
        description="Train a PPO controller (stable-baselines3; with --recurrent sb3-contrib's RecurrentPPO) on an "
        "sls_env task, natively batched.",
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
    the task, difficulty, frame stack, residual, recurrent and image-policy flags of the agent it was tuned for.
    Checked as a run of their own, so that a bad value names the file."""
    header, values = read_hyperparams(path)
    settings = {"env_id": header["env_id"], "difficulty": header["difficulty"],
                "frame_stack": frame_stack_of(header["algo"]), "residual": is_residual(header["algo"]),
                "recurrent": is_recurrent(header["algo"]), "image_policy": reads_image(header["algo"]), **values}
    try:
        check_args(Args(**settings))
    except ValueError as error:
        raise ValueError(f"{str(path)!r}: {error}") from None
    return settings


def warn_if_retargeted(namespace, from_file):
    """A warning when the command line trains another task or agent than the file's
    hyperparameters were tuned for: allowed, but rarely meant."""
    changed = [f"--{name.replace('_', '-')} {getattr(namespace, name)} (the file's: {from_file[name]})"
               for name in ("env_id", "difficulty", "frame_stack", "residual", "recurrent", "image_policy")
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
    "member_blocks": (1, None, False, False),
    "block_threads": (1, None, False, False),  # None: one a block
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
    "lstm_hidden_size": (1, None, False, False),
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
    if args.member_blocks > min(args.num_envs, args.eval_episodes):
        raise ValueError(f"--member-blocks must be at most --num-envs ({args.num_envs}) and --eval-episodes "
                         f"({args.eval_episodes}), one member a block at least, got {args.member_blocks}")
    if args.block_threads is not None and args.block_threads > args.member_blocks:
        raise ValueError(f"--block-threads must be at most --member-blocks ({args.member_blocks}): a thread steps one "
                         f"block at a time, got {args.block_threads}")
    if args.env_streams not in ENV_STREAMS:
        raise ValueError(f"--env-streams must be one of {', '.join(ENV_STREAMS)}, got {args.env_streams!r}")
    if args.env_streams == "disjoint" and args.num_envs > TRAIN_SEED_STRIDE:
        raise ValueError(f"--num-envs must be at most {TRAIN_SEED_STRIDE} with --env-streams disjoint (each training "
                         f"seed has {TRAIN_SEED_STRIDE} streams), got {args.num_envs}")
    if args.recurrent and args.frame_stack != 1:
        raise ValueError(f"--frame-stack must be 1 with --recurrent (its LSTM remembers the earlier observations a "
                         f"stack would show), got --frame-stack {args.frame_stack}")
    if args.image_policy and args.recurrent:
        raise ValueError("--image-policy takes no --recurrent: the image CNN is trained with PPO only")
    net_arch_layers(args.net_arch)
    check_env_id(args.env_id)
    if args.image_policy:
        check_observes_image(args.env_id)
    if args.difficulty not in DIFFICULTIES:
        raise ValueError(f"--difficulty must be one of {', '.join(DIFFICULTIES)}, got {args.difficulty!r}")
    settings = env_settings(args)
    if args.member_blocks > 1 and settings.get("bed_bank") is not None:
        raise ValueError(f"--member-blocks must be 1 with a bed_bank in --env-kwargs (a bed drawn per episode needs "
                         f"single envs, and member blocks are native vector envs), got {args.member_blocks}")
    return args


def check_observes_image(env_id):
    """``env_id`` observes a thermal image, else a one-line ValueError saying which do."""
    try:
        image_columns(registered_observation_names(env_id))
    except ValueError:
        raise ValueError(f"--image-policy needs an env that observes a thermal image (ScanTrack-v2, LayerScan-v2), "
                         f"got --env-id {env_id!r}, which observes none") from None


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
