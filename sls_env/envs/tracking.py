"""Compiled (numba) episode bookkeeping: which particles reached or left the sintering
window, the per-step target summary, the reward and the observation, for all batch
members in one pass each.

In numpy these are some twenty array expressions per step, whose call overheads cost
more than the physics on the paper's 1200 particles; tests/test_tracking.py checks the
kernels against those expressions.
"""

import numpy as np
from numba import njit

from ..dem.kernels import all_finite
from ..dem.units import ZERO_CELSIUS_K

_compile = njit(cache=True, nogil=True)

STAT_NAMES = ("window_share", "overheat_share", "unsintered_share", "max_target_c",
              "max_temperature_c", "center_temperature_c")
"""Columns of the ``stats`` array :func:`summarise` fills."""

REWARD_TERMS = ("window", "overheat", "unsintered", "energy")
"""Columns of the ``terms`` array, in the order of :class:`~sls_env.tasks.reward.RewardWeights`."""


@_compile
def track_window(temperature_k, low_c, high_c, reached, exceeded):
    """reached |= T ≥ low, exceeded |= T > high, elementwise over ``(N, B)`` arrays."""
    rows, members = temperature_k.shape
    for i in range(rows):
        for b in range(members):
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            reached[i, b] |= celsius >= low_c
            exceeded[i, b] |= celsius > high_c


@_compile
def _theta(celsius, center_c, scale_k, low, high):
    return min(max((celsius - center_c) / scale_k, low), high)


@njit(cache=True, nogil=True, fastmath=True)
def _hottest_k(temperature_k, hottest):
    """Each member's hottest particle, K (a maximum is exact in any order, so
    ``fastmath`` may vectorise it)."""
    rows, members = temperature_k.shape
    hottest[:] = -np.inf
    for i in range(rows):
        for b in range(members):
            hottest[b] = max(hottest[b], temperature_k[i, b])


@_compile
def _count_targets(temperature_k, active, targets, reached, low_c, high_c, counts, hottest_target):
    """Per member: active targets, those in the window, those above it, targets, those
    not yet sintered (``counts`` ``(5, B)``), and the hottest target, °C. Targets are few,
    so the loop only tests the masks for the rest."""
    rows, members = temperature_k.shape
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
def summarise(temperature_k, active, targets, reached, low_c, high_c, preheat_c, patch_index,
              theta_range, power_w, max_power_w, step_count, steps_per_episode, weights, observation, stats, terms,
              reward):
    """Fills, per member b: ``stats[b]`` (columns ``STAT_NAMES``), ``terms[b]`` and
    ``reward[b]`` (the weighted reward terms and their sum) and ``observation[b]``'s
    first P + 5 entries (the θ patch at ``patch_index[b]``, then power share, time left,
    window share, unsintered share and θ of the hottest target). Masks are ``(N, B)``;
    the power share is P / max_power_w, the time left 1 − steps / steps_per_episode.

    ``theta_range`` is (centre °C, scale K, low, high); the scalars of the observation
    are clipped to [−1, high]. The centre particle is the patch's middle sample."""
    rows, members = temperature_k.shape
    center_c, scale_k, theta_low, theta_high = theta_range[0], theta_range[1], theta_range[2], theta_range[3]
    samples = patch_index.shape[1]
    counts = np.empty((5, members), dtype=np.int64)
    hottest_target = np.empty(members)
    hottest = np.empty(members)
    _count_targets(temperature_k, active, targets, reached, low_c, high_c, counts, hottest_target)
    _hottest_k(temperature_k, hottest)
    for b in range(members):
        power_share = power_w[b] / max_power_w
        time_left_share = 1.0 - step_count[b] / steps_per_episode
        window = counts[1, b] / max(counts[0, b], 1)
        overheat = counts[2, b] / max(counts[0, b], 1)
        unsintered_share = counts[4, b] / max(counts[3, b], 1)
        max_target = hottest_target[b] if counts[3, b] > 0 else preheat_c
        stats[b, 0] = window
        stats[b, 1] = overheat
        stats[b, 2] = unsintered_share
        stats[b, 3] = max_target
        stats[b, 4] = hottest[b] - ZERO_CELSIUS_K
        stats[b, 5] = temperature_k[patch_index[b, samples // 2], b] - ZERO_CELSIUS_K
        terms[b, 0] = weights[0] * window
        terms[b, 1] = -weights[1] * overheat
        terms[b, 2] = -weights[2] * unsintered_share
        terms[b, 3] = -weights[3] * power_share
        reward[b] = terms[b, 0] + terms[b, 1] + terms[b, 2] + terms[b, 3]
        for p in range(samples):
            celsius = temperature_k[patch_index[b, p], b] - ZERO_CELSIUS_K
            observation[b, p] = _theta(celsius, center_c, scale_k, theta_low, theta_high)
        observation[b, samples] = min(max(power_share, -1.0), theta_high)
        observation[b, samples + 1] = min(max(time_left_share, -1.0), theta_high)
        observation[b, samples + 2] = min(max(window, -1.0), theta_high)
        observation[b, samples + 3] = min(max(unsintered_share, -1.0), theta_high)
        observation[b, samples + 4] = max(_theta(max_target, center_c, scale_k, theta_low, theta_high), -1.0)


@_compile
def close_step(temperature_k, active, targets, reached, exceeded, low_c, high_c, preheat_c, patch_index,
               theta_range, power_w, max_power_w, control_dt_s, energy_j, step_count, steps_per_episode, truncated,
               weights, observation, stats, terms, reward):
    """The end of a control step for every member: the window tracking of its last
    substep, the energy delivered, the step count and the truncation flag, then
    :func:`summarise`; one call instead of four. Returns whether every temperature is
    finite (checked first: nothing is summarised from a non-finite one)."""
    if not all_finite(temperature_k):
        return False
    track_window(temperature_k, low_c, high_c, reached, exceeded)
    for b in range(power_w.shape[0]):
        energy_j[b] += power_w[b] * control_dt_s
        step_count[b] += 1
        truncated[b] = step_count[b] >= steps_per_episode
    summarise(temperature_k, active, targets, reached, low_c, high_c, preheat_c, patch_index, theta_range,
              power_w, max_power_w, step_count, steps_per_episode, weights, observation, stats, terms, reward)
    return True
