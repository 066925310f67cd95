"""Rates of workloads timed in turns, so that a noisy machine slows them alike: what
``sls-bench`` and the substep study compare their figures by; and the "median [min, max]"
the studies print repeated figures as."""

import time
from statistics import median


def interleaved_samples(workloads, repeats, after_round=None):
    """``{name: [rate of each round]}`` of ``workloads`` (name → callable returning the
    units it did), run in turns so that background load hits them alike; ``after_round``,
    if given, is called after each round."""
    samples = {name: [] for name in workloads}
    for _ in range(repeats):
        for name, work in workloads.items():
            started = time.perf_counter()
            units = work()
            samples[name].append(units / (time.perf_counter() - started))
        if after_round:
            after_round()
    return samples


def interleaved_rates(workloads, repeats):
    """``{name: median rate}`` of :func:`interleaved_samples`."""
    return {name: median(values) for name, values in interleaved_samples(workloads, repeats).items()}


def median_and_range(values, scale=1.0, digits=2):
    """``"median [min, max]"`` of ``values`` × ``scale``, each to ``digits`` decimals."""
    scaled = [value * scale for value in values]
    return f"{median(scaled):.{digits}f} [{min(scaled):.{digits}f}, {max(scaled):.{digits}f}]"
