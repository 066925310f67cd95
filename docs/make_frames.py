"""Render one frame of each task for the README: `python docs/make_frames.py`."""

from pathlib import Path

import gymnasium as gym
import numpy as np

import sls_env  # noqa: F401
from sls_env.envs.rendering import save_png

FIGURES = Path(__file__).parent / "figures"


def frame(env_id, power_action, steps):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(steps):
        env.step(np.array([power_action], dtype=np.float32))
    return env.render()


if __name__ == "__main__":
    FIGURES.mkdir(parents=True, exist_ok=True)
    save_png(frame("sls_env/StaticSpot-v1", 0.7, 6), FIGURES / "static_spot_frame.png")
    save_png(frame("sls_env/ScanTrack-v1", -0.1, 40), FIGURES / "scan_track_frame.png")
    print(f"wrote {FIGURES / 'static_spot_frame.png'} and {FIGURES / 'scan_track_frame.png'}")
