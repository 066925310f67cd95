"""Compiled (numba) episode bookkeeping: which particles reached or left the sintering
window, the per-step target summary, the reward and the observation, for all batch
members in one pass each.

In numpy these are some twenty array expressions per step, whose call overheads cost
more than the physics on the paper's 1200 particles. The numpy expressions they
replace are kept in :mod:`sls_env.envs.core` as the reference the tests compare with.
"""

from numba import njit

from ..dem.units import ZERO_CELSIUS_K

_compile = njit(cache=True, nogil=True)

STAT_NAMES = ("window_share", "overheat_share", "unsintered_share", "max_target_c",
              "max_temperature_c", "center_temperature_c")
"""Columns of the ``stats`` array :func:`summarise` fills."""

REWARD_TERMS = ("window", "overheat", "unsintered", "energy")
"""Columns of the ``terms`` array, in the order of :class:`~sls_env.tasks.reward.RewardWeights`."""


@_compile
def track_window(temperature_k, low_c, high_c, reached, exceeded):
    """reached |= T ≥ low, exceeded |= T > high, for ``(N, B)`` temperatures and
    ``(B, N)`` masks."""
    rows, members = temperature_k.shape
    for i in range(rows):
        for b in range(members):
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            if celsius >= low_c:
                reached[b, i] = True
            if celsius > high_c:
                exceeded[b, i] = True


@_compile
def _theta(celsius, center_c, scale_k, low, high):
    return min(max((celsius - center_c) / scale_k, low), high)


@_compile
def summarise(temperature_k, active, targets, reached, low_c, high_c, preheat_c, patch_index,
              theta_range, power_share, time_left_share, weights, observation, stats, terms, reward):
    """Fills, per member b: ``stats[b]`` (columns ``STAT_NAMES``), ``terms[b]`` and
    ``reward[b]`` (the weighted reward terms and their sum) and ``observation[b]``'s
    first P + 5 entries (the θ patch at ``patch_index[b]``, then power share, time left,
    window share, unsintered share and θ of the hottest target).

    ``theta_range`` is (centre °C, scale K, low, high); the scalars of the observation
    are clipped to [−1, high]. The centre particle is the patch's middle sample."""
    rows, members = temperature_k.shape
    center_c, scale_k, theta_low, theta_high = theta_range[0], theta_range[1], theta_range[2], theta_range[3]
    samples = patch_index.shape[1]
    for b in range(members):
        active_count, in_window, overheated = 0, 0, 0
        target_count, unsintered = 0, 0
        hottest_target, hottest = -1e300, -1e300
        for i in range(rows):
            celsius = temperature_k[i, b] - ZERO_CELSIUS_K
            hottest = max(hottest, celsius)
            if active[b, i]:
                active_count += 1
                if celsius >= low_c and celsius <= high_c:
                    in_window += 1
                if celsius > high_c:
                    overheated += 1
            if targets[b, i]:
                target_count += 1
                hottest_target = max(hottest_target, celsius)
                if not reached[b, i]:
                    unsintered += 1
        window = in_window / max(active_count, 1)
        overheat = overheated / max(active_count, 1)
        unsintered_share = unsintered / max(target_count, 1)
        max_target = hottest_target if target_count > 0 else preheat_c
        stats[b, 0] = window
        stats[b, 1] = overheat
        stats[b, 2] = unsintered_share
        stats[b, 3] = max_target
        stats[b, 4] = hottest
        stats[b, 5] = temperature_k[patch_index[b, samples // 2], b] - ZERO_CELSIUS_K
        terms[b, 0] = weights[0] * window
        terms[b, 1] = -weights[1] * overheat
        terms[b, 2] = -weights[2] * unsintered_share
        terms[b, 3] = -weights[3] * power_share[b]
        reward[b] = terms[b, 0] + terms[b, 1] + terms[b, 2] + terms[b, 3]
        for p in range(samples):
            celsius = temperature_k[patch_index[b, p], b] - ZERO_CELSIUS_K
            observation[b, p] = _theta(celsius, center_c, scale_k, theta_low, theta_high)
        observation[b, samples] = min(max(power_share[b], -1.0), theta_high)
        observation[b, samples + 1] = min(max(time_left_share[b], -1.0), theta_high)
        observation[b, samples + 2] = min(max(window, -1.0), theta_high)
        observation[b, samples + 3] = min(max(unsintered_share, -1.0), theta_high)
        observation[b, samples + 4] = max(_theta(max_target, center_c, scale_k, theta_low, theta_high), -1.0)
