"""``sls-benchmark report``: one or more runs as a markdown page. First a table of paired
differences: per task × difficulty, each agent's score against the best non-learned
observation-only agent's on the same episodes, with its 95 % paired bootstrap interval,
the claim that interval makes and a mark on any claim from fewer than
:data:`~sls_agents.benchmark.inputs.FEW_EPISODES` episodes, then the same split into
in- and out-of-distribution episodes where the runs say which are which. Then per task ×
difficulty a table of each agent's means with 95 % bootstrap intervals, a figure, the
claims in words and whether the scan task needs feedback at all."""

import os
from dataclasses import dataclass
from pathlib import Path

from sls_env.dem.decomposition import DECOMPOSED_CONVERSION

from ..common.names import (
    CONSTANT_REFERENCE,
    FIELD_HIDDEN_REFERENCE,
    OPEN_LOOP_AGENTS,
    PRIVILEGED_REFERENCE,
)
from .arguments import UsageError, warn
from .bed_transfer import check_pair, per_bed_table, transfer, transfer_table
from .bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, PairedBootstrap
from .claims import (
    agent_order,
    by_agent,
    claim,
    difference_table,
    episode_values,
    few,
    format_difference,
    paired_differences,
)
from .distribution import split_by_distribution
from .inputs import FEW_EPISODES, episodes_per_seed, read_run
from .paired_runs import beside
from .retrained import check_retrained, retrained_section
from .retuned import check_retuned, retuned_section

FEEDBACK_THRESHOLD = 0.80
"""The 'task needs feedback' check: no open-loop agent reaches this mean share sintered
without degradation on a headline task (:data:`HEADLINE_TASKS`), and the best feedback
agent beats the best open-loop one (:func:`feedback_statement`)."""

BEHAVIOUR_FIGURE = "behaviour_ScanTrack-v1_hard.png"
"""The behaviour figure (:mod:`sls_agents.benchmark.behaviour`) the report shows when it is there."""
TASK_ORDER = ("sls_env/LayerScan-v2", "sls_env/LayerScan-v1", "sls_env/ScanTrack-v2", "sls_env/ScanTrack-v1",
              "sls_env/StaticSpot-v1", "sls_env/LayerScan-v0")
DIFFICULTY_ORDER = ("easy", "medium", "hard")

HEADLINE_TASKS = (("sls_env/LayerScan-v2", "easy"), ("sls_env/LayerScan-v2", "medium"),
                  ("sls_env/LayerScan-v2", "hard"), ("sls_env/ScanTrack-v2", "hard"),
                  ("sls_env/LayerScan-v1", "easy"), ("sls_env/LayerScan-v1", "medium"),
                  ("sls_env/LayerScan-v1", "hard"), ("sls_env/ScanTrack-v1", "hard"))
"""The benchmark's headline: the physical scene at every difficulty and the monolayer
scan task at its hardest, observed by a machine's sensors (v2) or by the first versions'
patch camera (v1). StaticSpot and the easier ScanTrack levels are tutorial and sanity
tasks: a constant power or the PID-plus-feedforward already nearly solves them, so they
show that an agent works, not which one is better."""


def _headline_missing(runs):
    """The headline task × difficulty pairs (by task name, any version) no run covers."""
    covered = {(task.split("/")[-1].split("-")[0], difficulty) for task, difficulty in runs
               if (task, difficulty) in HEADLINE_TASKS}
    missing = []
    for task, difficulty in HEADLINE_TASKS:
        name = task.split("/")[-1].split("-")[0]
        if (name, difficulty) not in covered and f"{name} {difficulty}" not in missing:
            missing.append(f"{name} {difficulty}")
    return missing


REPORT_METRICS = (
    ("sintered_without_degradation", "sintered without degradation", 1.0, "{:.3f}"),
    ("degraded_per_target", "degraded per target", 1.0, "{:.3f}"),
    ("decomposed_per_target", "decomposed per target (kinetics)", 1.0, "{:.3f}"),
    ("energy_delivered_j", "energy (mJ)", 1e3, "{:.1f}"),
    ("normalized_score", "normalized score", 1.0, "{:.2f}"),
)

