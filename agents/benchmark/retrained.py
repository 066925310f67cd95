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
from .bootstrap import BOOTSTRAP_RESAMPLES
from .cells import file_digest
from .claims import agent_order, by_agent, difference_table, paired_differences
from .models import trained_on
from .paired_runs import beds_clause, beds_label, check_same_episodes, gains_against_first, remade_runs, renamed
from .retuned import retuned_claims, tuning_label


def trained_beds(record):
    """The names of the beds a run record's training played: the bank half or the bed
    files of its ``bed_bank``, its ``bed_path``, or none (the env's own bed); a ValueError
    where the record names beds in another form."""
    env_kwargs = record.get("env_kwargs") if isinstance(record.get("env_kwargs"), dict) else {}
    bank, path = env_kwargs.get("bed_bank"), env_kwargs.get("bed_path")
    if isinstance(bank, str) and bank in BANK_SEEDS:
        return [bed_name(bed) for bed in bank_bed_paths(bank)]
    if isinstance(bank, list) and bank and all(isinstance(bed, str) for bed in bank):
        return [bed_name(bed) for bed in bank]
    if bank is not None:
        raise ValueError(f"its bed_bank {bank!r} is neither a half of the bank ({', '.join(map(repr, BANK_SEEDS))}) "
                         "nor a list of bed files")
    return [bed_name(path)] if isinstance(path, str) and path else []


@dataclass(frozen=True)
class ModelsFolder:
    """The learned agents a run plays from a models folder of the user's
    (``sls-benchmark evaluate --models DIR``): ``models`` as
    :func:`~sls_agents.benchmark.models.committed_models` finds them, the beds their
    training played, from their run records (one kind of training a folder, as one tuned
    file holds one kind of tuning), and the digests of those records."""

    folder: Path
    models: dict
    beds: list
    """Bed names; empty: the env's own bed."""
    records: dict
    """``{algo: {training seed: sha256 of its run record}}``."""

    @classmethod
    def read(cls, folder, env_id, difficulty, models):
        """Every model of ``models`` has the run record of a finished training on
        ``env_id`` at ``difficulty``, and all played the same beds; else a ValueError
        naming the model."""
        played, records = {}, {}
        for algo, seeds in models.items():
            for seed, path in seeds.items():
                found = read_run_record(path)
                if found is None:
                    raise ValueError(f"{str(path)!r} has no run record ({path.stem}.run.json beside it, as sls-train "
                                     "writes run.json): what it was trained on is unknown")
                record, record_path = found
                trained = trained_on(record)
                if trained != (env_id, difficulty):
                    raise ValueError(f"{str(path)!r} was trained on {trained[0]} {trained[1]} (its run record "
                                     f"{str(record_path)!r}), not {env_id} {difficulty}")
                if record.get("finished") is False:
                    raise ValueError(f"{str(path)!r} is of a training that did not finish (its run record "
                                     f"{str(record_path)!r}); finish it with sls-train --resume-from, or leave it out")
                try:
                    played[(algo, seed)] = trained_beds(record)
                except ValueError as error:
                    raise ValueError(f"{str(path)!r}: {error} (its run record {str(record_path)!r})") from None
                records.setdefault(algo, {})[seed] = file_digest(record_path)
        kinds = {tuple(beds) for beds in played.values()}
        if len(kinds) > 1:
            own = "the env's own bed"
            each = "; ".join(f"{algo} seed {seed}: {', '.join(beds) or own}" for (algo, seed), beds in played.items())
            raise ValueError(f"its models were trained on different beds ({each}): one models folder holds one kind "
                             "of training")
        return cls(Path(folder), dict(models), list(next(iter(kinds))), records)

    def record(self, shown):
        """What a run records of the folder: ``shown`` (where it lies, as the run names it),
        and each agent's beds and training seeds."""
        return {"folder": shown, "agents": {algo: {"beds": self.beds, "training_seeds": sorted(seeds)}
                                            for algo, seeds in self.models.items()}}


