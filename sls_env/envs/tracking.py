"""Compiled (numba) episode bookkeeping: every particle's peak temperature, the first
time it is sintered or degraded, its decomposition dose and its degree-seconds above the
window, tracked at every integration substep; then, once per control step, the reward,
the cost, the observation and the end of every batch member's episode.

In numpy these are some twenty array expressions per step, whose call overheads cost
more than the physics on the paper's 1200 particles; tests/test_tracking.py checks the
kernels against those expressions.

Arrays shared with :class:`~sls_env.envs.core.EpisodeBatch`:

- ``masks``: ``(4, N, B)`` bool, rows ``MASK_NAMES`` (the layout of the temperatures);
- ``peak_k``: ``(N, B)``, every particle's highest temperature of the episode, K;
- ``counters``: ``(3, B)`` int64, rows ``COUNTER_NAMES``, the episode's totals so far;
- ``credited``: ``(2, B)`` int64, the sintered targets and degraded particles already
  paid or charged by the reward;
- ``watched_rows``: the particles active or a target for some member, the only rows
  the per-step counts read (a beam covers a few dozen of the bed's particles);
- ``settings``: float array, entries ``SETTING_NAMES`` (:func:`pack_settings`);
- outputs ``observation`` ``(B, D)`` float32, ``stats`` ``(B, 4)`` (``STAT_NAMES``),
  ``terms`` ``(B, 3)`` (the reward terms), ``reward`` and ``cost`` ``(B,)``.

The arrays that live as long as the batch reach :func:`summarise` as one
:class:`EpisodeBook`. The envs' step packs them further, so that a call from Python
types few arrays (numba types each array argument in 0.05–0.2 µs, on a step of tens
of microseconds): ``particles`` (:data:`PARTICLE_NAMES`), the int64 ``state``
(:data:`STATE_NAMES`), the float ``report`` (:data:`REPORT_NAMES`) and ``constants``
(:data:`CONSTANT_NAMES`), whose rows the batch's attributes view. A step makes one
compiled call per integration substep (:func:`track_dose`), the last of them together
with the step's close (:func:`track_and_close`).
"""

from typing import NamedTuple

import numpy as np
from numba import njit

# the dose's own compiled formulas, so that the fused pass gives its numbers to the bit
from ..dem.decomposition import _log_mean_rate, _rate
from ..dem.severity import excess_integral
from ..dem.units import ZERO_CELSIUS_K
from ..tasks.observation import LAYOUT_COLUMN_NAMES
from ..tasks.reward import REWARD_TERMS

_compile = njit(cache=True, nogil=True)

MASK_NAMES = ("active", "targets", "reached", "exceeded")
"""Rows of ``masks``: particles under the lit beam now, targets of the episode, particles
that reached the sintering temperature, particles that exceeded the window."""
ACTIVE, TARGETS, REACHED, EXCEEDED = range(len(MASK_NAMES))

COUNTER_NAMES = ("sintered_targets", "degraded_particles", "degraded_targets")
"""Rows of ``counters``: targets that have reached 180 °C, particles anywhere that have
exceeded 300 °C, and targets among them."""
SINTERED_TARGETS, DEGRADED_PARTICLES, DEGRADED_TARGETS = range(len(COUNTER_NAMES))

SETTING_NAMES = ("window_low_c", "window_high_c", "preheat_c", "max_power_w", "theta_center_c", "theta_scale_k",
                 "theta_low", "theta_high", "sintered_weight", "degraded_weight", "energy_weight", "severity_weight",
                 "severity_scale_k_s", "settle_sintering")
"""Entries of ``settings``, in order (``settle_sintering``: 1.0 where an episode that
ends once settled also waits until no target can still sinter, else 0.0)."""
(LOW_C, HIGH_C, PREHEAT_C, MAX_POWER_W, THETA_CENTER_C, THETA_SCALE_K, THETA_LOW, THETA_HIGH,
 SINTERED_WEIGHT, DEGRADED_WEIGHT, ENERGY_WEIGHT, SEVERITY_WEIGHT, SEVERITY_SCALE_K_S,
 SETTLE_SINTERING) = range(len(SETTING_NAMES))

STAT_NAMES = ("window_share", "max_target_c", "max_temperature_c", "center_temperature_c")
"""Columns of ``stats``."""
WINDOW_SHARE, MAX_TARGET_C, MAX_TEMPERATURE_C, CENTER_TEMPERATURE_C = range(len(STAT_NAMES))

SINTERED_TERM, DEGRADED_TERM, ENERGY_TERM, SEVERITY_TERM = (REWARD_TERMS.index(name) for name in
                                                             ("sintered", "degraded", "energy", "severity"))
"""Columns of ``terms``."""

(FIRST_SAMPLE_COLUMN, POWER_COLUMN, TIME_LEFT_COLUMN, WINDOW_COLUMN, UNSINTERED_COLUMN, DEGRADED_COLUMN,
 MAX_TARGET_COLUMN, COAX_COLUMN) = range(len(LAYOUT_COLUMN_NAMES))
"""Entries of an :class:`~sls_env.tasks.observation.ObservationLayout`'s ``columns``."""

CONSTANT_NAMES = ("window_low_c", "window_high_c", "gate_k", "log_prefactor", "activation_k", "substep_s",
                  "control_dt", "path_start", "substeps_per_beam",
                  *(f"{name}_column" for name in LAYOUT_COLUMN_NAMES))
"""Entries of the batch's ``constants``, what the compiled step reads besides the
reward's settings: the window, °C; the decomposition dose's gate (K), ln A and Ea/R (K)
(:mod:`sls_env.dem.decomposition`); the integration substep and the control step, s;
the first observation column of the path features; the integration substeps of one
beam substep; then the observation layout's columns (:data:`LAYOUT_COLUMN_NAMES`, −1
where not observed; the last ten whole numbers, held as floats)."""
(WINDOW_LOW_C, WINDOW_HIGH_C, GATE_K, LOG_PREFACTOR, ACTIVATION_K, SUBSTEP_S, CONTROL_DT, PATH_START,
 SUBSTEPS_PER_BEAM, FIRST_LAYOUT_CONSTANT) = range(len(CONSTANT_NAMES) - len(LAYOUT_COLUMN_NAMES) + 1)