SEVERITY_METRICS = (
    ("severity_k_s", "severity (K·s above 300 °C)", 1.0, "{:.3g}"),
    ("peak_excess_k", "peak excess (K)", 1.0, "{:.0f}"),
    ("power_swing_w", "power swing per step (mW)", 1e3, "{:.0f}"),
    ("energy_delivered_j", "energy (mJ)", 1e3, "{:.1f}"),
)
"""The severity and smoothness table's columns: the bed's degree-seconds above the
window's upper edge over the episode, the hottest peak's excess over it, the mean
step-to-step change of the commanded power, and the energy delivered."""


@dataclass
class AgentSummary:
    name: str
    learned: bool
    privileged: bool
    training_seeds: int
    episodes: int
    intervals: dict
    """metric → (mean, low, high), or None where a value is missing."""


def summarise(rows, resamples=BOOTSTRAP_RESAMPLES):
    """One :class:`AgentSummary` per agent, in the benchmark's order; every interval from
    one :class:`~sls_agents.benchmark.bootstrap.PairedBootstrap` over the run's episodes."""
    agents = by_agent(rows)
    seeds = sorted({row["seed"] for row in rows})
    bootstrap = PairedBootstrap(len(seeds), resamples=resamples)
    summaries = []
    for name in agent_order(rows):
        agent_rows = agents[name]
        intervals = {}
        # the bootstrap's draws are made per agent on its first metric, so the severity
        # metrics after them leave every other interval as it was
        for metric in [key for key, *_ in REPORT_METRICS] + ["score"] + [key for key, *_ in SEVERITY_METRICS[:-1]]:
            values = episode_values(agent_rows, metric, seeds)
            intervals[metric] = None if values is None else bootstrap.mean(name, values)
        summaries.append(AgentSummary(
            name=name, learned=agent_rows[0]["learned"], privileged=agent_rows[0]["privileged"],
            training_seeds=len({row["training_seed"] for row in agent_rows}) if agent_rows[0]["learned"] else 0,
            episodes=len(seeds), intervals=intervals,
        ))
    return summaries




def validation_scores(env_id, difficulty):
    """``{baseline: mean s on its tuning's validation episodes}`` from the shipped tuned
    file of ``env_id`` at ``difficulty`` (``agents/tuned``); empty where there is none."""
    from ..controllers import tuned

    try:
        return tuned.validation_scores(env_id, difficulty)
    except ValueError:
        return {}


def references(summaries, validation=None):
    """``(reference, best learned)``: the non-learned agent that sees only the observation
    with the best ``validation`` score (``{agent: s on validation episodes}``, as the
    tuning found it, so that the reference is never picked on the test episodes; where
    no such agent has one, the best by test mean), and the learned agent with the best
    test mean; the first in the benchmark's order on a tie, either None where there is
    none."""
    def best(candidates, score):
        candidates = list(candidates)
        return max(candidates, key=score).name if candidates else None

    observation_only = [s for s in summaries if not s.privileged]
    baselines = [s for s in observation_only if not s.learned]
    validated = [s for s in baselines if validation and s.name in validation]
    reference = (best(validated, lambda s: validation[s.name]) if validated
                 else best(baselines, lambda s: _score(s)[0]))
    return reference, best((s for s in observation_only if s.learned), lambda s: _score(s)[0])


def format_interval(interval, scale=1.0, form="{:.3f}"):
    if interval is None:
        return "—"
    def text(value):
        written = form.format(value * scale)
        # a mean that is zero by construction must not print as −0.00
        return written[1:] if written.startswith("-") and float(written) == 0.0 else written

    mean, low, high = interval
    return f"{text(mean)} [{text(low)}, {text(high)}]"


def markdown_table(summaries):
    header = (["agent", "learned", "privileged", "training seeds × episodes"]
              + [title for _, title, _, _ in REPORT_METRICS])
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 4 + ["--:"] * len(REPORT_METRICS)) + "|"]
    for summary in summaries:
        count = f"{summary.training_seeds} × {summary.episodes}" if summary.learned else f"{summary.episodes}"
        cells = [f"`{summary.name}`", "yes" if summary.learned else "no", "yes" if summary.privileged else "no", count]
        cells += [format_interval(summary.intervals[key], scale, form) for key, _, scale, form in REPORT_METRICS]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines)


def recorded_severity(rows):
    """Whether a run's rows carry the severity and smoothness columns (runs written
    before them do not)."""
    return all(row.get(key) is not None for row in rows for key, *_ in SEVERITY_METRICS)


