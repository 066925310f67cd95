"""Every tuned baseline re-tuned for one task × difficulty, each by its own procedure, into
the tuned file (:mod:`sls_agents.controllers.tuned`)."""

from sls_env.dem.bed_bank import bank_bed_paths

from ..common.cli import sls_env_ids, takes_bed
from ..common.rollouts import make_batch_env
from ..controllers.best_fixed import tune_best_constant, validation_seeds
from ..controllers.feedforward import tune_feedforward, tune_pid_feedforward
from ..controllers.ilc import tune_ilc
from ..controllers.open_loop import tune_open_loop
from ..controllers.pid import TUNING_SEEDS, tune_pid
from ..controllers.tuned import (
    BANK_FOLDER,
    DEFAULT_TUNING_OUT,
    TUNED_FOLDER,
    tuned_file_name,
    tuning_command,
    update_tuned_file,
)


def tune_baselines(env_id, difficulty, out_dir=None, seeds=None, progress=print, bed_bank=None):
    """Tune every baseline of :data:`sls_agents.common.names.TUNED_BASELINES` for ``env_id``
    at ``difficulty`` on the train split's validation seeds (``seeds``: how many, by default
    8 at easy and 16 otherwise) and write ``out_dir/<EnvName>-<difficulty>.json`` after each, so that an
    interrupted run keeps what it finished (``out_dir`` by default ``runs/tuned``). With
    ``bed_bank="train"`` (LayerScan-v1, -v2), each validation seed plays the bank's train
    bed it picks instead of the env's own bed, into ``runs/tuned/train-bank`` by default;
    the test half is held out from every fit and refused. Returns the file's path."""
    tuned_file_name(env_id, difficulty)
    count = TUNING_SEEDS[difficulty] if seeds is None else seeds
    validation_seeds(count)
    if bed_bank not in (None, "train"):
        raise ValueError(f"bed_bank must be None (the env's own bed) or 'train' (the bank's train beds; its test "
                         f"beds are held out from tuning), got {bed_bank!r}")
    if bed_bank and not takes_bed(env_id):
        raise ValueError(f"bed_bank={bed_bank!r}: {env_id} plays only its own bed; the envs that take another are "
                         f"{', '.join(name for name in sls_env_ids() if takes_bed(name))}")
    beds = bank_bed_paths(bed_bank) if bed_bank else ()
    if out_dir is None:
        out_dir = f"{DEFAULT_TUNING_OUT}/{BANK_FOLDER}" if bed_bank else DEFAULT_TUNING_OUT
    env_kwargs = {"difficulty": difficulty, "split": "train"}
    # the command that refreshes the shipped file of this kind
    refresh = (tuning_command(env_id, difficulty, f"agents/{TUNED_FOLDER}/{BANK_FOLDER}", bed_bank=bed_bank) if bed_bank
               else tuning_command(env_id, difficulty))
    records = {}

    def done(name, record):
        records[name] = record
        path = update_tuned_file(out_dir, env_id, difficulty, {name: record}, refresh=refresh)
        if progress:
            validation = record["validation"]
            progress(f"{env_id} {difficulty} {name}: {record['parameters']} — score {validation['score']:.3f} "
                     f"(sintered {validation['sintered_without_degradation']:.3f}, degraded "
                     f"{validation['degraded_per_target']:.3f}) in {record['wall_time_s']:.0f} s")
        return path

    done("best-constant", tune_best_constant(env_id, validation_seeds(count), env_kwargs, beds=beds))
    done("feedforward", tune_feedforward(env_id, difficulty, count, beds=beds))
    done("pid", tune_pid(env_id, difficulty, count, beds=beds))
    done("pid+feedforward", tune_pid_feedforward(env_id, records["feedforward"]["parameters"], difficulty, count,
                                                 beds=beds))
    done("ilc", tune_ilc(env_id, records["pid+feedforward"]["parameters"], difficulty, count, beds=beds))
    max_power_w = _max_power_w(env_id, env_kwargs)
    start = records["best-constant"]["parameters"]["power_w"] / max_power_w
    return done("open-loop-cem", tune_open_loop(env_id, difficulty, count, start_share=start, beds=beds))


def _max_power_w(env_id, env_kwargs):
    return make_batch_env(env_id, 1, **env_kwargs).max_power_w
