"""What tuning the baselines elsewhere is worth: a run of the baselines with the
parameters of another tuned file (``sls-benchmark evaluate --tuned DIR``, e.g. tuned on
the bed bank's train beds), beside the run of the same test episodes with the shipped
tuning. Both play the same episodes on the same beds, so every comparison is a paired
difference on those episodes, from one bootstrap over them
(:class:`~sls_agents.benchmark.bootstrap.PairedBootstrap`):

- each baseline re-tuned against itself with the shipped tuning, and
- every agent of both runs (the learned ones as trained, on the shipped tuning) against
  the re-tuned baseline of the best validation score, as the tuning found it, never
  chosen on these test episodes.

A re-tuned baseline is named ``<name> (<label>)``, the label saying what it was tuned
on (:func:`tuning_label`)."""

from .bootstrap import BOOTSTRAP_RESAMPLES
from .claims import agent_order, difference_table, paired_differences
from .paired_runs import beds_clause, beds_label, check_same_episodes, gains_against_first, remade_runs, renamed


def tuning_label(header):
    """``tuned on the train beds`` where every baseline of the run's tuned file was tuned
    on the bank's train half, ``tuned on <beds>`` on other beds, ``re-tuned`` on the
    env's own bed."""
    beds = {tuple(record["beds"]) for record in header["tuned"]["baselines"].values()}
    return beds_label(next(iter(beds)), "tuned", "re-tuned") if len(beds) == 1 else "re-tuned"


def check_retuned(paired, retuned):
    """The re-tuned run plays the episodes of the run beside it and holds only baselines,
    each also in the run beside it (:func:`~.paired_runs.check_same_episodes`)."""
    check_same_episodes(paired, retuned, "baselines of another tuning", False,
                        "which play the shipped tuning whatever the run")


def retuning_gains(paired_rows, retuned_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: each re-tuned baseline against itself with the shipped tuning."""
    return gains_against_first(paired_rows, retuned_rows, label, resamples)


def retuned_claims(paired_rows, retuned_header, retuned_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``(reference, [Difference])``: every agent of both runs against the re-tuned
    observation-only baseline of the best validation score (None and [] where none has one)."""
    validation = {f"{name} ({label})": record["validation_score"]
                  for name, record in retuned_header["tuned"]["baselines"].items()}
    privileged = {row["agent"] for row in retuned_rows if row["privileged"]}
    # in the benchmark's order of their own names, so that a tie goes to the first, as it
    # does where the report chooses among the shipped tuning's baselines
    candidates = [f"{name} ({label})" for name in agent_order(retuned_rows) if name not in privileged]
    candidates = [name for name in candidates if name in validation]
    if not candidates:
        return None, []
    reference = max(candidates, key=lambda name: validation[name])
    rows = paired_rows + renamed(retuned_rows, label)
    return reference, paired_differences(rows, reference, resamples=resamples)


def learned_against_each(paired_rows, retuned_rows, learned, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: the learned agent ``learned`` of the run beside against every
    re-tuned baseline in turn, none chosen, so that no choice of reference on these
    episodes stands between the reader and the claim."""
    rows = paired_rows + renamed(retuned_rows, label)
    return [next(difference for difference in paired_differences(rows, f"{name} ({label})", resamples=resamples)
                 if difference.agent == learned)
            for name in agent_order(retuned_rows)]


def retuned_section(order, runs, runs_on_beds, runs_retuned, source, where, best_learned=None, severity=None,
                    resamples=BOOTSTRAP_RESAMPLES):
    """The report's lines on each re-tuned run of ``runs_retuned`` beside the run of the
    same episodes (``runs_on_beds`` where it plays other beds, else ``runs``);
    ``source(directory, header, what)`` writes a run's source line, ``where(directory)``
    a run's folder as the page links it, ``best_learned`` names each task × difficulty's
    best learned agent (None where it has none), ``severity(rows, reference, learned)``
    says how the learned agent's overheating compares with the reference's. Empty without
    re-tuned runs."""
    remade = remade_runs(order, runs, runs_on_beds, runs_retuned, tuning_label)
    if not remade:
        return []
    gains, claims, against_each, severities, sources = [], [], [], [], []
    for key, (directory, header, rows), paired, label in remade:
        task, difficulty = key[0].split("/")[-1], key[1]
        gains.append((task, difficulty, "all test episodes", retuning_gains(paired[2], rows, label, resamples)))
        reference, differences = retuned_claims(paired[2], header, rows, label, resamples)
        if reference:
            claims.append((task, difficulty, "all test episodes", differences))
        learned = (best_learned or {}).get(key)
        if learned and any(row["agent"] == learned for row in paired[2]):
            against_each.append((task, difficulty, "all test episodes",
                                 learned_against_each(paired[2], rows, learned, label, resamples)))
            statement = severity(paired[2] + renamed(rows, label), reference, learned) if severity and reference else ""
            if statement:
                severities.append(f"- {task} {difficulty}: {statement}")
        sources.append(f"- {task} {difficulty}: {source(directory, header, beds_clause(header))}, with the tuned file "
                       f"`{header['tuned']['file']}`; beside run `{where(paired[0])}`.")
    on_beds = all(label != "re-tuned" for *_, label in remade)
    how = ("; `agents/tuned/train-bank`: every baseline tuned by its own procedure on the validation seeds, each "
           "seed on the bed bank's train bed it picks" if on_beds else "")
    lines = ["", "### Baselines tuned on other beds" if on_beds else "### Baselines of another tuning", "",
             "The tuned baselines of a run beside are played again with the parameters of another tuned file "
             f"(`sls-benchmark evaluate --tuned TUNED_DIR`{how}), on the same test episodes and beds; each is named "
             "by what it was tuned on. Each against itself with the shipped tuning, paired on those episodes:", "",
             difference_table(gains), ""]
    if claims:
        lines += ["Every agent of both runs (learned ones as trained, on the shipped tuning) against the re-tuned "
                  "baseline of the best validation score (on the re-tuning's validation episodes, not these):", "",
                  difference_table(claims), ""]
    if against_each:
        lines += ["The best learned agent against every re-tuned baseline in turn:", "", difference_table(against_each),
                  ""]
    if severities:
        lines += [*severities, ""]
    return lines + sources
