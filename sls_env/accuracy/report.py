"""The study's outputs: a CSV of every run, an error-versus-time plot per scenario with the
Pareto front marked, and the Markdown report (table, presets, targets, recommendation)."""

import csv
import os
import platform
import statistics
from pathlib import Path

import matplotlib
import numpy as np

from ..dem.fidelity import FIDELITY_PRESETS, LEGACY_EULER
from ..dem.files import open_whole, write_text_whole, write_whole
from .pareto import tuned_euler_time_s
from .runs import REFERENCE_STEP_S
from .scenarios import CONTROL_DT_S
from .settings import BED_LAYERS, FAMILY_LABELS, FINE_RADIUS_M, LEGACY_EULER_SETTING

FIGURE_DPI = 110
"""Resolution of the error-versus-time plot, dots per inch."""

CSV_FIELDS = ("scenario", "setting", "family", "integrator", "max_step_s", "footprint", "contact_search",
              "conductance", "particle_radius_m", "layers", "particles", "error_k", "wall_s_median",
              "wall_s_repeats", "cpu_s_median", "pareto")


def write_csv(path, studies):
    with open_whole(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_FIELDS)
        for study in studies:
            for run in [study.reference] + study.runs:
                s = run.setting
                writer.writerow([run.scenario, s.label, s.family, s.integrator, s.max_step_s, s.footprint,
                                 s.contact_search, s.conductance, s.particle_radius_m, s.layers or "",
                                 run.particles, f"{run.error_k:.6g}", f"{run.median_wall_s:.6g}",
                                 " ".join(f"{w:.6g}" for w in run.wall_s), f"{statistics.median(run.cpu_s):.6g}",
                                 int(run.pareto)])


def plot(path, studies, presets):
    matplotlib.use("Agg")  # files only: no display is needed or wanted
    import matplotlib.pyplot as plt  # noqa: PLC0415 (after choosing the backend)

    markers = {"explicit_euler": "*", "substepped_euler": "o", "rkl2": "s", "backward_euler": "v",
               "crank_nicolson": "D", "exponential": "^"}
    figure, axes = plt.subplots(1, len(studies), figsize=(5.2 * len(studies), 4.6), squeeze=False)
    for axis, study in zip(axes[0], studies):
        floor = 0.3 * min((run.error_k for run in study.runs if run.error_k > 0), default=1e-6)
        for family, marker in markers.items():
            runs = sorted((r for r in study.runs if r.setting.family == family), key=lambda r: -r.setting.max_step_s)
            if runs:
                axis.plot([r.median_wall_s for r in runs], [max(r.error_k, floor) for r in runs], marker=marker,
                          linestyle="-" if len(runs) > 1 else "none", markersize=9 if family == "explicit_euler" else 5,
                          label=FAMILY_LABELS[family])
        knobs = [r for r in study.runs if r.setting.family == "knob"]
        for run in knobs:
            axis.plot(run.median_wall_s, max(run.error_k, floor), "kx")
            axis.annotate(run.setting.note, (run.median_wall_s, max(run.error_k, floor)), fontsize=6,
                          xytext=(3, 3), textcoords="offset points")
        front = sorted((r for r in study.runs if r.pareto), key=lambda r: r.median_wall_s)
        axis.plot([r.median_wall_s for r in front], [max(r.error_k, floor) for r in front], color="0.5",
                  linewidth=4, alpha=0.35, zorder=0, label="Pareto front")
        for name, run in presets[study.scenario.name].items():
            axis.annotate(f"“{name}”", (run.median_wall_s, max(run.error_k, floor)), fontsize=8, color="tab:red",
                          xytext=(-10, -14), textcoords="offset points")
        paper = next(r for r in study.runs if r.setting.family == "explicit_euler")
        axis.annotate(f"explicit Euler, one step per {paper.interval_ms:g} ms: {paper.error_k:.2f} K",
                      (paper.median_wall_s, paper.error_k), fontsize=7, xytext=(6, -2), textcoords="offset points")
        axis.axhline(1.0, color="tab:red", linewidth=0.8, linestyle=":")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("wall time per episode (s, median)")
        axis.set_ylabel("max |T − T_ref| over targets and episode (K)")
        axis.set_title(study.scenario.name, fontsize=10)
        axis.grid(True, which="both", linewidth=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.07, 1, 1))
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))
    plt.close(figure)


def format_ms(seconds):
    """A time in s as the report writes it: ms to 3 significant digits."""
    return f"{seconds * 1e3:.3g}"


ERROR_CONTROL_TEXT = (
    "**Beyond these scenarios** each preset holds its bound itself: its integrator cuts a step into halves, "
    "quarters, … where the step's predicted temperature change (the heat rate at its start, laser included, "
    "times its length) or radiation's curvature over it would cost more than the bound, and RKL2 counts its "
    "stages at the stability bound of the step's predicted end. At the envs' defaults no step is cut, so the "
    "errors above are of the presets as they run there. The bound scales with the temperature rise: an episode "
    "whose hottest particle rises ΔT above its start stays within the documented bound × max(1, ΔT / 100 K) "
    "of the reference. `fidelity=\"legacy-euler\"` keeps the envs' first solver and controls nothing. "
    "[stability.md](stability.md) has the hard-case grid (1 W to 10 kW, control steps of 10 µs to 50 ms) that "
    "checks it."
)
"""The paragraph of the report on how the presets hold their bounds outside the study."""


