"""What LayerScan-v0's beam substeps buy and cost: the same episodes with the beam moved
in longer or shorter substeps, each against a split finer than the env's own.

A moving beam is held at one position through each beam substep (its footprint looked up
at the substep's middle), and every substep is its own advance of the temperatures, the
melt and the necks. LayerScan moves its beam at most one median particle radius, 30 µm,
per substep (:data:`~sls_env.tasks.layer_scan.LAYER_SUBSTEP_TRAVEL_M`): 7 substeps per
0.1 ms control step at 2 m/s. Coarser substeps cost fewer advances and hold the beam
still over longer stretches of its path, so that a particle's dwell under it is rounded
to a substep; this study measures both sides of that trade. The deviation is taken over
every particle at every observation, so it includes the rounding of the dwell near the
edges of the track, where it is largest.

The timings answer a second question: how fast could SB3 PPO train on LayerScan at each
split, if its own updates and rollout bookkeeping cost nothing? PPO cannot take env steps
faster than the env makes them, so the vector env's env-steps/s ÷ Pendulum-v1's PPO
training steps/s (the baseline of ``sls-bench`` row f, measured in turns with it) bounds
row f's ratio from above, for a policy whose powers cost the env what random ones do
(lower powers melt less, which consolidation then has less to follow).
"""

import time
from dataclasses import dataclass, field
from statistics import median

import numpy as np

from ..envs.layer_scan import LayerScanEnv, LayerScanVectorEnv
from ..tasks.layer_scan import LAYER_SUBSTEP_TRAVEL_M, LayerScanTask
from .timing import interleaved_samples

REFERENCE_TRAVEL_M = 7.5e-6
"""The finest split, m of beam travel per substep (a quarter of the env's): every other
split is measured against it."""

TRAVELS_M = (15e-6, LAYER_SUBSTEP_TRAVEL_M, 60e-6, 100e-6, 200e-6)
"""The splits compared with the reference, m per substep: from half the env's 30 µm to
one substep per control step (200 µm, the beam's radius, at 2 m/s)."""

QUICK_TRAVELS_M = (LAYER_SUBSTEP_TRAVEL_M, 200e-6)
"""A smoke run's splits."""

POLICIES = ("random", "constant")
"""The power sequences every split runs: uniform random actions in [−1, 1] from the
episode's seed, and a constant half of the maximum power (15 W)."""

PENDULUM_PPO = "Pendulum-v1 PPO"
"""The PPO baseline's name among the timed workloads."""

VECTOR_ENVS = 8
"""Members of the vector env whose env-steps/s are timed: row f's eight."""


def layer_scan_task(travel_m):
    """LayerScan's task with the beam moved at most ``travel_m`` per substep."""
    if not travel_m > 0.0:
        raise ValueError(f"travel_m must be a positive distance in m, got {travel_m!r}")
    return type(f"LayerScanTask{travel_m * 1e6:g}um", (LayerScanTask,), {"substep_travel_m": float(travel_m)})


def layer_scan_env(travel_m, num_envs=None, **kwargs):
    """A LayerScan-v0 env (the vector env with ``num_envs``) whose beam moves at most
    ``travel_m`` per substep; every other setting as ``kwargs`` give it."""
    task = layer_scan_task(travel_m)
    if num_envs is None:
        return type("LayerScanStudyEnv", (LayerScanEnv,), {"task_class": task})(**kwargs)
    return type("LayerScanStudyVectorEnv", (LayerScanVectorEnv,), {"task_class": task})(num_envs=num_envs, **kwargs)


def _action(policy, rng):
    if policy == "random":
        return rng.uniform(-1.0, 1.0, size=(1,)).astype(np.float32)
    return np.zeros(1, dtype=np.float32)


