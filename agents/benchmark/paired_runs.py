"""Runs that replay the episodes of another run with some of its agents made otherwise
(baselines of another tuning, :mod:`.retuned`; learned agents of another models folder,
:mod:`.retrained`): the check that both play the same episodes, the renaming that keeps
the two makings of an agent apart, and each remade agent against its first making."""

from sls_env.dem.bed_bank import bank_bed_paths, bed_name

from .arguments import UsageError
from .bootstrap import BOOTSTRAP_RESAMPLES
from .claims import agent_order, by_agent, paired_differences


def check_same_episodes(paired, other, kind, learned, why):
    """``other`` (a run of ``kind``, e.g. "baselines of another tuning") plays the episodes
    of ``paired``: the same seeds, split and beds, and the same draws; it holds only
    learned agents if ``learned`` else only baselines (``why`` says why the others are
    out), each also in ``paired``. Else a UsageError naming what differs."""
    (paired_dir, paired_header, paired_rows), (other_dir, other_header, other_rows) = paired, other

    def refuse(what):
        raise UsageError(f"run {str(other_dir)!r} ({kind}) and run {str(paired_dir)!r} must play the same episodes "
                         f"to be compared: {what}")

    for field in ("seeds", "split", "beds"):
        if paired_header.get(field) != other_header.get(field):
            refuse(f"their {field} differ: {paired_header.get(field)} and {other_header.get(field)}")
    wrong = sorted({row["agent"] for row in other_rows if bool(row["learned"]) != learned})
    if wrong:
        refuse(f"it holds {'baselines' if learned else 'learned agents'} ({', '.join(wrong)}), {why}")
    missing = sorted({row["agent"] for row in other_rows} - {row["agent"] for row in paired_rows})
    if missing:
        refuse(f"its {'learned agents' if learned else 'baselines'} {', '.join(missing)} are not in the run beside "
               "it")
    draws = {row["seed"]: row.get("params") for row in paired_rows}
    for row in other_rows:
        if row.get("params") is not None and draws.get(row["seed"]) not in (None, row["params"]):
            refuse(f"they drew other parameters for seed {row['seed']}")


def beside(runs, runs_on_beds, header):
    """The runs a remade run of ``header`` is paired with: those on other beds where it
    plays other beds, else those on the env's own bed."""
    return runs_on_beds if header.get("beds") else runs


def remade_runs(order, runs, runs_on_beds, remade, label_of):
    """``[(key, run, paired, label)]`` for each task × difficulty of ``order`` that
    ``remade`` holds: the remade run, the run of the same episodes it is paired with
    (:func:`beside`) and the remade run's label, ``label_of(header)``."""
    return [(key, remade[key], beside(runs, runs_on_beds, remade[key][1])[key], label_of(remade[key][1]))
            for key in order if key in remade]


def renamed(rows, label):
    """``rows`` with each agent named ``<agent> (<label>)``."""
    return [{**row, "agent": f"{row['agent']} ({label})"} for row in rows]


def gains_against_first(paired_rows, other_rows, label, resamples=BOOTSTRAP_RESAMPLES):
    """``[Difference]``: each agent of ``other_rows``, named with ``label``, against the
    agent of its name in ``paired_rows``, paired on their episodes."""
    first = by_agent(paired_rows)
    gains = []
    for name in agent_order(other_rows):
        rows = first[name] + renamed(by_agent(other_rows)[name], label)
        gains += paired_differences(rows, name, resamples=resamples)
    return gains


def beds_label(beds, verb, fallback):
    """``<verb> on the train beds`` where ``beds`` (bed names) are the bank's train half,
    ``<verb> on <beds>`` for other beds, ``fallback`` for none (the env's own bed)."""
    if not beds:
        return fallback
    if set(beds) == {bed_name(path) for path in bank_bed_paths("train")}:
        return f"{verb} on the train beds"
    return f"{verb} on " + ", ".join(beds)


def beds_clause(header):
    """``, on `bed`, …`` for a run that plays other beds than the env's own, else empty."""
    beds = header.get("beds")
    return (", on " + ", ".join(f"`{bed['name']}`" for bed in beds)) if beds else ""
