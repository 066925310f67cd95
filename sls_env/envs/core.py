"""The batched episode logic shared by the single and the vector envs.

A single env is this core with one member, so both give the same numbers by
construction. Every per-member quantity is an array over the batch; nothing on the
step path loops over members or particles in Python: the window tracking, the target
summary, the reward and the observation are compiled passes (:mod:`.tracking`).
"""

import math

import numpy as np

from ..dem.fidelity import fidelity_preset
from ..dem.integrators import NON_FINITE_TEMPERATURE, SubsteppedEuler
from ..dem.memo import ArrayMemo
from ..dem.simulator import Simulator
from ..dem.units import celsius_to_kelvin
from ..dem.validation import require_in_range, require_positive
from ..tasks.reward import SINTERING_WINDOW_C, RewardWeights
from .tracking import MASK_NAMES, REWARD_TERMS, STAT_NAMES, close_step, summarise, track_window

PATCH_SIZE = 7
"""The thermal-camera patch is PATCH_SIZE × PATCH_SIZE samples around the beam."""

PATCH_HALF_WIDTH_BEAMS = 1.5
"""The patch spans ±1.5 beam radii around the beam centre."""

THETA_CENTER_C, THETA_SCALE_K = 240.0, 60.0
"""Observed temperatures are θ = (T − 240 °C) / 60 K, so the window 180–300 °C is θ ∈ [−1, 1]."""

THETA_LOW, THETA_HIGH = -2.0, 6.0
"""θ is clipped to [−2, 6], i.e. 120–600 °C."""

PREHEAT_RANGE_C = (20.0, 179.0)
"""Allowed preheat temperatures, °C: up to just below the sintering temperature."""

PREHEAT_JITTER_K = 2.0
"""Each episode's bed starts at preheat + U(−2, 2) K, plus N(0, 0.5 K) per particle."""

PARTICLE_NOISE_K = 0.5

DEFAULT_FIDELITY = "fast"
"""The envs' temperature solve: one RKL2 super-step per control interval (or beam
substep), within 0.6 K of the reference over an episode (docs/accuracy.md)."""

DEFAULT_INTEGRATION_STEP_S = 2.5e-4
"""With ``fidelity=None``, the longest substep of the substepped forward Euler the envs
used before the presets existed, s (0.7–1.4 K from the reference over an episode)."""


def observation_bounds(task):
    patch = PATCH_SIZE * PATCH_SIZE
    low = [THETA_LOW] * patch + [0.0, 0.0, -1.0, 0.0, THETA_LOW]
    high = [THETA_HIGH] * patch + [1.0, 1.0, 1.0, 1.0, THETA_HIGH]
    for name in task.path_feature_names:
        low.append(-1.0 if name == "direction_x" else 0.0)
        high.append(1.0)
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def observation_names(task):
    patch = [f"patch_theta[{row},{col}]" for row in range(PATCH_SIZE) for col in range(PATCH_SIZE)]
    return patch + ["power_share", "time_left_share", "window_share", "unsintered_share", "max_target_theta"] + list(task.path_feature_names)


def theta(temperature_c):
    return np.clip((temperature_c - THETA_CENTER_C) / THETA_SCALE_K, THETA_LOW, THETA_HIGH)


