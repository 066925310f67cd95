"""The best open-loop power schedule: a function of the episode's progress alone.

The schedule is piecewise linear in the progress fraction x = 1 − (time left share)
(the observation's ``time_left_share``), through ``K`` knots evenly spaced on x ∈ [0, 1],
each a power share of max_power_w; so it applies to an episode of any length, and to a
batch whose episodes have different lengths. The agent reads nothing else of the observation: no
temperature, no path feature. It is the best a controller without feedback can do,
the reference a feedback controller has to beat.

The knots are optimised by the cross-entropy method (Rubinstein 1999; de Boer et al.,
"A tutorial on the cross-entropy method", Ann. Oper. Res. 134, 2005): sample a
population from a Gaussian per knot, score every member on the same validation seeds
of the train split (:data:`sls_agents.controllers.best_fixed.OBJECTIVE`), refit the Gaussian to the
elite, repeat. The best schedule ever scored is kept.
"""

import time

import numpy as np

from sls_env.envs.base import power_to_action
from sls_env.tasks.observation import TIME_LEFT_SHARE, observation_names

from .best_fixed import SCORE_TIE, score_candidates, tuning_record, validation_seeds
from .pid import TUNING_SEEDS

KNOTS = 16
"""Knots of the schedule: one per ≈ 7 % of the episode, ≈ 6 control steps of
ScanTrack-v1's 'easy' 101-step episode, finer than a scan vector (≈ 25 steps)."""


class CEMSettings:
    """The cross-entropy method's settings: ``population`` schedules per iteration, of
    which the ``elite_share`` best refit the mean and standard deviation (blended with
    the old ones by ``smoothing``, the weight of the new fit, so that one lucky elite
    cannot collapse the search); ``initial_std`` and ``min_std`` are power shares."""

    def __init__(self, iterations=12, population=32, elite_share=0.25, initial_std=0.15, min_std=0.02,
                 smoothing=0.7, seed=0):
        for name, value, lowest, highest in (("iterations", iterations, 1, 1000), ("population", population, 2, 10000)):
            if int(value) != value or not lowest <= value <= highest:
                raise ValueError(f"{name} must be an integer in [{lowest}, {highest}], got {value!r}")
        for name, value in (("elite_share", elite_share), ("initial_std", initial_std), ("min_std", min_std),
                            ("smoothing", smoothing)):
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} must lie in (0, 1], got {value!r}")
        self.iterations, self.population = int(iterations), int(population)
        self.elite_share, self.initial_std, self.min_std = elite_share, initial_std, min_std
        self.smoothing, self.seed = smoothing, seed

    def as_dict(self):
        return dict(vars(self))


def schedule_shares(knots, progress):
    """Power share of each member at its progress: ``knots`` ``(K,)`` or ``(B, K)``,
    ``progress`` ``(B,)`` in [0, 1]."""
    knots = np.atleast_2d(knots)
    count = knots.shape[1]
    position = np.clip(progress, 0.0, 1.0) * (count - 1)
    left = np.minimum(position.astype(int), count - 2)
    fraction = position - left
    rows = np.arange(len(progress)) if len(knots) > 1 else np.zeros(len(progress), dtype=int)
    return knots[rows, left] * (1.0 - fraction) + knots[rows, left + 1] * fraction


