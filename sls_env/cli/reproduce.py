"""``sls-reproduce``: the paper's Figs. 10, 12 and 13 rerun, and the same powers on a
physically grounded 3D bed that uses no calibration.

Every number it writes comes from one of four kinds of run, each named in the CSV:

- ``calibrated_env_paper_step``: :class:`~sls_env.envs.fixed_power.FixedPowerAgent`
  through ``gym.make("sls_env/StaticSpot-v1", max_power_w=2.0, control_dt=1e-3,
  integration_step_s=1e-3, fidelity="legacy-euler")``: one explicit-Euler step of the paper's Δτ = 1 ms per
  action, the paper's own numerics;
- ``calibrated_env_converged``: the same agent and env at control_dt = 0.1 ms and
  integration_step_s = 1e-5 s (converged);
- ``calibrated_engine_converged``: the engine itself,
  :func:`~sls_env.dem.calibration.center_temperature_history_c` on
  :func:`~sls_env.dem.paper.paper_scene` with explicit Euler at CONVERGED_STEP_S from a
  uniform 170 °C: the run the calibration is defined on, and the one the tables quote;
- ``grounded3d_engine_converged``: the engine on a 3D bed of several layers with the
  literature absorptance 0.95 in place of the calibrated absorbed fraction.

With ``--physical`` it also runs the paper's spot on the physical PA12 bed beside the
calibrated monolayer (:mod:`.reproduce_physical`, whose runs its own CSV names).

The env starts every episode at preheat + U(−2, 2) K plus N(0, 0.5 K) per particle;
env runs reset with seed 0 so that they are repeatable, and the engine runs start from
exactly 170 °C, so the two differ by that draw (a few tenths of a kelvin at the centre).
"""

import argparse
import csv
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from ..dem.beds import PAPER_BED_COLUMNS, PAPER_BED_ROWS, PAPER_PARTICLE_RADIUS_M, regular_bed_3d
from ..dem.calibration import CONVERGED_STEP_S, center_temperature_history_c, fit_absorbed_fraction
from ..dem.files import open_whole, write_text_whole, write_whole
from ..dem.material import PA12
from ..dem.paper import (
    CALIBRATED_ABSORBED_FRACTION,
    PAPER_BEAM_CENTER_M,
    PAPER_BEAM_RADIUS_M,
    PAPER_CENTER_TEMPERATURE_C,
    PAPER_EXPOSURE_S,
    PAPER_PREHEAT_C,
    PAPER_TIME_STEP_S,
    paper_scene,
)
from ..dem.simulator import Simulator
from ..envs.fixed_power import FixedPowerAgent
from ..tasks.reward import SINTERING_WINDOW_C
from . import reproduce_physical
from .checks import check_out_dir
from .failures import one_line_stops
from .run_folder import FORCE_HELP, FolderRefused, claim_run_folder, writes

ENV_ID = "sls_env/StaticSpot-v1"
"""Registered by the sls_env package, which importing this module has already imported."""

ENV_MAX_POWER_W = 2.0
"""Action scale of the env runs, W: the StaticSpot default, so 1.7 W is the action 0.7."""

ENV_SEED = 0
"""Reset seed of every env run: fixes the per-episode preheat jitter."""

PAPER_CENTER_C_AT_6_MS = {1.7: PAPER_CENTER_TEMPERATURE_C, 0.9: 250.0, 0.6: 200.0}
"""Beam-centre temperatures the paper reports, °C: 316 °C at 1.7 W after 6 ms (section 4,
Fig. 10); ≈ 250 °C at 0.9 W and ≈ 200 °C at 0.6 W (section 4, Fig. 13; the text does not
state their exposure time, read here as the same 6 ms)."""

PAPER_POWERS_W = tuple(PAPER_CENTER_C_AT_6_MS)

LONG_EXPOSURE_S = 20e-3
"""Exposure of the trend runs, s: long enough to show where each power leaves the window."""

FINE_CONTROL_DT_S = 1e-4
"""Control interval of the converged env runs, s: ten readings per paper step."""

RECORD_EVERY_S = 1e-4
"""Sampling interval of the engine histories written to the CSV, s."""

MAP_TIMES_S = (1e-3, 3e-3, 6e-3)
"""The three instants of the paper's Fig. 12, s."""