def run_episode(env, seed, policy):
    """One episode: ``(temperatures (steps + 1, N) °C, final info, wall s per step)``; the
    power sequence depends on the seed and the policy only, never on the split."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    temperatures = [env.physics.temperature_c[0].copy()]
    wall_s, steps = 0.0, 0
    while True:
        action = _action(policy, rng)
        started = time.perf_counter()
        _, _, terminated, truncated, info = env.step(action)
        wall_s += time.perf_counter() - started
        steps += 1
        temperatures.append(env.physics.temperature_c[0].copy())
        if terminated or truncated:
            return np.array(temperatures), info, wall_s / steps


@dataclass
class SplitResult:
    """One split's episodes against the reference's: ``deviation_k`` the largest
    |T − T_ref| over every particle and observation of each episode, ``sintered`` and
    ``degraded`` the differences in the episode's share of targets sintered without
    degradation and its degraded particles per target, ``energy`` the relative difference in the
    laser energy delivered (the laser fires or not by substep, so a split whose substeps
    straddle the path's end delivers a little more or less); ``step_s`` the single env's wall time per step of each
    episode and ``vector_step_s`` the vector env's per env-step, in repeats."""

    travel_m: float
    substeps: int
    deviation_k: list = field(default_factory=list)
    sintered: list = field(default_factory=list)
    degraded: list = field(default_factory=list)
    energy: list = field(default_factory=list)
    step_s: list = field(default_factory=list)
    vector_step_s: list = field(default_factory=list)

    @property
    def reference(self):
        return self.travel_m == REFERENCE_TRAVEL_M


@dataclass
class SubstepStudy:
    """Every split's results, the reference first, the PPO baseline's training steps/s
    in repeats (empty when SB3 is not installed), and the vector env steps each timed
    round took."""

    difficulty: str
    seeds: tuple
    splits: list
    pendulum_ppo_steps_per_s: list
    vector_steps: int = 0

    def bound_on_row_f(self, split):
        """The split's vector env-steps/s ÷ Pendulum-v1 PPO training steps/s (medians), or
        None without a PPO baseline."""
        if not self.pendulum_ppo_steps_per_s or not split.vector_step_s:
            return None
        return (1.0 / median(split.vector_step_s)) / median(self.pendulum_ppo_steps_per_s)


def _vector_work(env, steps):
    """A callable stepping ``env`` ``steps`` times (through its episodes' ends, so that its
    resets count as they do in training) with random actions of a fixed stream; returns the
    env-steps it made."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(steps, env.num_envs, 1)).astype(np.float32)

    def work():
        for action in actions:
            env.step(action)
        return steps * env.num_envs

    env.reset(seed=0)
    work()  # a first pass outside the timing fills the caches and starts the episodes anew
    return work


def run_study(difficulty="easy", seeds=(0, 1, 2), travels_m=TRAVELS_M, vector_steps=102, repeats=3,
              pendulum_ppo=None, progress=None):
    """Run every policy on every seed at the reference split and at each of ``travels_m``,
    in turns (split after split for each episode, so that background load hits them alike),
    then time the vector env at each split and, with ``pendulum_ppo`` (a callable doing a
    stretch of Pendulum-v1 PPO training and returning its steps), the PPO baseline, in turns
    over ``repeats`` rounds. ``progress`` is called with a short label after each piece."""
    travels = (REFERENCE_TRAVEL_M, *(t for t in travels_m if t != REFERENCE_TRAVEL_M))
    envs = {travel: layer_scan_env(travel, difficulty=difficulty) for travel in travels}
    splits = {travel: SplitResult(travel, envs[travel]._batch.beam_substeps) for travel in travels}
    for seed in seeds:
        for policy in POLICIES:
            episodes = {}
            for travel in travels:
                episodes[travel] = run_episode(envs[travel], seed, policy)
                if progress:
                    progress(f"{travel * 1e6:g} µm, seed {seed}, {policy}")
            reference_t, reference_info, _ = episodes[REFERENCE_TRAVEL_M]
            for travel, (temperatures, info, step_s) in episodes.items():
                split = splits[travel]
                split.deviation_k.append(float(np.abs(temperatures - reference_t).max()))
                split.sintered.append(info["sintered_without_degradation"]
                                      - reference_info["sintered_without_degradation"])
                split.degraded.append(info["degraded_per_target"] - reference_info["degraded_per_target"])
                split.energy.append(info["energy_delivered_j"] / reference_info["energy_delivered_j"] - 1.0)
                split.step_s.append(step_s)
    for env in envs.values():
        env.close()
    ppo_rates = []
    if vector_steps:
        vectors = {travel: layer_scan_env(travel, num_envs=VECTOR_ENVS, difficulty=difficulty) for travel in travels}
        works = {travel: _vector_work(env, vector_steps) for travel, env in vectors.items()}
        if pendulum_ppo is not None:
            works[PENDULUM_PPO] = pendulum_ppo
        samples = interleaved_samples(works, repeats, (lambda: progress("vector env timings")) if progress else None)
        for travel in travels:
            splits[travel].vector_step_s = [1.0 / rate for rate in samples[travel]]
        ppo_rates = samples.get(PENDULUM_PPO, [])
        for env in vectors.values():
            env.close()
    return SubstepStudy(difficulty, tuple(seeds), [splits[t] for t in travels], ppo_rates, vector_steps)
