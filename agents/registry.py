"""Every baseline controller by name, built from the parameters tuned for a task × difficulty.

:data:`BASELINES` maps a name to a builder ``(env_id, difficulty, env) -> agent``; each
agent follows the agents' protocol (``reset(num_envs)``, ``act(observations (B, D)) ->
actions (B, 1)`` in [−1, 1], ``learned``, ``privileged``, ``name``). ``env`` is the env
the agent will act in (single or vector, wrapped or not): builders read its power
range, control step and observation layout from it.

The tuned baselines read ``agents/tuned/<EnvName>-<difficulty>.json`` (package data of
``sls_agents``), one file per task × difficulty holding every tuned baseline's
parameters, the procedure that tuned them, the objective, the validation seeds and
score and the tuning's wall time::

    {"env_id": ..., "difficulty": ..., "split": "train", "objective": ...,
     "baselines": {"pid": {"parameters": {...}, "procedure": ..., "validation": {...},
                           "wall_time_s": ...}, ...}}

Every baseline is tuned on the train split's validation seeds (10000 onwards) by the
mean of ``sintered_without_degradation − degraded_fraction``
(:data:`sls_agents.best_fixed.OBJECTIVE`), never on test seeds.
:func:`tune_baselines` re-tunes all of them for one task × difficulty; to refresh the
shipped files, write into the package's folder::

    python -c "from sls_agents.registry import tune_baselines; tune_baselines('sls_env/ScanTrack-v1', 'hard', 'agents/tuned')"

(``sls-tune-pid --out agents/tuned`` refreshes only the PID's entry). Left to their
defaults, both write into ``./runs/tuned``, so that tuning never changes an installed package
or dirties a checkout (``runs/`` is git-ignored).
"""

import json
from importlib import resources
from pathlib import Path

from sls_env.envs.fixed_power import FixedPowerAgent
from sls_env.tasks.randomization import DIFFICULTIES

from .best_fixed import OBJECTIVE, tune_best_constant, validation_seeds
from .feedforward import FeedforwardAgent, PIDFeedforwardAgent, tune_feedforward, tune_pid_feedforward
from .mpc import ObservedMPCAgent, PrivilegedMPCAgent
from .open_loop import OpenLoopAgent, tune_open_loop
from .pid import TUNING_SEEDS, PIDAgent, PIDGains, tune_pid

TUNED_FOLDER = "tuned"
"""The shipped tuned files' folder inside the package."""

DEFAULT_TUNING_OUT = "runs/tuned"
"""Where re-tuning writes unless told otherwise."""

TUNED_BASELINES = ("best-constant", "feedforward", "pid", "pid+feedforward", "open-loop-cem")
"""The baselines whose parameters are tuned and shipped, in the order they are tuned
(the PID-plus-feedforward starts from the tuned feedforward, the open-loop schedule
from the best constant power)."""


def tuned_file_name(env_id, difficulty):
    """``<EnvName>-<difficulty>.json``, e.g. ``ScanTrack-v1-hard.json``."""
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"difficulty must be one of {', '.join(map(repr, DIFFICULTIES))}, got {difficulty!r}")
    return f"{env_id.split('/')[-1]}-{difficulty}.json"


def tuning_command(env_id, difficulty, out_dir="agents/tuned"):
    return (f"python -c \"from sls_agents.registry import tune_baselines; "
            f"tune_baselines('{env_id}', '{difficulty}', '{out_dir}')\"")


def _tuned_source(env_id, difficulty, directory):
    name = tuned_file_name(env_id, difficulty)
    if directory is None:
        return resources.files(__package__).joinpath(TUNED_FOLDER, name), f"agents/{TUNED_FOLDER}/{name}"
    path = Path(directory) / name
    return path, str(path)


def load_tuned(env_id, difficulty, directory=None):
    """The tuned file of ``env_id`` at ``difficulty``, as a dict: the shipped one, or the
    one in ``directory``. A missing file is a ValueError naming the tuning command."""
    source, shown = _tuned_source(env_id, difficulty, directory)
    if not source.is_file():
        raise ValueError(f"no tuned parameters for {env_id!r} at difficulty {difficulty!r}: {shown} does not exist; "
                         f"tune them with: {tuning_command(env_id, difficulty)}")
    table = json.loads(source.read_text())
    if table.get("env_id") != env_id or table.get("difficulty") != difficulty:
        raise ValueError(f"{shown} holds env_id {table.get('env_id')!r} at difficulty {table.get('difficulty')!r}, "
                         f"not {env_id!r} at {difficulty!r}; re-tune with: {tuning_command(env_id, difficulty)}")
    return table


def tuned_parameters(env_id, difficulty, baseline, directory=None):
    """The tuned ``parameters`` of one baseline; a ValueError names what is missing."""
    table = load_tuned(env_id, difficulty, directory)
    entry = table.get("baselines", {}).get(baseline)
    if entry is None:
        _, shown = _tuned_source(env_id, difficulty, directory)
        raise ValueError(f"{shown} has no tuned parameters for baseline {baseline!r} (it has "
                         f"{sorted(table.get('baselines', {}))}); tune them with: {tuning_command(env_id, difficulty)}")
    return entry["parameters"]


