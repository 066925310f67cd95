"""A benchmark cell, one agent on one task × difficulty at one training seed, as a unit
of work that runs alike in this process and on a Ray worker; and the run folder's
record of each finished cell.

A cell is a pure function of what it carries: the task, the test seeds, and either a
baseline's builder, a model's bytes, or the sls-train arguments to train one with. It
reads and writes nothing outside a scratch folder of its own and returns its episodes'
rows and, when it trained, its training folder packed as bytes. So it needs no shared
file system on a cluster, and its results depend on the protocol's seeds alone: the
training seed (policy and training envs), the validation seeds of the periodic
evaluation and the test seeds, with torch on one thread.

The run folder holds one record per finished cell, ``cells/<agent>/<seed k|baseline>.json``,
written whole or not at all as the cell's result arrives, with a trained model's folder
``models/<Env>/<difficulty>/<algo>/seed<k>/`` moved into place just before it. A sweep
run again skips every cell whose record says it was made for the same cell (the same
task, seeds, agent and model or training settings); a failed cell leaves its traceback
in ``cells/<agent>/<seed k|baseline>.error.txt`` and no record, so it runs again.

Ctrl-C in a training cell run in this process stops its training as it stops sls-train,
at a rollout's end with a resumable state (:mod:`sls_agents.learning.resume`), and that
unfinished run is kept in the cell's model folder before the sweep stops; the sweep run
again carries it in the cell (``interrupted_run``), whose training then resumes from it
to the model an uninterrupted cell trains. Ctrl-C after the training, in the cell's
evaluation, keeps the finished training there, which the sweep run again takes up.
"""

import hashlib
import io
import json
import os
import socket
import sys
import tarfile
import tempfile
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

from sls_env.cli.failures import is_interrupt
from sls_env.cli.run_folder import LOCK_FILE
from sls_env.dem.bed_bank import bed_name

from ..common.atomic import partial_folder, replace_folder, write_text_atomically
from ..common.rollouts import SEVERITY_KEYS, make_batch_env, run_episodes, seed_groups
from ..controllers.tuned import tuned_file_name
from ..learning.arguments import command_line, defining_settings, recorded_args
from ..learning.ppo_agent import load_learned_agent
from ..learning.resume import RESUME_FILE
from ..learning.threads import one_torch_thread
from ..learning.train_ppo import TrainingInterrupted, load_model, train

MODEL_FILE = "final_model.zip"


@dataclass(frozen=True)
class Cell:
    """One agent at one training seed on ``env_id`` × ``difficulty``, evaluated on ``seeds``.

    A baseline has its ``builder`` (``(env_id, difficulty, env) -> agent``). A learned
    agent has its saved ``model`` as bytes, or the sls-train
    :class:`~sls_agents.learning.arguments.Args` of the model to train first as ``training``, or
    both: the model an earlier run trained with those arguments, taken up untrained."""

    env_id: str
    difficulty: str
    split: str
    seeds: tuple
    agent: str
    training_seed: int = None
    builder: object = None
    model: bytes = None
    training: object = None
    model_source: str = None
    """Where ``model`` came from; for ``training``, the folder the trained run is kept in."""
    tuned_digest: str = None
    """For a baseline: a digest of its tuned parameters, which its result depends on."""
    tuned_file: bytes = None
    """For a baseline tuned elsewhere than the shipped tuned files (``sls-benchmark
    evaluate --tuned DIR``): the bytes of its task's tuned file, which its builder reads
    from the cell's scratch folder; None: the shipped file."""
    tuned_shown: str = None
    """Where ``tuned_file`` was read, for the errors its builder raises."""
    interrupted_run: bytes = None
    """For ``training``: the packed folder of this training, interrupted in an earlier run
    (:func:`resumable_training`), to resume rather than train from step 0."""
    beds: tuple = ()
    """The beds the episodes play, each on the one its seed picks
    (:func:`sls_env.dem.bed_bank.bed_of_episode`), as ``(name, bytes of its .npz)`` pairs,
    written to the cell's scratch folder for the env's ``bed_path``; empty: the env's own bed."""

    def __post_init__(self):
        learned = self.model is not None or self.training is not None
        if (self.builder is not None) == learned:
            raise ValueError(f"a cell is a baseline (a builder) or a learned agent (a model, training arguments or "
                             f"both), got builder={self.builder!r}, model given: {self.model is not None}, training "
                             f"given: {self.training is not None}")

    @property
    def learned(self):
        return self.builder is None

    @property
    def key(self):
        """``(agent, training_seed)``: unique within a sweep of one task × difficulty."""
        return self.agent, self.training_seed

    @property
    def label(self):
        """``agent`` or ``agent seed k``: how progress lines name the cell."""
        return self.agent if self.training_seed is None else f"{self.agent} seed {self.training_seed}"

    @property
    def identity(self):
        """What the cell's result depends on: a finished record counts for this cell
        only if it was made for the same identity."""
        identity = {"env_id": self.env_id, "difficulty": self.difficulty, "split": self.split,
                    "seeds": list(self.seeds), "agent": self.agent, "training_seed": self.training_seed}
        if self.training is not None:  # trained by this sweep, now or earlier
            identity["training"] = training_identity(self.training)
        elif self.model is not None:
            identity["model_sha256"] = hashlib.sha256(self.model).hexdigest()
        else:
            identity["tuned_sha256"] = self.tuned_digest
            if self.tuned_file is not None:  # a baseline of the shipped tuning is identified as before
                identity["tuned_file_sha256"] = hashlib.sha256(self.tuned_file).hexdigest()
        if self.beds:  # a cell on the env's own bed is identified as before beds could be given
            identity["beds"] = [[name, hashlib.sha256(data).hexdigest()] for name, data in self.beds]
        return identity


