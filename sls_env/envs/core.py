"""The batched episode core shared by the single and the vector envs.

It runs what a task (:mod:`sls_env.tasks`) defines, for B episodes at once on one
shared bed: each member's draws, beam plan, targets, sensor, reward and cost. A single
env is this core with one member, so both give the same numbers by construction.
Nothing on the step path loops over members or particles in Python: the tracking of
peaks, sintering and damage at every integration substep, the reward, the cost and the
observation are compiled passes (:mod:`.tracking`).
"""

import itertools
import math
import numbers
import warnings

import numpy as np

from ..dem.fidelity import LEGACY_EULER, LEGACY_EULER_STEP_S, fidelity_preset
from ..dem.integrators import NON_FINITE_TEMPERATURE, SubsteppedEuler, equal_steps
from ..dem.simulator import Simulator
from ..dem.validation import require_in_range, require_positive
from ..tasks import randomization
from ..tasks.observation import (
    THETA_CENTER_C,
    THETA_HIGH,
    THETA_LOW,
    THETA_SCALE_K,
    Sensor,
    observation_bounds,
    observation_names,
)
from ..tasks.patches import absorption_field
from ..tasks.protocol import PREHEAT_RANGE_C
from ..tasks.reward import REWARD_TERMS, RewardWeights
from .schedule import BeamSchedule
from .tracking import (
    CENTER_TEMPERATURE_C,
    COUNTER_NAMES,
    DEGRADED_PARTICLES,
    DEGRADED_TARGETS,
    MASK_NAMES,
    MAX_TEMPERATURE_C,
    EpisodeBook,
    SINTERED_TARGETS,
    STAT_NAMES,
    WINDOW_SHARE,
    count_events,
    pack_settings,
    summarise_spread,
    track,
)

DEFAULT_FIDELITY = "fast"
"""The envs' temperature solve: one RKL2 super-step per control interval (or beam
substep), within 0.6 K of the reference over an episode (docs/accuracy.md)."""



MAX_EPISODE_STEPS = 1_000_000
"""The most control steps an episode may have: settings whose episodes would be longer
(a tiny ``control_dt``, a long ``episode_time``) are refused, and no episode runs past it."""

MAX_POWER_W = 10_000.0
"""The most ``max_power_w`` may be, W: the top of the hard-case grid on which every
fidelity preset is tested to stay finite and within its error bound of the reference
(1 W to 10 kW × control steps of 10 µs to 50 ms, tests/test_error_control.py), about
6000 times the paper's 1.7 W laser."""

MAX_SUBSTEPS_PER_STEP = 10_000
"""The most tracked integration substeps one control step may take (a long ``control_dt``
on a moving beam, or a tiny ``integration_step_s``): settings needing more are refused."""


def require_real(name, value, unit=""):
    """``value`` if it is a real number; strings, bools and complex numbers, which float()
    would quietly turn into one (or fail on later), are refused by name."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        suffix = f" in {unit}" if unit else ""
        raise ValueError(f"{name} must be a real number{suffix} (not a bool or a string), "
                         f"got {value!r} of type {type(value).__name__}")
    return value


def require_count(name, value, allow_none=False):
    """``value`` as an int if it is a whole positive number (``None`` too, if allowed)."""
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
            or not math.isfinite(value) or value != int(value) or value < 1:
        allowed = "a positive whole number or None" if allow_none else "a positive whole number"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def _check_weights(reward_weights):
    if isinstance(reward_weights, RewardWeights) or reward_weights is None:
        return
    try:
        items = dict(reward_weights).items()
    except (TypeError, ValueError):
        return  # RewardWeights.from_mapping names what a mapping should be
    for term, weight in items:
        require_real(f"reward weight {term}", weight)


def _check_randomize(randomize):
    if randomize is None:
        return
    try:
        items = dict(randomize).items()
    except (TypeError, ValueError):
        return  # merge_ranges names what a mapping should be
    for name, value in items:
        bounds = list(value) if isinstance(value, (tuple, list, np.ndarray)) else [value]
        if any(isinstance(bound, (bool, np.bool_)) or not isinstance(bound, numbers.Real) for bound in bounds):
            raise ValueError(f"randomize[{name!r}] must be a number or a (low, high) pair of real numbers (not bools "
                             f"or strings), got {value!r}")


class _ReadKeys(dict):
    """Parameters that note which of them a task reads."""

    def __init__(self, values):
        super().__init__(values)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)


_LONGEST_EPISODES = {}


def longest_episode(task, control_dt, ranges, episode_time=None):
    """The most control steps an episode drawn from ``ranges`` takes: the task's length
    at the corners of the ranges of the parameters it depends on (a length grows or
    shrinks steadily with each, so its extremes lie at corners); exact when the length
    depends on no draw.

    Which parameters count is found by asking the task: those it reads to work out a
    length, and of these the ones whose range, flipped from one end to the other with
    the rest all low or all high, changes it. Memoised per task, step and ranges, as a
    path's length takes milliseconds to work out."""
    key = (type(task), control_dt, episode_time, tuple(sorted(ranges.items())))
    if key in _LONGEST_EPISODES:
        return _LONGEST_EPISODES[key]
    names = task.parameter_names
    ends = {name: ranges[name] for name in names}

    def steps(params):
        return task.episode_steps(control_dt, params, episode_time)

    low = _ReadKeys({name: ends[name][0] for name in names})
    base = steps(low)
    varying = [name for name in sorted(low.read) if ends[name][0] != ends[name][1]]
    high = {name: ends[name][1] for name in names}
    bases = (dict(low), high)
    lengths = [base, steps(high)]
    relevant = []
    for name in varying:
        flipped = [steps({**params, name: ends[name][0] + ends[name][1] - params[name]}) for params in bases]
        lengths += flipped
        if flipped[0] != lengths[0] or flipped[1] != lengths[1]:
            relevant.append(name)
    for corner in itertools.product(*(ends[name] for name in relevant)):
        lengths.append(steps({**low, **dict(zip(relevant, corner))}))
    _LONGEST_EPISODES[key] = longest = max(lengths)
    return longest


