"""The beam-substep study's outputs: a CSV of every episode, a figure of the deviation and
the bound on row f against the time per step, and the Markdown report."""

import csv
import os
import platform
from pathlib import Path
from statistics import median

import matplotlib

from ..dem.files import open_whole, write_text_whole, write_whole
from ..tasks.layer_scan import LAYER_SUBSTEP_TRAVEL_M
from .beam_substeps import POLICIES, REFERENCE_TRAVEL_M, VECTOR_ENVS
from .timing import median_and_range

FIGURE_DPI = 110
"""Resolution of the figure, dots per inch."""

ROW_F_TARGET = 0.5
"""Row f's target: SB3 PPO on LayerScan-v0 at ≥ 0.5× its speed on Pendulum-v1."""


def _episodes(study):
    for split in study.splits:
        index = 0
        for seed in study.seeds:
            for policy in POLICIES:
                yield split, seed, policy, index
                index += 1


def write_csv(path, study):
    with open_whole(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(("travel_um", "substeps", "seed", "policy", "deviation_k", "sintered_difference",
                         "degraded_difference", "energy_relative_difference", "step_ms"))
        for split, seed, policy, k in _episodes(study):
            writer.writerow((f"{split.travel_m * 1e6:g}", split.substeps, seed, policy, f"{split.deviation_k[k]:.6g}",
                             f"{split.sintered[k]:.6g}", f"{split.degraded[k]:.6g}", f"{split.energy[k]:.3g}",
                             f"{split.step_s[k] * 1e3:.6g}"))


def plot(path, study):
    matplotlib.use("Agg")  # files only: no display is needed or wanted
    import matplotlib.pyplot as plt  # noqa: PLC0415 (after choosing the backend)
    from matplotlib import ticker  # noqa: PLC0415

    splits = [split for split in study.splits if not split.reference]
    figure, (left, right) = plt.subplots(1, 2, figsize=(10.4, 4.4))
    times = [median(split.step_s) * 1e3 for split in splits]
    deviations = [max(split.deviation_k) for split in splits]
    typical = [median(split.deviation_k) for split in splits]
    left.plot(times, deviations, "o-", label="largest over the episodes")
    left.plot(times, typical, "s--", label="median over the episodes")
    for split, x, y in zip(splits, times, deviations):
        left.annotate(f"{split.travel_m * 1e6:g} µm ({split.substeps})", (x, y), fontsize=7, xytext=(4, 4),
                      textcoords="offset points")
    left.set_xscale("log")
    left.set_yscale("log")
    left.set_xlabel("single env wall time per control step, ms")
    left.set_ylabel(f"max |T − T_ref|, K (T_ref: {REFERENCE_TRAVEL_M * 1e6:g} µm substeps)")
    left.set_title(f"LayerScan-v0 {study.difficulty}: beam travel per substep (substeps)", fontsize=9)
    left.legend(fontsize=7)
    left.grid(True, which="both", alpha=0.3)
    bounds = [study.bound_on_row_f(split) for split in splits]
    if all(bound is not None for bound in bounds):
        vector = [median(split.vector_step_s) * 1e3 for split in splits]
        right.plot(vector, bounds, "o-", color="tab:green", label="vector env-steps/s ÷ Pendulum-v1 PPO steps/s")
        for split, x, y in zip(splits, vector, bounds):
            right.annotate(f"{split.travel_m * 1e6:g} µm", (x, y), fontsize=7, xytext=(4, 4),
                           textcoords="offset points")
        right.axhline(ROW_F_TARGET, color="tab:red", linestyle=":", label=f"row f's target, {ROW_F_TARGET:g}")
        right.set_xscale("log")
        right.set_yscale("log")
        right.set_xlabel(f"vector env ({VECTOR_ENVS}) wall time per env-step, ms")
        right.set_ylabel("the most row f could reach (PPO's own work free)")
        right.legend(fontsize=7)
        right.grid(True, which="both", alpha=0.3)
    else:
        right.set_axis_off()
        right.text(0.5, 0.5, "no PPO baseline: SB3 is not installed", ha="center", va="center")
    for axis in (left, right):
        for scale in (axis.xaxis, axis.yaxis):
            scale.set_major_formatter(ticker.FormatStrFormatter("%g"))
            scale.set_minor_formatter(ticker.NullFormatter())
    figure.tight_layout()
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))
    plt.close(figure)


