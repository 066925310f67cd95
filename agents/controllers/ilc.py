"""Iterative learning control across scan vectors: each vector's power corrected by the
error the previous vector measured at the same place along the hatch.

A hatch scans its vectors side by side, so the bed's slow variations (its absorptance
field, the heat the earlier vectors left) repeat from one vector to the next at the same
position along them, while a feedback loop sees each only once it has heated it. Machine
builders' answer is learning control across repetitions (layers, or vectors): the error
of repetition j, recorded against position, corrects the feedforward of repetition j + 1,

    c_{j+1}(x) = c_j(x) + γ · (e_j(x + lead) − ē_j),    e = setpoint_theta − θ_measured,

with x the beam's position along the vector, binned (``bins``), γ the learning gain and
``lead`` the control steps between a power and the reading it shows in (the sensor's
delay and the heat's own lag): the error read at step k belongs to where the beam was
``lead`` steps before. The action is the tuned PID-plus-feedforward's
(:class:`~sls_agents.controllers.feedforward.PIDFeedforwardAgent`) plus c at the beam's
bin, clipped to [−1, 1]; the error is the same reading and setpoint the PID uses.

Two choices keep the learning to what repeats. The vector's mean error ē is taken out:
the tuned loop holds its reading off the setpoint on purpose (it is tuned for the
physical score, not for tracking), and learning that offset only drives the loop away
from its tuned point. And only steps with the beam at ``min_speed_share`` of the scanner's
top speed or more are learned and corrected: at a vector's ends the scanner brakes and
turns, and what the reading shows there (the previous vector's heat at a serpentine's turn)
does not recur at the next vector's same place. ``alignment`` says what "the same place"
is: ``"space"``, the same stretch of bed (a vector run against the first one's heading has
x = 1 − progress), or ``"time"``, the same share of the vector's progress whatever its
heading (what repeats from vector to vector is then the scanner's own motion).

Vectors are read from the observation's path features alone: a new one starts where the
heading turns by more than 60° or the distance to the next corner jumps up (a serpentine's
turn, a raster's return, a jump), and, where the task has one, only steps with the laser on
count (:data:`sls_env.tasks.hatch.LASER_FEATURE`). On a vector run against the first one's
heading, position x along the first is 1 − progress, so that the correction lands on the
same stretch of bed. A task without path features (StaticSpot) has one vector and the
agent is the PID-plus-feedforward.

:func:`tune_ilc` grid-searches γ, the lead and the bins on the train split's validation
seeds around the tuned PID-plus-feedforward, like every tuned baseline; its grid holds
γ = 0, the PID-plus-feedforward itself.
"""

import itertools
import time

import numpy as np

from sls_env.tasks.observation import observation_names

from .best_fixed import score_candidates, tuning_record, validation_seeds
from .feedforward import FeedforwardAgent, PIDFeedforwardAgent, per_member, speed_column
from .pid import TUNING_SEEDS, PIDGains, measurement_columns

ILC_GRID = {
    "learning_gain": (0.0, 0.1, 0.25, 0.5),
    "lead_steps": (0, 2),
    "alignment": ("space", "time"),
    "bins": (8,),
    "min_speed_share": (0.5,),
}
"""The learning search (16 candidates): γ 0–0.5 moves the next vector's action by up to
half the measured θ error (one θ unit is 60 K; one action unit half the power range), and
γ = 0 is the PID-plus-feedforward itself, so the search can say that learning does not
pay; leads of 0 and 2 control steps span the sensor delays the randomisation draws (0–2);
8 bins resolve 0.25 mm of a 2 mm vector, about the absorptance field's shortest
correlation length. Larger gains (1–4), 16 bins, leads 1 and 3, learning the mean error
and learning at the vector ends were tried on 32 validation seeds of ScanTrack-v1 hard:
each lowered the score."""

ALIGNMENTS = ("space", "time")

TURN_COSINE = 0.5
"""A heading change with cosine below this (more than 60°) starts a new vector."""

CORNER_JUMP = 0.3
"""An increase of the observed distance-to-corner share by more than this starts a new vector."""

_PATH_COLUMNS = ("heading_x", "heading_y", "to_next_corner")
LASER_SHARE = "laser_share"