MAP_HALF_WIDTH_M = 400e-6
"""Half-width of the Fig. 12 maps around the beam centre, m: two beam radii."""

GROUNDED_LAYERS = 4
"""Depth of the grounded bed in particle layers: 4 × 50 µm = 200 µm, about the optical
penetration depth of PA12 at 10.6 µm (80–200 µm, COMSOL PA12 SLS model)."""

FIGURE_DPI = 110


@dataclass(frozen=True)
class Run:
    """One fixed-power beam-centre history."""

    name: str
    power_w: float
    step_s: float
    times_s: np.ndarray
    temperatures_c: np.ndarray

    def temperature_at_c(self, time_s):
        return float(np.interp(time_s, self.times_s, self.temperatures_c))

    def time_reaching_s(self, level_c):
        """First time the centre reaches ``level_c``, linearly interpolated between the
        recorded samples; None if it never does."""
        above = np.flatnonzero(self.temperatures_c >= level_c)
        if len(above) == 0:
            return None
        i = int(above[0])
        if i == 0:
            return float(self.times_s[0])
        t0, t1 = self.times_s[i - 1], self.times_s[i]
        T0, T1 = self.temperatures_c[i - 1], self.temperatures_c[i]
        return float(t0 + (level_c - T0) * (t1 - t0) / (T1 - T0))


# ---------------------------------------------------------------------- scenes and runs
def grounded_scene_3d(layers=GROUNDED_LAYERS):
    """The paper scene with nothing fitted: a simple-cubic bed of ``layers`` layers under
    the paper's 3 mm × 1 mm footprint, absorbing the literature absorptance 0.95.

    Everything else is paper_scene's (λ_c = λ·2r, walls at 170 °C, h, ζ, the beam). The
    simulator finds what the beam sees from above, so only the top layer is heated.
    """
    particles, box = regular_bed_3d(PA12.density_kg_m3, PAPER_BED_COLUMNS, PAPER_BED_ROWS, layers)
    scene = paper_scene(absorbed_fraction=PA12.absorptance)
    return replace(scene, particles=particles, box=box, name=f"grounded 3D bed, {layers} layers")


def run_env(power_w, exposure_s, control_dt_s, integration_step_s, name):
    """The fixed-power agent through the public env, reset with :data:`ENV_SEED`."""
    env = gym.make(ENV_ID, max_power_w=ENV_MAX_POWER_W, control_dt=control_dt_s,
                   integration_step_s=integration_step_s, episode_time=exposure_s, fidelity="legacy-euler")
    agent = FixedPowerAgent.from_env(env, power_w)
    observation, info = env.reset(seed=ENV_SEED)
    times, temperatures = [info["time_s"]], [info["center_temperature_c"]]
    for _ in range(int(round(exposure_s / control_dt_s))):
        observation, _, _, _, info = env.step(agent.act(observation))
        times.append(info["time_s"])
        temperatures.append(info["center_temperature_c"])
    env.close()
    return Run(name, power_w, integration_step_s, np.array(times), np.array(temperatures))


def run_engine(scene, power_w, exposure_s, name):
    """A converged explicit-Euler run of ``scene`` from its uniform initial temperature."""
    times, temperatures = center_temperature_history_c(
        scene, exposure_s, CONVERGED_STEP_S, power_w=power_w, record_every_s=RECORD_EVERY_S
    )
    return Run(name, power_w, CONVERGED_STEP_S, times, temperatures)


def planned_runs(exposure_s):
    """``(label, job)`` pairs; each job returns a :class:`Run`."""
    calibrated, grounded = paper_scene(), grounded_scene_3d()
    jobs = []
    for power in PAPER_POWERS_W:
        jobs += [
            (f"{power} W env, Δτ = 1 ms", lambda p=power: run_env(
                p, exposure_s, PAPER_TIME_STEP_S, PAPER_TIME_STEP_S, "calibrated_env_paper_step")),
            (f"{power} W env, converged", lambda p=power: run_env(
                p, exposure_s, FINE_CONTROL_DT_S, CONVERGED_STEP_S, "calibrated_env_converged")),
            (f"{power} W engine, 2D",
             lambda p=power: run_engine(calibrated, p, exposure_s, "calibrated_engine_converged")),
            (f"{power} W engine, 3D",
             lambda p=power: run_engine(grounded, p, exposure_s, "grounded3d_engine_converged")),
        ]
    return jobs