def _reading(study):
    """What the table says about the env's split and row f, in numbers."""
    by_travel = {split.travel_m: split for split in study.splits}
    own = by_travel.get(LAYER_SUBSTEP_TRAVEL_M)
    bounds = {split.travel_m: study.bound_on_row_f(split) for split in study.splits}
    if own is None or any(bound is None for bound in bounds.values()):
        return ""  # a study without the env's own split or a PPO baseline says nothing of row f
    finer = [split for split in study.splits if not split.reference and split.travel_m < LAYER_SUBSTEP_TRAVEL_M]
    coarsest = max(study.splits, key=lambda split: split.travel_m)
    reaching = [travel for travel, bound in bounds.items() if bound >= ROW_F_TARGET]
    text = f"At the env's {LAYER_SUBSTEP_TRAVEL_M * 1e6:g} µm the largest deviation is {max(own.deviation_k):.2f} K"
    if finer:
        nearest = finer[-1]
        text += (f", against {max(nearest.deviation_k):.2f} K at {nearest.travel_m * 1e6:g} µm, which costs "
                 f"{median(nearest.step_s) / median(own.step_s):.2f}× the time")
    text += (f". With PPO free and the power random, row f could reach {bounds[LAYER_SUBSTEP_TRAVEL_M]:.3f} at the "
             "env's split, "
             f"{ROW_F_TARGET / bounds[LAYER_SUBSTEP_TRAVEL_M]:.1f}× short of its target. ")
    if reaching:
        text += f"The target is in reach at {', '.join(f'{t * 1e6:g} µm' for t in sorted(reaching))}."
    else:
        text += (f"No split reaches it. The coarsest, {coarsest.travel_m * 1e6:g} µm ({coarsest.substeps} "
                 f"substep{'s' if coarsest.substeps > 1 else ''} per control step), could reach "
                 f"{bounds[coarsest.travel_m]:.3f}, and it deviates by up to {max(coarsest.deviation_k):.0f} K.")
    return text


def write_report(doc_path, study, figure_path, csv_path, command):
    doc_path = Path(doc_path)
    relative = lambda path: os.path.relpath(path, doc_path.parent)  # noqa: E731
    episodes = len(study.seeds) * len(POLICIES)
    lines = [
        "# LayerScan-v0's beam substeps: what they buy and what they cost",
        "",
        f"Generated by `{command}`; do not edit by hand. Machine: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} logical CPUs.",
        "",
        "A moving beam is held at one position through each beam substep, and every substep is an advance of "
        "the temperatures, the melt and the necks. LayerScan-v0 moves its beam at most "
        f"{LAYER_SUBSTEP_TRAVEL_M * 1e6:g} µm (one median particle radius) per substep. Each split below runs "
        f"the same {episodes} episodes ({study.difficulty}, seeds {', '.join(map(str, study.seeds))}; random "
        "power and a constant 15 W) and is compared with the same episodes split into "
        f"{REFERENCE_TRAVEL_M * 1e6:g} µm substeps. The deviation is the largest |T − T_ref| over every particle "
        "at every observation. The outcomes are the differences in the episode's share of targets sintered "
        "without degradation and in its degraded particles per target. The energy column is the largest relative "
        "difference in the laser energy delivered: the laser fires or not by substep, so a split whose substeps "
        "straddle the end of the path delivers a little more or less.",
        "",
        "Each cell is the median over the episodes and [min, max]; the wall times are the median per control "
        f"step of the single env and, over {len(study.splits[0].vector_step_s) or 0} rounds, per env-step of the "
        f"vector env with {VECTOR_ENVS} members (random power, {study.vector_steps} steps, through the episodes' "
        "ends and their resets).",
        "",
        "| travel per substep | substeps | largest deviation from T_ref (K) | Δ sintered without degradation | "
        "Δ degraded per target | energy | single env (ms/step) | vector env (ms/env-step) | bound on row f |",
        "|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for split in study.splits:
        vector = f"{median(split.vector_step_s) * 1e3:.3f}" if split.vector_step_s else "–"
        bound = study.bound_on_row_f(split)
        name = f"{split.travel_m * 1e6:g} µm" + (" (reference)" if split.reference else "") + (
            " (the env's)" if split.travel_m == LAYER_SUBSTEP_TRAVEL_M else "")
        lines.append(
            f"| {name} | {split.substeps} | {median_and_range(split.deviation_k)} | "
            f"{median_and_range(split.sintered, digits=3)} | "
            f"{median_and_range(split.degraded, digits=4)} | {max(abs(e) for e in split.energy):.1e} | "
            f"{median(split.step_s) * 1e3:.2f} | {vector} | {'–' if bound is None else f'{bound:.3f}'} |")
    if study.pendulum_ppo_steps_per_s:
        rates = study.pendulum_ppo_steps_per_s
        lines += [
            "",
            f"The bound on row f is the vector env's env-steps/s ÷ SB3 PPO's training steps/s on Pendulum-v1 "
            f"(row f's baseline, {median(rates):,.0f} steps/s, [{min(rates):,.0f}, {max(rates):,.0f}], timed in turns "
            "with the vector envs). PPO cannot take env steps faster than its env makes them, so this is the "
            "ratio row f would reach if PPO's updates and rollout bookkeeping cost nothing and its policy's powers "
            "cost the env what random ones do; the real ratio is lower. Row f's target is "
            f"{ROW_F_TARGET:g}.",
        ]
        lines += ["", _reading(study)] if _reading(study) else []
    lines += ["", f"![Deviation and the bound on row f against the time per step]({relative(figure_path)})", "",
              f"Every episode: [{Path(csv_path).name}]({relative(csv_path)}).", ""]
    doc_path.parent.mkdir(parents=True, exist_ok=True)
    write_text_whole(doc_path, "\n".join(lines))