def severity_statement(rows, reference, best_learned, resamples=BOOTSTRAP_RESAMPLES,
                       subject="Severity of the best learned against the reference"):
    """The best learned agent's severity (degree-seconds above 300 °C) against the
    reference's, paired on the same episodes, so that a claim on s says whether it was
    bought with worse overheating (``subject`` opens the sentence); empty where the run has
    no severity columns or no such pair."""
    if not (reference and best_learned and recorded_severity(rows)):
        return ""
    # every agent in the benchmark's order, as for s, so that each agent's training seeds
    # are resampled by the same draw as in its claim on s
    difference, = [d for d in paired_differences(rows, reference, resamples=resamples, metric="severity_k_s")
                   if d.agent == best_learned]
    mean, low, high = difference.interval
    verdict = ("more severe: interval above 0" if low > 0.0 else "less severe: interval below 0" if high < 0.0
               else "not separated: interval includes 0")
    def signed(value):
        return f"{value:+.3g}".replace("-", "−")

    return (f"{subject}, paired on the same {difference.episodes} episodes: "
            f"`{best_learned}` − `{reference}` = {signed(mean)} [{signed(low)}, {signed(high)}] K·s above 300 °C "
            f"({verdict}).")


def severity_table(entries):
    """How badly and how smoothly: ``entries`` are ``(task, difficulty, summaries)``;
    each cell the mean and its 95 % bootstrap interval (the same bootstrap as the
    agents' tables)."""
    header = ["task", "difficulty", "agent"] + [title for _, title, _, _ in SEVERITY_METRICS]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 3 + ["--:"] * len(SEVERITY_METRICS)) + "|"]
    for task, difficulty, summaries in entries:
        for summary in summaries:
            cells = [task, difficulty, f"`{summary.name}`"]
            cells += [format_interval(summary.intervals[key], scale, form) for key, _, scale, form in SEVERITY_METRICS]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _score(summary):
    return summary.intervals["score"]


def comparison_statement(differences, summaries, reference_validation=None):
    """The claims of one task × difficulty, each worded from a paired interval on the same
    episodes: who is better or worse than the best non-learned observation-only agent (by
    its validation score ``reference_validation`` where it has one, else by test mean),
    who is not separated from it, and where the best learned and the privileged reference
    stand against it."""
    if not differences:
        return "Fewer than two agents were evaluated, so there is nothing to compare."
    reference = differences[0].against
    mean = next(_score(s)[0] for s in summaries if s.name == reference)
    episodes = differences[0].episodes

    def quote(difference):
        return f"`{difference.agent}` (Δs = {format_difference(difference.interval)})"

    groups = {}
    for difference in differences:
        if not difference.privileged:
            groups.setdefault(claim(difference).split(":")[0], []).append(difference)
    parts = []
    for verdict, wording in (("better", "better, interval above 0"), ("worse", "worse, interval below 0"),
                             ("not separated", "not separated, interval includes 0"),
                             ("same s on every episode", "the same s on every episode")):
        if verdict in groups:
            parts.append(f"{wording}: {', '.join(quote(d) for d in groups[verdict])}")
    chosen = (f"by its validation score (s = {reference_validation:.3f} on the tuning's validation episodes, not "
              f"these; s = {mean:.3f} here)" if reference_validation is not None
              else f"by mean on these episodes, having no validation score (s = {mean:.3f})")
    text = (f"**Paired against `{reference}`**, the best non-learned observation-only agent {chosen}, on the same "
            f"{episodes} episodes: " + "; ".join(parts) + ".")
    learned = [d for d in differences if d.best_learned]
    if learned:
        top = learned[0]
        count = sum(d.learned for d in differences)
        text += (f" Best learned against best non-learned: `{top.agent}` against `{reference}`, "
                 f"Δs = {format_difference(top.interval)}: {claim(top)}"
                 + (f" (the best by mean of {count} learned agents on these episodes)" if count > 1 else "") + ".")
    for difference in (d for d in differences if d.privileged):
        text += (f" The privileged `{difference.agent}` against `{reference}`: "
                 f"Δs = {format_difference(difference.interval)}: {claim(difference)}.")
    if few(episodes):
        text += (f" ⚠ These claims rest on {episodes} episodes, fewer than {FEW_EPISODES}: a difference of a few "
                 "thousandths may be real and not show, and the best agent by mean was picked on these same "
                 "episodes.")
    return text