def find_run(runs, name, power_w):
    return next(run for run in runs if run.name == name and run.power_w == power_w)


def temperature_snapshots_c(scene, times_s, step_s=CONVERGED_STEP_S):
    """Particle temperatures (°C) of ``scene`` at each of ``times_s`` (ascending)."""
    simulator = Simulator(scene, integrator="explicit_euler")
    snapshots, done = [], 0
    for time_s in times_s:
        steps = int(round(time_s / step_s))
        for _ in range(steps - done):
            simulator.advance(step_s)
        done = steps
        snapshots.append(simulator.temperature_c)
    return simulator.particles.positions_m, simulator.particles.radii_m, snapshots


# ---------------------------------------------------------------------- numbers
@dataclass(frozen=True)
class CalibrationMeaning:
    """What the fitted absorbed fraction says physically."""

    absorbed_share_of_absorptance: float  # η / 0.95
    equivalent_layers: float  # monolayers a 0.95 absorptance must heat to read the same
    equivalent_depth_m: float
    grounded_fitted_fraction: float  # η the grounded 3D bed needs for the paper's 316 °C


def calibration_meaning(fit_grounded=True):
    layers = PA12.absorptance / CALIBRATED_ABSORBED_FRACTION
    fitted = fit_absorbed_fraction(scene=grounded_scene_3d()) if fit_grounded else float("nan")
    return CalibrationMeaning(
        absorbed_share_of_absorptance=CALIBRATED_ABSORBED_FRACTION / PA12.absorptance,
        equivalent_layers=layers,
        equivalent_depth_m=layers * 2.0 * PAPER_PARTICLE_RADIUS_M,
        grounded_fitted_fraction=fitted,
    )


def rise_ratio(grounded, calibrated, time_s):
    """(T_3D − T_0) / (T_2D − T_0) at ``time_s``: how much more the grounded bed heats."""
    return ((grounded.temperature_at_c(time_s) - PAPER_PREHEAT_C)
            / (calibrated.temperature_at_c(time_s) - PAPER_PREHEAT_C))


