"""The study's scenarios: an env task driven by a fixed power schedule, the laser intervals
it integrates and the target particles its error is read on."""

from dataclasses import dataclass

import numpy as np

from ..dem.integrators import equal_steps
from ..envs.schedule import BeamSchedule
from ..tasks.scan_track import SCAN_SPEED_M_S, ScanTrackTask
from ..tasks.static_spot import StaticSpotTask

CONTROL_DT_S = 1e-3
"""Control interval of every scenario, s: both envs' default."""

STATIC_POWER_W = 1.7
"""StaticSpot's constant power, W: the paper's (Table 1)."""

BANG_BANG_POWER_W = 2.0
BANG_BANG_HALF_PERIOD_STEPS = 3
"""Bang-bang schedule: 2 W (the env's full power) for 3 control steps, off for 3, ...: the
sharpest source switching an agent can produce."""

SCAN_LINE_POWER_W = 1.2
SCAN_MIN_POWER_SHARE = 0.25
"""ScanTrack schedule: 1.2 W at full speed, scaled with the beam speed (constant energy
per length, a common open-loop hatch strategy), never below a quarter of it at the corners."""


@dataclass(frozen=True)
class Scenario:
    """An env task driven by a fixed power schedule (W per control step)."""

    name: str
    env_id: str
    task: object
    powers_w: np.ndarray
    description: str

    @property
    def steps(self):
        return len(self.powers_w)

    def plan(self):
        """The env's beam plan of the fixed task, this scenario's steps long."""
        return self.task.nominal_plan(CONTROL_DT_S, self.steps)

    @property
    def substeps(self):
        """Beam substeps per control step: the beam holds each one's position for
        ``interval_s``."""
        return self.plan().laser_on.shape[1]

    @property
    def interval_s(self):
        """The length of one piecewise-constant laser interval, s."""
        return CONTROL_DT_S / self.substeps

    def interval_powers_w(self):
        """The power of every laser interval, step by step and substep by substep, W
        (0 where the plan holds the laser off)."""
        return (self.powers_w[:, None] * self.plan().laser_on).ravel()

    def schedule(self, footprint, particles):
        """The env's beam schedule of this scenario's plan on the bed of ``footprint`` and
        ``particles``: the deposit of every interval and the targets, as the env looks them up."""
        plan = self.plan()
        schedule = BeamSchedule.for_task(self.task, footprint, 1, plan.laser_on.shape[1], particles)
        schedule.start({0: plan}, {0: None})
        return schedule

    def base_scene(self):
        return self.task.build_scene(self.task.default_preheat_c)


def scenarios(episode_s=None):
    """The study's three scenarios; ``episode_s`` shortens every episode (quick runs, tests)."""
    static = StaticSpotTask()
    scan = ScanTrackTask()

    def steps(duration_s):
        duration_s = duration_s if episode_s is None else min(episode_s, duration_s)
        return equal_steps(duration_s, CONTROL_DT_S)[0]

    static_steps = steps(static.default_episode_time_s)
    bang = np.where((np.arange(static_steps) // BANG_BANG_HALF_PERIOD_STEPS) % 2 == 0, BANG_BANG_POWER_W, 0.0)
    path = scan.path(scan.nominal_parameters())
    scan_steps = steps(path.duration_s)
    middle = (np.arange(scan_steps) + 0.5) * CONTROL_DT_S
    delta = 1e-6  # s, a central difference well below the corners' 1 ms braking time
    speed = np.linalg.norm(path.centers_m(middle + delta) - path.centers_m(middle - delta), axis=1) / (2 * delta)
    scan_power = SCAN_LINE_POWER_W * np.clip(speed / SCAN_SPEED_M_S, SCAN_MIN_POWER_SHARE, 1.0)
    return [
        Scenario("StaticSpot 1.7 W", "sls_env/StaticSpot-v1", static, np.full(static_steps, STATIC_POWER_W),
                 f"StaticSpot-v1, constant {STATIC_POWER_W:g} W for {static_steps} ms"),
        Scenario("StaticSpot bang-bang", "sls_env/StaticSpot-v1", static, bang,
                 f"StaticSpot-v1, {BANG_BANG_POWER_W:g} W for {BANG_BANG_HALF_PERIOD_STEPS} ms, off for "
                 f"{BANG_BANG_HALF_PERIOD_STEPS} ms, repeated for {static_steps} ms"),
        Scenario("ScanTrack fixed schedule", "sls_env/ScanTrack-v1", scan, scan_power,
                 f"ScanTrack-v1, {SCAN_LINE_POWER_W:g} W × beam speed / {SCAN_SPEED_M_S:g} m/s (at least "
                 f"{SCAN_MIN_POWER_SHARE:g} of it) for {scan_steps} ms, "
                 f"{scan.beam_substeps(CONTROL_DT_S, scan.ranges())} beam substeps per step"),
    ]


def target_particles(scenario, simulator):
    """The env's targets: particles whose centres the lit beam came within its radius of."""
    return scenario.schedule(simulator.footprint, simulator.particles).targets(0)