PARTICLE_NAMES = ("peak_k", "dose", "dose_from_k", "dose_from_rate", "severity_k_s")
"""Rows of the batch's float ``particles`` ``(5, N, B)``: every particle's peak
temperature of the episode (K), its decomposition dose ∫k dt, its temperature at the
last substep's end (K), its rate k there (s⁻¹; negative where not computed) and its
degree-seconds above the window's upper edge, ∫ max(T − T_high, 0) dt (K·s,
:mod:`sls_env.dem.severity`)."""
PEAK, DOSE, DOSE_FROM_K, DOSE_FROM_RATE, SEVERITY = range(len(PARTICLE_NAMES))

STATE_NAMES = ("step_count", "episode_steps", "target_count", *COUNTER_NAMES, "credited_sintered",
               "credited_degraded", "terminal_end", "settle_from_step")
"""Rows of the batch's int64 ``state`` ``(10 + beams, B)``: the episode clock, the targets,
the counters (:data:`COUNTER_NAMES`), what the reward has already credited of them,
whether the episode's end is terminal (1) or a truncation (0), the step from which the
episode may end as soon as its bed has settled (0: it runs its planned steps; see
:func:`settled`); then the beam table's column of each beam substep of the next step.
The batch's attributes of the same names are views of its rows, so that one array
crosses into the compiled step instead of seven."""
STEP_COUNT, EPISODE_STEPS, TARGET_COUNT, FIRST_COUNTER = range(4)
FIRST_CREDITED = FIRST_COUNTER + len(COUNTER_NAMES)
TERMINAL_END = FIRST_CREDITED + 2
SETTLE_FROM = TERMINAL_END + 1
FIRST_COLUMN = len(STATE_NAMES)

REPORT_NAMES = ("time_s", "laser_power_w", *STAT_NAMES, "cost", *REWARD_TERMS, "reward", "hottest_c",
                "terminated", "truncated", "energy_j", "step_severity_k_s", "severity_k_s", "open_severity_k_s",
                "power_swing_w")
"""Rows of the batch's float ``report`` ``(R + beams + 1, B)``: what a step hands back
(the info's numbers, the reward, each member's hottest particle (°C), whether its
episode was terminated or truncated (1.0 or 0.0)), the energy its laser delivered this
episode (J), the bed's degree-seconds above the window's upper edge over the last
step and over the episode (K·s, summed over its particles), those of the substeps of
the step under way, and the episode's summed |ΔP| between consecutive control steps
(W); then the next step's lit share of each beam substep and its lit integration
substeps in all. ``stats`` and ``terms`` are views of its rows, so a single env reads a
step's every number with one ``tolist``."""
(TIME_ROW, POWER_ROW, WINDOW_ROW, MAX_TARGET_ROW, MAX_TEMPERATURE_ROW, CENTER_ROW, COST_ROW, *TERM_ROWS, REWARD_ROW,
 HOTTEST_ROW, TERMINATED_ROW, TRUNCATED_ROW, ENERGY_ROW, STEP_SEVERITY_ROW, SEVERITY_ROW, OPEN_SEVERITY_ROW,
 SWING_ROW) = range(len(REPORT_NAMES))
FIRST_TERM_ROW, STAT_COUNT, TERM_COUNT = TERM_ROWS[0], len(STAT_NAMES), len(REWARD_TERMS)
FIRST_LIT_ROW = len(REPORT_NAMES)


def pack_settings(**values):
    """The ``settings`` array from its entries by name: every one of
    :data:`SETTING_NAMES`, and no other."""
    missing, unknown = set(SETTING_NAMES) - values.keys(), values.keys() - set(SETTING_NAMES)
    if missing or unknown:
        raise TypeError(f"settings need exactly {SETTING_NAMES}; missing {sorted(missing)}, unknown {sorted(unknown)}")
    return np.array([float(values[name]) for name in SETTING_NAMES])


class EpisodeBook(NamedTuple):
    """The arrays the per-step pass reads and writes that live as long as the batch
    (see the module docstring for their layouts): the episodes' state, then the outputs."""

    masks: np.ndarray
    settings: np.ndarray
    counters: np.ndarray
    credited: np.ndarray
    target_count: np.ndarray
    episode_steps: np.ndarray
    step_count: np.ndarray
    hottest: np.ndarray
    step_severity: np.ndarray
    observation: np.ndarray
    stats: np.ndarray
    terms: np.ndarray
    reward: np.ndarray
    cost: np.ndarray
    columns: np.ndarray
    """The observation layout's columns (``(8,)`` int64, :data:`LAYOUT_COLUMN_NAMES`)."""


@_compile
def track(temperature_k, masks, peak_k, low_c, high_c, hottest):
    """One pass over ``(N, B)`` after an integration substep: each particle's peak,
    reached |= T ≥ low, exceeded |= T > high, and each member's hottest particle, °C
    (into ``hottest``). Returns whether every temperature is finite (x·0 is 0 for a
    finite x and NaN otherwise, so a sum of those says it). The counts of what was
    sintered or degraded are taken from the masks once per control step
    (:func:`count_events`), not here: this pass runs at every substep."""
    if temperature_k.shape[1] == 1:
        return _track_single(temperature_k, masks, peak_k, low_c, high_c, hottest)
    return _track_batch(temperature_k, masks, peak_k, low_c, high_c, hottest)