def path_columns(env):
    """The observation columns ``(heading_x, heading_y, to_next_corner, laser_share)`` of
    ``env``'s task (laser_share None where the task has none), or None where the task has
    no path features."""
    names = observation_names(env.unwrapped.task)
    if not all(name in names for name in _PATH_COLUMNS):
        return None
    return (*(names.index(name) for name in _PATH_COLUMNS), names.index(LASER_SHARE) if LASER_SHARE in names
            else None)


class ILCAgent:
    """The PID-plus-feedforward ``base`` plus a correction learned across vectors (see the
    module docstring). ``learning_gain``, ``lead_steps`` and ``bins`` may be one value or
    one per batch member; ``columns`` is :func:`path_columns` of the env (None: no
    vectors, the agent is ``base``)."""

    name = "ilc"
    learned = False
    privileged = False

    def __init__(self, base, learning_gain, lead_steps, bins, columns, alignment="space", min_speed_share=0.5,
                 speed_column=None):
        if not isinstance(base, PIDFeedforwardAgent):
            raise ValueError(f"base must be a PIDFeedforwardAgent, got {type(base).__name__}")
        self.base = base
        count = len(base._measurements)
        self.learning_gain = per_member("learning_gain", learning_gain, 0.0, 10.0, count)
        self.lead_steps = per_member("lead_steps", lead_steps, 0, 16, count, integer=True)
        self.bins = per_member("bins", bins, 1, 256, count, integer=True)
        self.min_speed_share = per_member("min_speed_share", min_speed_share, 0.0, 1.0, count)
        aligned = np.broadcast_to(np.asarray(alignment, dtype=object), (count,))
        if not all(value in ALIGNMENTS for value in aligned):
            raise ValueError(f"alignment must be one of {ALIGNMENTS} (or one per env), got {alignment!r}")
        self.by_time = np.array([value == "time" for value in aligned])
        self.columns = columns
        self.speed_column = speed_column
        self.reset(count)

    @classmethod
    def from_env(cls, env, gains, power_at_top_speed_w, floor_share, learning_gain, lead_steps, bins,
                 alignment="space", min_speed_share=0.5):
        base = PIDFeedforwardAgent(gains, env.unwrapped.control_dt,
                                   FeedforwardAgent.from_env(env, power_at_top_speed_w, floor_share),
                                   measurement_columns(env))
        return cls(base, learning_gain, lead_steps, bins, path_columns(env), alignment, min_speed_share,
                   speed_column(env))

    def reset(self, num_envs=1):
        self.base.reset(num_envs)
        if len(self.learning_gain) not in (1, num_envs):
            raise ValueError(f"this agent holds parameters for {len(self.learning_gain)} envs, asked to reset "
                             f"{num_envs}")
        if len(self.learning_gain) == 1 and num_envs > 1:
            for name in ("learning_gain", "lead_steps", "bins", "min_speed_share", "by_time"):
                setattr(self, name, np.repeat(getattr(self, name), num_envs))
        widest = int(self.bins.max())
        self._correction = np.zeros((num_envs, widest))
        self._error_sum = np.zeros((num_envs, widest))
        self._error_count = np.zeros((num_envs, widest))
        self._recent_bins = np.full((num_envs, int(self.lead_steps.max()) + 1), -1)
        self._axis = np.full((num_envs, 2), np.nan)
        self._heading = np.full((num_envs, 2), np.nan)
        self._to_corner = np.full(num_envs, np.nan)

    def reset_members(self, mask):
        """Start the members where ``mask`` is true afresh (a vector env's autoreset)."""
        mask = np.asarray(mask, dtype=bool)
        self.base.reset_members(mask)
        for array in (self._correction, self._error_sum, self._error_count):
            array[mask] = 0.0
        self._recent_bins[mask] = -1
        self._axis[mask] = np.nan
        self._heading[mask] = np.nan
        self._to_corner[mask] = np.nan

    def act(self, observations):
        observations = np.atleast_2d(observations)
        base = self.base.act(observations)[:, 0].astype(float)
        if self.columns is None:
            return np.clip(base, -1.0, 1.0).astype(np.float32)[:, None]
        lit, position = self._follow_vectors(observations)
        if self.speed_column is not None:
            lit &= observations[:, self.speed_column] >= self.min_speed_share
        members = np.arange(len(observations))
        here = np.minimum((position * self.bins).astype(int), self.bins - 1)
        correction = np.where(lit, self._correction[members, here], 0.0)
        self._learn(observations, lit, here)
        return np.clip(base + correction, -1.0, 1.0).astype(np.float32)[:, None]

    def _follow_vectors(self, observations):
        """Which members have the laser on this step, and each one's position along the
        first vector's heading in [0, 1]; a member starting a new vector hands its
        recorded error to its correction first."""
        heading_x, heading_y, to_corner, laser = self.columns
        heading = observations[:, [heading_x, heading_y]].astype(float)
        corner = observations[:, to_corner].astype(float)
        lit = np.ones(len(observations), dtype=bool) if laser is None else observations[:, laser] > 0.0
        first = lit & np.isnan(self._axis[:, 0])
        self._axis[first] = heading[first]
        turned = np.einsum("ij,ij->i", heading, self._heading) < TURN_COSINE
        jumped = corner > self._to_corner + CORNER_JUMP
        new_vector = lit & ~first & (turned | jumped)
        if new_vector.any():
            self._close_vector(new_vector)
        self._heading = np.where(lit[:, None], heading, self._heading)
        self._to_corner = np.where(lit, corner, self._to_corner)
        along = self.by_time | (np.einsum("ij,ij->i", heading, np.nan_to_num(self._axis)) >= 0.0)
        progress = np.clip(1.0 - corner, 0.0, 1.0)
        return lit, np.where(along, progress, 1.0 - progress)

    def _close_vector(self, members):
        """c ← c + γ·(e − ē) over the bins the finished vector measured, for ``members``."""
        counts = self._error_count[members]
        measured = counts > 0.0
        binned = np.divide(self._error_sum[members], counts, out=np.zeros_like(counts), where=measured)
        bins_measured = measured.sum(axis=1)
        offset = np.divide(binned.sum(axis=1), bins_measured, out=np.zeros(len(counts)), where=bins_measured > 0)
        self._correction[members] += self.learning_gain[members, None] * np.where(measured, binned - offset[:, None],
                                                                                   0.0)
        self._error_sum[members] = 0.0
        self._error_count[members] = 0.0
        self._recent_bins[members] = -1

    def _learn(self, observations, lit, here):
        """Book this step's error against the bin the beam was in ``lead`` lit steps ago."""
        setpoint = self.base._columns["setpoint_theta"]
        error = setpoint - self.base.measured(observations)
        self._recent_bins[lit] = np.roll(self._recent_bins[lit], 1, axis=1)
        self._recent_bins[lit, 0] = here[lit]
        members = np.arange(len(observations))
        source = self._recent_bins[members, self.lead_steps]
        booked = lit & (source >= 0)
        np.add.at(self._error_sum, (members[booked], source[booked]), error[booked])
        np.add.at(self._error_count, (members[booked], source[booked]), 1.0)