def training_identity(args):
    """The sls-train settings that decide a trained model
    (:func:`~sls_agents.learning.arguments.defining_settings`)."""
    return defining_settings(args)


def file_digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def carried_beds(paths):
    """Bed files as a cell carries them (:attr:`Cell.beds`): ``(name, bytes)`` pairs."""
    return tuple((bed_name(path), Path(path).read_bytes()) for path in paths)


def parameters_digest(value):
    """A digest of a JSON-able value, e.g. a baseline's tuned parameters."""
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()


# ---------------------------------------------------------------------------- running one

def run_cell(cell):
    """Train if the cell says so, then run its agent on its seeds. Returns an outcome
    dict: ``ok`` and, if so, the rows, the agent's description and flags, wall times and
    the packed training folder; else the error and its traceback. Any exception of the
    cell's own is an outcome, so that one broken cell costs no other."""
    started = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        return {"ok": True, "worker": worker, **_evaluate(cell)}
    except Exception as error:  # noqa: BLE001  (reported with its traceback, not raised)
        return failed_outcome(f"{type(error).__name__}: {error}", traceback.format_exc(),
                              time.perf_counter() - started, worker)


class CellInterrupted(TrainingInterrupted):
    """Ctrl-C stopped a training cell, in its training at a rollout's boundary (``step`` <
    ``total``) or after it, in the evaluation (``step`` == ``total``): ``archive`` is the
    packed training folder, resumable or finished, for :meth:`RunFolder.save_interrupted`."""

    def __init__(self, cell, step, total, archive):
        super().__init__(step, total, cell.model_source)
        self.cell, self.archive = cell, archive

    @property
    def trained(self):
        return self.step >= self.total


def failed_outcome(error, trace, wall_time_s, worker=None):
    return {"ok": False, "error": error, "traceback": trace, "wall_time_s": wall_time_s, "worker": worker}


