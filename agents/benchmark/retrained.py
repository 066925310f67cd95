"""What training the learned agents elsewhere is worth: a run of learned agents from
another models folder (``sls-benchmark evaluate --models DIR``, e.g. trained on the bed
bank's train beds), beside the run of the same test episodes with the committed models,
and beside the run of the baselines re-tuned on the same beds where there is one. All
play the same episodes on the same beds, so every comparison is a paired difference on
those episodes, from one bootstrap over them
(:class:`~sls_agents.benchmark.bootstrap.PairedBootstrap`):

- each re-trained agent against the committed agent of the same name, and
- each re-trained agent against every non-learned observation-only baseline of both
  tunings in turn, none chosen on these episodes.

A re-trained agent is named ``<name> (<label>)``, the label saying what it was trained on
(:func:`training_label`)."""

from dataclasses import dataclass
from pathlib import Path

from sls_env.dem.bed_bank import BANK_SEEDS, bank_bed_paths, bed_name

from ..learning.run_records import read_run_record
from .arguments import UsageError
from .bootstrap import BOOTSTRAP_RESAMPLES
from .claims import agent_order, by_agent, difference_table, paired_differences
from .retuned import renamed, retuned_claims, tuning_label


def trained_beds(record):
    """The names of the beds a run record's training played: the bank half of its
    ``bed_bank``, its ``bed_path``, or none (the env's own bed)."""
    env_kwargs = record.get("env_kwargs") if isinstance(record.get("env_kwargs"), dict) else {}
    if env_kwargs.get("bed_bank") in BANK_SEEDS:
        return [bed_name(path) for path in bank_bed_paths(env_kwargs["bed_bank"])]
    if env_kwargs.get("bed_path"):
        return [bed_name(env_kwargs["bed_path"])]
    return []


@dataclass(frozen=True)
class ModelsFolder:
    """The learned agents a run plays from a models folder of the user's
    (``sls-benchmark evaluate --models DIR``): ``models`` as
    :func:`~sls_agents.benchmark.models.committed_models` finds them, and the beds each
    agent was trained on, from its run records."""

    folder: Path
    models: dict
    beds: dict
    """``{algo: [bed names]}``; empty: the env's own bed."""

    @classmethod
    def read(cls, folder, env_id, difficulty, models):
        """Every model of ``models`` has a run record of a training on ``env_id`` at
        ``difficulty``, and an agent's training seeds played the same beds; else a
        ValueError naming the model."""
        beds = {}
        for algo, seeds in models.items():
            played = {}
            for seed, path in seeds.items():
                found = read_run_record(path)
                if found is None:
                    raise ValueError(f"{str(path)!r} has no run record ({path.stem}.run.json beside it, as sls-train "
                                     "writes run.json): what it was trained on is unknown")
                record, record_path = found
                trained = (str(record["args"]["env_id"]),
                           str((record.get("env_kwargs") or {}).get("difficulty", record["args"].get("difficulty"))))
                if trained != (env_id, difficulty):
                    raise ValueError(f"{str(path)!r} was trained on {trained[0]} {trained[1]} (its run record "
                                     f"{str(record_path)!r}), not {env_id} {difficulty}")
                played[seed] = trained_beds(record)
            kinds = {tuple(names) for names in played.values()}
            if len(kinds) > 1:
                own = "the env's own bed"
                each = "; ".join(f"seed {seed}: {', '.join(names) or own}" for seed, names in played.items())
                raise ValueError(f"the training seeds of {algo!r} were trained on different beds ({each}): one "
                                 "agent's seeds are one recipe")
            beds[algo] = list(next(iter(kinds)))
        return cls(Path(folder), dict(models), beds)

    def record(self, shown):
        """What a run records of the folder: ``shown`` (where it lies, as the run names it),
        and each agent's beds and training seeds."""
        return {"folder": shown, "agents": {algo: {"beds": self.beds[algo], "training_seeds": sorted(seeds)}
                                            for algo, seeds in self.models.items()}}


def training_label(header):
    """``trained on the train beds`` where every agent of the run's models folder was
    trained on the bank's train half, ``trained on <beds>`` on other beds, ``from <folder>``
    on the env's own bed."""
    beds = {tuple(record["beds"]) for record in header["models"]["agents"].values()}
    if len(beds) != 1 or not next(iter(beds)):
        return f"from {header['models']['folder']}"
    beds = next(iter(beds))
    if set(beds) == {bed_name(path) for path in bank_bed_paths("train")}:
        return "trained on the train beds"
    return "trained on " + ", ".join(beds)


def check_retrained(paired, retrained):
    """The re-trained run plays the episodes of the run beside it: the same seeds, split and
    beds, and the same draws; it holds only learned agents, each also in the run beside it.
    Else a UsageError naming what differs."""
    (paired_dir, paired_header, paired_rows), (trained_dir, trained_header, trained_rows) = paired, retrained

    def refuse(what):
        raise UsageError(f"run {str(trained_dir)!r} (learned agents of another models folder) and run "
                         f"{str(paired_dir)!r} must play the same episodes to be compared: {what}")

    for field in ("seeds", "split", "beds"):
        if paired_header.get(field) != trained_header.get(field):
            refuse(f"their {field} differ: {paired_header.get(field)} and {trained_header.get(field)}")
    baselines = sorted({row["agent"] for row in trained_rows if not row["learned"]})
    if baselines:
        refuse(f"it holds baselines ({', '.join(baselines)}), which another models folder does not change")
    missing = sorted({row["agent"] for row in trained_rows} - {row["agent"] for row in paired_rows})
    if missing:
        refuse(f"its learned agents {', '.join(missing)} are not in the run beside it")
    draws = {row["seed"]: row.get("params") for row in paired_rows}
    for row in trained_rows:
        if row.get("params") is not None and draws.get(row["seed"]) not in (None, row["params"]):
            refuse(f"they drew other parameters for seed {row['seed']}")


