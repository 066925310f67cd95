"""``sls-rollout``: a fixed-power run of the paper's scene, printing the beam-centre temperature."""

import argparse
import contextlib
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from ..dem.calibration import CONVERGED_STEP_S
from ..dem.paper import PAPER_EXPOSURE_S, PAPER_POWER_W, paper_scene
from ..dem.simulator import Simulator
from ..dem.vtk_output import ParticleSeriesWriter
from .checks import refuse_unwritable
from .failures import one_line_stops
from .run_folder import FORCE_HELP, FolderRefused, claim_run_folder, writes


def build_parser():
    parser = argparse.ArgumentParser(
        prog="sls-rollout",
        description=(
            "Hold the laser at a constant power on the paper's PA12 bed (1200 particles of 25 µm, "
            "200 µm beam at the centre, 170 °C preheat) and print the temperature of the particle "
            "at the beam centre over time."
        ),
    )
    parser.add_argument("--power-w", type=float, default=PAPER_POWER_W,
                        help="laser power in W (default: %(default)s, the paper's)")
    parser.add_argument("--duration-ms", type=float, default=PAPER_EXPOSURE_S * 1e3,
                        help="exposure time in ms, a whole number of steps (default: %(default)s)")
    parser.add_argument("--report-every-ms", type=float, default=1.0,
                        help="print interval in ms, a whole number of steps; the last line is at the duration "
                        "(default: %(default)s)")
    parser.add_argument(
        "--step-ms", type=float, default=CONVERGED_STEP_S * 1e3,
        help="explicit-Euler time step in ms (default: %(default)s, converged; the paper used 1)",
    )
    parser.add_argument("--describe", action="store_true", help="also print what the scene simulates")
    parser.add_argument(
        "--vtk", metavar="DIR", type=Path,
        help=(
            "also write the particles (radius, temperature, peak, consolidated, degraded) at every "
            "printed time as a ParaView series into DIR (created if missing; earlier frames of the "
            "same names are overwritten, older frames beyond them removed): open DIR/particles.pvd. A DIR "
            "holding another power's or step's series, or other files, is refused unless --force is given"
        ),
    )
    parser.add_argument("--force", action="store_true", help=f"with --vtk: {FORCE_HELP}")
    return parser


SERIES_FILES = writes("particles.pvd", "particles_" + "[0-9]" * 6 + ".vtu")
"""The files of a --vtk series (:class:`~sls_env.dem.vtk_output.ParticleSeriesWriter`)."""


def run_settings(args):
    """What makes two series in one folder the same run: the power and the step. A longer
    or shorter run, or one printed more often, rewrites the whole series (the writer
    removes the frames of an older, longer one), so those do not tell runs apart."""
    return {"power_w": args.power_w, "step_ms": args.step_ms}


def _whole_steps(span_ms, step_ms):
    """How many steps of ``step_ms`` make ``span_ms``, or None when no whole number does
    (to a relative 1e-9, so that 0.3 ms of 0.1 ms steps counts as three)."""
    count = round(span_ms / step_ms)
    if count < 1 or abs(count * step_ms - span_ms) > 1e-9 * span_ms:
        return None
    return count


