"""The benchmark's confidence intervals: a hierarchical percentile bootstrap over
training seeds and their episodes."""

import numpy as np

BOOTSTRAP_RESAMPLES = 5000
BOOTSTRAP_SEED = 20_250
"""Fixed, so that the same runs give the same report to the last digit."""

CONFIDENCE = 0.95


def bootstrap_interval(groups, resamples=BOOTSTRAP_RESAMPLES, seed=BOOTSTRAP_SEED, confidence=CONFIDENCE):
    """Mean of all values and its percentile bootstrap interval, ``(mean, low, high)``.

    ``groups`` holds one 1-D sample per training seed (one group for an agent without
    training seeds). Each resample draws the groups with replacement and then, within
    each drawn group, its episodes with replacement, and takes the mean over every drawn
    episode: the spread between training runs and the spread between episodes both
    widen the interval, which resampling the pooled episodes would hide."""
    groups = [np.asarray(group, dtype=float).ravel() for group in groups]
    if not groups or any(len(group) == 0 for group in groups):
        raise ValueError(f"groups must be one or more non-empty samples, got sizes {[len(g) for g in groups]}")
    if int(resamples) != resamples or resamples < 1:
        raise ValueError(f"resamples must be a positive integer, got {resamples!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    resamples = int(resamples)
    counts = np.array([len(group) for group in groups])
    padded = np.zeros((len(groups), counts.max()))
    for index, group in enumerate(groups):
        padded[index, :len(group)] = group
    rng = np.random.default_rng(seed)
    chosen = rng.integers(len(groups), size=(resamples, len(groups)))
    drawn_counts = counts[chosen]
    picks = np.floor(rng.random((resamples, len(groups), counts.max())) * drawn_counts[..., None]).astype(np.int64)
    # a drawn group only contributes as many episodes as it has
    valid = np.arange(counts.max()) < drawn_counts[..., None]
    values = padded[chosen[..., None], picks]
    means = np.where(valid, values, 0.0).sum(axis=(1, 2)) / valid.sum(axis=(1, 2))
    low, high = np.quantile(means, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return float(np.concatenate(groups).mean()), float(low), float(high)