@_compile
def _track_single(temperature_k, masks, peak_k, low_c, high_c, hottest):
    """:func:`track` of one member, its maxima kept in eight lanes: one would chain every
    comparison through the last."""
    reached, exceeded = masks[REACHED], masks[EXCEEDED]
    low_k, high_k = low_c + ZERO_CELSIUS_K, high_c + ZERO_CELSIUS_K
    top = np.full(8, -np.inf)
    probe = np.zeros(8)
    for i in range(temperature_k.shape[0]):
        value = temperature_k[i, 0]
        lane = i & 7
        top[lane] = max(top[lane], value)
        probe[lane] += value * 0.0
        peak_k[i, 0] = max(peak_k[i, 0], value)
        reached[i, 0] |= value >= low_k
        exceeded[i, 0] |= value > high_k
    hottest[0] = top.max() - ZERO_CELSIUS_K
    return np.isfinite(probe.sum())


@_compile
def _track_batch(temperature_k, masks, peak_k, low_c, high_c, hottest):
    """:func:`track` of several members, members innermost, every update a plain select
    (which vectorises, where ``max`` and ``|=`` do not)."""
    rows, members = temperature_k.shape
    reached, exceeded = masks[REACHED], masks[EXCEEDED]
    low_k, high_k = low_c + ZERO_CELSIUS_K, high_c + ZERO_CELSIUS_K
    top = np.full(members, -np.inf)
    probe = np.zeros(members)
    for i in range(rows):
        row, peak = temperature_k[i, :], peak_k[i, :]
        for b in range(members):
            value, highest, tallest = row[b], top[b], peak[b]
            top[b] = highest if highest >= value else value
            peak[b] = tallest if tallest >= value else value
            probe[b] += value * 0.0
        reached_row, exceeded_row = reached[i, :], exceeded[i, :]
        for b in range(members):
            value = row[b]
            reached_row[b] = reached_row[b] | (value >= low_k)
            exceeded_row[b] = exceeded_row[b] | (value > high_k)
    for b in range(members):
        hottest[b] = top[b] - ZERO_CELSIUS_K
    return np.isfinite(probe.sum())


@_compile
def count_events(masks, watched_rows, counters):
    """The episode's totals into ``counters``: targets sintered and degraded (the targets
    are among ``watched_rows``) and particles degraded anywhere (a pass over the bed's
    flags; damage may be done far from any target)."""
    members = masks.shape[2]
    targets, reached, exceeded = masks[TARGETS], masks[REACHED], masks[EXCEEDED]
    sintered = np.zeros(members, dtype=np.int64)
    degraded_targets = np.zeros(members, dtype=np.int64)
    degraded = np.zeros(members, dtype=np.int64)
    for i in watched_rows:
        for b in range(members):
            sintered[b] += targets[i, b] & reached[i, b]
            degraded_targets[b] += targets[i, b] & exceeded[i, b]
    if members == 1:  # a plain sum, which vectorises where the members' running counts do not
        total = 0
        for i in range(exceeded.shape[0]):
            total += exceeded[i, 0]
        degraded[0] = total
    else:
        for i in range(exceeded.shape[0]):
            row = exceeded[i, :]
            for b in range(members):
                degraded[b] += row[b]
    for b in range(members):
        counters[SINTERED_TARGETS, b] = sintered[b]
        counters[DEGRADED_PARTICLES, b] = degraded[b]
        counters[DEGRADED_TARGETS, b] = degraded_targets[b]


@_compile
def _theta(celsius, settings):
    value = (celsius - settings[THETA_CENTER_C]) / settings[THETA_SCALE_K]
    return min(max(value, settings[THETA_LOW]), settings[THETA_HIGH])


