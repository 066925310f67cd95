"""Where an env step's time goes: the vector env stepped under cProfile, its functions'
own time summed into the parts of the physics, per env-step and as shares of the whole
(``sls-study profile``; docs/performance.md's profile tables).

cProfile sees a compiled kernel as one call, so each kernel's time lands in the part its
module names. Everything cProfile attributes to Python functions of the package and to
numpy is "Python and numpy between the compiled calls"; the profiler's own overhead
inflates that part (about 1 µs a call), which is why the table also gives the step's time
without the profiler (measured right after, so on a loaded machine the two move apart).
"""

import cProfile
import pstats
import time
import warnings
from typing import NamedTuple

import numpy as np

PARTS = (
    ("conduction (RKL2 stages)", ("dem/kernels.py", "dem/integrators.py", "dem/heat.py", "dem/multirate.py")),
    ("latent heat", ("dem/latent_heat.py",)),
    ("consolidation", ("dem/consolidation.py",)),
    ("beam-path lookups (resets)", ("dem/absorption.py", "dem/ray_sums.py", "dem/beam_grid.py", "tasks/hatch.py",
                                    "envs/schedule.py")),
    ("beam deposit and books", ("dem/beam_share.py", "dem/energy.py", "dem/laser.py")),
    ("peak tracking and decomposition", ("envs/tracking.py", "dem/decomposition.py")),
)
"""Each part's name and the package files whose functions' own time it sums; what no file
claims is Python and numpy between the compiled calls."""

BETWEEN = "Python and numpy between the compiled calls"


class ProfileRow(NamedTuple):
    part: str
    share: float
    us_per_env_step: float


class StepProfile(NamedTuple):
    env_id: str
    difficulty: str | None
    num_envs: int
    steps: int
    rows: list
    profiled_ms_per_step: float
    plain_ms_per_step: float


def _part_of(filename):
    path = filename.replace("\\", "/")
    for part, files in PARTS:
        if any(path.endswith(name) for name in files):
            return part
    return BETWEEN


def profile_steps(env_id="sls_env/LayerScan-v1", num_envs=8, steps=300, warm_steps=50, seed=0, difficulty=None):
    """Step the native vector env of ``env_id`` with ``num_envs`` members (at its default
    difficulty, or ``difficulty``) by uniform random
    actions (episodes reset as they end, so resets are counted at their share), first
    ``warm_steps`` unprofiled (compiling and warming the caches), then ``steps`` under
    cProfile, then ``steps`` plain."""
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the envs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        options = {} if difficulty is None else {"difficulty": difficulty}
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **options)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    shape = (num_envs,) + env.single_action_space.shape
    low, high = env.single_action_space.low, env.single_action_space.high

    def actions():
        return rng.uniform(low, high, shape).astype(env.single_action_space.dtype)

    for _ in range(warm_steps):
        env.step(actions())
    profiler = cProfile.Profile()
    started = time.perf_counter()
    profiler.enable()
    for _ in range(steps):
        env.step(actions())
    profiler.disable()
    profiled_s = time.perf_counter() - started
    started = time.perf_counter()
    for _ in range(steps):
        env.step(actions())
    plain_s = time.perf_counter() - started
    env.close()
    totals = {part: 0.0 for part, _ in PARTS}
    totals[BETWEEN] = 0.0
    stats = pstats.Stats(profiler)
    for (filename, _line, _name), (_calls, _primitive, own_s, _cumulative, _callers) in stats.stats.items():
        totals[_part_of(filename)] += own_s
    whole = sum(totals.values())
    env_steps = steps * num_envs
    rows = [ProfileRow(part, seconds / whole, seconds / env_steps * 1e6)
            for part, seconds in totals.items()]
    rows.sort(key=lambda row: -row.share)
    return StepProfile(env_id, difficulty, num_envs, steps, rows, profiled_s / steps * 1e3, plain_s / steps * 1e3)


def format_profile(profile):
    """The profile as a Markdown table, its step time without the profiler in the heading."""
    lines = [
        f"{profile.env_id}{'' if profile.difficulty is None else ' ' + profile.difficulty}, "
        f"{profile.num_envs}-member vector env, {profile.steps} steps of random power: "
        f"{profile.plain_ms_per_step:.2f} ms a vector step "
        f"({profile.plain_ms_per_step / profile.num_envs * 1e3:.0f} µs an env-step; "
        f"{profile.profiled_ms_per_step:.2f} ms under the profiler)",
        "",
        "| part | share | µs per env-step, profiled |",
        "|---|---|---|",
    ]
    for row in profile.rows:
        lines.append(f"| {row.part} | {row.share:.0%} | {row.us_per_env_step:.0f} |")
    return "\n".join(lines)