def information_statement(rows, differences, resamples=BOOTSTRAP_RESAMPLES):
    """How the privileged MPC's lead over the best non-learned observation-only agent
    splits into information and control, where the run holds both privileged references:
    the privileged MPC against itself with the absorptance field hidden (what knowing the
    field is worth), and the field-hidden MPC against the reference (what the true state
    and parameters and the planner are worth without it); paired, on the same episodes."""
    agents = by_agent(rows)
    by_name = {difference.agent: difference for difference in differences}
    if not differences or PRIVILEGED_REFERENCE not in by_name or FIELD_HIDDEN_REFERENCE not in by_name:
        return ""
    seeds = sorted({row["seed"] for row in rows})
    bootstrap = PairedBootstrap(len(seeds), resamples=resamples)
    field = bootstrap.difference(PRIVILEGED_REFERENCE, episode_values(agents[PRIVILEGED_REFERENCE], "score", seeds),
                                 FIELD_HIDDEN_REFERENCE,
                                 episode_values(agents[FIELD_HIDDEN_REFERENCE], "score", seeds))
    lead, rest = by_name[PRIVILEGED_REFERENCE].interval, by_name[FIELD_HIDDEN_REFERENCE].interval
    reference = differences[0].against
    text = (f"**Information against control.** The privileged MPC leads `{reference}` by "
            f"Δs = {format_difference(lead)}. Knowing the bed's absorptance field is worth "
            f"Δs = {format_difference(field)} of it (`{PRIVILEGED_REFERENCE}` against `{FIELD_HIDDEN_REFERENCE}`, "
            f"the same planner on the true state and parameters without the field), and the field-hidden MPC "
            f"stands at Δs = {format_difference(rest)} against `{reference}`: what the true state and parameters "
            "and the planner are worth without the field.")
    if lead[0] > 0.0 and field[0] >= lead[0]:
        text += (f" The field is worth more than the whole lead ({field[0] / lead[0]:.0%} of it): without it the "
                 f"privileged planner does no better than `{reference}`, so what separates the observation-only "
                 "agents from the top is information the observation does not carry before the beam heats it, "
                 "not estimation or control.")
    elif lead[0] > 0.0:
        text += (f" Of the lead, {field[0] / lead[0]:.0%} is the field, information the observation does not carry "
                 "before the beam heats it, and the rest estimation and control.")
    return text


def scale_note(summaries):
    """A warning where the two references are so close that the normalized score
    magnifies differences the physical columns show to be small."""
    means = {s.name: _score(s)[0] for s in summaries if s.name in (CONSTANT_REFERENCE, PRIVILEGED_REFERENCE)}
    if len(means) < 2:
        return ""
    gap = means[PRIVILEGED_REFERENCE] - means[CONSTANT_REFERENCE]
    if gap == 0.0 or abs(gap) >= 0.05:
        return ""
    return (f"The references are only Δs = {gap:.3f} apart here, so one unit of normalized score is a small "
            "physical difference: read the physical columns first.")


