"""The best constant power for a task: a sweep on validation seeds, all powers at once.

It also holds what every tuned baseline is scored by (:func:`physical_score`) and the
batched scoring that tunes them (:func:`score_candidates`): many candidate settings,
each on the same validation seeds, run as the members of a few batched envs.
"""

import time

import numpy as np

from sls_env.dem.bed_bank import bed_name
from sls_env.envs.fixed_power import FixedPowerAgent

from ..common.rollouts import make_batch_env, run_episodes, seed_groups
from ..common.seeds import TEST_SEED_BASE, VALIDATION_SEED_BASE

SWEEP_POINTS = 41
"""Powers tried, evenly spaced from 0 to the env's max_power_w."""

OBJECTIVE = "mean over validation episodes of sintered_without_degradation − degraded_per_target"
"""What tuning maximises: the physical outcome, not the return. Both terms are shares of
the episode's targets, so a degraded particle costs as much as a target left unsintered
— and one that sintered, then degraded, costs twice (it also leaves the first term)."""

MEMBERS_PER_BATCH = 256
"""Most episodes in one batched env while scoring candidates: past a few hundred members
a batch's per-particle arrays (1200 × B doubles each) outgrow the caches, and episodes
per second fall with the batch's size."""


SCORE_TIE = 1e-9
"""Scores this close are equal: a share of whole targets, summed and averaged."""


def physical_score(records):
    """Per-episode ``sintered_without_degradation − degraded_per_target`` (see :data:`OBJECTIVE`)."""
    return records.sintered_without_degradation - records.degraded_per_target


def validation_seeds(count):
    """``count`` validation seeds, 10000 onwards (:mod:`sls_agents.common.seeds`)."""
    if int(count) != count or count < 1 or VALIDATION_SEED_BASE + count > TEST_SEED_BASE:
        raise ValueError(f"seeds must be a number of validation seeds from 1 to "
                         f"{TEST_SEED_BASE - VALIDATION_SEED_BASE}, "
                         f"got {count!r}")
    return [VALIDATION_SEED_BASE + i for i in range(int(count))]


class CandidateScores:
    """Scores of C candidates on the same S seeds: ``score``, ``sintered``, ``degraded`` and
    ``returns`` are ``(C, S)`` per episode; :meth:`mean` averages over the seeds."""

    def __init__(self, score, sintered, degraded, returns, seeds):
        self.score, self.sintered, self.degraded, self.returns = score, sintered, degraded, returns
        self.seeds = list(seeds)

    def mean(self, candidate):
        return {"score": float(self.score[candidate].mean()),
                "sintered_without_degradation": float(self.sintered[candidate].mean()),
                "degraded_per_target": float(self.degraded[candidate].mean())}

    def best(self):
        """The candidate of the best mean score; among those that tie (several settings
        often sinter every target cleanly), the one of the best mean return, which also
        charges the energy."""
        score = self.score.mean(axis=1)
        tied = score >= score.max() - SCORE_TIE
        return int(np.flatnonzero(tied)[np.argmax(self.returns.mean(axis=1)[tied])])