# ---------------------------------------------------------------------- outputs
def write_csv(runs, path):
    """Tidy rows: run, power_w, step_s, time_ms, center_temperature_c."""
    with open_whole(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run", "power_w", "step_s", "time_ms", "center_temperature_c"])
        for run in runs:
            for time_s, temperature in zip(run.times_s, run.temperatures_c):
                writer.writerow([run.name, f"{run.power_w:g}", f"{run.step_s:g}", f"{time_s * 1e3:.4f}",
                                 f"{temperature:.4f}"])


def _signed(value, digits):
    """``value`` with an explicit sign, never "-0.0" for a difference that rounds to zero."""
    return f"{round(value, digits) + 0.0:+.{digits}f}"


def _format_time_ms(time_s):
    return "never" if time_s is None else f"{time_s * 1e3:.2f} ms"


def table_markdown(runs, exposure_s, meaning):
    """The comparison tables as Markdown."""
    t6 = PAPER_EXPOSURE_S
    lines = [
        f"## Beam-centre temperature after {t6 * 1e3:g} ms: calibrated paper scene vs the paper",
        "",
        "| P (W) | paper (°C) | ours, converged (°C) | ours − paper (K) | env, Δτ = 1 ms, seed 0 (°C) "
        "| env, converged, seed 0 (°C) | Δτ = 1 ms − converged, env (K) |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for power in PAPER_POWERS_W:
        ours = find_run(runs, "calibrated_engine_converged", power).temperature_at_c(t6)
        env_coarse = find_run(runs, "calibrated_env_paper_step", power).temperature_at_c(t6)
        env_fine = find_run(runs, "calibrated_env_converged", power).temperature_at_c(t6)
        paper = PAPER_CENTER_C_AT_6_MS[power]
        lines.append(
            f"| {power:g} | {paper:.0f} | {ours:.1f} | {_signed(ours - paper, 1)} | {env_coarse:.1f} | {env_fine:.1f} "
            f"| {_signed(env_coarse - env_fine, 2)} |"
        )
    low_power = min(PAPER_POWERS_W)
    level = PAPER_CENTER_C_AT_6_MS[low_power]
    reach = find_run(runs, "calibrated_engine_converged", low_power).time_reaching_s(level)
    reach_env = find_run(runs, "calibrated_env_paper_step", low_power).time_reaching_s(level)
    lines += [
        "",
        f"{low_power:g} W reaches the paper's {level:.0f} °C after {_format_time_ms(reach)} (converged engine; "
        f"{_format_time_ms(reach_env)} interpolated between the env's 1 ms readings), not after {t6 * 1e3:g} ms.",
        "",
        f"## Calibrated 2D monolayer vs physically grounded 3D bed ({GROUNDED_LAYERS} layers, no calibration)",
        "",
        f"| P (W) | calibrated 2D, η = {CALIBRATED_ABSORBED_FRACTION:.4g}, {t6 * 1e3:g} ms (°C) "
        f"| grounded 3D, η = {PA12.absorptance:g}, {t6 * 1e3:g} ms (°C) | rise ratio 3D/2D, {t6 * 1e3:g} ms "
        f"| calibrated 2D, {exposure_s * 1e3:g} ms (°C) | grounded 3D, {exposure_s * 1e3:g} ms (°C) |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for power in PAPER_POWERS_W:
        calibrated = find_run(runs, "calibrated_engine_converged", power)
        grounded = find_run(runs, "grounded3d_engine_converged", power)
        lines.append(
            f"| {power:g} | {calibrated.temperature_at_c(t6):.1f} | {grounded.temperature_at_c(t6):.1f} "
            f"| {rise_ratio(grounded, calibrated, t6):.2f} | {calibrated.temperature_at_c(exposure_s):.1f} "
            f"| {grounded.temperature_at_c(exposure_s):.1f} |"
        )
    ratios = [
        rise_ratio(find_run(runs, "grounded3d_engine_converged", power),
                   find_run(runs, "calibrated_engine_converged", power), t6)
        for power in PAPER_POWERS_W
    ]
    lines += [
        "",
        "## What the calibration means",
        "",
        f"- η / absorptance = {CALIBRATED_ABSORBED_FRACTION:.4g} / {PA12.absorptance:g} = "
        f"{meaning.absorbed_share_of_absorptance:.3f}: the monolayer keeps {meaning.absorbed_share_of_absorptance:.1%} "
        "of the power a 0.95 absorptance would deposit.",
        f"- Equivalently, absorbing 0.95 of the beam the heated mass would have to be {meaning.equivalent_layers:.2f} "
        f"monolayers, i.e. about {meaning.equivalent_depth_m * 1e6:.0f} µm of powder of the lattice's density.",
        f"- The grounded bed's rise is {min(ratios):.2f}–{max(ratios):.2f} times the calibrated one at {t6 * 1e3:g} "
        "ms, "
        f"against an absorbed-power ratio of {PA12.absorptance / CALIBRATED_ABSORBED_FRACTION:.2f}: within the "
        "exposure "
        f"the {GROUNDED_LAYERS}-layer bed passes part of the extra power to the layers beneath.",
    ]
    if np.isfinite(meaning.grounded_fitted_fraction):
        lines.append(
            f"- η the grounded {GROUNDED_LAYERS}-layer bed would need for the paper's {PAPER_CENTER_TEMPERATURE_C:.0f} "
            "°C "
            f"at 1.7 W, 6 ms: {meaning.grounded_fitted_fraction:.4g} "
            f"({meaning.grounded_fitted_fraction / PA12.absorptance:.1%} "
            "of the absorptance)."
        )
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- figures
def _new_axes(width_in=6.4, height_in=4.2):
    # An object-oriented Figure renders through Agg on savefig and leaves pyplot's
    # global backend alone, so importing this module never changes a user's session.
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), layout="constrained")
    return figure, figure.add_subplot()


def _shade_window(axes):
    low, high = SINTERING_WINDOW_C
    axes.axhspan(low, high, color="tab:green", alpha=0.12, label=f"sintering window {low:.0f}–{high:.0f} °C")


def plot_fig10(runs, path):
    """Fig. 10 analogue: 1.7 W, paper numerics vs converged, with the paper's point."""
    figure, axes = _new_axes()
    power = PAPER_POWERS_W[0]
    converged = find_run(runs, "calibrated_engine_converged", power)
    coarse = find_run(runs, "calibrated_env_paper_step", power)
    shown = converged.times_s <= PAPER_EXPOSURE_S + 1e-12
    axes.plot(converged.times_s[shown] * 1e3, converged.temperatures_c[shown], color="tab:blue",
              label=f"converged, explicit Euler {CONVERGED_STEP_S:g} s (engine)")
    shown = coarse.times_s <= PAPER_EXPOSURE_S + 1e-12
    axes.plot(coarse.times_s[shown] * 1e3, coarse.temperatures_c[shown], "o--", color="tab:orange",
              label=f"paper numerics, Δτ = {PAPER_TIME_STEP_S * 1e3:g} ms (env, seed {ENV_SEED})")
    axes.plot([PAPER_EXPOSURE_S * 1e3], [PAPER_CENTER_TEMPERATURE_C], "k*", markersize=14,
              label="paper, Fig. 10: 316 °C")
    axes.set(xlabel="time (ms)", ylabel="beam-centre temperature (°C)",
             title=f"Fig. 10 analogue: {power:g} W, calibrated η = {CALIBRATED_ABSORBED_FRACTION:.4g}")
    axes.grid(alpha=0.3)
    axes.legend(loc="upper left")
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))


