"""The batched episode core shared by the single and the vector envs.

It runs what a task (:mod:`sls_env.tasks`) defines, for B episodes at once on one
shared bed: each member's draws, beam plan, targets, sensor, reward and cost. A single
env is this core with one member, so both give the same numbers by construction.
Nothing on the step path loops over members or particles in Python: the tracking of
peaks, sintering and damage at every integration substep, the reward, the cost and the
observation are compiled passes (:mod:`.tracking`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..dem.decomposition import DECOMPOSED_CONVERSION, PA12_KINETICS
from ..dem.integrators import NON_FINITE_TEMPERATURE
from ..dem.multirate import multirate_step
from ..dem.simulator import Simulator
from ..dem.units import ZERO_CELSIUS_K, celsius_to_kelvin
from ..dem.validation import require_positive
from ..tasks.observation import (
    LAYOUT_COLUMN_NAMES,
    THETA_CENTER_C,
    THETA_HIGH,
    THETA_LOW,
    THETA_SCALE_K,
    Sensor,
    observation_layout,
)
from ..tasks.patches import absorption_field
from ..tasks.protocol import Task
from ..tasks.reward import REWARD_TERMS
from .moving_step import MovingStep
from .schedule import BeamSchedule
from .settings import EpisodeSettings
from .still_step import StillStep
from .tracking import (
    CENTER_ROW,
    CONSTANT_NAMES,
    COST_ROW,
    DEGRADED_PARTICLES,
    DEGRADED_TARGETS,
    DOSE,
    DOSE_FROM_K,
    DOSE_FROM_RATE,
    ENERGY_ROW,
    EPISODE_STEPS,
    FIRST_COLUMN,
    FIRST_COUNTER,
    FIRST_CREDITED,
    FIRST_LIT_ROW,
    FIRST_TERM_ROW,
    HOTTEST_ROW,
    MASK_NAMES,
    MAX_TEMPERATURE_ROW,
    OPEN_SEVERITY_ROW,
    PARTICLE_NAMES,
    PEAK,
    POWER_ROW,
    REWARD_ROW,
    SETTLE_FROM,
    SEVERITY,
    SEVERITY_ROW,
    SINTERED_TARGETS,
    STAT_COUNT,
    STEP_COUNT,
    STEP_SEVERITY_ROW,
    SWING_ROW,
    TARGET_COUNT,
    TERM_COUNT,
    TERMINAL_END,
    TERMINATED_ROW,
    TIME_ROW,
    TRUNCATED_ROW,
    WINDOW_ROW,
    decomposition_counts,
    dose_tracker,
    pack_settings,
    plan_lit,
    reset_books,
    summarise_books,
    track_and_close,
)

Floats = NDArray[np.float64]
Bools = NDArray[np.bool_]


class EpisodeBatch:
    """B episodes of one task on one shared bed, under one env's
    :class:`~sls_env.envs.settings.EpisodeSettings`."""

    def __init__(self, settings: EpisodeSettings, batch_size: int) -> None:
        self.settings = settings
        task = self.task = settings.task
        self.max_power_w, self.control_dt = settings.max_power_w, settings.control_dt
        self.ranges, self.weights = settings.ranges, settings.weights
        self.beam_substeps, self.tracked_substeps = settings.beam_substeps, settings.tracked_substeps
        self._substeps_per_beam, self._substep_s = settings.substeps_per_beam, settings.substep_s
        self.size = batch_size

        self.simulator = Simulator(task.build_scene(settings.preheat_c), integrator=settings.make_integrator(),
                                   batch_size=batch_size)
        self.beam_share = self.simulator.beam_share
        self.count = self.simulator.particles.count
        self.positions_m = self.simulator.particles.positions_m
        self.schedule = BeamSchedule.for_task(task, self.simulator.footprint, batch_size, self.beam_substeps,
                                              self.simulator.particles, self.beam_share)
        # the multirate preset's split of each control step (sls_env.dem.multirate)
        self._multirate = multirate_step(settings.fidelity, self.simulator, self.beam_share, task.beam_moves)

        layout = self.layout = observation_layout(task)
        self.observation_low, self.observation_high = layout.low.copy(), layout.high.copy()
        width = len(layout.names)
        self._observation_exact = np.zeros((batch_size, width), dtype=np.float32)
        self._observation = self._observation_exact
        # what a step hands back, one row per entry of REPORT_NAMES, then the next step's
        # lit shares; the stats, terms, reward, cost and energy are views of its rows
        self._report = np.zeros((FIRST_LIT_ROW + self.beam_substeps + 1, batch_size))
        self._stats = self._report[WINDOW_ROW:WINDOW_ROW + STAT_COUNT].T
        self._terms = self._report[FIRST_TERM_ROW:FIRST_TERM_ROW + TERM_COUNT].T
        self._reward, self._cost, self._hottest, self.energy_j = (
            self._report[row] for row in (REWARD_ROW, COST_ROW, HOTTEST_ROW, ENERGY_ROW))
        self._lit = self._report[FIRST_LIT_ROW:]
        # the episodes' clocks, targets, counts and ends and the next step's beam columns,
        # one int64 array for the compiled step; the attributes are views of its rows
        self._state = np.zeros((FIRST_COLUMN + self.beam_substeps, batch_size), dtype=np.int64)
        self.step_count, self.episode_steps, self.target_count = (
            self._state[row] for row in (STEP_COUNT, EPISODE_STEPS, TARGET_COUNT))
        self.counters = self._state[FIRST_COUNTER:FIRST_CREDITED]
        self._credited = self._state[FIRST_CREDITED:TERMINAL_END]
        self._columns = self._state[FIRST_COLUMN:]
        self.episode_steps[...] = 1
        self.power_w = np.zeros(batch_size)
        self.params = {name: np.zeros(batch_size) for name in task.parameter_names}
        self._members = np.arange(batch_size)
        # per-particle arrays are (N, B), the layout of the temperatures they track
        self._masks = np.zeros((len(MASK_NAMES), self.count, batch_size), dtype=bool)
        self.active, self.targets, self.reached, self.exceeded = self._masks  # views, written in place
        # each particle's peak, its decomposition dose ∫k dt, its temperature and rate at
        # the last substep's end (a negative rate: not computed) and its degree-seconds
        # above the window, views of one array
        self._particles = np.zeros((len(PARTICLE_NAMES), self.count, batch_size))
        self.peak_k, self.dose, self._dose_from_k, self._dose_from_rate, self.severity_k_s = (
            self._particles[row] for row in (PEAK, DOSE, DOSE_FROM_K, DOSE_FROM_RATE, SEVERITY))
        self._dose_from_rate[...] = -1.0
        self.kinetics = PA12_KINETICS
        self._dose_gate_k = self.kinetics.gate_k(self.longest_episode * self.control_dt)
        low_c, high_c = task.sintering_window_c
        if self._multirate is not None:  # the far particles' dose and severity, over their one step
            self._multirate.book_dose(self.dose, self._dose_gate_k, self.kinetics.log_prefactor,
                                      self.kinetics.activation_k)
            self._multirate.book_severity(self.severity_k_s, celsius_to_kelvin(high_c),
                                          self._report[OPEN_SEVERITY_ROW])
        constants = dict(window_low_c=low_c, window_high_c=high_c, gate_k=self._dose_gate_k,
                         log_prefactor=self.kinetics.log_prefactor, activation_k=self.kinetics.activation_k,
                         substep_s=self._substep_s, control_dt=self.control_dt,
                         path_start=layout.path_start, substeps_per_beam=self._substeps_per_beam,
                         **{f"{name}_column": column
                            for name, column in zip(LAYOUT_COLUMN_NAMES, layout.columns, strict=True)})
        self._constants = np.array([float(constants[name]) for name in CONSTANT_NAMES])
        self._settings = self._packed_settings()
        self._watched_rows = np.empty(0, dtype=np.int64)
        self.sensor = Sensor(batch_size, width, self.observation_low, self.observation_high, layout.channels)
        self._still_step = (StillStep(self, self._substep_s) if self._multirate is None and StillStep.fits(
            self.simulator, self.schedule.beam_moves, self.tracked_substeps) else None)
        self._moving_step = (MovingStep(self, self._substep_s, self._substeps_per_beam)
                             if self._multirate is None and MovingStep.fits(self.simulator, self.schedule.beam_moves)
                             else None)

    @classmethod
    def for_task(cls, task: Task, batch_size: int, **keywords: Any) -> EpisodeBatch:
        """A batch of ``task`` under the env keywords ``keywords``
        (:meth:`~sls_env.envs.settings.EpisodeSettings.from_keywords`)."""
        return cls(EpisodeSettings.from_keywords(task, **keywords), batch_size)

    def _packed_settings(self):
        """The window, power and reward weights as the compiled summary reads them."""
        task, weights = self.task, self.weights
        return pack_settings(
            window_low_c=task.sintering_window_c[0], window_high_c=task.sintering_window_c[1],
            preheat_c=self.settings.preheat_c, max_power_w=self.max_power_w, theta_center_c=THETA_CENTER_C,
            theta_scale_k=THETA_SCALE_K, theta_low=THETA_LOW, theta_high=THETA_HIGH,
            sintered_weight=weights.sintered, degraded_weight=weights.degraded, energy_weight=weights.energy,
            severity_weight=weights.severity,
            # the severity term divides by it: 0 would make a NaN of a weight-0 reward
            severity_scale_k_s=require_positive(f"{task.name} severity_scale_k_s", task.severity_scale_k_s, "K·s"),
            settle_sintering=task.settles_sintering,
        )

    @property
    def longest_episode(self) -> int:
        """The most steps any episode of these settings can take
        (:attr:`~sls_env.envs.settings.EpisodeSettings.longest_episode`)."""
        # the settings are frozen, and their lookup builds a key of the task's and the
        # ranges' items, which would cost every reset tens of microseconds
        longest = self.__dict__.get("_longest_episode")
        if longest is None:
            longest = self._longest_episode = self.settings.longest_episode
        return longest

    # ------------------------------------------------------------------ episode
    def reset(self, members: Bools, generators: Sequence[np.random.Generator]) -> NDArray[np.float32]:
        """Start fresh episodes for the masked members, each drawing its initial state,
        its parameters and its sensor noise from its own generator, in that order."""
        mask = np.asarray(members, dtype=bool)
        chosen = np.flatnonzero(mask)
        start_k = np.zeros((self.size, self.count))
        rngs, plans = {}, {}
        longest = self.longest_episode
        for member in chosen:
            rng = rngs[member] = generators[member]
            params = self.task.draw_episode(self.ranges, rng, self.settings.preheat_c, start_k[member])
            for name, value in params.items():
                self.params[name][member] = value
            natural = self.task.episode_steps(self.control_dt, params)
            steps = min(self.task.episode_steps(self.control_dt, params, self.settings.episode_time), longest)
            plan = plans[member] = self.task.plan_episode(params, self.control_dt, self.beam_substeps, steps)
            # an episode cut short of the task's own end is truncated, whatever that end
            self._state[TERMINAL_END, member] = terminal = plan.terminal and steps >= natural
            # an episode that runs to the task's own end may end once its bed has settled
            self._state[SETTLE_FROM, member] = self.task.settle_from_step(self.control_dt, params) if terminal else 0
            self.episode_steps[member] = steps
        self.beam_share.set_scale(self.params["power_gain"], self.params["absorption_scale"])
        self._set_conductivity(mask)
        self.schedule.start(plans, self._draw_absorption_fields(chosen, rngs))
        self.simulator.reset_temperatures(mask, start_k)
        reset_books(mask, start_k, self._masks, self._particles, self._state, self.power_w, self._report)
        for member in chosen:
            rows = self.schedule.targets(member)
            self.targets[rows, member] = True
            self.target_count[member] = len(rows)
        # one member's target rows are already unique and sorted; the members' together are
        # the rows of the target mask that any member marks (each member's column holds its
        # schedule's targets since its reset), sorted as np.unique would give them
        # a writable copy of the single member's (read-only, cached) rows: a read-only array
        # is another type to numba, and every kernel taking it compiled twice, once for a
        # single env and once for a batch
        self._watched_rows = (self.schedule.targets(0).copy() if self.size == 1 else
                              np.flatnonzero(self.targets.any(axis=1)))
        self.schedule.mark_active(self.active, self.step_count)
        # the hottest in K, then in °C: the subtraction is monotonic, so this is the hottest
        # of the temperatures in °C to the bit, without converting the whole bed
        self._summarise(self.simulator.temperatures_k_view().max(axis=0) - ZERO_CELSIUS_K)
        channels = self.sensor.channels
        for member in chosen:
            self.sensor.start(member, [int(self.params[channel.delay_parameter][member]) for channel in channels],
                              [float(self.params[channel.noise_parameter][member]) for channel in channels],
                              rngs[member], self._observation_exact[member], int(self.episode_steps[member]))
        seen = self.sensor.first(self._observation_exact, mask)
        if seen is self._observation_exact:
            self._observation = seen
        else:
            if self._observation is self._observation_exact:
                self._observation = self._observation_exact.copy()
            self._observation[mask] = seen[mask]
        if self._still_step is not None:  # the reset made the deposit, scales and patch anew
            self._still_step.prepare()
        return self.observation()

    def _set_conductivity(self, mask):
        scale = self.params["conductivity_scale"]
        if np.all(scale == 1.0) and np.all(self.simulator.conductivity_scale == 1.0):
            return  # an even conductivity stays on the simulator's unscaled fast path
        self.simulator.set_conductivity_scale(scale[mask], members=mask)

    def _draw_absorption_fields(self, chosen, rngs):
        """Each reset member's uneven bed, drawn after its parameters (none drawn while
        every member's bed is even), for the beam share to take."""
        patchiness = self.params["absorption_patchiness"]
        if not patchiness.any() and self.beam_share.fields is None:
            return dict.fromkeys(chosen)
        xy_m = self.positions_m[:, :2]
        return {member: absorption_field(xy_m, float(patchiness[member]), rngs[member], np.empty(self.count))
                for member in chosen}

    def step(self, power_w: Floats) -> tuple[Floats, Floats, Bools, Bools]:
        """Advance every member by one control interval at its own commanded power;
        returns (reward, cost, terminated, truncated), each ``(B,)``."""
        self.advance(power_w)
        report = self._report
        return (report[REWARD_ROW].copy(), report[COST_ROW].copy(), report[TERMINATED_ROW] > 0.0,
                report[TRUNCATED_ROW] > 0.0)

    def advance(self, power_w: Floats) -> None:
        """:meth:`step` without building what it returns: the step's numbers are left in
        the report (:meth:`member_report`), which a single env reads at once."""
        self.power_w = power_w
        still = self._still_step
        if still is not None and still.advance(power_w):
            self._observation = self.sensor.observe(self._observation_exact, self.step_count)
            return
        simulator, schedule, share = self.simulator, self.schedule, self.beam_share
        masks, particles, constants, report = self._masks, self._particles, self._constants, self._report
        substep_s, per_beam, lit = self._substep_s, self._substeps_per_beam, self._lit
        moves = schedule.beam_moves
        absorbed = share.open_step(power_w)
        multirate = self._multirate
        if self._moving_step is not None:
            temperature_k = self._moving_step.advance(self._columns, lit, absorbed)
        else:
            last_beam, last_piece = self.beam_substeps - 1, per_beam - 1
            advance = simulator.advance_deposit
            if multirate is not None:  # the substeps advance the beam's neighbourhood alone
                multirate.open_step(self._columns)
                advance = multirate.substep
            track_dose = dose_tracker(masks.shape[2])  # masks: (4, N, B)
            for beam in range(self.beam_substeps):
                # held over the beam substep's pieces; a still beam has one deposit
                deposit = share.deposit(self._columns[beam] if moves else None, absorbed * lit[beam])
                for piece in range(per_beam):
                    advance(substep_s, deposit)
                    temperature_k = simulator.temperatures_k_view()
                    if beam == last_beam and piece == last_piece:
                        break  # tracked with the close of the step below
                    if not track_dose(temperature_k, masks, particles, report, constants):
                        raise FloatingPointError(NON_FINITE_TEMPERATURE)
        if multirate is not None:
            # the far field over the step (its dose completed there): the close below
            # tracks the whole bed at the step's end, the far particles' peaks with it
            multirate.close_step()
            temperature_k = simulator.temperatures_k_view()
        delivered_j = share.close_step(lit[-1], power_w, substep_s)
        if moves:
            after = self.step_count + 1
            schedule.mark_active(self.active, after)
            patch = schedule.patch_particles_at(after)
        else:
            patch = schedule.patch_particles_at(self.step_count)
        if not track_and_close(temperature_k, masks, particles, self._watched_rows, patch, power_w, self._settings,
                               self._state, self._observation_exact, self._report, schedule.features,
                               schedule.lit_share, delivered_j, constants, schedule.coax_rows,
                               schedule.coax_particle, schedule.coax_weight):
            raise FloatingPointError(NON_FINITE_TEMPERATURE)
        self._observation = self.sensor.observe(self._observation_exact, self.step_count)

    @property
    def fuses_substeps(self) -> bool:
        """Whether a step runs its substeps as one compiled call
        (:class:`~sls_env.envs.moving_step.MovingStep`)."""
        return self._moving_step is not None

    @property
    def splits_multirate(self) -> bool:
        """Whether a step splits the bed under the multirate preset
        (:class:`~sls_env.dem.multirate.MultirateStep`)."""
        return self._multirate is not None

    def unfuse_substeps(self) -> None:
        """From here on, run a step's substeps as separate compiled calls from Python: the
        same numbers, to the bit, at the cost of the Python between the calls; what a
        profiler needs to tell the parts of a step apart (``sls-study profile``)."""
        self._moving_step = None

    def tracking_arguments(self) -> tuple:
        """What :func:`~sls_env.envs.tracking.track_dose` takes of this batch after the
        temperatures: ``(masks, particles, report, constants)``."""
        return self._masks, self._particles, self._report, self._constants

    def close_arguments(self, patch: NDArray[np.int64]) -> tuple:
        """What :func:`~sls_env.envs.tracking.track_and_close` takes of this batch,
        less the step's powers and delivered energy, in its order: the camera patch's
        particles ``patch`` are the schedule's for the step."""
        schedule = self.schedule
        return (self._masks, self._particles, self._watched_rows, patch, self._settings, self._state,
                self._observation_exact, self._report, schedule.features, schedule.lit_share, self._constants,
                schedule.coax_rows, schedule.coax_particle, schedule.coax_weight)

    @property
    def terminal_end(self) -> Bools:
        """Whether each member's episode ends in a terminal state (else it is truncated),
        ``(B,)`` (a copy)."""
        return self._state[TERMINAL_END] != 0

    # ------------------------------------------------------------------ observations
    @property
    def temperature_c(self) -> Floats:
        """Every member's particle temperatures, °C, ``(B, N)`` (a copy)."""
        return self.simulator.temperature_c.reshape(self.size, self.count)

    @property
    def absorption_fields(self) -> Floats | None:
        """Each member's absorbed-share multiplier of every particle, ``(B, N)`` (the
        beam share's, read-only), or None while every bed has been even."""
        return self.beam_share.fields

    def beam_centers(self) -> Floats:
        """Every member's beam centre now, ``(B, 2)`` m."""
        return self._observation_centers()

    def observation(self, member: int | None = None) -> NDArray[np.float32]:
        """The observations of the last reset or step, ``(B, D)`` float32, or one member's
        ``(D,)`` (a copy)."""
        return self._observation.copy() if member is None else self._observation[member].copy()

    def reward_terms(self) -> dict[str, Floats]:
        """Each signed reward term of the last step, per member (views of one copy)."""
        terms = self._terms.copy()
        return {name: terms[:, column] for column, name in enumerate(REWARD_TERMS)}

    def info(self, terms: dict[str, Floats]) -> dict[str, Any]:
        report = self._report[:STEP_SEVERITY_ROW + 1].copy()  # one copy; the entries are views of its rows
        return {
            "time_s": report[TIME_ROW],
            "laser_power_w": report[POWER_ROW],
            "center_temperature_c": report[CENTER_ROW],
            "max_temperature_c": report[MAX_TEMPERATURE_ROW],
            "window_fraction": report[WINDOW_ROW],
            "cost": report[COST_ROW],
            "step_severity_k_s": report[STEP_SEVERITY_ROW],
            "reward_terms": terms,
        }

    def member_report(self, member: int) -> list[float]:
        """``member``'s row of the last reset's or step's report, plain floats in the order
        of :data:`~sls_env.envs.tracking.REPORT_NAMES`."""
        return self._report[:, member].tolist()

    def member_info(self, member: int, with_terms: bool = True) -> dict[str, Any]:
        """:meth:`info` of one member with plain floats: what a single env returns."""
        return report_info(self.member_report(member), with_terms)

    def member_params(self, member: int) -> dict[str, float]:
        """What ``member``'s episode drew, as plain numbers."""
        return {name: values[member].item() for name, values in self.params.items()}

    def episode_summary(self) -> dict[str, Floats]:
        """Share of targets sintered without degradation, particles degraded anywhere in
        the bed per target particle (the episode's summed cost; above 1 where more
        particles burn than there are targets), the energy the laser delivered, the
        energy the bed absorbed of it (its particles and the substrate below them) and
        the substrate's part of that, J; how badly and how smoothly
        (:meth:`severity_summary`). ``degraded_fraction`` is the deprecated name of
        ``degraded_per_target``, kept with the same value for one version: in the
        summary of a task whose ``deprecated_damage_key`` is true (every first version's)."""
        targets = np.maximum(self.target_count, 1)
        clean = self.counters[SINTERED_TARGETS] - self.counters[DEGRADED_TARGETS]
        degraded_per_target = self.counters[DEGRADED_PARTICLES] / targets
        # the books open afresh with each episode, so their entries are this episode's
        ledger = self.simulator.ledger
        substrate = ledger.substrate_j.copy()
        deprecated = {"degraded_fraction": degraded_per_target.copy()} if self.task.deprecated_damage_key else {}
        return {
            "sintered_without_degradation": clean / targets,
            "degraded_per_target": degraded_per_target,
            **deprecated,
            "energy_delivered_j": self.energy_j.copy(),
            "energy_absorbed_j": ledger.entries_j.get("laser", np.zeros(self.size)) + substrate,
            "energy_absorbed_substrate_j": substrate,
            **self.decomposition_summary(),
            **self.severity_summary(),
        }

    def severity_summary(self) -> dict[str, Floats]:
        """How badly and how smoothly, per member: the bed's degree-seconds above the
        window's upper edge T_high over the episode, ∫ max(T − T_high, 0) dt summed over
        its particles (``severity_k_s``, K·s, every integration substep;
        :mod:`sls_env.dem.severity`), the largest excess of any particle's peak over
        T_high (``peak_excess_k``, K; 0 where none passed it), and the mean |ΔP| between
        consecutive control steps' commanded powers (``power_swing_w``, W; 0 for a
        one-step episode)."""
        high_k = celsius_to_kelvin(self.task.sintering_window_c[1])
        report = self._report
        pairs = np.maximum(self.step_count - 1, 1)
        return {
            "severity_k_s": report[SEVERITY_ROW].copy(),
            "peak_excess_k": np.maximum(self.peak_k.max(axis=0) - high_k, 0.0),
            "power_swing_w": report[SWING_ROW] / pairs,
        }

    @property
    def conversion(self) -> Floats:
        """Every particle's decomposition conversion α this episode, ``(B, N)`` in [0, 1]
        (:mod:`sls_env.dem.decomposition`; a copy)."""
        return self.kinetics.conversion(self.dose.T)

    def decomposition_summary(self) -> dict[str, Floats]:
        """Damage by PA12's decomposition kinetics, per member: particles anywhere in the
        bed whose conversion passed :data:`~sls_env.dem.decomposition.DECOMPOSED_CONVERSION`
        per target particle (``decomposed_per_target``, the kinetic counterpart of
        ``degraded_per_target``), the share of the targets that did
        (``decomposed_target_share``), and the largest conversion among the targets
        (``max_target_conversion``; 0 without targets) and anywhere
        (``max_conversion``)."""
        conversion = self.kinetics.conversion(self.dose)  # (N, B)
        per_target, target_share, top_target, top = decomposition_counts(conversion, self.targets,
                                                                         DECOMPOSED_CONVERSION, self.target_count)
        return {
            "decomposed_per_target": per_target,
            "decomposed_target_share": target_share,
            "max_target_conversion": top_target,
            "max_conversion": top,
        }

    # ------------------------------------------------------------------ internals
    def _observation_centers(self):
        steps = np.minimum(self.step_count, self.schedule.observed_centers_m.shape[1] - 1)
        return self.schedule.observed_centers_m[self._members, steps]

    def _summarise(self, hottest):
        """Stats, reward, cost and exact observation of every member after a reset, in one
        compiled pass (``hottest``: each member's hottest particle now, °C), and the lit
        shares of their next step."""
        self._hottest[...] = hottest
        schedule = self.schedule
        summarise_books(self.simulator.temperatures_k_view(), self._masks, self._watched_rows,
                        schedule.patch_particles_at(self.step_count), self.power_w, self._settings, self._state,
                        self._observation_exact, self._report, schedule.features, self._constants,
                        schedule.coax_rows, schedule.coax_particle, schedule.coax_weight)
        plan_lit(self._state, self._report, schedule.lit_share, self._constants)


_TERM_ROWS = tuple(zip(REWARD_TERMS, range(FIRST_TERM_ROW, FIRST_TERM_ROW + TERM_COUNT), strict=True))
"""Each reward term's name and its row of the report."""


def report_info(values: list[float], with_terms: bool = True) -> dict[str, Any]:
    """A single env's info from its row of the report (:meth:`EpisodeBatch.member_report`):
    a fresh dict of plain floats."""
    return {
        "time_s": values[TIME_ROW],
        "laser_power_w": values[POWER_ROW],
        "center_temperature_c": values[CENTER_ROW],
        "max_temperature_c": values[MAX_TEMPERATURE_ROW],
        "window_fraction": values[WINDOW_ROW],
        "cost": values[COST_ROW],
        "step_severity_k_s": values[STEP_SEVERITY_ROW],
        "reward_terms": {name: values[row] for name, row in _TERM_ROWS} if with_terms else {},
    }
