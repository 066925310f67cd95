"""Compiled (numba) episode bookkeeping: which particles reached or left the sintering
window, the per-step target summary, the reward and the observation, for all batch
members, in one call per control step.

In numpy these are some twenty array expressions per step, whose call overheads cost
more than the physics on the paper's 1200 particles; tests/test_tracking.py checks the
kernels against those expressions.

Arrays shared with :class:`~sls_env.envs.core.EpisodeBatch`:

- ``masks``: ``(4, N, B)`` bool, rows ``MASK_NAMES`` (the layout of the temperatures);
- ``watched_rows``: the particles active or a target for some member, the only rows
  the counts read (a beam covers a few dozen of the bed's particles);
- ``settings``: float array, entries ``SETTING_NAMES``;
- outputs ``observation`` ``(B, D)`` float32, ``stats`` ``(B, 6)`` (``STAT_NAMES``),
  ``terms`` ``(B, 4)`` (``REWARD_TERMS``) and ``reward`` ``(B,)``.
"""

import numpy as np
from numba import njit

from ..dem.units import ZERO_CELSIUS_K

_compile = njit(cache=True, nogil=True)

MASK_NAMES = ("active", "targets", "reached", "exceeded")
"""Rows of ``masks``: particles under the beam now, targets of the episode, particles
that reached the sintering temperature, particles that exceeded the window."""
ACTIVE, TARGETS, REACHED, EXCEEDED = range(len(MASK_NAMES))

SETTING_NAMES = ("window_low_c", "window_high_c", "preheat_c", "max_power_w", "control_dt_s",
                 "steps_per_episode", "theta_center_c", "theta_scale_k", "theta_low", "theta_high")
"""Entries of ``settings``, in order."""
(LOW_C, HIGH_C, PREHEAT_C, MAX_POWER_W, CONTROL_DT_S, STEPS_PER_EPISODE,
 THETA_CENTER_C, THETA_SCALE_K, THETA_LOW, THETA_HIGH) = range(len(SETTING_NAMES))

STAT_NAMES = ("window_share", "overheat_share", "unsintered_share", "max_target_c",
              "max_temperature_c", "center_temperature_c")
"""Columns of ``stats``."""

REWARD_TERMS = ("window", "overheat", "unsintered", "energy")
"""Columns of ``terms``, in the order of :class:`~sls_env.tasks.reward.RewardWeights`."""


@_compile
def track_window(temperature_k, masks, low_c, high_c):
    """reached |= T ≥ low, exceeded |= T > high, elementwise over ``(N, B)``: the tracking
    of :func:`_scan`, whose maxima and finiteness test are then left unread."""
    _scan(temperature_k, masks, low_c, high_c, True, np.empty(temperature_k.shape[1]))


@_compile
def _theta(celsius, settings):
    value = (celsius - settings[THETA_CENTER_C]) / settings[THETA_SCALE_K]
    return min(max(value, settings[THETA_LOW]), settings[THETA_HIGH])


@_compile
def _scan(temperature_k, masks, low_c, high_c, track, hottest):
    """One pass over ``(N, B)``: optionally the window tracking of :func:`track_window`,
    each member's hottest particle (°C, into ``hottest``), and whether every temperature
    is finite (returned; x·0 is 0 for a finite x and NaN otherwise, so a sum of those
    says it)."""
    if temperature_k.shape[1] == 1:
        return _scan_single(temperature_k, masks, low_c, high_c, track, hottest)
    return _scan_batch(temperature_k, masks, low_c, high_c, track, hottest)


@_compile
def _scan_single(temperature_k, masks, low_c, high_c, track, hottest):
    """:func:`_scan` of one member, its maxima kept in eight lanes: one would chain
    every comparison through the last."""
    reached, exceeded = masks[REACHED], masks[EXCEEDED]
    top = np.full(8, -np.inf)
    probe = np.zeros(8)
    for i in range(temperature_k.shape[0]):
        value = temperature_k[i, 0]
        lane = i & 7
        top[lane] = max(top[lane], value)
        probe[lane] += value * 0.0
        if track:
            celsius = value - ZERO_CELSIUS_K
            reached[i, 0] |= celsius >= low_c
            exceeded[i, 0] |= celsius > high_c
    hottest[0] = top.max() - ZERO_CELSIUS_K
    return np.isfinite(probe.sum())


@_compile
def _scan_batch(temperature_k, masks, low_c, high_c, track, hottest):
    """:func:`_scan` of several members, members innermost. Maxima and flags are
    written as plain selects, which vectorise (``max`` and ``|=`` measured 1.7× slower)."""
    rows, members = temperature_k.shape
    reached, exceeded = masks[REACHED], masks[EXCEEDED]
    top = np.full(members, -np.inf)
    probe = np.zeros(members)
    for i in range(rows):
        row = temperature_k[i, :]
        for b in range(members):
            value, highest = row[b], top[b]
            top[b] = highest if highest >= value else value
            probe[b] += value * 0.0
        if track:
            reached_row, exceeded_row = reached[i, :], exceeded[i, :]
            for b in range(members):
                celsius = row[b] - ZERO_CELSIUS_K
                reached_row[b] = reached_row[b] | (celsius >= low_c)
                exceeded_row[b] = exceeded_row[b] | (celsius > high_c)
    for b in range(members):
        hottest[b] = top[b] - ZERO_CELSIUS_K
    return np.isfinite(probe.sum())