def tune_ilc(env_id, pid_feedforward, difficulty="easy", seeds=None, env_kwargs=None, grid=ILC_GRID, beds=()):
    """Grid search of the learning gain, lead and bins around the tuned
    ``pid_feedforward`` (its tuned file entry's parameters) on the train split's
    validation seeds (each on the bed it picks among ``beds``, if given:
    :func:`~.best_fixed.score_candidates`); returns the tuning record."""
    started = time.perf_counter()
    env_kwargs = {"difficulty": difficulty, "split": "train", **(env_kwargs or {})}
    seeds = validation_seeds(TUNING_SEEDS[difficulty] if seeds is None else seeds)
    names = list(grid)
    combos = [dict(zip(names, values)) for values in itertools.product(*(grid[name] for name in names))]
    gains = PIDGains(**pid_feedforward["gains"])
    top_w, floor = float(pid_feedforward["power_at_top_speed_w"]), float(pid_feedforward["floor_share"])

    def make(members, env):
        columns = {name: [combo[name] for combo in members] for name in names}
        return ILCAgent.from_env(env, [gains] * len(members), top_w, floor, **columns)

    scores = score_candidates(make, combos, env_id, seeds, env_kwargs, beds=beds)
    best = scores.best()
    sizes = " × ".join(f"{len(values)} {name}" for name, values in grid.items())
    procedure = (f"sls_agents.controllers.ilc.tune_ilc: grid over ILC_GRID ({sizes} = {len(combos)} candidates) "
                 f"on the tuned pid+feedforward, each on {len(seeds)} validation seeds; the best mean score wins")
    parameters = {**pid_feedforward, **combos[best]}
    return tuning_record(parameters, procedure, scores, best, started, env_kwargs, beds)