def feedback_statement(summaries, rows=None, resamples=BOOTSTRAP_RESAMPLES):
    """Whether the task needs feedback: yes where no constant power or open-loop schedule
    reaches the feedback threshold and, given the run's ``rows``, the best feedback agent
    (observation-only, not open loop, learned or not; by test mean) beats the best
    open-loop one (by test mean) on s, paired on the same episodes. Below the threshold but
    not beaten, it is not shown: the threshold alone would call a task that no agent
    solves one that needs feedback."""
    open_loop = [s for s in summaries if s.name in OPEN_LOOP_AGENTS]
    if not open_loop:
        return (f"The 'task needs feedback' check cannot be made: none of {', '.join(OPEN_LOOP_AGENTS)} was evaluated.")
    quoted = ", ".join(f"`{s.name}` {format_interval(s.intervals['sintered_without_degradation'])}" for s in open_loop)
    reaching = [s for s in open_loop if s.intervals["sintered_without_degradation"][0] >= FEEDBACK_THRESHOLD]
    threshold = f"{FEEDBACK_THRESHOLD * 100:.0f} %"
    if reaching:
        return (f"**Task needs feedback: not shown.** {', '.join(f'`{s.name}`' for s in reaching)} reaches a mean of "
                f"≥ {threshold} sintered without degradation without looking at the camera ({quoted}).")
    below = (f"No constant power or open-loop schedule (no agent whose power ignores the measured temperatures) "
             f"reaches a mean of {threshold} sintered without degradation ({quoted})")
    feedback = [s for s in summaries if s.name not in OPEN_LOOP_AGENTS and not s.privileged]
    if rows is None or not feedback:
        return f"**Task needs feedback: yes.** {below}."
    best_open = max(open_loop, key=lambda s: _score(s)[0])
    best_feedback = max(feedback, key=lambda s: _score(s)[0])
    difference, = [d for d in paired_differences(rows, best_open.name, resamples=resamples)
                   if d.agent == best_feedback.name]
    warning = " ⚠" if few(difference.episodes) else ""
    paired = (f"the best feedback agent by mean, `{best_feedback.name}`, against the best open-loop one, "
              f"`{best_open.name}` (by mean too), on the same {difference.episodes} episodes{warning}: "
              f"Δs = {format_difference(difference.interval)}")
    if difference.interval[1] > 0.0:
        return f"**Task needs feedback: yes.** {below}, and {paired}."
    return (f"**Task needs feedback: not shown.** {below}, but no feedback agent beats the open loop: {paired} "
            f"({claim(difference)}).")


def plot_summaries(summaries, title, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(8.0, 4.4))
    for index, summary in enumerate(summaries):
        sintered = summary.intervals["sintered_without_degradation"]
        degraded = summary.intervals["degraded_per_target"]
        marker = "s" if summary.privileged else ("^" if summary.learned else "o")
        axes.errorbar(degraded[0], sintered[0], xerr=[[degraded[0] - degraded[1]], [degraded[2] - degraded[0]]],
                      yerr=[[sintered[0] - sintered[1]], [sintered[2] - sintered[0]]], fmt=marker,
                      color=f"C{index % 10}", capsize=3, label=summary.name)
    axes.set(xlabel="degraded particles per target (anywhere in the bed; lower is better)",
             ylabel="sintered without degradation",
             title=f"{title}: means and 95 % bootstrap intervals")
    axes.grid(alpha=0.3)
    # outside the axes: inside, it hides whichever agents sit in the emptiest corner
    axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                title="○ non-learned\n△ learned\n□ privileged", title_fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(figure)


def report_figures_dir(out: Path, figures_dir: Path | None = None) -> Path:
    """Where the report's figures go: ``figures_dir``, else ``figures/benchmark`` beside the page."""
    return Path(figures_dir) if figures_dir else Path(out).parent / "figures" / "benchmark"