@_compile
def _count_watched(temperature_k, masks, watched_rows, low_c, high_c, counts, hottest_target):
    """Per member: active targets, those in the window, those above it, targets, those
    not yet sintered (``counts`` ``(5, B)``), and the hottest target, °C, over the
    ``watched_rows``: every particle that is active or a target for some member (few:
    the rest can add nothing)."""
    members = temperature_k.shape[1]
    active, targets, reached = masks[ACTIVE], masks[TARGETS], masks[REACHED]
    counts[:, :] = 0
    hottest_target[:] = -np.inf
    for i in watched_rows:
        for b in range(members):
            is_active, is_target = active[i, b], targets[i, b]
            if not (is_active or is_target):
                continue
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            if is_active:
                counts[0, b] += 1
                if celsius >= low_c and celsius <= high_c:
                    counts[1, b] += 1
                if celsius > high_c:
                    counts[2, b] += 1
            if is_target:
                counts[3, b] += 1
                if not reached[i, b]:
                    counts[4, b] += 1
                hottest_target[b] = max(hottest_target[b], celsius)


@_compile
def summarise(temperature_k, masks, watched_rows, patch_index, settings, weights, power_w, step_count,
              observation, stats, terms, reward, track):
    """Fills, per member b: ``stats[b]``, ``terms[b]`` and ``reward[b]`` (the weighted
    reward terms and their sum) and ``observation[b]``'s first P + 5 entries (the θ patch
    at ``patch_index[b]``, then power share, time left, window share, unsintered share and
    θ of the hottest target; the last five clipped to [−1, θ_high]). ``track`` first does
    :func:`track_window`. ``watched_rows`` lists every particle active or a target for
    some member (the counts look nowhere else). The centre particle is the patch's middle
    sample. Returns whether every temperature is finite; if not, nothing is filled."""
    hottest = np.empty(temperature_k.shape[1])
    if not _scan(temperature_k, masks, settings[LOW_C], settings[HIGH_C], track, hottest):
        return False
    _summarise_scanned(temperature_k, masks, watched_rows, patch_index, settings, weights, power_w, step_count,
                       hottest, observation, stats, terms, reward)
    return True


@_compile
def _summarise_scanned(temperature_k, masks, watched_rows, patch_index, settings, weights, power_w, step_count,
                       hottest, observation, stats, terms, reward):
    """:func:`summarise` after the scan, which gave each member's hottest particle."""
    members = temperature_k.shape[1]
    counts = np.empty((5, members), dtype=np.int64)
    hottest_target = np.empty(members)
    _count_watched(temperature_k, masks, watched_rows, settings[LOW_C], settings[HIGH_C], counts, hottest_target)
    _fill(temperature_k, patch_index, settings, weights, power_w, step_count, counts, hottest_target, hottest,
          observation, stats, terms, reward)


@_compile
def _fill(temperature_k, patch_index, settings, weights, power_w, step_count, counts, hottest_target, hottest,
          observation, stats, terms, reward):
    """The stats, reward terms, reward and observation of every member from its counts."""
    members = temperature_k.shape[1]
    samples = patch_index.shape[1]
    high = settings[THETA_HIGH]
    for b in range(members):
        power_share = power_w[b] / settings[MAX_POWER_W]
        time_left_share = 1.0 - step_count[b] / settings[STEPS_PER_EPISODE]
        window = counts[1, b] / max(counts[0, b], 1)
        overheat = counts[2, b] / max(counts[0, b], 1)
        unsintered_share = counts[4, b] / max(counts[3, b], 1)
        max_target = hottest_target[b] if counts[3, b] > 0 else settings[PREHEAT_C]
        stats[b, 0] = window
        stats[b, 1] = overheat
        stats[b, 2] = unsintered_share
        stats[b, 3] = max_target
        stats[b, 4] = hottest[b]
        stats[b, 5] = temperature_k[patch_index[b, samples // 2], b] - ZERO_CELSIUS_K
        terms[b, 0] = weights[0] * window
        terms[b, 1] = -weights[1] * overheat
        terms[b, 2] = -weights[2] * unsintered_share
        terms[b, 3] = -weights[3] * power_share
        reward[b] = terms[b, 0] + terms[b, 1] + terms[b, 2] + terms[b, 3]
        for p in range(samples):
            observation[b, p] = _theta(temperature_k[patch_index[b, p], b] - ZERO_CELSIUS_K, settings)
        observation[b, samples] = min(max(power_share, -1.0), high)
        observation[b, samples + 1] = min(max(time_left_share, -1.0), high)
        observation[b, samples + 2] = min(max(window, -1.0), high)
        observation[b, samples + 3] = min(max(unsintered_share, -1.0), high)
        observation[b, samples + 4] = max(_theta(max_target, settings), -1.0)


@_compile
def close_step(temperature_k, masks, watched_rows, patch_index, settings, weights, power_w, energy_j, step_count,
               truncated, observation, stats, terms, reward):
    """The end of a control step for every member: the energy delivered, the step count
    and the truncation flag, then :func:`summarise` with the window tracking of the last
    substep; one call. Returns whether every temperature is finite (nothing is
    summarised from a non-finite one, and nothing counted)."""
    hottest = np.empty(temperature_k.shape[1])
    if not _scan(temperature_k, masks, settings[LOW_C], settings[HIGH_C], True, hottest):
        return False
    for b in range(power_w.shape[0]):
        energy_j[b] += power_w[b] * settings[CONTROL_DT_S]
        step_count[b] += 1
        truncated[b] = step_count[b] >= settings[STEPS_PER_EPISODE]
    _summarise_scanned(temperature_k, masks, watched_rows, patch_index, settings, weights, power_w, step_count,
                       hottest, observation, stats, terms, reward)
    return True
