"""The MPC model's memo: one computation per distinct key array, and bounded."""

import numpy as np

from sls_agents.controllers.memo import ArrayMemo


def test_a_memo_computes_once_per_content_and_stays_bounded():
    memo = ArrayMemo(entries=3)
    calls = []

    def compute(value):
        calls.append(value)
        return value * 2

    for value in [1.0, 2.0, 1.0, 2.0]:
        assert memo.get(np.array([value]), lambda value=value: compute(value)) == 2 * value
    assert calls == [1.0, 2.0]
    # same bytes, other shape: another key
    memo.get(np.array([[1.0]]), lambda: compute(-1.0))
    assert calls == [1.0, 2.0, -1.0]
    memo.get(np.array([3.0]), lambda: compute(3.0))  # full: starts afresh, keeping only this one
    for value in [3.0, 1.0, 2.0]:
        memo.get(np.array([value]), lambda value=value: compute(value))
    assert calls == [1.0, 2.0, -1.0, 3.0, 1.0, 2.0]