def build_report(run_dirs, out, figures_dir=None, resamples=BOOTSTRAP_RESAMPLES, command=None):
    """Write the markdown report and its figures; returns the markdown text."""
    out = Path(out)
    figures_dir = report_figures_dir(out, figures_dir)
    runs, runs_on_beds, runs_retuned, runs_retrained = {}, {}, {}, {}
    for directory in run_dirs:
        header, rows = read_run(directory)
        key = (header.get("env_id"), header.get("difficulty"))
        if header.get("tuned"):
            held, kind = runs_retuned, " of another tuning"
        elif header.get("models"):
            held, kind = runs_retrained, " from another models folder"
        elif header.get("beds"):
            held, kind = runs_on_beds, " on other beds"
        else:
            held, kind = runs, ""
        if key in held:
            raise UsageError(f"runs {str(held[key][0])!r} and {str(directory)!r} both hold {key[0]} {key[1]}{kind}; "
                             "give one run per task × difficulty, at most one more on other beds, one of "
                             "baselines of another tuning and one of learned agents from another models folder")
        held[key] = (Path(directory), header, rows)
        episodes = episodes_per_seed(header)
        if episodes < FEW_EPISODES:
            warn(f"--runs {str(directory)!r}: the claims on {key[0]} {key[1]} rest on {episodes} test episodes per "
                 f"agent, fewer than {FEW_EPISODES}")
    for key, (directory, _, _) in runs_on_beds.items():
        if key not in runs:
            raise UsageError(f"run {str(directory)!r} plays {key[0]} {key[1]} on other beds: give the run of the same "
                             "task × difficulty on the env's own bed beside it, which its claims are compared with")
        check_pair(runs[key], runs_on_beds[key])
    for remade, what, first, check in ((runs_retuned, "baselines of another tuning", "the shipped tuning",
                                        check_retuned),
                                       (runs_retrained, "learned agents of another models folder",
                                        "the committed models", check_retrained)):
        for key, (directory, header, _) in remade.items():
            paired_with = beside(runs, runs_on_beds, header)
            if key not in paired_with:
                same_beds = ", on the same beds" if header.get("beds") else ""
                raise UsageError(f"run {str(directory)!r} plays {key[0]} {key[1]}'s {what}: give the run of the same "
                                 f"episodes with {first} beside it{same_beds}")
            check(paired_with[key], remade[key])
    order = sorted(runs, key=lambda key: (_rank(TASK_ORDER, key[0]), _rank(DIFFICULTY_ORDER, key[1]), str(key)))
    lines = [
        "# Benchmark: every committed controller on the test seeds",
        "",
        "Generated by `sls-benchmark report`" + (f" (`{command}`)" if command else "") + " from the runs listed under "
        "each table; do not edit by hand. Each episode's score is s = sintered without degradation − degraded "
        "per target (particles degraded anywhere in the bed per target particle, so it can exceed 1); the "
        "normalized score puts the best constant power's mean s at 0 and the privileged MPC's at 1 "
        "on the same seeds (those two means are held fixed, so its interval leaves out their own uncertainty). "
        "'Decomposed per target (kinetics)' counts damage by PA12's decomposition kinetics rather than by "
        "the window's 300 °C edge: particles anywhere whose conversion, integrated over their temperature history, "
        f"passed {DECOMPOSED_CONVERSION:.1%}, per target particle; the score does not use it, and it reads — "
        "for runs written before it was recorded. Runs that record how far past 300 °C and for how long the "
        "bed went (its degree-seconds above the edge), the hottest peak's excess over it and the power's mean "
        "change from step to step also get a severity and smoothness table after the paired differences; the "
        "score uses none of them, and runs written before they were recorded have no such table.",
        "",
        f"The claims are paired differences: every agent (and every training seed of a learned one) plays the same "
        f"test episodes, so each claim compares two agents' s episode by episode, by a percentile bootstrap "
        f"({resamples} resamples, RNG seed {BOOTSTRAP_SEED}) that draws the episodes once per resample for every "
        "agent and training seed alike, and a learned agent's training seeds as a second, nested level (a claim on "
        "a learned agent is one on its training recipe, and another training run differs as much as the committed "
        "ones do). A claim is made where the 95 % interval of the difference excludes 0; where it includes 0, "
        f"the two are not separated. ⚠ marks a claim from fewer than {FEW_EPISODES} episodes. The reference "
        "against which the others are compared, the best non-learned observation-only agent, is picked by the "
        "validation score its tuning recorded (agents/tuned), never on the test episodes (by test mean only where "
        "a task has no tuned file); the best learned agent is the one with the best mean on the test episodes, "
        "one of several learned agents, so a claim on it is the best of several comparisons.",
        "",
        "Every cell is the mean over episodes and its 95 % bootstrap interval from the same paired bootstrap "
        "(episodes drawn once per resample, shared by every agent and training seed; a learned agent's "
        "training seeds resampled as a nested level). Energy is the laser energy delivered to the bed per "
        "episode. 'Privileged' agents read the simulator's true state and parameters: references, not "
        "deployable controllers. These intervals describe each agent; they are not the claims: two agents' "
        "intervals may overlap where their paired difference is clear, since much of each interval's width is "
        "how hard the episodes are, which the two share.",
        "",
        "## Paired differences on the same episodes",
        "",
        "Each agent against the best non-learned agent that sees only the observation (by its validation "
        "score), per task × difficulty, on every test episode of the run:",
        "",
    ]
    analyses = {}
    for key in order:
        directory, header, rows = runs[key]
        summaries = summarise(rows, resamples)
        validation = validation_scores(*key)
        reference, best_learned = references(summaries, validation)
        differences = paired_differences(rows, reference, best_learned, resamples=resamples) if reference else []
        analyses[key] = (summaries, reference, best_learned, differences, validation.get(reference))
    headline = [key for key in order if key in HEADLINE_TASKS]
    for title, keys in (("Headline tasks", headline),
                        ("Tutorial and sanity tasks", [key for key in order if key not in HEADLINE_TASKS])):
        if keys:
            lines += [f"### {title}", "", difference_table([(key[0].split("/")[-1], key[1], "all test episodes",
                                                            analyses[key][3]) for key in keys]), ""]
    lines.pop()
    lines += ["", f"⚠: fewer than {FEW_EPISODES} episodes; such a claim is a hint, not a finding.", "",
              "### In- and out-of-distribution episodes", "",
              "An episode is in-distribution where every parameter it drew lies inside the train ranges of its "
              "task × difficulty (`ranges(difficulty, \"train\")` of `sls_env.tasks.randomization`'s presets), "
              "out-of-distribution where one lies outside them (the test ranges are wider). The same reference "
              "agents as above:", ""]
    split_entries, notes = [], []
    for key in order:
        directory, header, rows = runs[key]
        summaries, reference, best_learned, _, _ = analyses[key]
        name = f"{key[0].split('/')[-1]} {key[1]}"
        split = split_by_distribution(header, rows)
        if split.in_seeds is None:
            notes.append(f"- {name}: not separable: {split.note}.")
            continue
        if not split.out_seeds:
            notes.append(f"- {name}: {split.note}; the table above is its in-distribution one, and it has no "
                         "out-of-distribution episodes.")
            continue
        notes.append(f"- {name}: {len(split.in_seeds)} in-distribution and {len(split.out_seeds)} "
                     f"out-of-distribution episodes, {split.note}.")
        for subset, seeds in (("in-distribution", split.in_seeds), ("out-of-distribution", split.out_seeds)):
            if seeds and reference:
                split_entries.append((key[0].split("/")[-1], key[1], subset,
                                      paired_differences(rows, reference, best_learned, seeds, resamples)))
    lines += notes
    if split_entries:
        lines += ["", difference_table(split_entries)]
    lines += bed_transfer_section(order, runs, runs_on_beds, analyses, out, resamples)
    lines += retuned_section(order, runs, runs_on_beds, runs_retuned,
                             lambda directory, header, what: _run_source(directory, header, out, what),
                             lambda directory: _relative(directory, out),
                             {key: analyses[key][2] for key in analyses},
                             lambda rows, reference, learned: severity_statement(rows, reference, learned, resamples),
                             resamples)
    lines += retrained_section(order, runs, runs_on_beds, runs_retuned, runs_retrained,
                               lambda directory, header, what: _run_source(directory, header, out, what),
                               lambda directory: _relative(directory, out),
                               lambda rows, reference, learned, subject: severity_statement(rows, reference, learned,
                                                                                            resamples, subject),
                               resamples)
    severity_entries = [(key[0].split("/")[-1], key[1], analyses[key][0]) for key in order
                        if recorded_severity(runs[key][2])]
    if severity_entries:
        lines += ["", "## Severity and smoothness", "",
                  "How far past the window's upper edge and for how long, which the score's count of degraded "
                  "particles does not say, and how much the power swings: severity is the bed's degree-seconds "
                  "above 300 °C over the episode, ∫ max(T − 300 °C, 0) dt summed over its particles at every "
                  "integration substep; peak excess is the hottest particle's peak above 300 °C (0 where none "
                  "passed it); the power swing per step is the mean of |ΔP|, the commanded power's change between "
                  "consecutive control steps; energy is the laser energy delivered. Runs written before these were "
                  "recorded are left out of this table.", "", severity_table(severity_entries)]
    for key in order:
        directory, header, rows = runs[key]
        env_id, difficulty = key
        summaries, reference, best_learned, differences, reference_validation = analyses[key]
        name = str(env_id).split("/")[-1]
        figure = figures_dir / f"{name}-{difficulty}.png"
        plot_summaries(summaries, f"{name} {difficulty}", figure)
        seeds = header["seeds"]
        lines += ["", f"## {name}, {difficulty}", "",
                  f"Split `{header.get('split', '?')}`, test seeds {seeds[0]}–{seeds[1] - 1} "
                  f"({seeds[1] - seeds[0]} episodes per agent and training seed); "
                  f"{_run_source(directory, header, out)}.", ""]
        lines.append(markdown_table(summaries))
        lines += ["", comparison_statement(differences, summaries, reference_validation)]
        severity = severity_statement(rows, reference, best_learned, resamples)
        if severity:
            lines += ["", severity]
        information = information_statement(rows, differences, resamples)
        if information:
            lines += ["", information]
        if scale_note(summaries):
            lines += ["", scale_note(summaries)]
        if key in HEADLINE_TASKS:
            lines += ["", feedback_statement(summaries, rows, resamples)]
        notes = _run_notes(header)
        if notes:
            lines += ["", notes]
        lines += ["", f"![{name} {difficulty}: sintered without degradation against degraded per target]"
                      f"({_relative(figure, out)})"]
    behaviour = figures_dir / BEHAVIOUR_FIGURE
    if behaviour.is_file():
        lines += ["", "## What the agents do", "",
                  "The scores say how well; what each agent actually does on one hard ScanTrack test episode (its "
                  "power, the hottest particle, and what it sintered, missed and burnt), and what the reward lets "
                  "the learned ones get away with, is in [agents.md](agents.md#what-the-agents-actually-do), drawn by "
                  "`python -m sls_agents.benchmark.behaviour`:", "",
                  f"![Every agent on the same hard ScanTrack test episode]({_relative(behaviour, out)})"]
    missing = _headline_missing(runs)
    if missing:
        lines += ["", "## Not in this report", "", f"No run was given for the headline tasks {', '.join(missing)}."]
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