def plot_fig12(path, power_w=PAPER_POWERS_W[0]):
    """Fig. 12 analogue: particle temperatures around the beam at 1, 3 and 6 ms."""
    from matplotlib.collections import PatchCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    positions, radii, snapshots = temperature_snapshots_c(paper_scene(power_w=power_w), MAP_TIMES_S)
    center = np.asarray(PAPER_BEAM_CENTER_M)
    near = np.all(np.abs(positions - center) <= MAP_HALF_WIDTH_M + radii[:, None], axis=1)
    top = 10.0 * np.ceil(max(snapshot[near].max() for snapshot in snapshots) / 10.0)
    scale = Normalize(vmin=PAPER_PREHEAT_C, vmax=top)  # one scale for all three panels

    figure = Figure(figsize=(11.0, 3.9), layout="constrained")
    panels = figure.subplots(1, len(MAP_TIMES_S), sharey=True)
    for axes, time_s, snapshot in zip(panels, MAP_TIMES_S, snapshots):
        discs = PatchCollection([Circle(xy, r) for xy, r in zip(positions[near] * 1e3, radii[near] * 1e3)],
                                cmap="inferno", norm=scale)
        discs.set_array(snapshot[near])
        axes.add_collection(discs)
        axes.add_patch(Circle(center * 1e3, PAPER_BEAM_RADIUS_M * 1e3, fill=False, color="cyan", lw=1.5))
        axes.set(xlim=(center[0] * 1e3 - MAP_HALF_WIDTH_M * 1e3, center[0] * 1e3 + MAP_HALF_WIDTH_M * 1e3),
                 ylim=(center[1] * 1e3 - MAP_HALF_WIDTH_M * 1e3, center[1] * 1e3 + MAP_HALF_WIDTH_M * 1e3),
                 aspect="equal", xlabel="x (mm)", title=f"τ = {time_s * 1e3:g} ms, max {snapshot[near].max():.0f} °C")
    panels[0].set_ylabel("y (mm)")
    bar = figure.colorbar(discs, ax=panels, label="temperature (°C)", shrink=0.9)
    for level in SINTERING_WINDOW_C:
        bar.ax.axhline(level, color="cyan", lw=2)
    bar.set_ticks(sorted({PAPER_PREHEAT_C, *SINTERING_WINDOW_C, top}))
    figure.suptitle(f"Fig. 12 analogue: {power_w:g} W, beam (cyan circle) r = {PAPER_BEAM_RADIUS_M * 1e6:g} µm; "
                    f"window edges {SINTERING_WINDOW_C[0]:.0f}/{SINTERING_WINDOW_C[1]:.0f} °C marked on the scale")
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))


POWER_COLOURS = {1.7: "tab:red", 0.9: "tab:blue", 0.6: "tab:purple"}