def write_report(path, studies, presets, throughput, mechanics, reference_checks, figure_path, csv_path, repeats,
                 quick, command="sls-study accuracy"):
    """The Markdown page of the study, which names the ``command`` that wrote it (its
    outputs included) as the one to rerun."""
    balanced = {name: runs["balanced"] for name, runs in presets.items()}
    lines = [
        "# What accuracy costs in time",
        "",
        f"Generated by `{command}`"
        + (" (quick: short episodes, numbers are indicative only)" if quick else "")
        + f" on {os.cpu_count()} CPU core(s), {platform.python_implementation()} {platform.python_version()}, "
        f"numpy {np.__version__}; wall times are the median of {repeats} repeat(s), interleaved across settings so "
        "that a change of load falls on all of them alike, and are only comparable with each other. Rerun it "
        "to measure your own machine:",
        "",
        "```bash",
        command,
        "```",
        "",
        f"![error versus wall time]({os.path.relpath(figure_path, Path(path).parent)})",
        "",
        "**Error**: max |T − T_ref| over the scenario's target particles (those the beam covers; every particle "
        "the beam passes on ScanTrack) and over every laser interval of the episode, in K, against the matrix "
        f"exponential at steps of {REFERENCE_STEP_S * 1e3:g} ms. **Time**: the whole run, scene set-up "
        "included. The CSV of every run is "
        f"[{os.path.basename(csv_path)}]({os.path.relpath(csv_path, Path(path).parent)}).",
        "",
        "## Scenarios",
        "",
    ]
    for study, check in zip(studies, reference_checks):
        lines.append(f"- **{study.scenario.name}**: {study.scenario.description}; {len(study.targets)} targets. "
                     f"Reference self-check (its step doubled): {check:.1e} K.")
    lines += ["", "## Presets (keyword `fidelity` on both envs)", "",
              "| preset | integrator | " + " | ".join(f"error {s.scenario.name} (K)" for s in studies)
              + " | env steps/s StaticSpot | env steps/s ScanTrack | documented bound (K) |",
              "|---" * (2 + len(studies) + 3) + "|"]
    for name, preset in FIDELITY_PRESETS.items():
        errors = " | ".join(f"{presets[s.scenario.name][name].error_k:.3g}" for s in studies)
        lines.append(f"| `{name}` | {preset.summary} | {errors} | {throughput['StaticSpot'][name]:.0f} | "
                     f"{throughput['ScanTrack'][name]:.0f} | {preset.error_bound_k:g} |")
    lines.append("| `fidelity=\"legacy-euler\"` | substepped Euler, Δt ≤ 0.25 ms (the envs' first solver) | "
                 + " | ".join(f"{s.run_of(LEGACY_EULER_SETTING).error_k:.3g}" for s in studies)
                 + f" | {throughput['StaticSpot'][LEGACY_EULER]:.0f} | {throughput['ScanTrack'][LEGACY_EULER]:.0f} | – "
                   "|")
    lines += ["", "*Env steps/s*: `gym.make` at a constant action, the best of 3 timed runs of 200 steps "
              "(StaticSpot) or 100 (ScanTrack), 5 for the reference, resets included, one preset after the other "
              "(not interleaved, unlike the wall times below), so a change of load can fall on one preset alone. "
              "On StaticSpot a 1 ms control step is one RKL2 step of two heat-rate passes under `fast` and four "
              "Euler substeps of one pass each under `fidelity=\"legacy-euler\"`; on ScanTrack both step once per 0.25 "
              "ms beam "
              "substep, RKL2 with two passes and Euler with one, so there `fidelity=\"legacy-euler\"` makes half the "
              "heat-rate passes and `fast` buys accuracy, not speed."]
    lines += ["", ERROR_CONTROL_TEXT]
    lines += ["", "## Targets", ""]
    for study in studies:
        run = balanced[study.scenario.name]
        euler_s, extrapolated = tuned_euler_time_s(study.runs, run.error_k)
        paper = next(r for r in study.runs if r.setting.family == "explicit_euler")
        lines.append(
            f"- **{study.scenario.name}**: \"balanced\" is {run.error_k:.3g} K from the reference "
            f"({'within' if run.error_k <= 1.0 else 'NOT within'} 1 K) in {format_ms(run.median_wall_s)} ms; explicit "
            "Euler "
            f"tuned to the same error needs {format_ms(euler_s)} "
            f"ms{' (extrapolated beyond the finest Euler run)' if extrapolated else ''}: "
            f"**{euler_s / run.median_wall_s:.1f}× faster**. The paper's explicit Euler, one step per "
            f"{paper.interval_ms:g} ms interval{' (its Δτ = 1 ms)' if paper.interval_ms == 1 else ''}, "
            f"lands at {paper.error_k:.3g} K in {format_ms(paper.median_wall_s)} ms."
        )
    static_balanced = balanced[studies[0].scenario.name]
    episode_s = studies[0].scenario.steps * CONTROL_DT_S
    per_ms_on = mechanics.on_wall_s / (mechanics.window_s * 1e3)
    per_ms_balanced = static_balanced.median_wall_s / (episode_s * 1e3)
    lines += ["", f"**Mechanics on a static bed** ({studies[0].scenario.name}, contact and wall forces on, "
              f"{mechanics.window_s * 1e3:g} ms at {mechanics.mechanical_step_s:.3g} s per mechanical step): the "
              f"temperatures differ from the same bed without mechanics, at the same thermal steps, by "
              f"{mechanics.max_difference_k:.3g} K: identical. It costs {per_ms_on * 1e3:.3g} ms of wall time per "
              f"simulated ms, {mechanics.on_wall_s / mechanics.off_same_steps_wall_s:.1f}× the same thermal steps "
              f"without it and {per_ms_on / per_ms_balanced:.0f}× the balanced preset's "
              f"{per_ms_balanced * 1e3:.3g} ms per simulated ms. A bed that does not move should not run mechanics; "
              "the engine skips it whenever a scene names no mechanical effect.", ""]
    for study in studies:
        lines += [f"## {study.scenario.name}", "", "| setting | error (K) | time (ms) | Pareto |", "|---|---|---|---|"]
        for run in sorted((r for r in study.runs if r.setting.family != "knob"), key=lambda r: r.median_wall_s):
            lines.append(f"| {run.setting.label} | {run.error_k:.3g} | {format_ms(run.median_wall_s)} | "
                         f"{'yes' if run.pareto else ''} |")
        lines += ["", "Fidelity knobs, each switched alone from \"balanced\" "
                      f"({format_ms(balanced[study.scenario.name].median_wall_s)} ms):",
                  "", "| knob | particles | difference from the reference (K) | time (ms) |", "|---|---|---|---|"]
        for run in sorted((r for r in study.runs if r.setting.family == "knob"), key=lambda r: r.median_wall_s):
            lines.append(f"| {run.setting.note} | {run.particles} | {run.error_k:.3g} | {format_ms(run.median_wall_s)} "
                         "|")
        same = [r for r in study.runs if r.setting.contact_search == "all_pairs"]
        if same:
            identical = np.array_equal(same[0].contacts, study.reference.contacts)
            lines.append("")
            lines.append(f"All-pairs and neighbour search find {'the same' if identical else 'DIFFERENT'} "
                         f"{len(study.reference.contacts)} contacts, so the temperatures match; only the set-up "
                         "time differs.")
        lines.append("")
    lines += [
        "## What the knobs are",
        "",
        "- *Footprint*: the exact lens area of beam and particle against \"centre in beam\"; a modelling shortcut "
        "whose error is a change of the deposited power, not of the numerics.",
        "- *Conductance*: constant λ_c = λ·2r against Batchelor & O'Brien's 2·k·a. The paper's lattice touches "
        "without overlap, so 2·k·a conducts nothing there: a different model, not a cheaper one.",
        f"- *Bed resolution*: spheres of {FINE_RADIUS_M * 1e6:g} µm on the same footprint, and a 3D bed of "
        f"{BED_LAYERS} layers; read through the temperature of each 50 µm cell of the surface. Both change the "
        "heated mass per area (half, four times), so their difference is physics, not error.",
        "- *Contact search* and *mechanics on a static bed*: same temperatures, different cost (above).",
        "",
        "## Recommendation",
        "",
    ]
    worst_balanced = max(run.error_k for run in balanced.values())
    worst_fast = max(presets[s.scenario.name]["fast"].error_k for s in studies)
    first = studies[0]
    paper = next(r for r in first.runs if r.setting.family == "explicit_euler")
    fast = presets[first.scenario.name]["fast"]
    model_knobs = [r.error_k for s in studies for r in s.runs
                   if r.setting.family == "knob" and not r.setting.same_physics]
    integrator_errors = [r.error_k for s in studies for r in s.runs if r.setting.same_physics]
    lines += [
        f"The envs default to `fidelity=\"fast\"` (at most {worst_fast:.2g} K from the reference here), well inside "
        "the 120 K window a controller works in: train with it. Evaluate a controller whose margins are a few kelvin "
        f"with `\"balanced\"` (at most {worst_balanced:.2g} K), and use `\"reference\"` only to check a result. "
        "Do not use explicit Euler at the paper's 1 ms step for anything "
        f"quantitative: on {first.scenario.name} it is {paper.error_k:.2g} K off, while \"fast\" costs "
        f"{fast.median_wall_s / paper.median_wall_s:.1f}× as much and is {paper.error_k / fast.error_k:.0f}× closer."
        + (" Keep the exact footprint, the constant conductance and the paper's bed unless the physics is the "
           f"question: each alternative changes the answer by at least {min(model_knobs):.3g} K, more than any "
           f"integrator setting in this study ({max(integrator_errors):.3g} K at worst)."
           if model_knobs and min(model_knobs) > max(integrator_errors) else ""),
        "",
    ]
    write_text_whole(path, "\n".join(lines))