def update_tuned_file(directory, env_id, difficulty, records):
    """Write ``records`` (``{baseline: tuning record}``) into ``directory``'s tuned file of
    the task × difficulty, keeping the entries of other baselines; returns its path."""
    path = Path(directory) / tuned_file_name(env_id, difficulty)
    table = json.loads(path.read_text()) if path.is_file() else {}
    if table and (table.get("env_id"), table.get("difficulty")) != (env_id, difficulty):
        raise ValueError(f"{path} holds env_id {table.get('env_id')!r} at difficulty {table.get('difficulty')!r}, "
                         f"not {env_id!r} at {difficulty!r}")
    baselines = {**table.get("baselines", {}), **records}
    table = {"env_id": env_id, "difficulty": difficulty, "split": "train", "objective": OBJECTIVE,
             "refresh": tuning_command(env_id, difficulty),
             "baselines": {name: baselines[name] for name in sorted(baselines, key=_tuning_order)}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(table, indent=2, ensure_ascii=False) + "\n")
    return path


def _tuning_order(name):
    return TUNED_BASELINES.index(name) if name in TUNED_BASELINES else len(TUNED_BASELINES)


def tune_baselines(env_id, difficulty, out_dir=DEFAULT_TUNING_OUT, seeds=None, progress=print):
    """Tune every baseline of :data:`TUNED_BASELINES` for ``env_id`` at ``difficulty`` on the
    train split's validation seeds (``seeds``: how many, by default 8 at easy and 16
    otherwise) and write ``out_dir/<EnvName>-<difficulty>.json`` after each, so that an
    interrupted run keeps what it finished. Returns the file's path."""
    tuned_file_name(env_id, difficulty)
    count = TUNING_SEEDS[difficulty] if seeds is None else seeds
    validation_seeds(count)
    env_kwargs = {"difficulty": difficulty, "split": "train"}
    records = {}

    def done(name, record):
        records[name] = record
        path = update_tuned_file(out_dir, env_id, difficulty, {name: record})
        if progress:
            validation = record["validation"]
            progress(f"{env_id} {difficulty} {name}: {record['parameters']} — score {validation['score']:.3f} "
                     f"(sintered {validation['sintered_without_degradation']:.3f}, degraded "
                     f"{validation['degraded_fraction']:.3f}) in {record['wall_time_s']:.0f} s")
        return path

    done("best-constant", tune_best_constant(env_id, validation_seeds(count), env_kwargs))
    done("feedforward", tune_feedforward(env_id, difficulty, count))
    done("pid", tune_pid(env_id, difficulty, count))
    done("pid+feedforward", tune_pid_feedforward(env_id, records["feedforward"]["parameters"], difficulty, count))
    max_power_w = _max_power_w(env_id, env_kwargs)
    start = records["best-constant"]["parameters"]["power_w"] / max_power_w
    return done("open-loop-cem", tune_open_loop(env_id, difficulty, count, start_share=start))


def _max_power_w(env_id, env_kwargs):
    from .rollouts import make_batch_env

    return make_batch_env(env_id, 1, **env_kwargs).max_power_w


def _check_env(env_id, env):
    """The env must run env_id's task: parameters tuned on one task mean nothing on another."""
    task = env.unwrapped.task.name
    if not env_id.split("/")[-1].startswith(task + "-"):
        raise ValueError(f"env runs the {task!r} task, but parameters for {env_id!r} were asked for")


def _best_constant(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    parameters = tuned_parameters(env_id, difficulty, "best-constant", tuned_dir)
    agent = FixedPowerAgent(parameters["power_w"], env.unwrapped.max_power_w)
    agent.name = "best-constant"
    return agent


def _feedforward(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    parameters = tuned_parameters(env_id, difficulty, "feedforward", tuned_dir)
    return FeedforwardAgent.from_env(env, parameters["power_at_top_speed_w"], parameters["floor_share"])


def _pid(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    return PIDAgent(PIDGains(**tuned_parameters(env_id, difficulty, "pid", tuned_dir)), env.unwrapped.control_dt)


def _pid_feedforward(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    parameters = tuned_parameters(env_id, difficulty, "pid+feedforward", tuned_dir)
    return PIDFeedforwardAgent.from_env(env, PIDGains(**parameters["gains"]), parameters["power_at_top_speed_w"],
                                        parameters["floor_share"])


def _open_loop(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    return OpenLoopAgent(tuned_parameters(env_id, difficulty, "open-loop-cem", tuned_dir)["knot_shares"])


def _mpc(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    return ObservedMPCAgent.from_env(env)


def _mpc_privileged(env_id, difficulty, env, tuned_dir=None):
    _check_env(env_id, env)
    return PrivilegedMPCAgent.from_env(env)


BASELINES = {
    "best-constant": _best_constant,
    "feedforward": _feedforward,
    "pid": _pid,
    "pid+feedforward": _pid_feedforward,
    "open-loop-cem": _open_loop,
    "mpc": _mpc,
    "mpc-privileged": _mpc_privileged,
}
"""Name → builder ``(env_id, difficulty, env, tuned_dir=None) -> agent``; ``tuned_dir``
replaces the shipped tuned files' folder. The MPCs are not tuned: they plan on the
engine's own linear model (:mod:`sls_agents.mpc`)."""
