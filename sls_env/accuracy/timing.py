"""Rates of workloads timed in turns, so that a noisy machine slows them alike: what
``sls-bench`` and the substep study compare their figures by."""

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
