"""Timed runs of one scenario against its exponential reference."""

import statistics
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..dem.integrators import finite_or_raise
from ..dem.simulator import Simulator
from .scenarios import target_particles
from .settings import Setting

REFERENCE_STEP_S = 5e-5
"""Step of the exponential reference, s. Its own error is estimated by a second run at
twice the step and reported with the results."""


@dataclass
class Run:
    """One setting on one scenario: what it read (K), its timed repeats (s) and its error (K)."""

    scenario: str
    setting: Setting
    particles: int
    samples_k: np.ndarray  # (intervals, targets): temperatures of the reference targets
    interval_ms: float
    wall_s: list = field(default_factory=list)
    cpu_s: list = field(default_factory=list)
    contacts: np.ndarray = None
    error_k: float = 0.0
    pareto: bool = False

    @property
    def median_wall_s(self):
        return statistics.median(self.wall_s)


def cell_average(reference_positions_m, reference_radius_m, targets, simulator):
    """``(targets, N)`` averaging matrix: each reference target's temperature read, on any
    bed, as the mean over the surface particles whose (x, y) fall in its square cell of
    side 2r. On the reference bed itself it picks the target."""
    xy = simulator.particles.positions_m[:, :2]
    surface = np.ones(len(xy), dtype=bool)
    if simulator.particles.dimension == 3:
        top = simulator.particles.positions_m[:, 2]
        surface = top >= top.max() - 0.5 * float(np.min(simulator.particles.radii_m))
    rows, cols = [], []
    for row, target in enumerate(targets):
        inside = (np.all(np.abs(xy - reference_positions_m[target, :2]) < reference_radius_m * (1 - 1e-9), axis=1)
                  & surface)
        members = np.flatnonzero(inside)
        rows += [row] * len(members)
        cols += list(members)
    rows, cols = np.array(rows), np.array(cols)
    weights = 1.0 / np.bincount(rows, minlength=len(targets))[rows]
    return sp.csr_matrix((weights, (rows, cols)), shape=(len(targets), len(xy)))


def simulate(scenario, setting, powers_w, reading):
    """One timed run: set-up, the env's beam schedule on this bed and every laser
    interval at its power (``powers_w``, :meth:`Scenario.interval_powers_w`). Returns
    (samples, wall s, CPU s, simulator). ``reading`` maps the simulator to its
    ``(targets, N)`` reading matrix."""
    start, cpu = time.perf_counter(), time.process_time()
    simulator = Simulator(setting.scene(scenario), integrator=setting.make_integrator())
    schedule = scenario.schedule(simulator.footprint, simulator.particles)
    reader = reading(simulator)
    samples = np.empty((len(powers_w), reader.shape[0]))
    substeps, interval_s = scenario.substeps, scenario.interval_s
    for row, power in enumerate(powers_w):
        step, substep = divmod(row, substeps)
        simulator.advance_deposit(interval_s, schedule.deposit(np.array([step]), substep, np.array([power])))
        finite_or_raise(simulator.temperatures_k_view())
        samples[row] = reader @ simulator.temperature_k
    return samples, time.perf_counter() - start, time.process_time() - cpu, simulator


class ScenarioStudy:
    """Every run of one scenario against its reference."""

    def __init__(self, scenario, reference_step_s=REFERENCE_STEP_S):
        self.scenario = scenario
        self.powers_w = scenario.interval_powers_w()
        reference = Setting("reference", "exponential", reference_step_s, note="reference")
        probe = Simulator(reference.scene(scenario), integrator="exponential")
        self.targets = target_particles(scenario, probe)
        self.reference_positions_m = probe.particles.positions_m
        self.reference_radius_m = float(probe.particles.radii_m[0])
        self.reference = self._measure(reference, repeats=1)
        self.runs = []

    def reading(self, simulator):
        if simulator.particles.count == len(self.reference_positions_m) and np.array_equal(
            simulator.particles.positions_m, self.reference_positions_m
        ):
            return sp.csr_matrix((np.ones(len(self.targets)), (np.arange(len(self.targets)), self.targets)),
                                 shape=(len(self.targets), simulator.particles.count))
        return cell_average(self.reference_positions_m, self.reference_radius_m, self.targets, simulator)

    def run(self, setting, repeats):
        """Measure ``setting`` and keep it among this scenario's runs."""
        result = self._measure(setting, repeats)
        result.error_k = float(np.max(np.abs(result.samples_k - self.reference.samples_k)))
        self.runs.append(result)
        return result

    def run_of(self, setting):
        """The run of ``setting`` on the scenario's own physics (not a fidelity knob's)."""
        return next(run for run in self.runs if run.setting.family != "knob" and run.setting == setting)

    def run_interleaved(self, settings, repeats, on_measured=None):
        """Measure every setting ``repeats`` times, one repeat of all of them after the other,
        so that a load change on a shared machine falls on all settings alike.
        ``on_measured(setting)`` is called after each timed run (progress)."""
        results = []
        for setting in settings:
            results.append(self.run(setting, 1))
            if on_measured:
                on_measured(setting)
        for _ in range(repeats - 1):
            for result in results:
                _, wall, cpu, _ = simulate(self.scenario, result.setting, self.powers_w, self.reading)
                result.wall_s.append(wall)
                result.cpu_s.append(cpu)
                if on_measured:
                    on_measured(result.setting)
        return results

    def check_reference(self, step_s):
        """The reference's own error: its distance from the same scheme at ``step_s``."""
        check = self._measure(Setting("exponential", "exponential", step_s, note="reference check"), 1)
        return float(np.max(np.abs(check.samples_k - self.reference.samples_k)))

    def _measure(self, setting, repeats):
        walls, cpus = [], []
        for _ in range(repeats):
            samples, wall, cpu, simulator = simulate(self.scenario, setting, self.powers_w, self.reading)
            walls.append(wall)
            cpus.append(cpu)
        return Run(self.scenario.name, setting, simulator.particles.count, samples, self.scenario.interval_s * 1e3,
                   walls, cpus, simulator.contact_pairs)
