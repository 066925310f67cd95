"""A PID controller on an observed temperature, with gains tuned by a documented grid search.

The controlled variable is read from the observation, as a thermal camera would give it:
``patch_max`` is the hottest of the 7 × 7 samples around the beam, ``patch_center`` the
sample at the beam centre (both as θ = (T − 240 °C) / 60 K, see
:mod:`sls_env.tasks.observation`). The action is

    a = clip(kp·e + ki·Σ e·Δt + kd·Δe/Δt, −1, 1),   e = setpoint_theta − θ_measured,

with the integral clamped so that its share of the action stays within [−2, 2]
(anti-windup: a saturated laser must not accumulate error it cannot act on).

Gains are tuned per task and difficulty by :func:`tune_pid` on the train split's
validation seeds, scored by the physical outcome (:data:`sls_agents.controllers.best_fixed.OBJECTIVE`),
and shipped in ``agents/tuned/<EnvName>-<difficulty>.json`` (:mod:`sls_agents.controllers.tuned`).
``sls-tune-pid`` re-runs the search and writes ``./runs/tuned/`` unless told otherwise;
to refresh a shipped file, point ``--out`` at the package's own folder:

    sls-tune-pid --env-id sls_env/ScanTrack-v1 --difficulty hard --out agents/tuned
"""

import itertools
import time
from dataclasses import asdict, dataclass

import numpy as np

from sls_env.tasks.observation import PATCH_CENTER_INDEX, PATCH_SAMPLES, observation_names

from ..common.rollouts import make_batch_env
from .best_fixed import score_candidates, tuning_record, validation_seeds
from .tuned import tuned_parameters

MEASUREMENTS = ("patch_max", "patch_center")
"""The readings of the first versions' 7 × 7 camera patch."""

MACHINE_MEASUREMENTS = ("coax", "image_center", "image_max")
"""The readings of a machine's sensors (the versions observed by them,
:mod:`sls_env.tasks.machine_sensors`): the coaxial emission signal from the spot, the
thermal image's pixel at the beam, and the image's hottest pixel."""

PATCH_COLUMNS = {"patch_max": tuple(range(PATCH_SAMPLES)), "patch_center": (PATCH_CENTER_INDEX,)}
"""Each patch reading's observation columns (the reading is their maximum)."""


