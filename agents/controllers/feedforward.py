"""Speed feedforward: laser power proportional to the beam's observed speed.

A beam moving at speed v with power P deposits the line energy P / v (J/m) along its
path, so holding P / v constant deposits the same heat per length on the straight runs
and at the corners, where a galvanometer scanner brakes to 0.01 m/s
(:mod:`sls_env.tasks.hatch`) and a constant power would deposit up to ten times as
much. The power is

    P = power_at_top_speed_w · max(s, floor_share),   s = v / v_scanner (``speed_share``),

clipped to [0, max_power_w], with v_scanner = 0.15 m/s, the fastest ScanTrack-v1's
scanner marks (:data:`sls_env.tasks.scan_track.SCANNER_TOP_SPEED_M_S`). The floor keeps
some power at the corners: while the beam is slow, heat conducts away from under it over
the longer dwell, so the same line energy heats the particles less there and pure
P ∝ v under-heats the corners. A task without a speed feature (StaticSpot-v1: the beam never moves) has s = 1,
and the feedforward is the constant ``power_at_top_speed_w``. After the path ends the
laser is off whatever is commanded.

:class:`PIDFeedforwardAgent` adds a PID correction on a patch temperature
(:class:`sls_agents.controllers.pid.PIDAgent`) to the feedforward's action: the feedforward takes
the expected dose, the feedback what the episode's physics draws made of it.

Both are tuned by grid searches on the train split's validation seeds, scored by
:data:`sls_agents.controllers.best_fixed.OBJECTIVE`.
"""

import itertools
import time
from dataclasses import asdict

import numpy as np

from sls_env.envs.base import power_to_action
from sls_env.tasks.observation import observation_names

from ..common.rollouts import make_batch_env
from .best_fixed import score_candidates, tuning_record, validation_seeds
from .pid import TUNING_SEEDS, PIDAgent, PIDGains, measurement_columns, with_measurements

SPEED_FEATURE = "speed_share"
"""The observation entry of the beam's speed over the scanner's top speed."""

POWER_GRID_POINTS = 21
"""Powers at top speed tried, evenly spaced from 0 to max_power_w."""

FLOOR_GRID = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8)
"""Floor shares tried: 0 is pure P ∝ v; 0.8 is nearly a constant power at the episodes'
top speeds of 0.05–0.15 m/s (s = 0.33–1)."""

PID_FEEDFORWARD_GRID = {
    "measurement": ("patch_max", "patch_center"),
    "setpoint_theta": (-0.8, -0.6, -0.4, -0.2, 0.0),
    "kp": (0.1, 0.25, 0.5, 1.0),
    "ki": (0.0, 10.0, 30.0),
    "feedforward_scale": (0.85, 1.0, 1.15),
}
"""The PID-plus-feedforward search (360 candidates): the tuned feedforward's power at top
speed times ``feedforward_scale`` (its floor kept), and PID gains on top. The gains are
smaller than the PID's own grid (:data:`sls_agents.controllers.pid.TUNING_GRID`): the feedforward
already carries the bulk of the power, and a correction that swings the laser across its
range undoes it."""


def speed_column(env):
    """The observation column of the beam's speed in ``env`` (wrapped or not), or None
    for a task without one."""
    names = observation_names(env.unwrapped.task)
    return names.index(SPEED_FEATURE) if SPEED_FEATURE in names else None


def per_member(name, value, lowest, highest, count=None, integer=False):
    """A controller's parameter, one value or one per env, checked to lie in [lowest,
    highest] (and to be whole with ``integer``); with ``count``, broadcast to that many
    envs. A ValueError names the parameter otherwise."""
    kind = "an integer" if integer else "a number"
    message = f"{name} must be {kind} (or one per env) in [{lowest:g}, {highest:g}], got {value!r}"
    values = np.asarray(value, dtype=float)
    if count is not None:
        try:
            values = np.broadcast_to(values, (count,)).copy()
        except ValueError:
            raise ValueError(message) from None
    # written so that NaN fails the check too
    if values.ndim > 1 or not np.all((values >= lowest) & (values <= highest)) or (
            integer and np.any(values != np.round(values))):
        raise ValueError(message)
    return values.astype(int) if integer else values


