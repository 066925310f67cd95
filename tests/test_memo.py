"""Lookups that depend only on beam positions are made once per position."""

import gymnasium as gym
import numpy as np

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem.laser import BeamFootprint
from sls_env.dem.memo import ArrayMemo


def test_a_memo_computes_once_per_content_and_stays_bounded():
    memo = ArrayMemo(entries=3)
    calls = []

    def compute(value):
        calls.append(value)
        return value * 2

    for value in [1.0, 2.0, 1.0, 2.0]:
        assert memo.get(np.array([value]), lambda: compute(value)) == 2 * value
    assert calls == [1.0, 2.0]
    # same bytes, other shape: another key
    memo.get(np.array([[1.0]]), lambda: compute(-1.0))
    assert calls == [1.0, 2.0, -1.0]
    memo.get(np.array([3.0]), lambda: compute(3.0))  # full: starts afresh
    assert len(memo._values) == 1


def test_a_second_scan_track_episode_makes_no_footprint_lookup(monkeypatch):
    counts = {"absorbed_share": 0, "particles_within": 0, "nearest_particles": 0}
    for name in counts:
        original = getattr(BeamFootprint, name)

        def counted(self, *args, _original=original, _name=name, **kwargs):
            counts[_name] += 1
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(BeamFootprint, name, counted)
    env = gym.make("sls_env/ScanTrack-v1", max_episode_steps=10)
    first = []
    for episode in range(2):
        observation, _ = env.reset(seed=episode)
        before = dict(counts)
        rewards = []
        for _ in range(10):
            observation, reward, _, _, _ = env.step(np.array([0.4], np.float32))
            rewards.append(reward)
        made = {name: counts[name] - before[name] for name in counts}
        if episode == 0:
            assert all(made.values())
            first = rewards
        else:
            assert made == {name: 0 for name in counts}, made
            assert np.all(np.isfinite(rewards)) and len(rewards) == len(first)