class OpenLoopAgent:
    """The piecewise-linear schedule through ``knot_shares`` (power shares in [0, 1],
    ``(K,)`` with K ≥ 2, or ``(B, K)``: one schedule per batch member) over the episode's
    progress. Reads only the time left (``time_left_share``)."""

    name = "open-loop-cem"
    learned = False
    privileged = False

    def __init__(self, knot_shares, time_left_column=TIME_LEFT_SHARE):
        knots = np.asarray(knot_shares, dtype=float)
        # written so that NaN fails the check too
        if knots.ndim not in (1, 2) or knots.shape[-1] < 2 or not np.all((knots >= 0.0) & (knots <= 1.0)):
            raise ValueError("knot_shares must be (K,) or (B, K) power shares in [0, 1] with K ≥ 2, "
                             f"got shape {knots.shape} and values {knot_shares!r}")
        self.knot_shares = knots.copy()
        self.time_left_column = int(time_left_column)

    @classmethod
    def from_env(cls, env, knot_shares):
        """The schedule acting in ``env``, whose observation says where the time left is."""
        return cls(knot_shares, observation_names(env.unwrapped.task).index("time_left_share"))

    def reset(self, num_envs=1):
        """Nothing to forget: the schedule reads only the time left."""

    def act(self, observations):
        observations = np.atleast_2d(observations)
        progress = 1.0 - observations[:, self.time_left_column].astype(float)
        # a share is a power in units of max_power_w
        return power_to_action(schedule_shares(self.knot_shares, progress), 1.0).astype(np.float32)[:, None]


def tune_open_loop(env_id, difficulty="easy", seeds=None, env_kwargs=None, settings=None, start_share=None,
                   knots=KNOTS, beds=()):
    """Cross-entropy optimisation of the ``knots`` on the train split's validation seeds;
    ``start_share`` (a power share, by default 0.25) is the initial mean of every knot,
    e.g. the best constant power's; each seed plays the bed it picks among ``beds``, if
    given (:func:`~.best_fixed.score_candidates`). Returns the tuning record, whose parameters are
    ``{"knot_shares": [...]}``."""
    started = time.perf_counter()
    settings = settings or CEMSettings()
    env_kwargs = {"difficulty": difficulty, "split": "train", **(env_kwargs or {})}
    seeds = validation_seeds(TUNING_SEEDS[difficulty] if seeds is None else seeds)
    if start_share is None:
        start_share = 0.25
    rng = np.random.default_rng(settings.seed)
    mean = np.full(knots, float(start_share))
    std = np.full(knots, settings.initial_std)
    elite_count = max(1, int(round(settings.elite_share * settings.population)))
    best_knots, best_score, best_scores, history = None, None, None, []

    def make(members, env):
        return OpenLoopAgent.from_env(env, np.array(members))

    for _ in range(settings.iterations):
        population = np.clip(rng.normal(mean, std, size=(settings.population, knots)), 0.0, 1.0)
        population[0] = np.clip(mean, 0.0, 1.0)  # the current mean is always scored
        scores = score_candidates(make, list(population), env_id, seeds, env_kwargs, beds=beds)
        means = scores.score.mean(axis=1)
        # the best score first; among ties (several schedules sinter every target
        # cleanly) the best return, which also charges the energy
        order = np.lexsort((-scores.returns.mean(axis=1), -np.round(means / SCORE_TIE)))
        leader = (float(means[order[0]]), float(scores.returns[order[0]].mean()))
        if best_scores is None or leader[0] > best_score[0] + SCORE_TIE or (
                leader[0] >= best_score[0] - SCORE_TIE and leader[1] > best_score[1]):
            best_score, best_knots, best_scores = leader, population[order[0]].copy(), (scores, int(order[0]))
        elite = population[order[:elite_count]]
        mean = settings.smoothing * elite.mean(axis=0) + (1.0 - settings.smoothing) * mean
        std = np.maximum(settings.smoothing * elite.std(axis=0) + (1.0 - settings.smoothing) * std, settings.min_std)
        history.append(round(float(means[order[0]]), 4))
    procedure = (f"sls_agents.controllers.open_loop.tune_open_loop: cross-entropy method over {knots} knot shares, "
                 f"{settings.iterations} iterations of {settings.population} schedules, each on {len(seeds)} "
                 f"validation seeds, starting from every knot at {start_share:.3f}; the best schedule ever scored "
                 f"wins (settings {settings.as_dict()}; best score per iteration {history})")
    scores, candidate = best_scores
    return tuning_record({"knot_shares": [float(value) for value in best_knots]}, procedure, scores,
                         candidate, started, env_kwargs, beds)
