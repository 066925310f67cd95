"""Compiled (numba) episode bookkeeping: which particles reached or left the sintering
window, the per-step target summary, the reward and the observation, for all batch
members, in one call per control step.

In numpy these are some twenty array expressions per step, whose call overheads cost
more than the physics on the paper's 1200 particles; tests/test_tracking.py checks the
kernels against those expressions.

Arrays shared with :class:`~sls_env.envs.core.EpisodeBatch`:

- ``masks``: ``(4, N, B)`` bool, rows ``MASK_NAMES`` (the layout of the temperatures);
- ``settings``: float array, entries ``SETTING_NAMES``;
- outputs ``observation`` ``(B, D)`` float32, ``stats`` ``(B, 6)`` (``STAT_NAMES``),
  ``terms`` ``(B, 4)`` (``REWARD_TERMS``) and ``reward`` ``(B,)``.
"""

import numpy as np
from numba import njit

from ..dem.kernels import all_finite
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
    """reached |= T ≥ low, exceeded |= T > high, elementwise over ``(N, B)``."""
    rows, members = temperature_k.shape
    reached, exceeded = masks[REACHED], masks[EXCEEDED]
    for i in range(rows):
        for b in range(members):
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            reached[i, b] |= celsius >= low_c
            exceeded[i, b] |= celsius > high_c


@_compile
def _theta(celsius, settings):
    value = (celsius - settings[THETA_CENTER_C]) / settings[THETA_SCALE_K]
    return min(max(value, settings[THETA_LOW]), settings[THETA_HIGH])


@_compile
def _count_single(temperature_k, masks, low_c, high_c, track, counts, hottest_target, hottest):
    """One member in one pass: optionally the window tracking, then the counts of
    :func:`_count_batch` and the hottest particle. Branches are taken only at targets."""
    active, targets, reached, exceeded = masks[ACTIVE], masks[TARGETS], masks[REACHED], masks[EXCEEDED]
    active_count, in_window, overheated, target_count, unsintered = 0, 0, 0, 0, 0
    top_target, top = -np.inf, -np.inf
    for i in range(temperature_k.shape[0]):
        celsius = temperature_k[i, 0] - ZERO_CELSIUS_K
        if track:
            reached[i, 0] |= celsius >= low_c
            exceeded[i, 0] |= celsius > high_c
        top = max(top, celsius)
        if active[i, 0]:
            active_count += 1
            in_window += (celsius >= low_c) & (celsius <= high_c)
            overheated += celsius > high_c
        if targets[i, 0]:
            target_count += 1
            unsintered += not reached[i, 0]
            top_target = max(top_target, celsius)
    counts[0, 0], counts[1, 0], counts[2, 0], counts[3, 0], counts[4, 0] = (
        active_count, in_window, overheated, target_count, unsintered)
    hottest_target[0], hottest[0] = top_target, top


@njit(cache=True, nogil=True, fastmath=True)
def _hottest_c(temperature_k, hottest):
    """Each member's hottest particle, °C (a maximum is exact in any order, so
    ``fastmath`` may vectorise it; the temperatures were checked finite first)."""
    rows, members = temperature_k.shape
    hottest[:] = -np.inf
    for i in range(rows):
        for b in range(members):
            hottest[b] = max(hottest[b], temperature_k[i, b])
    for b in range(members):
        hottest[b] -= ZERO_CELSIUS_K


@_compile
def _count_batch(temperature_k, masks, low_c, high_c, counts, hottest_target):
    """Per member: active targets, those in the window, those above it, targets, those
    not yet sintered (``counts`` ``(5, B)``), and the hottest target, °C. Targets are few,
    so the loop only tests the masks for the rest."""
    rows, members = temperature_k.shape
    active, targets, reached = masks[ACTIVE], masks[TARGETS], masks[REACHED]
    counts[:, :] = 0
    hottest_target[:] = -np.inf
    for i in range(rows):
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
def summarise(temperature_k, masks, patch_index, settings, weights, power_w, step_count,
              observation, stats, terms, reward, track):
    """Fills, per member b: ``stats[b]``, ``terms[b]`` and ``reward[b]`` (the weighted
    reward terms and their sum) and ``observation[b]``'s first P + 5 entries (the θ patch
    at ``patch_index[b]``, then power share, time left, window share, unsintered share and
    θ of the hottest target; the last five clipped to [−1, θ_high]). ``track`` first does
    :func:`track_window`. The centre particle is the patch's middle sample."""
    rows, members = temperature_k.shape
    low_c, high_c = settings[LOW_C], settings[HIGH_C]
    samples = patch_index.shape[1]
    counts = np.empty((5, members), dtype=np.int64)
    hottest_target = np.empty(members)
    hottest = np.empty(members)
    if members == 1:
        _count_single(temperature_k, masks, low_c, high_c, track, counts, hottest_target, hottest)
    else:
        if track:
            track_window(temperature_k, masks, low_c, high_c)
        _count_batch(temperature_k, masks, low_c, high_c, counts, hottest_target)
        _hottest_c(temperature_k, hottest)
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
def close_step(temperature_k, masks, patch_index, settings, weights, power_w, energy_j, step_count, truncated,
               observation, stats, terms, reward):
    """The end of a control step for every member: the window tracking of its last
    substep, the energy delivered, the step count and the truncation flag, then
    :func:`summarise`; one call. Returns whether every temperature is finite (checked
    first: nothing is summarised from a non-finite one)."""
    if not all_finite(temperature_k):
        return False
    for b in range(power_w.shape[0]):
        energy_j[b] += power_w[b] * settings[CONTROL_DT_S]
        step_count[b] += 1
        truncated[b] = step_count[b] >= settings[STEPS_PER_EPISODE]
    summarise(temperature_k, masks, patch_index, settings, weights, power_w, step_count,
              observation, stats, terms, reward, True)
    return True