class EpisodeBatch:
    """B episodes of one task on one shared bed."""

    def __init__(self, task, batch_size, max_power_w=None, control_dt=None, episode_time=None,
                 preheat_c=170.0, integration_step_s=None, reward_weights=None,
                 max_episode_steps=None, fidelity=DEFAULT_FIDELITY):
        self.task = task
        self.max_power_w = require_positive("max_power_w", task.default_max_power_w if max_power_w is None else max_power_w, "W")
        self.control_dt = require_positive("control_dt", task.default_control_dt_s if control_dt is None else control_dt, "s")
        self.episode_time = require_positive("episode_time", task.default_episode_time_s if episode_time is None else episode_time, "s")
        self.preheat_c = require_in_range("preheat_c", preheat_c, *PREHEAT_RANGE_C, "°C")
        # a preset picks the integrator, and integration_step_s, if given, its step;
        # fidelity None is the envs' first solver (substepped Euler), kept for old results
        self.fidelity = None if fidelity is None else fidelity_preset(fidelity)
        if integration_step_s is not None:
            integration_step_s = require_positive("integration_step_s", integration_step_s, "s")
        if self.fidelity is None:
            self.integration_step_s = DEFAULT_INTEGRATION_STEP_S if integration_step_s is None else integration_step_s
            integrator = SubsteppedEuler(max_step_s=self.integration_step_s)
        else:
            self.integration_step_s = self.fidelity.max_step_s if integration_step_s is None else integration_step_s
            integrator = self.fidelity.make_integrator(self.integration_step_s)
        if reward_weights is not None and not isinstance(reward_weights, RewardWeights):
            reward_weights = RewardWeights.from_mapping(reward_weights)
        self.weights = reward_weights or RewardWeights()
        if max_episode_steps is not None and (int(max_episode_steps) != max_episode_steps or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
        self.steps_per_episode = int(max_episode_steps) if max_episode_steps else max(1, math.ceil(self.episode_time / self.control_dt - 1e-9))
        self.size = batch_size

        scene = task.build_scene(self.preheat_c)
        self.simulator = Simulator(scene, integrator=integrator, batch_size=batch_size)
        self.count = self.simulator.particles.count
        self.positions_m = self.simulator.particles.positions_m
        footprint = self.simulator.footprint
        span = PATCH_HALF_WIDTH_BEAMS * task.beam_radius_m
        grid = np.linspace(-span, span, PATCH_SIZE)
        # row 0 is the far side in y, as a camera image would show it
        self._patch_offsets = np.stack(np.meshgrid(grid, grid[::-1], indexing="xy"), axis=-1).reshape(-1, 2)
        self._footprint = footprint
        self.substeps = task.beam_substeps(self.control_dt)
        self._substep_s = float(self.control_dt / self.substeps)
        self._trusted_advance = not self.simulator.moves and self.simulator.footprint is not None
        # lookups per set of beam positions, kept: a beam on a fixed path repeats them
        self._patches = ArrayMemo()
        self._within = ArrayMemo()
        self._targets_key = None

        self._every_member = np.ones(batch_size, dtype=bool)
        self._static_patch = None if task.beam_moves else self._patch_particles(
            np.ascontiguousarray(task.beam_center_m(np.zeros(batch_size))))
        self._settings = np.array([SINTERING_WINDOW_C[0], SINTERING_WINDOW_C[1], self.preheat_c, self.max_power_w,
                                   self.control_dt, self.steps_per_episode, THETA_CENTER_C, THETA_SCALE_K,
                                   THETA_LOW, THETA_HIGH], dtype=float)
        self._weights = np.array([getattr(self.weights, name) for name in REWARD_TERMS])
        width = len(observation_names(task))
        self._path_columns = slice(width - len(task.path_feature_names), width)
        self._observation_full = np.zeros((batch_size, width), dtype=np.float32)
        self._stats = np.zeros((batch_size, len(STAT_NAMES)))
        self._terms = np.zeros((batch_size, len(REWARD_TERMS)))
        self._reward_full = np.zeros(batch_size)

        self.step_count = np.zeros(batch_size, dtype=np.int64)
        self.power_w = np.zeros(batch_size)
        self.energy_j = np.zeros(batch_size)
        # per-particle masks are (N, B), the layout of the temperatures they track
        self._masks = np.zeros((len(MASK_NAMES), self.count, batch_size), dtype=bool)
        self.active, self.targets, self.reached, self.exceeded = self._masks  # views, written in place
        self._watched = np.zeros(self.count, dtype=bool)  # any member's active or target particles
        self._watched_rows = np.empty(0, dtype=np.int64)

    # ------------------------------------------------------------------ episode
    def reset(self, members, generators):
        """Start fresh episodes for the masked members, each drawing from its own generator."""
        mask = np.asarray(members, dtype=bool)
        every = bool(mask.all())
        chosen = np.flatnonzero(mask)
        preheat_k = celsius_to_kelvin(self.preheat_c)
        start_k = np.full((self.size, self.count), preheat_k)
        for member in chosen:
            rng = generators[member]
            offset = rng.uniform(-PREHEAT_JITTER_K, PREHEAT_JITTER_K)
            noise = start_k[member]
            rng.standard_normal(out=noise)  # the draws of rng.normal(0, σ), written in place
            noise *= PARTICLE_NOISE_K
            np.maximum(noise, -3 * PARTICLE_NOISE_K, out=noise)  # clipped to ±3σ (np.clip's wrapper costs more)
            np.minimum(noise, 3 * PARTICLE_NOISE_K, out=noise)
            noise += preheat_k + offset
        self.simulator.reset_temperatures(mask, start_k)
        self.step_count[mask] = 0
        self.power_w[mask] = 0.0
        self.energy_j[mask] = 0.0
        if every:  # the common case (all episodes end together): whole-array writes
            self._masks[1:] = False
            self._watched[:] = False
        else:
            self.reached[:, mask] = False
            self.exceeded[:, mask] = False
            self.targets[:, mask] = False
        self._targets_key = None  # the reset members' targets were just cleared
        centers = self.task.beam_center_m(np.zeros(self.size))
        self._mark_targets(centers, self._every_member if every else mask)
        self._summarise()
        return self.observation()

    def step(self, power_w):
        """Advance every member by one control interval at its own power."""
        self.power_w = power_w
        simulator = self.simulator
        low_c, high_c = SINTERING_WINDOW_C
        # the shell has checked the power; close_step checks the temperatures
        advance = simulator.advance_checked_power if self._trusted_advance else simulator.advance
        start = self.step_count * self.control_dt if self.task.beam_moves else None
        for k in range(self.substeps):
            if self.task.beam_moves:
                centers = self.task.beam_center_m(start + (k + 0.5) * self._substep_s)
                advance(self._substep_s, power_w, centers)
                self._mark_targets(centers, self._every_member)
            else:
                advance(self._substep_s, power_w)
            if k < self.substeps - 1:  # the last substep is tracked by close_step
                track_window(simulator.temperatures_k_view(), self._masks, low_c, high_c)
        truncated = np.empty(self.size, dtype=bool)
        finite = close_step(
            simulator.temperatures_k_view(), self._masks, self._watched_rows, self._current_patch(), self._settings,
            self._weights, power_w, self.energy_j, self.step_count, truncated,
            self._observation_full, self._stats, self._terms, self._reward_full,
        )
        if not finite:
            raise FloatingPointError(NON_FINITE_TEMPERATURE)
        self._write_path_features()
        return self._reward_full.copy(), truncated

    # ------------------------------------------------------------------ observations
    @property
    def temperature_c(self):
        """Every member's particle temperatures, °C, ``(B, N)`` (a copy)."""
        return self.simulator.temperature_c.reshape(self.size, self.count)

    def beam_centers(self):
        return self.task.beam_center_m(self.step_count * self.control_dt)

    def observation(self, member=None):
        """The observations of the last reset or step, ``(B, D)`` float32, or one member's
        ``(D,)`` (a copy)."""
        return self._observation_full.copy() if member is None else self._observation_full[member].copy()

    def reward_terms(self):
        """Each signed reward term of the last step, per member (views of one copy)."""
        terms = self._terms.copy()
        return {name: terms[:, column] for column, name in enumerate(REWARD_TERMS)}

    def info(self, terms):
        return {
            "time_s": self.step_count * self.control_dt,
            "laser_power_w": self.power_w.copy(),
            "center_temperature_c": self._stats[:, 5].copy(),
            "max_temperature_c": self._stats[:, 4].copy(),
            "window_fraction": self._stats[:, 0].copy(),
            "reward_terms": terms,
        }

    def member_info(self, member, with_terms=True):
        """:meth:`info` of one member with plain floats: what a single env returns."""
        window, _, _, _, hottest, center = self._stats[member].tolist()
        return {
            "time_s": self.step_count[member].item() * self.control_dt,
            "laser_power_w": self.power_w[member].item(),
            "center_temperature_c": center,
            "max_temperature_c": hottest,
            "window_fraction": window,
            "reward_terms": dict(zip(REWARD_TERMS, self._terms[member].tolist())) if with_terms else {},
        }

    def episode_summary(self):
        """Share of targets sintered without degradation, and the energy delivered."""
        targets = np.maximum(self.targets.sum(axis=0), 1)
        good = (self.targets & self.reached & ~self.exceeded).sum(axis=0)
        return {
            "sintered_without_degradation": good / targets,
            "degraded_fraction": (self.targets & self.exceeded).sum(axis=0) / targets,
            "energy_delivered_j": self.energy_j.copy(),
        }

    # ------------------------------------------------------------------ internals
    def _patch_particles(self, centers):
        """Particles nearest each patch sample, ``(B, PATCH_SIZE²)``; the middle sample is
        the beam centre. Beam positions seen before reuse their lookup."""
        def lookup():
            samples = (centers[:, None, :] + self._patch_offsets[None, :, :]).reshape(-1, 2)
            return self._footprint.nearest_particles(samples).reshape(self.size, -1)

        return self._patches.get(centers, lookup)

    def _mark_targets(self, centers, members):
        # a beam that has not moved over the same members marks the same particles again
        key = (centers.tobytes(), members.tobytes())
        if key == self._targets_key:
            return
        self._targets_key = key
        particle, beam = self._within.get(centers, lambda: self._footprint.particles_within(centers, self.task.beam_radius_m))
        if members is self._every_member:  # the step path: no mask to apply
            self.active[...] = False
            self.active[particle, beam] = True
            if self.task.targets_accumulate:
                self.targets[particle, beam] = True
                self._watch(particle, grow=True)
            else:
                self.targets[...] = self.active
                self._watch(particle, grow=False)
            return
        keep = members[beam]
        active = np.zeros((self.count, self.size), dtype=bool)
        active[particle[keep], beam[keep]] = True
        self.active[:, members] = active[:, members]
        if self.task.targets_accumulate:
            self.targets |= active
        else:
            self.targets[:, members] = active[:, members]
        self._watched[:] = (self.active | self.targets).any(axis=1)
        self._watched_rows = np.flatnonzero(self._watched)

    def _watch(self, particles, grow):
        """Keep ``_watched_rows`` the particles active or a target for some member, after
        the step path marked ``particles`` (and, unless ``grow``, only those) active."""
        if grow:
            if self._watched[particles].all():
                return
        else:
            self._watched[:] = False
        self._watched[particles] = True
        self._watched_rows = np.flatnonzero(self._watched)

    def _current_patch(self):
        """The camera patch's particles for the beams' present positions."""
        return self._patch_particles(self.beam_centers()) if self.task.beam_moves else self._static_patch

    def _write_path_features(self):
        if self.task.beam_moves:
            self._observation_full[:, self._path_columns] = self.task.path_features(self.step_count * self.control_dt)

    def _summarise(self):
        """Target summary, reward and observation of every member, in one compiled pass."""
        finite = summarise(
            self.simulator.temperatures_k_view(), self._masks, self._watched_rows, self._current_patch(),
            self._settings, self._weights, self.power_w, self.step_count, self._observation_full, self._stats,
            self._terms, self._reward_full, False,
        )
        if not finite:
            raise FloatingPointError(NON_FINITE_TEMPERATURE)
        self._write_path_features()

    @property
    def render_fps(self):
        return 1.0 / self.control_dt