class FeedforwardAgent:
    """P = ``power_at_top_speed_w`` · max(s, ``floor_share``), s the observed beam speed
    over the scanner's top speed (see the module docstring). Both parameters may be one
    value or one per batch member. ``speed_column`` is the observation column of s
    (:func:`speed_column`; None: no speed feature, s = 1); ``max_power_w`` the env's."""

    name = "feedforward"
    learned = False
    privileged = False

    def __init__(self, power_at_top_speed_w, floor_share, max_power_w, speed_column=None):
        max_power_w = float(max_power_w)
        if not np.isfinite(max_power_w) or max_power_w <= 0.0:
            raise ValueError(f"max_power_w must be a positive number of W, got {max_power_w!r}")
        self.max_power_w = max_power_w
        self.power_at_top_speed_w = per_member("power_at_top_speed_w", power_at_top_speed_w, 0.0, max_power_w)
        self.floor_share = per_member("floor_share", floor_share, 0.0, 1.0)
        if speed_column is not None and (int(speed_column) != speed_column or speed_column < 0):
            raise ValueError(f"speed_column must be None or a non-negative observation column, got {speed_column!r}")
        self.speed_column = None if speed_column is None else int(speed_column)

    @classmethod
    def from_env(cls, env, power_at_top_speed_w, floor_share):
        return cls(power_at_top_speed_w, floor_share, env.unwrapped.max_power_w, speed_column(env))

    def reset(self, num_envs=1):
        """Nothing to forget: the feedforward reads only the current speed."""

    def power_w(self, observations):
        """The feedforward power of each member, ``(B,)`` W."""
        observations = np.atleast_2d(observations)
        if self.speed_column is None:
            speed = np.ones(len(observations))
        else:
            if observations.shape[1] <= self.speed_column:
                raise ValueError(f"observations have {observations.shape[1]} entries; the speed is column "
                                 f"{self.speed_column}: is this agent built for another task?")
            speed = observations[:, self.speed_column].astype(float)
        power = self.power_at_top_speed_w * np.maximum(speed, self.floor_share)
        return np.clip(power, 0.0, self.max_power_w)

    def act(self, observations):
        action = power_to_action(self.power_w(observations), self.max_power_w)
        return np.clip(action, -1.0, 1.0).astype(np.float32)[:, None]


class PIDFeedforwardAgent(PIDAgent):
    """The feedforward's action plus a PID correction: a = clip(a_ff + kp·e + ki·Σe·Δt +
    kd·Δe/Δt, −1, 1), with e as in :class:`~sls_agents.controllers.pid.PIDAgent` (one unit of action
    is max_power_w / 2 of power). ``feedforward`` is a :class:`FeedforwardAgent`."""

    name = "pid+feedforward"

    def __init__(self, gains, control_dt, feedforward, columns=None):
        super().__init__(gains, control_dt, columns)
        self.feedforward = feedforward

    @classmethod
    def from_env(cls, env, gains, power_at_top_speed_w, floor_share):
        return cls(gains, env.unwrapped.control_dt, FeedforwardAgent.from_env(env, power_at_top_speed_w, floor_share),
                   measurement_columns(env))

    def act(self, observations):
        observations = np.atleast_2d(observations)
        base = power_to_action(self.feedforward.power_w(observations), self.feedforward.max_power_w)
        return np.clip(base + self._feedback(observations), -1.0, 1.0).astype(np.float32)[:, None]


