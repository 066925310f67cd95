"""Whether a run's claims carry to beds no agent was fitted on: the same test episodes
played once on the env's own bed and once on other packings (``sls-benchmark evaluate
--bed-bank``), each claim taken on both and the change between them as a paired
difference of its own.

Every agent and every training seed plays each episode on both beds, so the change of
a claim, (agent − reference on the other beds) − (agent − reference on the own bed), is
a difference of four scores of one episode; one bootstrap draws the episodes once per
resample for all of them, and a learned agent's training seeds as the nested level
(:class:`~sls_agents.benchmark.bootstrap.PairedBootstrap`), the same draw on both beds,
since it is the same policy.
"""

from .arguments import UsageError
from .bootstrap import BOOTSTRAP_RESAMPLES, PairedBootstrap
from .claims import by_agent, claim, episode_count, episode_values, format_difference, paired_differences


def check_pair(own, on_beds):
    """The two runs play the same episodes: the same seeds and split, the same agents and
    training seeds; else a UsageError naming what differs."""
    (own_dir, own_header, own_rows), (beds_dir, beds_header, beds_rows) = own, on_beds
    for field in ("seeds", "split"):
        if own_header.get(field) != beds_header.get(field):
            raise UsageError(f"runs {str(own_dir)!r} and {str(beds_dir)!r} must play the same episodes to be "
                             f"compared bed against bed, but their {field} differ: {own_header.get(field)} and "
                             f"{beds_header.get(field)}")
    cells = [{(row["agent"], row["training_seed"]) for row in rows} for rows in (own_rows, beds_rows)]
    if cells[0] != cells[1]:
        only = sorted(cells[0] ^ cells[1], key=str)
        raise UsageError(f"runs {str(own_dir)!r} and {str(beds_dir)!r} must hold the same agents and training "
                         f"seeds to be compared bed against bed; not in both: {only[:3]}")
    draws = [{row["seed"]: row.get("params") for row in rows} for rows in (own_rows, beds_rows)]
    for seed, params in draws[0].items():
        if params is not None and draws[1].get(seed) is not None and draws[1][seed] != params:
            raise UsageError(f"runs {str(own_dir)!r} and {str(beds_dir)!r} drew other parameters for seed {seed}: "
                             "its episodes differ by more than the bed, and cannot be compared bed against bed")


def transfer(own_rows, beds_rows, reference, resamples=BOOTSTRAP_RESAMPLES):
    """``[(agent, own, on_beds, change)]``: each agent's paired difference from
    ``reference`` on the own bed and on the other beds (:class:`Difference`), and the
    change between them, ``(mean, low, high)``, in the benchmark's order."""
    seeds = sorted({row["seed"] for row in own_rows})
    own = {difference.agent: difference for difference in paired_differences(own_rows, reference, seeds=seeds,
                                                                              resamples=resamples)}
    on_beds = {difference.agent: difference for difference in paired_differences(beds_rows, reference, seeds=seeds,
                                                                                  resamples=resamples)}
    bootstrap = PairedBootstrap(len(seeds), resamples=resamples)
    own_agents, beds_agents = by_agent(own_rows), by_agent(beds_rows)

    def change_of(name):
        return (episode_values(beds_agents[name], "score", seeds) - episode_values(own_agents[name], "score", seeds))

    base = change_of(reference)
    return [(name, own[name], on_beds[name], bootstrap.difference(name, change_of(name), reference, base))
            for name in own]


def transfer_table(entries):
    """``entries``: ``(task, difficulty, [(agent, own, on_beds, change)])``."""
    header = ["task", "difficulty", "agent", "against", "Δs on the env's own bed", "Δs on the other beds",
              "change [95 % paired interval]", "n", "claim on the own bed → on the other beds"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 4 + ["--:"] * 4 + ["---"]) + "|"]
    for task, difficulty, rows in entries:
        for agent, own, on_beds, change in rows:
            count = episode_count(own.episodes)
            before, after = claim(own), claim(on_beds)
            verdict = f"holds: {before}" if before == after else f"{before} → {after}"
            cells = [task, difficulty, f"`{agent}`", f"`{own.against}`", format_difference(own.interval),
                     format_difference(on_beds.interval), format_difference(change), count, verdict]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def per_bed_table(task, difficulty, beds_rows, reference, agent, resamples=BOOTSTRAP_RESAMPLES):
    """The claim of ``agent`` against ``reference`` on each bed of the run alone."""
    header = ["task", "difficulty", "bed", "agent", "against", "Δs [95 % paired interval]", "n", "claim"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 5 + ["--:", "--:", "---"]) + "|"]
    for bed in sorted({row["bed"] for row in beds_rows}):
        rows = [row for row in beds_rows if row["bed"] == bed]
        seeds = sorted({row["seed"] for row in rows})
        # every agent's, though one is shown: the bootstrap draws each agent's training seeds in turn
        difference = next(difference for difference in paired_differences(rows, reference, seeds=seeds,
                                                                          resamples=resamples)
                          if difference.agent == agent)
        lines.append("| " + " | ".join([task, difficulty, f"`{bed}`", f"`{agent}`", f"`{reference}`",
                                        format_difference(difference.interval), episode_count(difference.episodes),
                                        claim(difference)]) + " |")
    return "\n".join(lines)
