"""The benchmark's claims: one agent's score s against a reference agent's on the same
test episodes, as a paired bootstrap difference (:class:`Difference`), what its 95 %
interval says (:func:`claim`), and the markdown table of such differences."""

from dataclasses import dataclass

import numpy as np

from ..common.names import BASELINE_NAMES
from .bootstrap import BOOTSTRAP_RESAMPLES, PairedBootstrap
from .inputs import FEW_EPISODES
from .run import physical_score


def agent_order(rows):
    """The agents of ``rows`` in the benchmark's order: the non-learned ones as listed in
    :data:`BASELINE_NAMES`, then the learned ones by name. A baseline of another tuning,
    ``<name> (<what it was tuned on>)`` (:mod:`.retuned`), follows the shipped ones, in
    their order."""
    first = {}
    for row in rows:
        first.setdefault(row["agent"], row)
    order = {name: index for index, name in enumerate(BASELINE_NAMES)}

    def place(name):
        base, _, tuning = name.partition(" (")
        return first[name]["learned"], bool(tuning), order.get(base, len(order)), name

    return sorted(first, key=place)


def episode_values(agent_rows, metric, seeds):
    """An agent's ``metric`` (or the score s) on ``seeds`` as ``(training seeds, episodes)``,
    training seeds in order; None where a value is missing."""
    by_training = {}
    for row in agent_rows:
        by_training.setdefault(row["training_seed"], {})[row["seed"]] = row
    matrix = []
    for training in sorted(by_training, key=lambda seed: -1 if seed is None else seed):
        episodes = [by_training[training][seed] for seed in seeds]
        if metric == "score":
            matrix.append(physical_score([r["sintered_without_degradation"] for r in episodes],
                                         [r["degraded_per_target"] for r in episodes]))
        else:
            values = [r.get(metric) for r in episodes]
            if any(value is None for value in values):
                return None
            matrix.append(values)
    return np.asarray(matrix, dtype=float)


def by_agent(rows):
    agents = {}
    for row in rows:
        agents.setdefault(row["agent"], []).append(row)
    return agents




@dataclass
class Difference:
    """One agent's score s minus the reference agent's on the same episodes."""

    agent: str
    learned: bool
    privileged: bool
    against: str
    interval: tuple
    """(mean, low, high) of the paired difference in s."""
    episodes: int
    identical: bool
    """Both agents score the same on every episode (and training seed)."""
    best_learned: bool = False


def paired_differences(rows, reference, best_learned=None, seeds=None, resamples=BOOTSTRAP_RESAMPLES,
                       metric="score"):
    """Each agent but ``reference`` against it on ``seeds`` (default: every test seed of
    ``rows``), in the benchmark's order, from one paired bootstrap over those episodes, on
    ``metric`` (a results column, or the score s)."""
    agents = by_agent(rows)
    seeds = sorted({row["seed"] for row in rows}) if seeds is None else list(seeds)
    bootstrap = PairedBootstrap(len(seeds), resamples=resamples)
    base = episode_values(agents[reference], metric, seeds)
    differences = []
    for name in agent_order(rows):
        if name == reference:
            continue
        values = episode_values(agents[name], metric, seeds)
        identical = bool(np.all(values == base))
        differences.append(Difference(
            agent=name, learned=agents[name][0]["learned"], privileged=agents[name][0]["privileged"],
            against=reference, interval=bootstrap.difference(name, values, reference, base), episodes=len(seeds),
            identical=identical, best_learned=name == best_learned))
    return differences


def claim(difference):
    """What the paired interval says: better, worse, not separated or identical."""
    _, low, high = difference.interval
    if difference.identical:
        return "same s on every episode"
    if low > 0.0:
        return "better: interval above 0"
    if high < 0.0:
        return "worse: interval below 0"
    return "not separated: interval includes 0"


def few(episodes):
    return episodes < FEW_EPISODES


def episode_count(episodes):
    """A claim's episode count as its tables write it, marked ⚠ under :data:`FEW_EPISODES`."""
    return f"{episodes}" + (" ⚠" if few(episodes) else "")


def format_difference(interval):
    def text(value):
        return "0.0000" if round(value, 4) == 0.0 else f"{value:+.4f}".replace("-", "−")

    mean, low, high = interval
    return f"{text(mean)} [{text(low)}, {text(high)}]"


def difference_table(entries):
    """The paired-difference table: ``entries`` are ``(task, difficulty, subset, differences)``."""
    header = ["task", "difficulty", "episodes", "agent", "against", "Δs = agent − against [95 % paired interval]",
              "n", "claim"]
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(["---"] * (len(header) - 3) + ["--:", "--:", "---"]) + "|"]
    for task, difficulty, subset, differences in entries:
        for difference in differences:
            kind = "privileged" if difference.privileged else "learned" if difference.learned else "non-learned"
            agent = f"`{difference.agent}` ({kind}" + (", best learned" if difference.best_learned else "") + ")"
            count = episode_count(difference.episodes)
            cells = [task, difficulty, subset, agent, f"`{difference.against}`",
                     format_difference(difference.interval), count, claim(difference)]
            lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines)