def score_candidates(make_agent, candidates, env_id, seeds, env_kwargs=None, members_per_batch=MEMBERS_PER_BATCH,
                     beds=()):
    """Every candidate on every seed (the same seeds for all, so that candidates are
    compared on the same episodes). ``make_agent(member_candidates, env)`` builds one
    agent acting for a batch whose member m runs ``member_candidates[m]``. With ``beds``
    (bed files of LayerScan), each seed plays the bed it picks
    (:func:`~sls_env.dem.bed_bank.bed_of_episode`), in one batched env per bed.
    Returns :class:`CandidateScores`."""
    seeds = [int(seed) for seed in seeds]
    groups = seed_groups(seeds, beds)
    per_batch = max(1, members_per_batch // max(len(indices) for _, indices in groups))
    parts = {key: np.zeros((len(candidates), len(seeds))) for key in ("score", "sintered", "degraded", "returns")}
    envs = {}  # one batched env per bed, rebuilt only for the last chunk's smaller batch
    try:
        for start in range(0, len(candidates), per_batch):
            chunk = candidates[start:start + per_batch]
            rows = slice(start, start + len(chunk))
            for bed, indices in groups:
                group_seeds = [seeds[index] for index in indices]
                members = [candidate for candidate in chunk for _ in group_seeds]
                env = envs.get(bed)
                if env is None or env.num_envs != len(members):
                    if env is not None:
                        env.close()
                    bed_kwargs = {} if bed is None else {"bed_path": str(bed)}
                    env = envs[bed] = make_batch_env(env_id, len(members), **(env_kwargs or {}), **bed_kwargs)
                records = run_episodes(make_agent(members, env), env_id, group_seeds * len(chunk), env=env)
                shape = (len(chunk), len(group_seeds))
                for key, values in (("score", physical_score(records)),
                                    ("sintered", records.sintered_without_degradation),
                                    ("degraded", records.degraded_per_target), ("returns", records.returns)):
                    parts[key][rows, indices] = values.reshape(shape)
    finally:
        for env in envs.values():
            env.close()
    return CandidateScores(*(parts[key] for key in ("score", "sintered", "degraded", "returns")), seeds)


def tuning_record(parameters, procedure, scores, candidate, started_s, env_kwargs, beds=()):
    """What a tuned file keeps of one baseline (:mod:`sls_agents.controllers.tuned`); a
    baseline tuned on ``beds`` records the names of those its seeds played."""
    played = {"beds": [bed_name(bed) for bed, _ in seed_groups(scores.seeds, beds)]} if beds else {}
    return {
        "parameters": parameters,
        "procedure": procedure,
        "objective": OBJECTIVE,
        "validation": {**scores.mean(candidate), "seeds": scores.seeds, **(env_kwargs or {}), **played},
        "wall_time_s": round(time.perf_counter() - started_s, 1),
    }


def sweep_constant_powers(env_id, seeds_per_power=4, points=SWEEP_POINTS, env_kwargs=None):
    """Mean return of each constant power, ``(powers_w, mean_returns)``, on validation seeds."""
    env_kwargs = env_kwargs or {}
    max_power_w = make_batch_env(env_id, 1, **env_kwargs).max_power_w
    powers = np.linspace(0.0, max_power_w, points)
    agent = FixedPowerAgent(np.repeat(powers, seeds_per_power), max_power_w)
    seeds = [VALIDATION_SEED_BASE + i for i in range(seeds_per_power)] * points
    records = run_episodes(agent, env_id, seeds, env_kwargs=env_kwargs)
    return powers, records.returns.reshape(points, seeds_per_power).mean(axis=1)


def best_fixed_power_agent(env_id, env_kwargs=None):
    """The :class:`FixedPowerAgent` at the power with the best mean validation return."""
    powers, returns = sweep_constant_powers(env_id, env_kwargs=env_kwargs)
    return FixedPowerAgent(float(powers[int(np.argmax(returns))]), powers[-1])


def tune_best_constant(env_id, seeds, env_kwargs=None, points=SWEEP_POINTS, beds=()):
    """The constant power with the best :func:`physical_score` over ``points`` powers from 0
    to max_power_w, each on ``seeds`` (on ``beds``, see :func:`score_candidates`); returns
    its tuning record."""
    started = time.perf_counter()
    max_power_w = make_batch_env(env_id, 1, **(env_kwargs or {})).max_power_w
    powers = list(np.linspace(0.0, max_power_w, points))
    scores = score_candidates(lambda members, env: FixedPowerAgent(np.array(members), env.max_power_w),
                              powers, env_id, seeds, env_kwargs, beds=beds)
    best = scores.best()
    procedure = (f"sls_agents.controllers.best_fixed.tune_best_constant: {points} powers evenly spaced from 0 to "
                 f"{max_power_w:g} W, each on {len(scores.seeds)} validation seeds; the best mean score wins")
    return tuning_record({"power_w": float(powers[best])}, procedure, scores, best, started, env_kwargs, beds)
