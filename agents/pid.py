"""A PID controller on an observed temperature, with gains tuned by a documented grid search.

The controlled variable is read from the observation, as a thermal camera would give it:
``patch_max`` is the hottest of the 7 × 7 samples around the beam, ``patch_center`` the
sample at the beam centre (both as θ = (T − 240 °C) / 60 K, see sls_env.envs.core). The
action is

    a = clip(kp·e + ki·Σ e·Δt + kd·Δe/Δt, −1, 1),   e = setpoint_theta − θ_measured,

with the integral clamped so that its share of the action stays within [−2, 2]
(anti-windup: a saturated laser must not accumulate error it cannot act on).
"""

import itertools
import json
from dataclasses import asdict, dataclass
from importlib import resources

import numpy as np

from .rollouts import make_batch_env, run_episodes
from .seeds import VALIDATION_SEED_BASE

PATCH_SAMPLES = 49
PATCH_CENTER_INDEX = 24
MEASUREMENTS = ("patch_max", "patch_center")
GAINS_FILE = "pid_gains.json"

TUNING_GRID = {
    "measurement": MEASUREMENTS,
    "setpoint_theta": (-0.5, -0.25, 0.0, 0.25, 0.5),
    "kp": (0.5, 1.0, 2.0, 4.0),
    "ki": (0.0, 20.0, 100.0, 400.0),
    "kd": (0.0,),
}
"""The tuning procedure: every combination, each on TUNING_SEEDS validation episodes in
one batched env; the combination with the best mean return wins."""

TUNING_SEEDS = 4


@dataclass(frozen=True)
class PIDGains:
    measurement: str
    setpoint_theta: float
    kp: float
    ki: float
    kd: float = 0.0


def measure(observations, measurement):
    patch = observations[:, :PATCH_SAMPLES]
    return patch.max(axis=1) if measurement == "patch_max" else patch[:, PATCH_CENTER_INDEX]


class PIDAgent:
    """PID control of the laser power; ``gains`` is one :class:`PIDGains` or one per env
    (for tuning many candidates in one batch). ``control_dt`` is the env's, in s."""

    def __init__(self, gains, control_dt):
        self.gains = gains
        self.control_dt = float(control_dt)
        many = gains if isinstance(gains, (list, tuple)) else [gains]
        for gain in many:
            if gain.measurement not in MEASUREMENTS:
                raise ValueError(f"PID measurement must be one of {MEASUREMENTS}, got {gain.measurement!r}")
        self._columns = {name: np.array([getattr(g, name) for g in many], dtype=float) for name in ("setpoint_theta", "kp", "ki", "kd")}
        self._by_max = np.array([g.measurement == "patch_max" for g in many])
        self.reset(len(many))

    def reset(self, num_envs=1):
        self._integral = np.zeros(num_envs)
        self._previous_error = None

    def act(self, observations):
        observations = np.atleast_2d(observations)
        measured = np.where(self._by_max, measure(observations, "patch_max"), measure(observations, "patch_center"))
        error = self._columns["setpoint_theta"] - measured
        ki = self._columns["ki"]
        self._integral = self._integral + error * self.control_dt
        limit = np.divide(2.0, ki, out=np.full_like(ki, np.inf), where=ki > 0)
        self._integral = np.clip(self._integral, -limit, limit)
        derivative = 0.0 if self._previous_error is None else (error - self._previous_error) / self.control_dt
        self._previous_error = error
        action = self._columns["kp"] * error + ki * self._integral + self._columns["kd"] * derivative
        return np.clip(action, -1.0, 1.0).astype(np.float32)[:, None]


def tune_pid(env_id, env_kwargs=None, grid=TUNING_GRID, seeds_per_candidate=TUNING_SEEDS):
    """Grid search over ``grid`` on validation seeds; returns ``(best_gains, best_mean_return)``."""
    env_kwargs = env_kwargs or {}
    names = list(grid)
    candidates = [PIDGains(**dict(zip(names, values))) for values in itertools.product(*(grid[n] for n in names))]
    batch = [gain for gain in candidates for _ in range(seeds_per_candidate)]
    env = make_batch_env(env_id, len(batch), **env_kwargs)
    agent = PIDAgent(batch, env.control_dt)
    seeds = [VALIDATION_SEED_BASE + i for i in range(seeds_per_candidate)] * len(candidates)
    returns = run_episodes(agent, env_id, seeds, env=env).returns
    means = returns.reshape(len(candidates), seeds_per_candidate).mean(axis=1)
    best = int(np.argmax(means))
    return candidates[best], float(means[best])


def stored_gains(env_id):
    """The tuned gains shipped with the package for ``env_id`` (see ``sls-tune-pid``)."""
    table = json.loads(resources.files(__package__).joinpath(GAINS_FILE).read_text())
    if env_id not in table:
        raise ValueError(f"no tuned PID gains for {env_id!r}; tuned ids are {sorted(table)}")
    return PIDGains(**table[env_id]["gains"])


def gains_record(gains, mean_return):
    return {"gains": asdict(gains), "validation_mean_return": mean_return,
            "procedure": "agents.pid.tune_pid: grid search over TUNING_GRID on validation seeds"}


TUNED_ENV_IDS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1")


def main(argv=None):
    """``sls-tune-pid``: re-run the grid search for every task and rewrite the stored gains."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(
        prog="sls-tune-pid",
        description="Tune the PID controller's gains for each task by a grid search on validation seeds "
        "and write them where sls-eval finds them.",
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name(GAINS_FILE),
                        help="JSON file to write (default: the one shipped with the agents)")
    args = parser.parse_args(argv)
    table = {}
    for env_id in TUNED_ENV_IDS:
        gains, mean_return = tune_pid(env_id)
        table[env_id] = gains_record(gains, mean_return)
        print(f"{env_id}: {gains} (validation mean return {mean_return:.2f})")
    args.out.write_text(json.dumps(table, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0