def retraining_gains(paired_rows, trained_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: each re-trained agent against the committed agent of its name."""
    committed = by_agent(paired_rows)
    gains = []
    for name in agent_order(trained_rows):
        rows = committed[name] + renamed(by_agent(trained_rows)[name], label)
        gains += paired_differences(rows, name, resamples=resamples)
    return gains


def retrained_against_each(rows, trained_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: each re-trained agent against every non-learned observation-only
    agent of ``rows`` (the run beside and, renamed, its re-tuned baselines) in turn."""
    rows = rows + renamed(trained_rows, label)
    agents = by_agent(rows)
    baselines = [name for name in agent_order(rows)
                 if not (agents[name][0]["learned"] or agents[name][0]["privileged"])]
    against = []
    for name in agent_order(trained_rows):
        learned = f"{name} ({label})"
        for baseline in baselines:
            against.append(next(difference for difference in paired_differences(rows, baseline, resamples=resamples)
                                if difference.agent == learned))
    return against


def standing(differences):
    """One line on where each re-trained agent stands against the baselines of ``differences``."""
    lines = []
    for agent in dict.fromkeys(difference.agent for difference in differences):
        mine = [difference for difference in differences if difference.agent == agent]
        unseparated = [difference.against for difference in mine if difference.interval[1] <= 0.0]
        if not unseparated:
            lines.append(f"`{agent}` beats every one of the {len(mine)} baselines, each interval above 0.")
        elif len(unseparated) == len(mine):
            lines.append(f"`{agent}` beats none of the {len(mine)} baselines, no interval above 0.")
        else:
            lines.append(f"`{agent}` beats {len(mine) - len(unseparated)} of the {len(mine)} baselines; not "
                         f"{', '.join(f'`{name}`' for name in unseparated)}.")
    return " ".join(lines)


def retrained_section(order, runs, runs_on_beds, runs_retuned, runs_retrained, source, where, severity=None,
                      resamples=BOOTSTRAP_RESAMPLES):
    """The report's lines on each run of ``runs_retrained`` beside the run of the same
    episodes (``runs_on_beds`` where it plays other beds, else ``runs``) and the re-tuned
    run of those episodes where ``runs_retuned`` has one; ``source(directory, header, what)``
    writes a run's source line, ``where(directory)`` a run's folder as the page links it,
    ``severity(rows, reference, learned)`` says how a learned agent's overheating compares
    with the reference's. Empty without re-trained runs."""
    keys = [key for key in order if key in runs_retrained]
    if not keys:
        return []
    gains, against_each, severities, sources = [], [], [], []
    for key in keys:
        task, difficulty = key[0].split("/")[-1], key[1]
        directory, header, rows = runs_retrained[key]
        paired = (runs_on_beds if header.get("beds") else runs)[key]
        label = training_label(header)
        gains.append((task, difficulty, "all test episodes", retraining_gains(paired[2], rows, label, resamples)))
        beside = paired[2]
        retuned = runs_retuned.get(key)
        if retuned is not None and retuned[1].get("beds") == header.get("beds"):
            beside = beside + renamed(retuned[2], tuning_label(retuned[1]))
        differences = retrained_against_each(beside, rows, label, resamples)
        against_each.append((task, difficulty, "all test episodes", differences))
        severities.append(f"- {task} {difficulty}: {standing(differences)}")
        if severity and retuned is not None:
            reference, _ = retuned_claims(paired[2], retuned[1], retuned[2], tuning_label(retuned[1]), resamples)
            for name in agent_order(rows):
                statement = severity(beside + renamed(rows, label), reference, f"{name} ({label})") if reference else ""
                if statement:
                    severities.append(f"- {task} {difficulty}: {statement}")
        beds = header.get("beds")
        on = (", on " + ", ".join(f"`{bed['name']}`" for bed in beds)) if beds else ""
        sources.append(f"- {task} {difficulty}: {source(directory, header, on)}, with the models folder "
                       f"`{header['models']['folder']}`; beside run `{where(paired[0])}`"
                       + (f" and run `{where(retuned[0])}`" if retuned is not None else "") + ".")
    return ["", "### Learned agents trained on other beds", "",
            "Learned agents of another models folder (`sls-benchmark evaluate --models MODELS_DIR`; "
            "`agents/models/train-bank`: trained by the committed agents' own recipe, each training episode on a bed "
            "of the bed bank's train half, validated alike) play the test episodes of a run beside, on the same "
            "beds; each is named by what it was trained on. Each against the committed agent of its name (trained "
            "on the env's own bed), paired on those episodes:", "",
            difference_table(gains), "",
            "Each against every non-learned observation-only baseline in turn, of the shipped tuning and of the "
            "tuning on the train beds where a run of it is given, none chosen on these episodes:", "",
            difference_table(against_each), "", *severities, "", *sources]
