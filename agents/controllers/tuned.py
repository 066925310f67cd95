"""The tuned baselines' parameters: ``agents/tuned/<EnvName>-<difficulty>.json`` (package
data of ``sls_agents``), one file per task × difficulty holding every tuned baseline's
parameters, the procedure that tuned them, the objective, the validation seeds and
score and the tuning's wall time::

    {"env_id": ..., "difficulty": ..., "split": "train", "objective": ...,
     "baselines": {"pid": {"parameters": {...}, "procedure": ..., "validation": {...},
                           "wall_time_s": ...}, ...}}

Every baseline is tuned on the train split's validation seeds (10000 onwards) by the
mean of ``sintered_without_degradation − degraded_per_target``
(:data:`sls_agents.controllers.best_fixed.OBJECTIVE`), never on test seeds.
:func:`sls_agents.tuning.baselines.tune_baselines` re-tunes all of them for one task ×
difficulty; to refresh the shipped files, write into the package's folder::

    python -c "from sls_agents.tuning.baselines import tune_baselines; \\
               tune_baselines('sls_env/ScanTrack-v1', 'hard', 'agents/tuned')"

(``sls-tune-pid --out agents/tuned`` refreshes only the PID's entry). Left to their
defaults, both write into ``./runs/tuned``, so that tuning never changes an installed package
or dirties a checkout (``runs/`` is git-ignored).
"""

import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from sls_env.tasks.randomization import DIFFICULTIES

from ..common.atomic import write_text_atomically
from ..common.names import TUNED_BASELINES
from .best_fixed import OBJECTIVE

TUNED_FOLDER = "tuned"
"""The shipped tuned files' folder inside the package."""

DEFAULT_TUNING_OUT = "runs/tuned"
"""Where re-tuning writes unless told otherwise."""

BANK_FOLDER = "train-bank"
"""The subfolder of tuned files (the shipped :data:`TUNED_FOLDER`'s, and re-tuning's
default) for baselines tuned on the bed bank's train beds
(``tune_baselines(..., bed_bank="train")``) rather than the env's own bed."""

def tuned_file_name(env_id, difficulty):
    """``<EnvName>-<difficulty>.json``, e.g. ``ScanTrack-v1-hard.json``."""
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"difficulty must be one of {', '.join(map(repr, DIFFICULTIES))}, got {difficulty!r}")
    return f"{env_id.split('/')[-1]}-{difficulty}.json"


def tuning_command(env_id, difficulty, out_dir="agents/tuned", bed_bank=None):
    bank = "" if bed_bank is None else f", bed_bank={bed_bank!r}"
    return (f"python -c \"from sls_agents.tuning.baselines import tune_baselines; "
            f"tune_baselines('{env_id}', '{difficulty}', '{out_dir}'{bank})\"")


def _tuned_source(env_id, difficulty, directory):
    name = tuned_file_name(env_id, difficulty)
    if directory is None:
        return resources.files("sls_agents").joinpath(TUNED_FOLDER, name), f"agents/{TUNED_FOLDER}/{name}"
    path = Path(directory) / name
    return path, str(path)


def load_tuned(env_id, difficulty, directory=None):
    """The tuned file of ``env_id`` at ``difficulty``, as a dict: the shipped one, or the
    one in ``directory``. A missing file is a ValueError naming the tuning command."""
    source, shown = _tuned_source(env_id, difficulty, directory)
    if not source.is_file():
        raise ValueError(f"no tuned parameters for {env_id!r} at difficulty {difficulty!r}: {shown} does not exist; "
                         f"tune them with: {_retuning(env_id, difficulty, directory)}")
    return check_tuned_table(json.loads(source.read_text()), env_id, difficulty, shown, directory)


@dataclass(frozen=True)
class TunedFile:
    """A task × difficulty's tuned file as read once, so that what is played, identified
    and recorded of it is the same bytes: where it was read, and its content."""

    shown: str
    data: bytes

    @classmethod
    def read(cls, env_id, difficulty, directory):
        """The tuned file of ``env_id`` at ``difficulty`` in ``directory``; a ValueError as
        :func:`load_tuned`'s where there is none or it is another task's."""
        path = Path(directory) / tuned_file_name(env_id, difficulty)
        if not path.is_file():
            load_tuned(env_id, difficulty, directory)  # raises, naming the file and the command that writes it
        data = path.read_bytes()
        try:
            table = json.loads(data)
        except ValueError as error:
            raise ValueError(f"{path} is not a tuned file (not JSON: {error})") from None
        check_tuned_table(table, env_id, difficulty, str(path), directory)
        return cls(str(path), data)

    @property
    def table(self):
        return json.loads(self.data)

    @property
    def sha256(self):
        return hashlib.sha256(self.data).hexdigest()