def _evaluate(cell):
    training_wall_s, trained_steps, archive, path = 0.0, None, None, None
    with tempfile.TemporaryDirectory(prefix="sls-cell-") as scratch:
        scratch = Path(scratch)
        if cell.learned or "torch" in sys.modules:
            # one torch thread: results then do not depend on the cores a worker has
            one_torch_thread()
        if cell.model is not None:
            path = scratch / MODEL_FILE
            path.write_bytes(cell.model)
        elif cell.training is not None:
            started = time.perf_counter()
            run_dir = scratch / "run"
            if cell.interrupted_run is not None:
                unpack_folder(cell.interrupted_run, run_dir)
            try:
                path, record = train(replace(cell.training, out=str(run_dir), progress_bar=False),
                                     command=command_line(cell.training))
            except TrainingInterrupted as stop:
                if not (run_dir / RESUME_FILE).is_file():
                    raise
                raise CellInterrupted(cell, stop.step, stop.total, pack_folder(run_dir)) from None
            training_wall_s, trained_steps = time.perf_counter() - started, record["num_timesteps"]
            archive = pack_folder(run_dir)
        started = time.perf_counter()
        beds = []
        for name, data in cell.beds:
            beds.append(scratch / f"{name}.npz")
            beds[-1].write_bytes(data)
        tuned_dir = None
        if cell.tuned_file is not None:
            tuned_dir = scratch / "tuned"
            tuned_dir.mkdir()
            (tuned_dir / tuned_file_name(cell.env_id, cell.difficulty)).write_bytes(cell.tuned_file)
        groups = episode_groups(cell.seeds, beds)
        try:
            played = [(bed, _play(cell, path, seeds, bed, tuned_dir)) for bed, seeds in groups]
        except (KeyboardInterrupt, SystemError) as error:
            if archive is None or not is_interrupt(error):  # numba raises an interrupt inside a kernel as a SystemError
                raise
            # trained, not yet evaluated: the finished training is kept, to be taken up untrained
            raise CellInterrupted(cell, trained_steps, trained_steps, archive) from None
    agent = played[0][1][0]
    learned = bool(getattr(agent, "learned", cell.learned))
    privileged = bool(getattr(agent, "privileged", False))
    rows = {}
    for bed, (_, records) in played:
        for index, seed in enumerate(records.seeds):
            rows[int(seed)] = {
                "agent": cell.agent, "learned": learned, "privileged": privileged, "seed": int(seed),
                "sintered_without_degradation": float(records.sintered_without_degradation[index]),
                "degraded_per_target": float(records.degraded_per_target[index]),
                "energy_delivered_j": float(records.energy_j[index]), "normalized_score": None,
                "training_seed": cell.training_seed, "episode_return": float(records.returns[index]),
                "decomposed_per_target": float(records.decomposed_per_target[index]),
                **{key: float(getattr(records, key)[index]) for key in SEVERITY_KEYS},
                "params": {name: float(values[index]) for name, values in records.params.items()},
                "bed": None if bed is None else bed_name(bed),
            }
    return {"rows": [rows[int(seed)] for seed in cell.seeds], "description": str(getattr(agent, "name", cell.agent)),
            "learned": learned, "privileged": privileged, "evaluation_wall_time_s": time.perf_counter() - started,
            "training_wall_time_s": training_wall_s, "trained_steps": trained_steps, "model_archive": archive}


def episode_groups(seeds, beds):
    """``[(bed, seeds)]``: the seeds each bed plays (:func:`~sls_agents.common.rollouts.seed_groups`),
    in the order of ``beds``, leaving out a bed no seed picks; ``[(None, seeds)]`` without beds."""
    return [(bed, tuple(seeds[index] for index in indices)) for bed, indices in seed_groups(list(seeds), beds)]


def _play(cell, model_path, seeds, bed, tuned_dir=None):
    """``(agent, records)`` of the cell's agent on ``seeds``, in one batched env on ``bed``
    (None: the env's own), a baseline tuned as in ``tuned_dir`` (None: the shipped files)."""
    env = make_batch_env(cell.env_id, len(seeds), difficulty=cell.difficulty, split=cell.split,
                         **({} if bed is None else {"bed_path": str(bed)}))
    try:
        if cell.learned:
            try:
                agent = load_learned_agent(model_path, cell.agent, env, cell.env_id, cell.difficulty)
            except ValueError as error:  # name the model where it lies, not its scratch copy
                raise ValueError(str(error).replace(str(model_path), str(_model_file(cell)))) from None
        else:
            if tuned_dir is None:  # a builder of the shipped tuning is given no folder
                agent = cell.builder(cell.env_id, cell.difficulty, env)
            else:
                try:
                    agent = cell.builder(cell.env_id, cell.difficulty, env, tuned_dir=tuned_dir)
                except ValueError as error:  # name the tuned file where it lies, not its scratch copy
                    scratch = str(tuned_dir / tuned_file_name(cell.env_id, cell.difficulty))
                    raise ValueError(str(error).replace(scratch, cell.tuned_shown)
                                     .replace(str(tuned_dir), str(Path(cell.tuned_shown).parent))) from None
        return agent, run_episodes(agent, cell.env_id, seeds, env=env)
    finally:
        env.close()


def _model_file(cell):
    source = Path(cell.model_source or MODEL_FILE)
    return source / MODEL_FILE if cell.training is not None else source