class EpisodeBatch:
    """B episodes of one task on one shared bed."""

    def __init__(self, task, batch_size, max_power_w=None, control_dt=None, episode_time=None,
                 preheat_c=None, integration_step_s=None, reward_weights=None, max_episode_steps=None,
                 fidelity=DEFAULT_FIDELITY, difficulty=randomization.DEFAULT_DIFFICULTY, split="train",
                 randomize=None):
        self.task = task
        for name, value, unit in (("max_power_w", max_power_w, "W"), ("control_dt", control_dt, "s"),
                                  ("episode_time", episode_time, "s"), ("preheat_c", preheat_c, "°C"),
                                  ("integration_step_s", integration_step_s, "s")):
            if value is not None:
                require_real(name, value, unit)
        _check_weights(reward_weights)
        _check_randomize(randomize)
        self.max_power_w = require_positive("max_power_w", task.default_max_power_w if max_power_w is None else max_power_w, "W")
        if self.max_power_w > MAX_POWER_W:
            raise ValueError(f"max_power_w must be at most {MAX_POWER_W:g} W, got {max_power_w!r}")
        self.control_dt = require_positive("control_dt", task.default_control_dt_s if control_dt is None else control_dt, "s")
        self.episode_time = None if episode_time is None else require_positive("episode_time", episode_time, "s")
        self.preheat_c = require_in_range("preheat_c", task.default_preheat_c if preheat_c is None else preheat_c,
                                          *PREHEAT_RANGE_C, "°C")
        self.difficulty, self.split = randomization.check_preset(difficulty, split)
        self.ranges = randomization.merge_ranges(task.ranges(difficulty, split), randomize, task.parameter_names)
        highest_scale = self.ranges["absorption_scale"][1]
        if highest_scale > task.max_absorption_scale:
            raise ValueError(
                f"randomize absorption_scale reaches {highest_scale:g}, but on the {task.name} task it multiplies a "
                f"measured absorptance and may be at most {task.max_absorption_scale:.4g} (the absorbed light "
                f"cannot exceed the delivered)"
            )
        self.step_limit = require_count("max_episode_steps", max_episode_steps, allow_none=True)
        self.weights = RewardWeights.from_mapping(reward_weights or {})
        integrator = self._make_integrator(fidelity, integration_step_s)
        self.size = batch_size
        self._check_work()

        scene = task.build_scene(self.preheat_c)
        self.simulator = Simulator(scene, integrator=integrator, batch_size=batch_size)
        self.count = self.simulator.particles.count
        self.positions_m = self.simulator.particles.positions_m
        self._footprint = self.simulator.footprint
        self.beam_share = self.simulator.beam_share
        self.schedule = BeamSchedule.for_task(task, self._footprint, batch_size, self.beam_substeps,
                                              self.simulator.particles, self.beam_share)

        settings = pack_settings(
            window_low_c=task.sintering_window_c[0], window_high_c=task.sintering_window_c[1], preheat_c=self.preheat_c,
            max_power_w=self.max_power_w, theta_center_c=THETA_CENTER_C, theta_scale_k=THETA_SCALE_K,
            theta_low=THETA_LOW, theta_high=THETA_HIGH, sintered_weight=self.weights.sintered,
            degraded_weight=self.weights.degraded, energy_weight=self.weights.energy,
        )
        self.observation_low, self.observation_high = observation_bounds(task)
        width = len(observation_names(task))
        self._path_columns = slice(width - len(task.path_features), width)
        self._observation_exact = np.zeros((batch_size, width), dtype=np.float32)
        self._observation = self._observation_exact
        self._stats = np.zeros((batch_size, len(STAT_NAMES)))
        self._terms = np.zeros((batch_size, len(REWARD_TERMS)))
        self._reward = np.zeros(batch_size)
        self._cost = np.zeros(batch_size)
        self._hottest = np.zeros(batch_size)

        self.step_count = np.zeros(batch_size, dtype=np.int64)
        self.episode_steps = np.ones(batch_size, dtype=np.int64)
        self.terminal_end = np.zeros(batch_size, dtype=bool)
        self.power_w = np.zeros(batch_size)
        self.energy_j = np.zeros(batch_size)
        self.params = {name: np.zeros(batch_size) for name in task.parameter_names}
        self._members = np.arange(batch_size)
        # per-particle arrays are (N, B), the layout of the temperatures they track
        self._masks = np.zeros((len(MASK_NAMES), self.count, batch_size), dtype=bool)
        self.active, self.targets, self.reached, self.exceeded = self._masks  # views, written in place
        self.peak_k = np.zeros((self.count, batch_size))
        self.counters = np.zeros((len(COUNTER_NAMES), batch_size), dtype=np.int64)
        self._credited = np.zeros((2, batch_size), dtype=np.int64)
        self.target_count = np.zeros(batch_size, dtype=np.int64)
        self._watched_rows = np.empty(0, dtype=np.int64)
        self.sensor = Sensor(batch_size, width, self.observation_low, self.observation_high)
        self._book = EpisodeBook(
            masks=self._masks, settings=settings, counters=self.counters, credited=self._credited,
            target_count=self.target_count, episode_steps=self.episode_steps, step_count=self.step_count,
            hottest=self._hottest, observation=self._observation_exact, stats=self._stats, terms=self._terms,
            reward=self._reward, cost=self._cost)

    def _check_work(self):
        """Refuse, before anything is built, settings whose control steps or episodes
        would take more work than :data:`MAX_SUBSTEPS_PER_STEP` and
        :data:`MAX_EPISODE_STEPS` allow."""
        settings = f"control_dt={self.control_dt!r} s, integration_step_s={self.integration_step_s!r} s"
        try:
            self.beam_substeps = self.task.beam_substeps(self.control_dt, self.ranges)
            # every integration substep is tracked: a beam substep longer than the
            # integrator's step is cut into several
            per_beam = equal_steps(self.control_dt / self.beam_substeps, self.integration_step_s)[0]
        except OverflowError:
            per_beam = math.inf
        if not self.beam_substeps * per_beam <= MAX_SUBSTEPS_PER_STEP:
            raise ValueError(f"control_dt and integration_step_s ({settings}) would need "
                             f"{self.beam_substeps * per_beam:.3g} integration substeps per control step; "
                             f"at most {MAX_SUBSTEPS_PER_STEP} are allowed: shorten control_dt or lengthen "
                             f"integration_step_s")
        self._substeps_per_beam = int(per_beam)
        self.tracked_substeps = self.beam_substeps * self._substeps_per_beam
        self._substep_s = float(self.control_dt / self.tracked_substeps)
        try:
            longest = self.task.episode_steps(self.control_dt, {name: low for name, (low, _) in self.ranges.items()},
                                              self.episode_time)
        except OverflowError:
            longest = math.inf  # too many to count, whatever the limit: refused
        if longest > MAX_EPISODE_STEPS and (self.step_limit is None or self.step_limit > MAX_EPISODE_STEPS
                                            or math.isinf(longest)):
            length = "the task's own length" if self.episode_time is None else f"episode_time={self.episode_time!r} s"
            raise ValueError(
                f"control_dt={self.control_dt!r} s and {length} would make episodes of {longest:.3g} steps; at most "
                f"{MAX_EPISODE_STEPS} steps are allowed: lengthen control_dt or shorten episode_time")

    @property
    def longest_episode(self):
        """The most steps any episode of these settings can take: the longest the ranges
        allow (:func:`longest_episode`), cut at ``step_limit`` and at
        :data:`MAX_EPISODE_STEPS`. No episode runs longer."""
        cap = MAX_EPISODE_STEPS if self.step_limit is None else min(self.step_limit, MAX_EPISODE_STEPS)
        return min(longest_episode(self.task, self.control_dt, self.ranges, self.episode_time), cap)

    def _make_integrator(self, fidelity, integration_step_s):
        # a preset picks the integrator, and integration_step_s, if given, its step
        if fidelity is None:
            warnings.warn(f"fidelity=None is deprecated: name the envs' first solver fidelity={LEGACY_EULER!r}",
                          DeprecationWarning, stacklevel=2)
            fidelity = LEGACY_EULER
        self.fidelity = fidelity_preset(fidelity)  # None: the legacy Euler
        if integration_step_s is not None:
            integration_step_s = require_positive("integration_step_s", integration_step_s, "s")
        if self.fidelity is None:
            self.integration_step_s = LEGACY_EULER_STEP_S if integration_step_s is None else integration_step_s
            return SubsteppedEuler(max_step_s=self.integration_step_s)
        self.integration_step_s = self.fidelity.max_step_s if integration_step_s is None else integration_step_s
        return self.fidelity.make_integrator(self.integration_step_s)

    # ------------------------------------------------------------------ episode
    def reset(self, members, generators):
        """Start fresh episodes for the masked members, each drawing its initial state,
        its parameters and its sensor noise from its own generator, in that order."""
        mask = np.asarray(members, dtype=bool)
        chosen = np.flatnonzero(mask)
        start_k = np.zeros((self.size, self.count))
        rngs, plans = {}, {}
        longest = self.longest_episode
        for member in chosen:
            rng = rngs[member] = generators[member]
            params = self.task.draw_episode(self.ranges, rng, self.preheat_c, start_k[member])
            for name, value in params.items():
                self.params[name][member] = value
            natural = self.task.episode_steps(self.control_dt, params)
            steps = min(self.task.episode_steps(self.control_dt, params, self.episode_time), longest)
            plan = plans[member] = self.task.plan_episode(params, self.control_dt, self.beam_substeps, steps)
            # an episode cut short of the task's own end is truncated, whatever that end
            self.terminal_end[member] = plan.terminal and steps >= natural
            self.episode_steps[member] = steps
        self.beam_share.set_scale(self.params["power_gain"], self.params["absorption_scale"])
        self._set_conductivity(mask)
        self.schedule.start(plans, self._draw_absorption_fields(chosen, rngs))
        self.simulator.reset_temperatures(mask, start_k)
        self.step_count[mask] = 0
        self.power_w[mask] = 0.0
        self.energy_j[mask] = 0.0
        self._masks[:, :, mask] = False
        self.peak_k[:, mask] = start_k[mask].T
        self.counters[:, mask] = 0
        self._credited[:, mask] = 0
        for member in chosen:
            rows = self.schedule.targets(member)
            self.targets[rows, member] = True
            self.target_count[member] = len(rows)
        # one member's target rows are already unique and sorted
        self._watched_rows = (self.schedule.targets(0) if self.size == 1 else
                              np.unique(np.concatenate([self.schedule.targets(member) for member in range(self.size)])))
        self.schedule.mark_active(self.active, self.step_count)
        self._summarise(self.temperature_c.max(axis=1))
        for member in chosen:
            self.sensor.start(member, int(self.params["sensor_delay_steps"][member]),
                              float(self.params["sensor_noise_k"][member]), rngs[member],
                              self._observation_exact[member], int(self.episode_steps[member]))
        seen = self.sensor.first(self._observation_exact, mask)
        if seen is self._observation_exact:
            self._observation = seen
        else:
            if self._observation is self._observation_exact:
                self._observation = self._observation_exact.copy()
            self._observation[mask] = seen[mask]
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

    def step(self, power_w):
        """Advance every member by one control interval at its own commanded power;
        returns (reward, cost, terminated, truncated), each ``(B,)``."""
        self.power_w = power_w
        simulator = self.simulator
        low_c, high_c = self.task.sintering_window_c
        schedule, share = self.schedule, self.beam_share
        absorbed = share.absorbed_power_w(power_w)
        steps = np.minimum(self.step_count, schedule.laser_on.shape[1] - 1)
        share.open_step()
        lit_substeps = np.zeros(self.size)
        for beam in range(self.beam_substeps):
            on = schedule.laser_on[self._members, steps, beam]
            deposit = schedule.deposit(steps, beam, absorbed * on)  # held over the beam substep's pieces
            for _ in range(self._substeps_per_beam):
                simulator.advance_deposit(self._substep_s, deposit)
                lit_substeps += on
                if not track(simulator.temperatures_k_view(), self._masks, self.peak_k, low_c, high_c, self._hottest):
                    raise FloatingPointError(NON_FINITE_TEMPERATURE)
        self.energy_j += share.close_step(lit_substeps, power_w, self._substep_s)
        self.step_count += 1
        ended = self.step_count >= self.episode_steps
        terminated = ended & self.terminal_end
        truncated = ended & ~self.terminal_end
        if self.task.beam_moves:
            schedule.mark_active(self.active, self.step_count)
        self._summarise(self._hottest)
        self._observation = self.sensor.observe(self._observation_exact, self.step_count)
        return self._reward.copy(), self._cost.copy(), terminated, truncated

    # ------------------------------------------------------------------ observations
    @property
    def temperature_c(self):
        """Every member's particle temperatures, °C, ``(B, N)`` (a copy)."""
        return self.simulator.temperature_c.reshape(self.size, self.count)

    @property
    def absorption_fields(self):
        """Each member's absorbed-share multiplier of every particle, ``(B, N)`` (the
        beam share's, read-only), or None while every bed has been even."""
        return self.beam_share.fields

    def beam_centers(self):
        """Every member's beam centre now, ``(B, 2)`` m."""
        return self._observation_centers()

    def observation(self, member=None):
        """The observations of the last reset or step, ``(B, D)`` float32, or one member's
        ``(D,)`` (a copy)."""
        return self._observation.copy() if member is None else self._observation[member].copy()

    def reward_terms(self):
        """Each signed reward term of the last step, per member (views of one copy)."""
        terms = self._terms.copy()
        return {name: terms[:, column] for column, name in enumerate(REWARD_TERMS)}

    def info(self, terms):
        return {
            "time_s": self.step_count * self.control_dt,
            "laser_power_w": self.power_w.copy(),
            "center_temperature_c": self._stats[:, CENTER_TEMPERATURE_C].copy(),
            "max_temperature_c": self._stats[:, MAX_TEMPERATURE_C].copy(),
            "window_fraction": self._stats[:, WINDOW_SHARE].copy(),
            "cost": self._cost.copy(),
            "reward_terms": terms,
        }

    def member_info(self, member, with_terms=True):
        """:meth:`info` of one member with plain floats: what a single env returns."""
        stats = self._stats[member]
        return {
            "time_s": self.step_count[member].item() * self.control_dt,
            "laser_power_w": self.power_w[member].item(),
            "center_temperature_c": stats[CENTER_TEMPERATURE_C].item(),
            "max_temperature_c": stats[MAX_TEMPERATURE_C].item(),
            "window_fraction": stats[WINDOW_SHARE].item(),
            "cost": self._cost[member].item(),
            "reward_terms": dict(zip(REWARD_TERMS, self._terms[member].tolist())) if with_terms else {},
        }

    def member_params(self, member):
        """What ``member``'s episode drew, as plain numbers."""
        return {name: values[member].item() for name, values in self.params.items()}

    def episode_summary(self):
        """Share of targets sintered without degradation, particles degraded anywhere per
        target (the episode's summed cost), the energy the laser delivered, the energy
        the bed absorbed of it (its particles and the substrate below them) and the
        substrate's part of that, J."""
        targets = np.maximum(self.target_count, 1)
        clean = self.counters[SINTERED_TARGETS] - self.counters[DEGRADED_TARGETS]
        # the books open afresh with each episode, so their entries are this episode's
        ledger = self.simulator.ledger
        substrate = ledger.substrate_j.copy()
        return {
            "sintered_without_degradation": clean / targets,
            "degraded_fraction": self.counters[DEGRADED_PARTICLES] / targets,
            "energy_delivered_j": self.energy_j.copy(),
            "energy_absorbed_j": ledger.entries_j.get("laser", np.zeros(self.size)) + substrate,
            "energy_absorbed_substrate_j": substrate,
        }

    # ------------------------------------------------------------------ internals
    def _observation_centers(self):
        steps = np.minimum(self.step_count, self.schedule.observed_centers_m.shape[1] - 1)
        return self.schedule.observed_centers_m[self._members, steps]

    def _summarise(self, hottest):
        """Stats, reward, cost and exact observation of every member, in two compiled
        passes (``hottest``: each member's hottest particle now, °C)."""
        count_events(self._masks, self._watched_rows, self.counters)
        self._hottest[...] = hottest
        summarise_spread(self.simulator.temperatures_k_view(), *self._book, self._watched_rows, self.schedule.patch_particles_at(self.step_count),
                         self.power_w)
        if self.task.path_features:
            steps = np.minimum(self.step_count, self.schedule.features.shape[1] - 1)
            self._observation_exact[:, self._path_columns] = self.schedule.features[self._members, steps]