def plot_fig13(runs, exposure_s, path):
    """Fig. 13 analogue: the three powers against time, the paper's points, the window."""
    figure, axes = _new_axes()
    _shade_window(axes)
    for power in PAPER_POWERS_W:
        colour = POWER_COLOURS[power]
        converged = find_run(runs, "calibrated_engine_converged", power)
        coarse = find_run(runs, "calibrated_env_paper_step", power)
        axes.plot(converged.times_s * 1e3, converged.temperatures_c, color=colour, label=f"{power:g} W, converged")
        axes.plot(coarse.times_s * 1e3, coarse.temperatures_c, "o", color=colour, markersize=3.5, alpha=0.7)
        axes.plot([PAPER_EXPOSURE_S * 1e3], [PAPER_CENTER_C_AT_6_MS[power]], "*", color=colour,
                  markeredgecolor="k", markersize=13)
    low_power = min(PAPER_POWERS_W)
    reach = find_run(runs, "calibrated_engine_converged", low_power).time_reaching_s(PAPER_CENTER_C_AT_6_MS[low_power])
    if reach is not None:
        axes.axvline(reach * 1e3, color=POWER_COLOURS[low_power], ls=":", lw=1)
        # the label sits below the curves, under the window band, where nothing is drawn
        axes.annotate(f"{low_power:g} W reaches 200 °C at {reach * 1e3:.1f} ms", (reach * 1e3, 200.0),
                      xytext=(reach * 1e3 + 0.4, 150.0), fontsize=8, color=POWER_COLOURS[low_power],
                      arrowprops={"arrowstyle": "->", "color": POWER_COLOURS[low_power]})
    axes.plot([], [], "k*", markersize=10, label="paper, 6 ms (316 / 250 / 200 °C)")
    axes.plot([], [], "ko", markersize=3.5, label=f"paper numerics, Δτ = 1 ms (env, seed {ENV_SEED})")
    axes.set(xlabel="time (ms)", ylabel="beam-centre temperature (°C)", xlim=(0.0, exposure_s * 1e3),
             ylim=(140.0, None), title="Fig. 13 analogue: calibrated paper scene, three powers")
    axes.grid(alpha=0.3)
    axes.legend(loc="upper left", fontsize=8)
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))


def plot_grounded(runs, exposure_s, path):
    """The calibrated monolayer beside the grounded 3D bed, all three powers."""
    figure, axes = _new_axes()
    _shade_window(axes)
    for power in PAPER_POWERS_W:
        colour = POWER_COLOURS[power]
        calibrated = find_run(runs, "calibrated_engine_converged", power)
        grounded = find_run(runs, "grounded3d_engine_converged", power)
        axes.plot(calibrated.times_s * 1e3, calibrated.temperatures_c, color=colour,
                  label=f"{power:g} W, calibrated 2D (η = {CALIBRATED_ABSORBED_FRACTION:.3f})")
        axes.plot(grounded.times_s * 1e3, grounded.temperatures_c, "--", color=colour,
                  label=f"{power:g} W, grounded 3D, {GROUNDED_LAYERS} layers (η = {PA12.absorptance:g})")
    axes.axvline(PAPER_EXPOSURE_S * 1e3, color="k", ls=":", lw=1)
    axes.set(xlabel="time (ms)", ylabel="beam-centre temperature (°C)", xlim=(0.0, exposure_s * 1e3),
             title="Calibrated paper scene vs a physically grounded bed (no calibration)")
    axes.grid(alpha=0.3)
    axes.legend(loc="upper left", fontsize=7)
    write_whole(path, lambda partial: figure.savefig(partial, dpi=FIGURE_DPI))


def run_physical(out, exposure_s):
    """The paper's spot on the physical bed and on the calibrated monolayer: prints the
    table and writes it, the centre histories and the figure; returns their paths."""
    paths = {key: out / name for key, name in PHYSICAL_OUTPUT_NAMES.items()}
    runs = []
    with tqdm(reproduce_physical.planned_spot_runs(PAPER_POWERS_W, exposure_s), desc="physical runs", unit="run",
              disable=None) as progress:
        for label, job in progress:
            progress.set_postfix_str(label)
            runs.append(job())
    table = reproduce_physical.spot_table_markdown(runs, PAPER_POWERS_W, exposure_s)
    print(table)
    reproduce_physical.write_spot_csv(runs, paths["physical_csv"])
    write_text_whole(paths["physical_table"], table)
    reproduce_physical.plot_spot_comparison(runs, PAPER_POWERS_W, exposure_s, paths["physical_figure"], dpi=FIGURE_DPI)
    return paths