def check_tuned_table(table, env_id, difficulty, shown, directory=None):
    """``table`` (a tuned file's content, read from ``shown``) is of ``env_id`` at
    ``difficulty``, else a ValueError naming what it holds; returns it."""
    if table.get("env_id") != env_id or table.get("difficulty") != difficulty:
        raise ValueError(f"{shown} holds env_id {table.get('env_id')!r} at difficulty {table.get('difficulty')!r}, "
                         f"not {env_id!r} at {difficulty!r}; re-tune with: {_retuning(env_id, difficulty, directory)}")
    return table


def _retuning(env_id, difficulty, directory):
    """The command that writes the tuned file where it was looked for: on the bank's train
    beds into a folder named for them (:data:`BANK_FOLDER`)."""
    if directory is None:
        return tuning_command(env_id, difficulty)
    bank = "train" if Path(directory).name == BANK_FOLDER else None
    return tuning_command(env_id, difficulty, directory, bed_bank=bank)


def validation_scores(env_id, difficulty, directory=None):
    """``{baseline: mean s on its tuning's validation episodes}`` of the tuned file of
    ``env_id`` at ``difficulty`` (the shipped one, or the one in ``directory``); a missing
    file is :func:`load_tuned`'s ValueError."""
    tuned = load_tuned(env_id, difficulty, directory).get("baselines", {})
    return {name: float(record["validation"]["score"]) for name, record in tuned.items()
            if isinstance(record, dict) and "validation" in record}


def tuned_parameters(env_id, difficulty, baseline, directory=None):
    """The tuned ``parameters`` of one baseline; a ValueError names what is missing."""
    table = load_tuned(env_id, difficulty, directory)
    entry = table.get("baselines", {}).get(baseline)
    if entry is None:
        _, shown = _tuned_source(env_id, difficulty, directory)
        raise ValueError(f"{shown} has no tuned parameters for baseline {baseline!r} (it has "
                         f"{sorted(table.get('baselines', {}))}); tune them with: "
                         f"{_retuning(env_id, difficulty, directory)}")
    return entry["parameters"]


def update_tuned_file(directory, env_id, difficulty, records, refresh=None):
    """Write ``records`` (``{baseline: tuning record}``) into ``directory``'s tuned file of
    the task × difficulty, keeping the entries of other baselines; ``refresh`` is the
    command that re-tunes it (by default :func:`tuning_command`'s). Returns its path."""
    path = Path(directory) / tuned_file_name(env_id, difficulty)
    table = json.loads(path.read_text()) if path.is_file() else {}
    if table and (table.get("env_id"), table.get("difficulty")) != (env_id, difficulty):
        raise ValueError(f"{path} holds env_id {table.get('env_id')!r} at difficulty {table.get('difficulty')!r}, "
                         f"not {env_id!r} at {difficulty!r}")
    def kind(record):
        beds = record.get("validation", {}).get("beds", [])
        return f"on the beds {', '.join(beds)}" if beds else "on the env's own bed"

    for name, record in records.items():
        # one kind: tuned on the env's own bed, or on other beds (however many its seeds played)
        other = [kept for kept, entry in table.get("baselines", {}).items()
                 if kept not in records and bool(entry.get("validation", {}).get("beds")) !=
                 bool(record.get("validation", {}).get("beds"))]
        if other:
            kept = table["baselines"][other[0]]
            raise ValueError(f"{path} holds {other[0]!r} tuned {kind(kept)}, and {name!r} was tuned {kind(record)}: "
                             "one tuned file holds one kind of tuning; write into another folder")
    baselines = {**table.get("baselines", {}), **records}
    table = {"env_id": env_id, "difficulty": difficulty, "split": "train", "objective": OBJECTIVE,
             "refresh": refresh or tuning_command(env_id, difficulty),
             "baselines": {name: baselines[name] for name in sorted(baselines, key=_tuning_order)}}
    # whole or not at all: a full disk leaves the file as it was, not half a table
    return write_text_atomically(path, json.dumps(table, indent=2, ensure_ascii=False) + "\n")


def _tuning_order(name):
    return TUNED_BASELINES.index(name) if name in TUNED_BASELINES else len(TUNED_BASELINES)