def bed_transfer_section(order, runs, runs_on_beds, analyses, out, resamples=BOOTSTRAP_RESAMPLES):
    """The lines on whether each claim carries to the beds of ``runs_on_beds``: empty without such runs."""
    keys = [key for key in order if key in runs_on_beds and analyses[key][1]]
    for key in order:
        if key in runs_on_beds and not analyses[key][1]:
            warn(f"run {str(runs_on_beds[key][0])!r} on other beds is left out: {key[0]} {key[1]} has no reference "
                 "agent (no non-learned observation-only agent) to take its claims against")
    if not keys:
        return []
    entries, per_bed, sources = [], [], []
    for key in keys:
        task, difficulty = key[0].split("/")[-1], key[1]
        _, reference, best_learned, _, _ = analyses[key]
        directory, header, rows = runs_on_beds[key]
        entries.append((task, difficulty, transfer(runs[key][2], rows, reference, resamples)))
        if best_learned:
            per_bed.append(per_bed_table(task, difficulty, rows, reference, best_learned, resamples))
        beds = ", ".join(f"`{bed['name']}`" for bed in header["beds"])
        sources.append(f"- {task} {difficulty}: {_run_source(directory, header, out, f', on {beds}')}.")
    lines = ["", "### On beds no agent was fitted on", "",
             "Every learned agent was trained, and every baseline tuned, on the env's own bed. The same test "
             "episodes (the same seeds, so the same draws of path, absorptance and noise) are played again on "
             "other settled packings of the same recipe (`sls_env.dem.bed_bank`), each episode on the bed its seed "
             "picks. Each claim is taken on both, against the same reference; the change is the paired difference "
             "of the two claims, episode by episode, from one bootstrap over the shared episodes (a learned "
             "agent's training seeds nested, drawn alike on both beds):", "", transfer_table(entries), "",
             "The best learned agent's claim on each bed alone:", "", "\n\n".join(per_bed), "", *sources]
    return lines


def _run_source(directory, header, out, what=""):
    """``run `DIR`WHAT, evaluated at commit `C` by `COMMAND```, as far as the run records them."""
    return (f"run `{_relative(directory, out)}`{what}"
            + (f", evaluated at commit `{header['commit']}`" if header.get("commit") else "")
            + (f" by `{header['command']}`" if header.get("command") else ""))


def _run_notes(header):
    notes = []
    if header.get("not_available"):
        notes.append(f"not registered or committed, or left out by --without, when this ran: "
                     f"{', '.join(header['not_available'])}")
    for skipped in header.get("skipped", []):
        notes.append(f"`{skipped['agent']}` failed and is not in the table ({skipped['reason']})")
    normalization = header.get("normalized_score", {})
    if normalization and not normalization.get("available", True):
        notes.append(normalization.get("reason", "normalized score not available"))
    return ("Notes: " + "; ".join(notes) + ".") if notes else ""


def _rank(order, value):
    return order.index(value) if value in order else len(order)


def _relative(path, markdown):
    return Path(os.path.relpath(Path(path).resolve(), Path(markdown).resolve().parent)).as_posix()