# ---------------------------------------------------------------------- command line
def build_parser():
    parser = argparse.ArgumentParser(
        prog="sls-reproduce",
        description=(
            "Reproduce the paper's beam-centre results (Figs. 10, 12, 13): a fixed-power agent at 1.7, 0.9 "
            "and 0.6 W through the StaticSpot-v1 env with the paper's Δτ = 1 ms and with a converged step, "
            "the engine's converged runs, and the same powers on a 3D bed with the literature absorptance "
            "and no calibration. Writes a tidy CSV, PNG figures and a Markdown table."
        ),
        epilog=(
            f"Env runs reset with seed {ENV_SEED} (the env jitters the preheat by up to ±2 K per episode). "
            "Takes a few seconds; --quick stops every run at the paper's 6 ms."
        ),
    )
    parser.add_argument("--out", type=Path, default=Path("runs/reproduction"), metavar="DIR",
                        help="directory to write into, created if missing (default: ./%(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help=f"stop at the paper's {PAPER_EXPOSURE_S * 1e3:g} ms instead of {LONG_EXPOSURE_S * 1e3:g} "
                             "ms, "
                             "and skip fitting η to the 3D bed")
    parser.add_argument("--physical", action="store_true",
                        help="also run the paper's setting (r = 200 µm, 1.7, 0.9 and 0.6 W, 170 °C preheat) on the "
                             "physical 3D PA12 bed (physical_scene(): absorptance 0.95 through the depth, gas and "
                             "contact conduction, latent heat, consolidation, nothing fitted) beside the calibrated "
                             f"monolayer, for {reproduce_physical.PHYSICAL_EXPOSURE_S * 1e3:g} ms "
                             f"({PAPER_EXPOSURE_S * 1e3:g} ms with --quick); prints its table and writes "
                             + ", ".join(PHYSICAL_OUTPUT_NAMES.values()))
    parser.add_argument("--force", action="store_true", help=FORCE_HELP)
    return parser


OUTPUT_NAMES = {
    "csv": "center_temperature.csv",
    "table": "reproduction_table.md",
    "fig10": "fig10_center_temperature.png",
    "fig12": "fig12_temperature_maps.png",
    "fig13": "fig13_powers.png",
    "grounded": "grounded_vs_calibrated.png",
}

PHYSICAL_OUTPUT_NAMES = {
    "physical_csv": "physical_center_history.csv",
    "physical_table": "physical_table.md",
    "physical_figure": "physical_vs_calibrated.png",
}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_out_dir(args.out)
    except ValueError as error:
        print(f"sls-reproduce: error: {error}", file=sys.stderr)
        return 2
    try:
        with one_line_stops("sls-reproduce", [("--out", args.out)]) as stop, claim_run_folder(
                args.out, "sls-reproduce", run_settings(args), force=args.force, merges_into=OWN_FILES):
            return _reproduce(args)
    except FolderRefused as error:
        print(f"sls-reproduce: error: {error}", file=sys.stderr)
        return 2
    return stop.status


def run_settings(args):
    """What makes two runs into one folder the same run: the exposure. --physical only adds
    its own files, of that exposure too, so a run with it extends a run without it, and one
    without it leaves them as they were."""
    return {"quick": args.quick}


OWN_FILES = writes(*OUTPUT_NAMES.values(), *PHYSICAL_OUTPUT_NAMES.values())
"""The files sls-reproduce writes: a folder of only these (the committed
docs/figures/reproduction) is its own output."""


def _reproduce(args):
    started = time.perf_counter()
    exposure_s = PAPER_EXPOSURE_S if args.quick else LONG_EXPOSURE_S
    paths = {key: args.out / name for key, name in OUTPUT_NAMES.items()}

    jobs = planned_runs(exposure_s)
    runs = []
    with tqdm(jobs, desc="runs", unit="run", disable=None) as progress:
        for label, job in progress:
            progress.set_postfix_str(label)
            runs.append(job())
    meaning = calibration_meaning(fit_grounded=not args.quick)

    write_csv(runs, paths["csv"])
    write_text_whole(paths["table"], table_markdown(runs, exposure_s, meaning))
    plot_fig10(runs, paths["fig10"])
    plot_fig12(paths["fig12"])
    plot_fig13(runs, exposure_s, paths["fig13"])
    plot_grounded(runs, exposure_s, paths["grounded"])
    if args.physical:
        physical_s = PAPER_EXPOSURE_S if args.quick else reproduce_physical.PHYSICAL_EXPOSURE_S
        paths.update(run_physical(args.out, physical_s))

    for path in paths.values():
        print(f"wrote {path}")
    print(f"done in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