@_compile
def summarise(temperature_k, book, watched_rows, patch_index, power_w):
    """Fills, per member b: ``stats[b]``; the reward terms of what happened since the last
    call (sintered and degraded since ``credited``, which is then brought up to date,
    the energy term of the power ``power_w[b]`` over one of ``episode_steps[b]``, and
    the severity term of the bed's degree-seconds above the window over the step,
    ``step_severity[b]``, per ``severity_scale_k_s`` and per target);
    ``reward[b]``, their sum; ``cost[b]``; and the entries of ``observation[b]`` that
    the book's layout ``columns`` place (the P thermal samples, θ at ``patch_index[b]``,
    from the first sample column on, then those of the summary entries of
    :data:`~sls_env.tasks.observation.SUMMARY_NAMES` that it observes). ``book`` is the batch's
    :class:`EpisodeBook`, whose ``hottest`` holds each member's hottest particle from
    :func:`track`; the centre particle is the patch's middle sample; the counts of
    particles under the beam look only at ``watched_rows``, the targets: the window share
    is that of the targets under the lit beam (on LayerScan, the fresh layer's, not the
    deeper powder the beam also reaches)."""
    masks, settings, counters, credited = book.masks, book.settings, book.counters, book.credited
    target_count, episode_steps, step_count, hottest = (book.target_count, book.episode_steps, book.step_count,
                                                        book.hottest)
    step_severity = book.step_severity
    observation, stats, terms, reward, cost = book.observation, book.stats, book.terms, book.reward, book.cost
    columns = book.columns
    members = temperature_k.shape[1]
    samples = patch_index.shape[1]
    low_c, high_c = settings[LOW_C], settings[HIGH_C]
    active, targets = masks[ACTIVE], masks[TARGETS]
    under_beam = np.zeros(members, dtype=np.int64)
    in_window = np.zeros(members, dtype=np.int64)
    hottest_target = np.full(members, -np.inf)
    for i in watched_rows:
        for b in range(members):
            if not (active[i, b] or targets[i, b]):
                continue
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            if active[i, b]:
                under_beam[b] += 1
                in_window[b] += (celsius >= low_c) & (celsius <= high_c)
            if targets[i, b]:
                hottest_target[b] = max(hottest_target[b], celsius)
    for b in range(members):
        count = max(target_count[b], 1)
        power_share = power_w[b] / settings[MAX_POWER_W]
        sintered_now = counters[SINTERED_TARGETS, b] - credited[0, b]
        degraded_now = counters[DEGRADED_PARTICLES, b] - credited[1, b]
        credited[0, b] = counters[SINTERED_TARGETS, b]
        credited[1, b] = counters[DEGRADED_PARTICLES, b]
        terms[b, SINTERED_TERM] = settings[SINTERED_WEIGHT] * sintered_now / count
        terms[b, DEGRADED_TERM] = -settings[DEGRADED_WEIGHT] * degraded_now / count
        terms[b, ENERGY_TERM] = -settings[ENERGY_WEIGHT] * power_share / max(episode_steps[b], 1)
        # with a weight of 0 the term is -0.0, which leaves the sum below as it was to the bit
        terms[b, SEVERITY_TERM] = -settings[SEVERITY_WEIGHT] * (step_severity[b] / settings[SEVERITY_SCALE_K_S]) / count
        reward[b] = terms[b, SINTERED_TERM] + terms[b, DEGRADED_TERM] + terms[b, ENERGY_TERM] + terms[b, SEVERITY_TERM]
        cost[b] = degraded_now / count
        window = in_window[b] / max(under_beam[b], 1)
        max_target = hottest_target[b] if target_count[b] > 0 else settings[PREHEAT_C]
        stats[b, WINDOW_SHARE] = window
        stats[b, MAX_TARGET_C] = max_target
        stats[b, MAX_TEMPERATURE_C] = hottest[b]
        stats[b, CENTER_TEMPERATURE_C] = temperature_k[patch_index[b, samples // 2], b] - ZERO_CELSIUS_K
        first = columns[FIRST_SAMPLE_COLUMN]
        for p in range(samples):
            observation[b, first + p] = _theta(temperature_k[patch_index[b, p], b] - ZERO_CELSIUS_K, settings)
        if columns[POWER_COLUMN] >= 0:
            observation[b, columns[POWER_COLUMN]] = min(max(power_share, 0.0), 1.0)
        if columns[TIME_LEFT_COLUMN] >= 0:
            observation[b, columns[TIME_LEFT_COLUMN]] = min(max(1.0 - step_count[b] / max(episode_steps[b], 1), 0.0),
                                                            1.0)
        if columns[WINDOW_COLUMN] >= 0:
            observation[b, columns[WINDOW_COLUMN]] = window
        if columns[UNSINTERED_COLUMN] >= 0:
            observation[b, columns[UNSINTERED_COLUMN]] = ((count - counters[SINTERED_TARGETS, b]) / count
                                                          if target_count[b] > 0 else 0.0)
        if columns[DEGRADED_COLUMN] >= 0:
            observation[b, columns[DEGRADED_COLUMN]] = min(counters[DEGRADED_PARTICLES, b] / count, 1.0)
        if columns[MAX_TARGET_COLUMN] >= 0:
            observation[b, columns[MAX_TARGET_COLUMN]] = _theta(max_target, settings)


@_compile
def observe_coax(temperature_k, step_count, coax_rows, coax_particle, coax_weight, settings, observation, column):
    """θ of each member's coaxial brightness temperature (T_coax = (Σ w T⁴ / Σ w)^(1/4),
    :mod:`sls_env.tasks.machine_sensors`) into ``observation[b, column]``: the rows
    ``coax_rows[b, c]`` (start, stop) of ``coax_particle`` and ``coax_weight`` at the
    member's observation ``c = step_count[b]`` (held at the last column past its end); a
    footprint without weight reads θ's lower bound."""
    last = coax_rows.shape[1] - 1
    for b in range(temperature_k.shape[1]):
        c = min(step_count[b], last)
        radiance = 0.0
        weight = 0.0
        for r in range(coax_rows[b, c, 0], coax_rows[b, c, 1]):
            kelvin = temperature_k[coax_particle[r], b]
            squared = kelvin * kelvin
            radiance += coax_weight[r] * squared * squared
            weight += coax_weight[r]
        if weight > 0.0:
            observation[b, column] = _theta((radiance / weight) ** 0.25 - ZERO_CELSIUS_K, settings)
        else:
            observation[b, column] = settings[THETA_LOW]


@_compile
def track_dose(temperature_k, masks, particles, report, constants):
    """:func:`track` and :func:`~sls_env.dem.decomposition.accumulate_dose` after an
    integration substep, in one call and one pass over ``(N, B)``, on the batch's
    ``particles`` (:data:`PARTICLE_NAMES`) and ``constants`` (:data:`CONSTANT_NAMES`),
    with each particle's degree-seconds above the window's upper edge over the substep
    (:func:`~sls_env.dem.severity.excess_integral`, from the same two end temperatures
    the dose reads) added to its row and to the ``report``'s open severity row; each
    member's hottest particle goes to the report's hottest row. Returns whether every
    temperature is finite; where one is not, the caller raises, and the doses and
    severities of that substep are not defined."""
    if temperature_k.shape[1] == 1:
        return _track_dose_single(temperature_k, masks, particles, report, constants)
    return _track_dose_batch(temperature_k, masks, particles, report, constants)


def dose_tracker(members):
    """The compiled :func:`track_dose` for a batch of ``members``: a batch of eight takes
    :func:`track_dose_eight`, the same numbers faster, chosen here rather than inside
    :func:`track_dose` so that it compiles only in a process that runs such a batch."""
    return track_dose_eight if members == 8 else track_dose


@_compile
def track_dose_eight(temperature_k, masks, particles, report, constants):
    """:func:`_track_dose_batch` of exactly eight members (the training recipe's batch, and
    one AVX-512 register of temperatures): the members' running maxima, peaks, window
    flags and finiteness probes as eight locals side by side, which the SLP vectorizer
    (:mod:`~sls_env.dem.slp_vectorizer`) runs in vector lanes, and the rows indexed, not
    sliced; the same operations in the same order as the general path, so the same
    numbers (a LayerScan-v1 substep's pass 80–86 → 50 µs). Kept apart from the general
    path: joined to it in one function, or with the row's dose and severity in a helper,
    the compiled pass ran at 220–400 µs."""
    rows, members = temperature_k.shape
    (reached, exceeded, peak_k, dose, previous_k, previous_rate, severity, low_k, high_k, gate_k, log_prefactor,
     activation_k, step_s) = _dose_books(masks, particles, constants)
    open_severity = report[OPEN_SEVERITY_ROW]
    top0 = top1 = top2 = top3 = top4 = top5 = top6 = top7 = -np.inf
    probe0 = probe1 = probe2 = probe3 = probe4 = probe5 = probe6 = probe7 = 0.0
    for i in range(rows):
        v0, v1, v2, v3 = temperature_k[i, 0], temperature_k[i, 1], temperature_k[i, 2], temperature_k[i, 3]
        v4, v5, v6, v7 = temperature_k[i, 4], temperature_k[i, 5], temperature_k[i, 6], temperature_k[i, 7]
        s0, s1, s2, s3 = previous_k[i, 0], previous_k[i, 1], previous_k[i, 2], previous_k[i, 3]
        s4, s5, s6, s7 = previous_k[i, 4], previous_k[i, 5], previous_k[i, 6], previous_k[i, 7]
        top0 = top0 if top0 >= v0 else v0
        top1 = top1 if top1 >= v1 else v1
        top2 = top2 if top2 >= v2 else v2
        top3 = top3 if top3 >= v3 else v3
        top4 = top4 if top4 >= v4 else v4
        top5 = top5 if top5 >= v5 else v5
        top6 = top6 if top6 >= v6 else v6
        top7 = top7 if top7 >= v7 else v7
        tallest = peak_k[i, 0]
        peak_k[i, 0] = tallest if tallest >= v0 else v0
        tallest = peak_k[i, 1]
        peak_k[i, 1] = tallest if tallest >= v1 else v1
        tallest = peak_k[i, 2]
        peak_k[i, 2] = tallest if tallest >= v2 else v2
        tallest = peak_k[i, 3]
        peak_k[i, 3] = tallest if tallest >= v3 else v3
        tallest = peak_k[i, 4]
        peak_k[i, 4] = tallest if tallest >= v4 else v4
        tallest = peak_k[i, 5]
        peak_k[i, 5] = tallest if tallest >= v5 else v5
        tallest = peak_k[i, 6]
        peak_k[i, 6] = tallest if tallest >= v6 else v6
        tallest = peak_k[i, 7]
        peak_k[i, 7] = tallest if tallest >= v7 else v7
        probe0 += v0 * 0.0
        probe1 += v1 * 0.0
        probe2 += v2 * 0.0
        probe3 += v3 * 0.0
        probe4 += v4 * 0.0
        probe5 += v5 * 0.0
        probe6 += v6 * 0.0
        probe7 += v7 * 0.0
        reached[i, 0] = reached[i, 0] | (v0 >= low_k)
        reached[i, 1] = reached[i, 1] | (v1 >= low_k)
        reached[i, 2] = reached[i, 2] | (v2 >= low_k)
        reached[i, 3] = reached[i, 3] | (v3 >= low_k)
        reached[i, 4] = reached[i, 4] | (v4 >= low_k)
        reached[i, 5] = reached[i, 5] | (v5 >= low_k)
        reached[i, 6] = reached[i, 6] | (v6 >= low_k)
        reached[i, 7] = reached[i, 7] | (v7 >= low_k)
        exceeded[i, 0] = exceeded[i, 0] | (v0 > high_k)
        exceeded[i, 1] = exceeded[i, 1] | (v1 > high_k)
        exceeded[i, 2] = exceeded[i, 2] | (v2 > high_k)
        exceeded[i, 3] = exceeded[i, 3] | (v3 > high_k)
        exceeded[i, 4] = exceeded[i, 4] | (v4 > high_k)
        exceeded[i, 5] = exceeded[i, 5] | (v5 > high_k)
        exceeded[i, 6] = exceeded[i, 6] | (v6 > high_k)
        exceeded[i, 7] = exceeded[i, 7] | (v7 > high_k)
        warm = ((s0 > gate_k) | (v0 > gate_k) | (s1 > gate_k) | (v1 > gate_k) | (s2 > gate_k) | (v2 > gate_k)
                | (s3 > gate_k) | (v3 > gate_k) | (s4 > gate_k) | (v4 > gate_k) | (s5 > gate_k) | (v5 > gate_k)
                | (s6 > gate_k) | (v6 > gate_k) | (s7 > gate_k) | (v7 > gate_k))
        hot = ((s0 > high_k) | (v0 > high_k) | (s1 > high_k) | (v1 > high_k) | (s2 > high_k) | (v2 > high_k)
               | (s3 > high_k) | (v3 > high_k) | (s4 > high_k) | (v4 > high_k) | (s5 > high_k) | (v5 > high_k)
               | (s6 > high_k) | (v6 > high_k) | (s7 > high_k) | (v7 > high_k))
        if hot:
            for b in range(members):
                added = excess_integral(previous_k[i, b], temperature_k[i, b], high_k, step_s)
                severity[i, b] += added
                open_severity[b] += added
        if warm:
            for b in range(members):
                start, end = previous_k[i, b], temperature_k[i, b]
                if start > gate_k or end > gate_k:
                    start_rate = previous_rate[i, b]
                    if start_rate < 0.0:
                        start_rate = _rate(start, log_prefactor, activation_k)
                    end_rate = _rate(end, log_prefactor, activation_k)
                    dose[i, b] += step_s * _log_mean_rate(start_rate, end_rate, start, end, activation_k)
                    previous_rate[i, b] = end_rate
                elif previous_rate[i, b] >= 0.0:
                    previous_rate[i, b] = -1.0
                previous_k[i, b] = end
        else:
            rate_row, start_row = previous_rate[i], previous_k[i]
            for b in range(members):
                held = rate_row[b]
                rate_row[b] = -1.0 if held >= 0.0 else held
                start_row[b] = temperature_k[i, b]
    report[HOTTEST_ROW, 0], report[HOTTEST_ROW, 1] = top0 - ZERO_CELSIUS_K, top1 - ZERO_CELSIUS_K
    report[HOTTEST_ROW, 2], report[HOTTEST_ROW, 3] = top2 - ZERO_CELSIUS_K, top3 - ZERO_CELSIUS_K
    report[HOTTEST_ROW, 4], report[HOTTEST_ROW, 5] = top4 - ZERO_CELSIUS_K, top5 - ZERO_CELSIUS_K
    report[HOTTEST_ROW, 6], report[HOTTEST_ROW, 7] = top6 - ZERO_CELSIUS_K, top7 - ZERO_CELSIUS_K
    return np.isfinite(probe0 + probe1 + probe2 + probe3 + probe4 + probe5 + probe6 + probe7)


@njit(cache=True, nogil=True, inline="always")
def _dose_books(masks, particles, constants):
    """What a dose pass reads and writes: the window's masks, the particles' peak, dose,
    last temperature and rate and severity, the window's edges (K), the dose's gate (K),
    ln A, Ea/R (K) and the integration substep (s)."""
    return (masks[REACHED], masks[EXCEEDED], particles[PEAK], particles[DOSE], particles[DOSE_FROM_K],
            particles[DOSE_FROM_RATE], particles[SEVERITY], constants[WINDOW_LOW_C] + ZERO_CELSIUS_K,
            constants[WINDOW_HIGH_C] + ZERO_CELSIUS_K, constants[GATE_K], constants[LOG_PREFACTOR],
            constants[ACTIVATION_K], constants[SUBSTEP_S])


@_compile
def _track_dose_single(temperature_k, masks, particles, report, constants):
    """:func:`track_dose` of one member in branch-free passes that vectorise: the peaks,
    the window's flags, the finiteness test (x − x is 0 for a finite x, NaN otherwise)
    and whether any particle is above the dose's gate at either end of the substep; the
    hottest in four running maxima (one would chain every comparison through the last);
    then the dose, by :func:`~sls_env.dem.decomposition.accumulate_dose`'s test and
    formulas where a particle is warm, else as its cold branch's plain selects; where
    any particle is above the window's upper edge at either end, the severity of those
    that are, before the dose's pass moves the last temperatures on."""
    rows = temperature_k.shape[0]
    (reached, exceeded, peak_k, dose, previous_k, previous_rate, severity, low_k, high_k, gate_k, log_prefactor,
     activation_k, step_s) = _dose_books(masks, particles, constants)
    non_finite = warm = hot = False  # integer ors, which vectorise where float reductions would not
    for i in range(rows):
        value, tallest, start = temperature_k[i, 0], peak_k[i, 0], previous_k[i, 0]
        peak_k[i, 0] = tallest if tallest >= value else value
        non_finite |= not (value - value == 0.0)
        reached[i, 0] = reached[i, 0] | (value >= low_k)
        exceeded[i, 0] = exceeded[i, 0] | (value > high_k)
        warm |= (start > gate_k) | (value > gate_k)
        hot |= (start > high_k) | (value > high_k)
    top0 = top1 = top2 = top3 = -np.inf
    i = 0
    while i + 4 <= rows:
        first, second, third, fourth = (temperature_k[i, 0], temperature_k[i + 1, 0], temperature_k[i + 2, 0],
                                        temperature_k[i + 3, 0])
        top0 = top0 if top0 >= first else first
        top1 = top1 if top1 >= second else second
        top2 = top2 if top2 >= third else third
        top3 = top3 if top3 >= fourth else fourth
        i += 4
    while i < rows:
        value = temperature_k[i, 0]
        top0 = top0 if top0 >= value else value
        i += 1
    report[HOTTEST_ROW, 0] = max(max(top0, top1), max(top2, top3)) - ZERO_CELSIUS_K
    if hot:  # every particle, 0 added where neither end is above: plain selects
        excess = 0.0
        for i in range(rows):
            added = excess_integral(previous_k[i, 0], temperature_k[i, 0], high_k, step_s)
            severity[i, 0] += added
            excess += added
        report[OPEN_SEVERITY_ROW, 0] += excess
    if warm:
        for i in range(rows):
            start, end = previous_k[i, 0], temperature_k[i, 0]
            if start > gate_k or end > gate_k:
                start_rate = previous_rate[i, 0]
                if start_rate < 0.0:
                    start_rate = _rate(start, log_prefactor, activation_k)
                end_rate = _rate(end, log_prefactor, activation_k)
                dose[i, 0] += step_s * _log_mean_rate(start_rate, end_rate, start, end, activation_k)
                previous_rate[i, 0] = end_rate
            elif previous_rate[i, 0] >= 0.0:
                previous_rate[i, 0] = -1.0
            previous_k[i, 0] = end
    else:
        for i in range(rows):
            held = previous_rate[i, 0]
            previous_rate[i, 0] = -1.0 if held >= 0.0 else held
            previous_k[i, 0] = temperature_k[i, 0]
    return not non_finite


@_compile
def _track_dose_batch(temperature_k, masks, particles, report, constants):
    """:func:`track_dose` of several members, row by row: a row whose particles all stay
    below the dose's gate at both ends of the substep (nearly every row) takes the
    dose's cold branch as plain selects, which vectorise; any other row takes
    :func:`~sls_env.dem.decomposition.accumulate_dose`'s test particle by particle; a
    row with a particle above the window's upper edge at either end adds the severity
    of those that are, first."""
    rows, members = temperature_k.shape
    (reached, exceeded, peak_k, dose, previous_k, previous_rate, severity, low_k, high_k, gate_k, log_prefactor,
     activation_k, step_s) = _dose_books(masks, particles, constants)
    open_severity = report[OPEN_SEVERITY_ROW]
    top = np.full(members, -np.inf)
    probe = np.zeros(members)
    for i in range(rows):
        row, peak, start_row, rate_row = temperature_k[i, :], peak_k[i, :], previous_k[i, :], previous_rate[i, :]
        for b in range(members):
            value, highest, tallest = row[b], top[b], peak[b]
            top[b] = highest if highest >= value else value
            peak[b] = tallest if tallest >= value else value
            probe[b] += value * 0.0
        reached_row, exceeded_row = reached[i, :], exceeded[i, :]
        warm = hot = False  # integer ors, which vectorise where a float maximum would not
        for b in range(members):
            value, start = row[b], start_row[b]
            reached_row[b] = reached_row[b] | (value >= low_k)
            exceeded_row[b] = exceeded_row[b] | (value > high_k)
            warm |= (start > gate_k) | (value > gate_k)
            hot |= (start > high_k) | (value > high_k)
        if hot:  # every member of the row, 0 added where neither end is above: plain selects
            severity_row = severity[i, :]
            for b in range(members):
                added = excess_integral(start_row[b], row[b], high_k, step_s)
                severity_row[b] += added
                open_severity[b] += added
        if warm:
            for b in range(members):
                start, end = start_row[b], row[b]
                if start > gate_k or end > gate_k:
                    start_rate = rate_row[b]
                    if start_rate < 0.0:
                        start_rate = _rate(start, log_prefactor, activation_k)
                    end_rate = _rate(end, log_prefactor, activation_k)
                    dose[i, b] += step_s * _log_mean_rate(start_rate, end_rate, start, end, activation_k)
                    rate_row[b] = end_rate
                elif rate_row[b] >= 0.0:
                    rate_row[b] = -1.0
                start_row[b] = end
        else:
            for b in range(members):
                held = rate_row[b]
                rate_row[b] = -1.0 if held >= 0.0 else held
                start_row[b] = row[b]
    for b in range(members):
        report[HOTTEST_ROW, b] = top[b] - ZERO_CELSIUS_K
    return np.isfinite(probe.sum())


@_compile
def summarise_books(temperature_k, masks, watched_rows, patch_index, power_w, settings, state, observation, report,
                    features, constants, coax_rows, coax_particle, coax_weight):
    """:func:`count_events` and :func:`summarise` on the batch's packed ``state``
    (:data:`STATE_NAMES`) and ``report`` (:data:`REPORT_NAMES`, its hottest row already
    each member's hottest particle), in the observation layout of the constants' layout
    columns; :func:`observe_coax` where the layout observes the coaxial signal; then the
    report's clock and power rows and the observation's path features from ``features``
    ``(B, S + 1, F)`` at each member's step, into its columns from the constants'
    ``path_start``."""
    counters = state[FIRST_COUNTER:FIRST_CREDITED]
    count_events(masks, watched_rows, counters)
    columns = np.empty(len(LAYOUT_COLUMN_NAMES), dtype=np.int64)
    for k in range(columns.shape[0]):
        columns[k] = int(constants[FIRST_LAYOUT_CONSTANT + k])
    book = EpisodeBook(masks, settings, counters, state[FIRST_CREDITED:TERMINAL_END], state[TARGET_COUNT],
                       state[EPISODE_STEPS], state[STEP_COUNT], report[HOTTEST_ROW], report[STEP_SEVERITY_ROW],
                       observation,
                       report[WINDOW_ROW:WINDOW_ROW + STAT_COUNT].T,
                       report[FIRST_TERM_ROW:FIRST_TERM_ROW + TERM_COUNT].T, report[REWARD_ROW], report[COST_ROW],
                       columns)
    summarise(temperature_k, book, watched_rows, patch_index, power_w)
    if columns[COAX_COLUMN] >= 0:
        observe_coax(temperature_k, state[STEP_COUNT], coax_rows, coax_particle, coax_weight, settings, observation,
                     columns[COAX_COLUMN])
    step_count = state[STEP_COUNT]
    control_dt, path_start = constants[CONTROL_DT], int(constants[PATH_START])
    last = features.shape[1] - 1
    for b in range(temperature_k.shape[1]):
        report[TIME_ROW, b] = step_count[b] * control_dt
        report[POWER_ROW, b] = power_w[b]
        step = min(step_count[b], last)
        for f in range(features.shape[2]):
            observation[b, path_start + f] = features[b, step, f]


@_compile
def plan_lit(state, report, lit_share, constants):
    """What each member's next step fires, from the schedule's ``lit_share``
    ``(B, S, beams)`` at its step (held at the last past the plan's end): into the
    report's lit rows, the share of each beam substep lit and the lit integration
    substeps in all (summed substep by substep, as a step would); into the state's
    column rows, the beam table's column of each beam substep."""
    beams = lit_share.shape[2]
    per_beam = int(constants[SUBSTEPS_PER_BEAM])
    last = lit_share.shape[1] - 1
    for b in range(state.shape[1]):
        step = min(state[STEP_COUNT, b], last)
        total = 0.0
        for beam in range(beams):
            on = lit_share[b, step, beam]
            report[FIRST_LIT_ROW + beam, b] = on
            state[FIRST_COLUMN + beam, b] = step * beams + beam
            for _ in range(per_beam):
                total += on
        report[FIRST_LIT_ROW + beams, b] = total


@_compile
def settled(hottest_c, sintered, target_count, settings):
    """Whether no particle of a bed whose hottest particle is at ``hottest_c`` °C can
    still cross a threshold of the window, with the laser off for good: with no source,
    the bed's maximum cannot rise (the discrete maximum principle; docs/stability.md
    says where it holds), so below the upper edge no new particle can degrade, and (where
    the settings' ``settle_sintering`` asks for it too) below the lower edge, or with
    every target already sintered, no new target can sinter."""
    if not hottest_c < settings[HIGH_C]:
        return False
    if settings[SETTLE_SINTERING] == 0.0:
        return True
    return hottest_c < settings[LOW_C] or sintered >= target_count


@_compile
def close_books(temperature_k, masks, watched_rows, patch_index, power_w, settings, state, observation, report,
                features, lit_share, delivered_j, constants, coax_rows, coax_particle, coax_weight):
    """The close of a control step in one call: every member's clock advances, the
    energy its laser delivered (``delivered_j``) is added to the report's, the severity
    of the step's substeps closes into the step's and the episode's, and the step's
    |ΔP| from the last step's power is added (none on an episode's first step); then
    :func:`summarise_books`; then each episode's end is reported (the report's
    terminated and truncated rows): at its planned steps, or, from its
    ``settle_from_step`` on (where that is above 0), as soon as its bed has
    :func:`settled`; then :func:`plan_lit` of the next step."""
    step_count, episode_steps, terminal_end = state[STEP_COUNT], state[EPISODE_STEPS], state[TERMINAL_END]
    settle_from = state[SETTLE_FROM]
    for b in range(step_count.shape[0]):
        if step_count[b] > 0:
            report[SWING_ROW, b] += abs(power_w[b] - report[POWER_ROW, b])
        step_count[b] += 1
        report[ENERGY_ROW, b] += delivered_j[b]
        step_severity = report[OPEN_SEVERITY_ROW, b]
        report[STEP_SEVERITY_ROW, b] = step_severity
        report[SEVERITY_ROW, b] += step_severity
        report[OPEN_SEVERITY_ROW, b] = 0.0
    summarise_books(temperature_k, masks, watched_rows, patch_index, power_w, settings, state, observation, report,
                    features, constants, coax_rows, coax_particle, coax_weight)
    for b in range(step_count.shape[0]):
        ended = step_count[b] >= episode_steps[b]
        if not ended and 0 < settle_from[b] <= step_count[b]:
            ended = settled(report[HOTTEST_ROW, b], state[FIRST_COUNTER + SINTERED_TARGETS, b], state[TARGET_COUNT, b],
                            settings)
        report[TERMINATED_ROW, b] = 1.0 if ended and terminal_end[b] != 0 else 0.0
        report[TRUNCATED_ROW, b] = 1.0 if ended and terminal_end[b] == 0 else 0.0
    plan_lit(state, report, lit_share, constants)


@_compile
def track_and_close(temperature_k, masks, particles, watched_rows, patch_index, power_w, settings, state, observation,
                    report, features, lit_share, delivered_j, constants, coax_rows, coax_particle, coax_weight):
    """:func:`track_dose` of a step's last substep and, where every temperature is
    finite (the value returned), :func:`close_books`: one call where a step would make
    two. With a non-finite temperature nothing of the close is written, so that no
    observation takes it."""
    if not track_dose(temperature_k, masks, particles, report, constants):
        return False
    close_books(temperature_k, masks, watched_rows, patch_index, power_w, settings, state, observation, report,
                features, lit_share, delivered_j, constants, coax_rows, coax_particle, coax_weight)
    return True


@_compile
def reset_books(members, start_k, masks, particles, state, power_w, report):
    """The books of the members masked by ``members`` ``(B,)`` opened afresh: their
    masks cleared, peaks and the dose's last temperatures at their starting ``start_k``
    ``(B, N)``, no dose, severity or rate yet computed, the clock, counts and credits at
    0, no power, energy delivered, severity or power swing. One pass, rows outermost
    (the layout of ``(N, B)``)."""
    for b in range(members.shape[0]):
        if members[b]:
            state[STEP_COUNT, b] = 0
            for row in range(FIRST_COUNTER, TERMINAL_END):
                state[row, b] = 0
            power_w[b] = 0.0
            for row in (ENERGY_ROW, STEP_SEVERITY_ROW, SEVERITY_ROW, OPEN_SEVERITY_ROW, SWING_ROW):
                report[row, b] = 0.0
    for i in range(particles.shape[1]):
        for b in range(members.shape[0]):
            if members[b]:
                for kind in range(masks.shape[0]):
                    masks[kind, i, b] = False
                start = start_k[b, i]
                particles[PEAK, i, b] = start
                particles[DOSE, i, b] = 0.0
                particles[DOSE_FROM_K, i, b] = start
                particles[DOSE_FROM_RATE, i, b] = -1.0
                particles[SEVERITY, i, b] = 0.0


@_compile
def decomposition_counts(conversion, targets, threshold, target_count):
    """Per member of ``(N, B)`` conversions and target flags, one pass: the particles
    past ``threshold`` per target and the share of the targets past it (both over
    max(targets, 1)), the largest conversion among the targets (0 without any) and
    anywhere; rows of the ``(4, B)`` result in that order."""
    rows, members = conversion.shape
    past = np.zeros(members, dtype=np.int64)
    past_targets = np.zeros(members, dtype=np.int64)
    result = np.zeros((4, members))
    top_target = result[2]
    top = np.full(members, -np.inf)
    for i in range(rows):
        for b in range(members):
            value = conversion[i, b]
            over = value > threshold
            past[b] += over
            if targets[i, b]:
                past_targets[b] += over
                top_target[b] = max(top_target[b], value)
            top[b] = max(top[b], value)
    for b in range(members):
        count = max(target_count[b], 1)
        result[0, b] = past[b] / count
        result[1, b] = past_targets[b] / count
        result[3, b] = top[b]
    return result