def pack_folder(folder):
    """A folder's files as the bytes of a gzipped tar."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        # the training's lock file held nothing but its process id
        archive.add(folder, arcname=".", filter=lambda info: None if Path(info.name).name == LOCK_FILE else info)
    return buffer.getvalue()


def unpack_folder(data, folder):
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as archive:
        if hasattr(tarfile, "data_filter"):  # Python ≥ 3.10.12: refuse links and paths out of the folder
            archive.extractall(folder, filter="data")
        else:
            archive.extractall(folder)


# ---------------------------------------------------------------------------- the run folder

def model_folder(out, env_id, difficulty, algo, training_seed):
    """Where ``sls-benchmark run`` keeps a model it trained."""
    return Path(out) / "models" / env_id.split("/")[-1] / difficulty / algo / f"seed{training_seed}"


class RunFolder:
    """The cells' records under a benchmark's ``--out``."""

    def __init__(self, out):
        self.out = Path(out)

    def record_path(self, cell):
        stem = "baseline" if cell.training_seed is None else f"seed{cell.training_seed}"
        return self.out / "cells" / cell.agent / f"{stem}.json"

    def error_path(self, cell):
        return self.record_path(cell).with_suffix(".error.txt")

    def finished(self, cell):
        """The cell's record if an earlier run finished this very cell, else None."""
        path = self.record_path(cell)
        try:
            record = json.loads(path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as error:
            print(f"sls-benchmark: warning: the record {str(path)!r} does not read ({error}); running {cell.label} "
                  "again", file=sys.stderr)
            return None
        return record if isinstance(record, dict) and record.get("cell") == cell.identity else None

    def save(self, cell, outcome):
        """Keep a finished cell: its trained model folder, then its record (the record
        last, so that a record always has its model). Returns the record."""
        model = cell.model_source
        if cell.training is not None:
            target = Path(cell.model_source)
            model = str(target / MODEL_FILE)
        if outcome.get("model_archive") is not None:
            partial = partial_folder(target)
            unpack_folder(outcome["model_archive"], partial)
            _point_run_record_at(partial, target)
            replace_folder(partial, target)
        record = {"cell": cell.identity, "model": model,
                  **{key: value for key, value in outcome.items() if key not in ("ok", "model_archive")}}
        write_text_atomically(self.record_path(cell), json.dumps(record, indent=1) + "\n")
        self.error_path(cell).unlink(missing_ok=True)
        return record

    def save_interrupted(self, cell, archive):
        """Keep a training cell's interrupted run in its model folder: resumable, or
        finished and not yet evaluated (a model the folder held would have been taken
        up, not trained)."""
        target = Path(cell.model_source)
        partial = partial_folder(target)
        unpack_folder(archive, partial)
        _point_run_record_at(partial, target)
        replace_folder(partial, target)
        return target

    def save_failure(self, cell, outcome):
        """Keep a failed cell's traceback; returns where."""
        path = self.error_path(cell)
        write_text_atomically(path, f"{cell.label} on {cell.env_id} {cell.difficulty}: {outcome['error']}\n\n"
                                    f"{outcome.get('traceback') or ''}")
        return path


def _point_run_record_at(folder, target):
    """A trained run's run.json names the folder it was trained in, a scratch one; make
    it name where it now lies."""
    path = folder / "run.json"
    if path.is_file():
        record = json.loads(path.read_text())
        record["args"]["out"] = str(target)
        path.write_text(json.dumps(record, indent=2) + "\n")


def reusable_model(folder, args):
    """The model a run trained in ``folder`` if its run.json says it was trained with
    ``args`` (up to where it was written), else None: an earlier, interrupted sweep's
    model is taken up instead of trained again."""
    folder = Path(folder)
    try:
        record = json.loads((folder / "run.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    try:
        earlier = recorded_args(record["args"])
    except (KeyError, TypeError):
        return None
    model = folder / MODEL_FILE
    if not model.is_file() or training_identity(earlier) != training_identity(args):
        return None
    try:
        load_model(model)
    except ValueError as error:
        print(f"sls-benchmark: warning: {error}; training it again", file=sys.stderr)
        return None
    return model


def resumable_training(folder, args):
    """The packed run an earlier, interrupted sweep's training left in ``folder`` if its
    run.json says it was trained with ``args`` (up to where it was written), unfinished,
    with its resume state, else None."""
    folder = Path(folder)
    try:
        record = json.loads((folder / "run.json").read_text())
        earlier = recorded_args(record["args"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if record.get("finished", True) or not (folder / RESUME_FILE).is_file() \
            or training_identity(earlier) != training_identity(args):
        return None
    return pack_folder(folder)