def report_plan(duration_ms, report_every_ms, step_ms):
    """The steps between the printed times: a list of step counts, one per report, whose
    steps of ``step_ms`` add up to exactly ``duration_ms``. A report falls every
    ``report_every_ms`` and a last one at the duration when the interval does not divide
    it. Raises ValueError, naming the flag, when the times are not whole numbers of steps:
    the run would simulate another exposure than the one asked for."""
    per_report = _whole_steps(report_every_ms, step_ms)
    if per_report is None:
        raise ValueError(f"--report-every-ms must be a whole number (at least 1) of --step-ms steps of "
                         f"{step_ms:g} ms, got {report_every_ms:g} ms")
    total = _whole_steps(duration_ms, step_ms)
    if total is None:
        raise ValueError(f"--duration-ms must be a whole number of --step-ms steps of {step_ms:g} ms, "
                         f"got {duration_ms:g} ms")
    plan = [per_report] * (total // per_report)
    if total % per_report:
        plan.append(total % per_report)  # the last report, at the duration itself
    return plan


def _check_arguments(parser, args):
    """Refuse, through argparse (a one-line error, exit status 2), what the run could not
    use, before any work: numbers out of range, times that are not whole numbers of steps
    and an output folder that cannot be made."""
    for name in ("duration_ms", "report_every_ms", "step_ms"):
        value = getattr(args, name)
        # `not value > 0` also refuses NaN; an infinite duration would never end
        if not (value > 0 and math.isfinite(value)):
            parser.error(f"--{name.replace('_', '-')} must be a positive finite number, got {value}")
    if not (args.power_w >= 0 and math.isfinite(args.power_w)):
        parser.error(f"--power-w must be a non-negative finite number, got {args.power_w}")
    try:
        plan = report_plan(args.duration_ms, args.report_every_ms, args.step_ms)
    except ValueError as error:
        parser.error(str(error))
    if args.vtk is not None:
        refuse_unwritable(parser.prog, [(args.vtk, "--vtk")])
    return plan


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    plan = _check_arguments(parser, args)
    outputs = [] if args.vtk is None else [("the --vtk series", args.vtk)]
    claim = contextlib.nullcontext() if args.vtk is None else claim_run_folder(
        args.vtk, "sls-rollout", run_settings(args), force=args.force, flag="--vtk", merges_into=SERIES_FILES)
    try:
        with one_line_stops("sls-rollout", outputs, kept=None if outputs else "nothing was written") as stop, claim:
            return _run(args, plan)
    except FolderRefused as error:
        print(f"sls-rollout: error: {error}", file=sys.stderr)
        return 2
    return stop.status


class _RanAway(Exception):
    """The simulator refused a step (an explicit step past the bed's stability bound) or
    met a non-finite temperature: raised for that alone, so that no other error of the
    run (the series writer's, say) is reported as the bed's."""


def _run(args, plan):
    scene = paper_scene(power_w=args.power_w)
    simulator = Simulator(scene, integrator="explicit_euler")
    if args.describe:
        print(simulator.describe(), end="\n\n")
    center = simulator.center_particle()
    step_s = args.step_ms * 1e-3
    try:
        # an interrupt or a full disk closes the series: its index lists the frames written whole
        with contextlib.ExitStack() as stack:
            writer = None
            if args.vtk is not None:
                writer = stack.enter_context(ParticleSeriesWriter.for_scene(args.vtk, scene))
                writer.write(simulator.time_s, simulator.temperatures_k_view()[:, 0])
            print(f"{'time (ms)':>10} {'centre (°C)':>12} {'hottest (°C)':>13}", flush=True)
            print(f"{0.0:>10.2f} {simulator.temperature_c[center]:>12.1f} {simulator.temperature_c.max():>13.1f}",
                  flush=True)
            for steps in plan:
                for step in range(steps):
                    try:
                        simulator.advance(step_s, laser_power_w=args.power_w)
                    except (ValueError, FloatingPointError) as error:
                        raise _RanAway(error) from None
                    if writer is not None and step < steps - 1:
                        # the peaks (and so the degraded and consolidated flags) count every
                        # step, not only the written ones
                        writer.observe(simulator.temperatures_k_view()[:, 0])
                if writer is not None:
                    writer.write(simulator.time_s, simulator.temperatures_k_view()[:, 0])
                temperature = simulator.temperature_c
                print(f"{simulator.time_s * 1e3:>10.2f} {temperature[center]:>12.1f} {temperature.max():>13.1f}",
                      flush=True)
    except _RanAway as error:
        # the bed ran away (at a power far beyond the paper's 0.6-1.7 W the explicit step
        # outgrows the bed's stability bound as it heats): say where, in one line
        print(f"sls-rollout: error: the run stopped at {simulator.time_s * 1e3:.2f} ms at {args.power_w:g} W: {error}",
              file=sys.stderr)
        return 1
    if writer is not None:
        print(f"wrote {len(writer.frames)} frames to {args.vtk} (index: {writer.pvd_path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