def tune_feedforward(env_id, difficulty="easy", seeds=None, env_kwargs=None, power_points=POWER_GRID_POINTS,
                     floors=FLOOR_GRID, beds=()):
    """Grid search of the power at top speed × the floor share on the train split's
    validation seeds (each on the bed it picks among ``beds``, if given:
    :func:`~.best_fixed.score_candidates`); returns the tuning record. On a task without a speed feature the
    floor does nothing and only the powers are tried."""
    started = time.perf_counter()
    env_kwargs = {"difficulty": difficulty, "split": "train", **(env_kwargs or {})}
    seeds = validation_seeds(TUNING_SEEDS[difficulty] if seeds is None else seeds)
    probe = make_batch_env(env_id, 1, **env_kwargs)
    floors = tuple(floors) if speed_column(probe) is not None else (0.0,)
    powers = np.linspace(0.0, probe.max_power_w, power_points)
    candidates = [(float(power), float(floor)) for power, floor in itertools.product(powers, floors)]

    def make(members, env):
        power, floor = np.array(members).T
        return FeedforwardAgent.from_env(env, power, floor)

    scores = score_candidates(make, candidates, env_id, seeds, env_kwargs, beds=beds)
    best = scores.best()
    procedure = (f"sls_agents.controllers.feedforward.tune_feedforward: grid of {power_points} powers at top speed "
                 f"from 0 to {probe.max_power_w:g} W × {len(floors)} floor shares {list(floors)}, each on "
                 f"{len(seeds)} validation seeds; the best mean score wins")
    power, floor = candidates[best]
    return tuning_record({"power_at_top_speed_w": power, "floor_share": floor}, procedure, scores, best, started,
                         env_kwargs, beds)


def tune_pid_feedforward(env_id, feedforward, difficulty="easy", seeds=None, env_kwargs=None,
                         grid=PID_FEEDFORWARD_GRID, beds=()):
    """Grid search of the PID gains and the feedforward's scale around ``feedforward``
    (the tuned ``{"power_at_top_speed_w", "floor_share"}``) on the train split's
    validation seeds (on ``beds``, as :func:`tune_feedforward`); returns the tuning record."""
    started = time.perf_counter()
    env_kwargs = {"difficulty": difficulty, "split": "train", **(env_kwargs or {})}
    seeds = validation_seeds(TUNING_SEEDS[difficulty] if seeds is None else seeds)
    probe = make_batch_env(env_id, 1, **env_kwargs)
    grid = with_measurements(grid, probe)
    names = list(grid)
    combos = [dict(zip(names, values)) for values in itertools.product(*(grid[name] for name in names))]
    top_w = float(feedforward["power_at_top_speed_w"])
    floor = float(feedforward["floor_share"])
    max_power_w = probe.max_power_w

    def scaled(combo):
        return min(top_w * combo["feedforward_scale"], max_power_w)

    def make(members, env):
        gains = [PIDGains(**{key: value for key, value in combo.items() if key != "feedforward_scale"})
                 for combo in members]
        power = np.array([scaled(combo) for combo in members])
        return PIDFeedforwardAgent.from_env(env, gains, power, floor)

    scores = score_candidates(make, combos, env_id, seeds, env_kwargs, beds=beds)
    best = scores.best()
    chosen = combos[best]
    gains = PIDGains(**{key: value for key, value in chosen.items() if key != "feedforward_scale"})
    sizes = " × ".join(f"{len(values)} {name}" for name, values in grid.items())
    procedure = (f"sls_agents.controllers.feedforward.tune_pid_feedforward: grid over PID_FEEDFORWARD_GRID ({sizes} = "
                 f"{len(combos)} candidates) around the tuned feedforward ({top_w:g} W at top speed, floor "
                 f"{floor:g}), each on {len(seeds)} validation seeds; the best mean score wins")
    parameters = {"gains": asdict(gains), "power_at_top_speed_w": scaled(chosen),
                  "floor_share": floor}
    return tuning_record(parameters, procedure, scores, best, started, env_kwargs, beds)