def measurement_columns(env):
    """Each reading ``env``'s observation offers and its observation columns (the
    reading is their maximum): :data:`MEASUREMENTS` on the patch camera's versions,
    :data:`MACHINE_MEASUREMENTS` on those observed by a machine's sensors."""
    names = observation_names(env.unwrapped.task)
    if "coax_theta" not in names:
        return dict(PATCH_COLUMNS)
    image = tuple(column for column, name in enumerate(names) if name.startswith("image_theta["))
    return {"coax": (names.index("coax_theta"),), "image_center": (image[len(image) // 2],), "image_max": image}


MACHINE_SETPOINTS_BELOW = (-1.6, -1.4, -1.2)
"""Setpoints added below a grid's own where a machine-sensor version is tuned (θ −1.6 to
−1.2: 144–168 °C). The coaxial signal and the image's pixel at the beam read the spot
as it is lit, before the heat below it has peaked, so they sit lower than the patch
camera's samples at the same targets' temperatures: the first tuning of ScanTrack-v2
hard on the patch camera's setpoints chose −1.0, the grid's lowest, which left open
whether the best lay below it. On the widened grid the PID chose −1.0 again and the PID
+ feedforward −0.8, both inside it (agents/tuned/ScanTrack-v2-hard.json)."""


def with_measurements(grid, env):
    """``grid`` with its readings replaced by those ``env`` offers where they are not
    among them (a grid written for the patch camera, tuning a machine-sensor version),
    and then :data:`MACHINE_SETPOINTS_BELOW` added to its setpoints."""
    offered = measurement_columns(env)
    if all(name in offered for name in grid["measurement"]):
        return grid
    lower = tuple(value for value in MACHINE_SETPOINTS_BELOW if value < min(grid["setpoint_theta"]))
    return {**grid, "measurement": tuple(offered), "setpoint_theta": lower + tuple(grid["setpoint_theta"])}

TUNING_GRID = {
    "measurement": MEASUREMENTS,
    "setpoint_theta": (-1.0, -0.8, -0.6, -0.4, -0.2, 0.0),
    "kp": (0.25, 0.5, 1.0, 2.0, 4.0),
    "ki": (0.0, 10.0, 30.0, 100.0),
    "kd": (0.0,),
}
"""The tuning procedure: every combination (240), each on the same validation seeds of
the train split, all in batched envs; the combination with the best mean physical score
wins (ties: the best mean return). θ setpoints −1 to 0 are 180–240 °C, the window's lower
half: a camera sample at the setpoint leaves headroom for the hotter particles it does
not see. kp 0.25–4 moves the power by 0.025–0.4 W per 6 K of error; ki 10–100 /s makes
a 0.1 θ error move it by 0.001–0.01 W per millisecond. The derivative term is left out:
the sensor's noise and delay at the harder levels make a derivative of the camera's
reading mostly noise."""

TUNING_SEEDS = {"easy": 8, "medium": 16, "hard": 16}
"""Validation episodes per candidate, by difficulty: 'easy' draws only the bed's few
kelvin of starting jitter; 'medium' and 'hard' draw physics, sensor and path."""


@dataclass(frozen=True)
class PIDGains:
    measurement: str
    setpoint_theta: float
    kp: float
    ki: float
    kd: float = 0.0


def measure(observations, measurement, columns=None):
    """The reading ``measurement`` of every member, θ: the maximum of its observation
    columns in ``columns`` (:func:`measurement_columns`; None: the patch camera's)."""
    chosen = list((PATCH_COLUMNS if columns is None else columns)[measurement])
    return observations[:, chosen].max(axis=1)


class PIDAgent:
    """PID control of the laser power; ``gains`` is one :class:`PIDGains` or one per env
    (for tuning many candidates in one batch). ``control_dt`` is the env's, in s;
    ``columns`` the readings the env's observation offers (:func:`measurement_columns`;
    None: the patch camera's)."""

    name = "pid"
    learned = False
    privileged = False

    def __init__(self, gains, control_dt, columns=None):
        self.gains = gains
        self.control_dt = float(control_dt)
        if not np.isfinite(self.control_dt) or self.control_dt <= 0.0:
            raise ValueError(f"control_dt must be a positive number of s, got {control_dt!r}")
        self.measurement_columns = dict(PATCH_COLUMNS if columns is None else columns)
        many = gains if isinstance(gains, (list, tuple)) else [gains]
        for gain in many:
            if gain.measurement not in self.measurement_columns:
                raise ValueError(f"PID measurement must be one of {tuple(self.measurement_columns)} on this env's "
                                 f"observation, got {gain.measurement!r}")
        self._columns = {name: np.array([getattr(g, name) for g in many], dtype=float)
                         for name in ("setpoint_theta", "kp", "ki", "kd")}
        self._measurements = np.array([g.measurement for g in many])
        self.reset(len(many))

    def measured(self, observations):
        """Every member's own reading, θ ``(B,)``."""
        readings = np.empty(len(observations))
        for name in np.unique(self._measurements):
            members = self._measurements == name if len(self._measurements) > 1 else slice(None)
            readings[members] = measure(observations[members], name, self.measurement_columns)
        return readings

    def reset(self, num_envs=1):
        self._integral = np.zeros(num_envs)
        self._previous_error = None

    def reset_members(self, mask):
        """Start the members where ``mask`` is true afresh (a vector env's autoreset): no
        integral, and no derivative on their next step."""
        mask = np.asarray(mask, dtype=bool)
        self._integral = np.where(mask, 0.0, self._integral)
        if self._previous_error is not None:
            self._previous_error = np.where(mask, np.nan, self._previous_error)

    def _feedback(self, observations):
        """kp·e + ki·Σe·Δt + kd·Δe/Δt per member, unclipped (the integral clamped)."""
        error = self._columns["setpoint_theta"] - self.measured(observations)
        ki = self._columns["ki"]
        self._integral = self._integral + error * self.control_dt
        limit = np.divide(2.0, ki, out=np.full_like(ki, np.inf), where=ki > 0)
        self._integral = np.clip(self._integral, -limit, limit)
        # a member just reset has no previous error (NaN): no derivative on its first step
        derivative = 0.0 if self._previous_error is None else np.nan_to_num(
            (error - self._previous_error) / self.control_dt, nan=0.0)
        self._previous_error = error
        return self._columns["kp"] * error + ki * self._integral + self._columns["kd"] * derivative

    def act(self, observations):
        observations = np.atleast_2d(observations)
        return np.clip(self._feedback(observations), -1.0, 1.0).astype(np.float32)[:, None]


def grid_candidates(grid):
    names = list(grid)
    return [PIDGains(**dict(zip(names, values))) for values in itertools.product(*(grid[n] for n in names))]


def tune_pid(env_id, difficulty="easy", seeds=None, grid=TUNING_GRID, env_kwargs=None, beds=()):
    """Grid search over ``grid`` on the train split's validation seeds (``seeds``: a count,
    by default :data:`TUNING_SEEDS` of ``difficulty``), each on the bed it picks among
    ``beds`` if given (:func:`~.best_fixed.score_candidates`); returns the tuning record whose
    ``parameters`` are the best :class:`PIDGains` as a dict."""
    started = time.perf_counter()
    env_kwargs = {"difficulty": difficulty, "split": "train", **(env_kwargs or {})}
    seeds = validation_seeds(TUNING_SEEDS[difficulty] if seeds is None else seeds)
    grid = with_measurements(grid, make_batch_env(env_id, 1, **env_kwargs))
    candidates = grid_candidates(grid)
    scores = score_candidates(lambda members, env: PIDAgent(members, env.control_dt, measurement_columns(env)),
                              candidates, env_id, seeds, env_kwargs, beds=beds)
    best = scores.best()
    sizes = " × ".join(f"{len(values)} {name}" for name, values in grid.items())
    procedure = (f"sls_agents.controllers.pid.tune_pid: grid search over TUNING_GRID ({sizes} = {len(candidates)} "
                 f"candidates), each on {len(seeds)} validation seeds; the best mean score wins")
    return tuning_record(asdict(candidates[best]), procedure, scores, best, started, env_kwargs, beds)


def stored_gains(env_id, difficulty="easy"):
    """The tuned gains shipped with the package for ``env_id`` at ``difficulty``."""
    return PIDGains(**tuned_parameters(env_id, difficulty, "pid"))