def training_label(header):
    """``trained on the train beds`` where the run's models were trained on the bank's
    train half, ``trained on <beds>`` on other beds, ``from <folder>`` on the env's own bed."""
    beds = {tuple(record["beds"]) for record in header["models"]["agents"].values()}
    fallback = f"from {header['models']['folder']}"
    return beds_label(next(iter(beds)), "trained", fallback) if len(beds) == 1 else fallback


def check_retrained(paired, retrained):
    """The re-trained run plays the episodes of the run beside it and holds only learned
    agents, each also in the run beside it (:func:`~.paired_runs.check_same_episodes`)."""
    check_same_episodes(paired, retrained, "learned agents of another models folder", True,
                        "which another models folder does not change")


def retraining_gains(paired_rows, trained_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: each re-trained agent against the committed agent of its name."""
    return gains_against_first(paired_rows, trained_rows, label, resamples)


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
    run of those episodes where ``runs_retuned`` has one on the same beds;
    ``source(directory, header, what)`` writes a run's source line, ``where(directory)`` a
    run's folder as the page links it, ``severity(rows, reference, learned, subject)`` says
    how a learned agent's overheating compares with the reference's. Empty without
    re-trained runs."""
    remade = remade_runs(order, runs, runs_on_beds, runs_retrained, training_label)
    if not remade:
        return []
    gains, against_each, lines_after, sources, tunings = [], [], [], [], set()
    for key, (directory, header, rows), paired, label in remade:
        task, difficulty = key[0].split("/")[-1], key[1]
        gains.append((task, difficulty, "all test episodes", retraining_gains(paired[2], rows, label, resamples)))
        beside = paired[2]
        retuned = runs_retuned.get(key)
        if retuned is not None and retuned[1].get("beds") != header.get("beds"):
            retuned = None  # played on other beds: other episodes than these
        if retuned is not None:
            tuned_label = tuning_label(retuned[1])
            tunings.add(tuned_label)
            beside = beside + renamed(retuned[2], tuned_label)
        differences = retrained_against_each(beside, rows, label, resamples)
        against_each.append((task, difficulty, "all test episodes", differences))
        lines_after.append(f"- {task} {difficulty}: {standing(differences)}")
        if severity and retuned is not None:
            reference, _ = retuned_claims(paired[2], retuned[1], retuned[2], tuned_label, resamples)
            for name in agent_order(rows) if reference else ():
                statement = severity(beside + renamed(rows, label), reference, f"{name} ({label})",
                                     "Severity of the re-trained agent against the re-tuned baseline of the best "
                                     "validation score")
                if statement:
                    lines_after.append(f"- {task} {difficulty}: {statement}")
        sources.append(f"- {task} {difficulty}: {source(directory, header, beds_clause(header))}, with the models "
                       f"folder `{header['models']['folder']}`; beside run `{where(paired[0])}`"
                       + (f" and run `{where(retuned[0])}`" if retuned is not None else "") + ".")
    on_beds = all(label.startswith("trained on ") for *_, label in remade)
    shipped = {header["models"]["folder"] for _, (_, header, _), _, _ in remade} == {"agents/models/train-bank"}
    how = ("; `agents/models/train-bank`: trained by the committed agents' own recipe with each training and "
           "validation episode on a bed of the bed bank's train half" if on_beds and shipped else "")
    of_tunings = "the shipped tuning" + "".join(f" and those {label}" for label in sorted(tunings))
    title = "### Learned agents trained on other beds" if on_beds else "### Learned agents of another models folder"
    return ["", title, "",
            f"Learned agents of another models folder (`sls-benchmark evaluate --models MODELS_DIR`{how}) play the "
            "test episodes of a run beside, on the same beds; each is named by what it was trained on. Each against "
            "the committed agent of its name, paired on those episodes:", "",
            difference_table(gains), "",
            f"Each against every non-learned observation-only baseline in turn, of {of_tunings}, none chosen on "
            "these episodes:", "",
            difference_table(against_each), "", *lines_after, "", *sources]
