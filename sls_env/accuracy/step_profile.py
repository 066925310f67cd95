"""Where an env step's time goes: the vector env stepped under cProfile, its functions'
own time summed into the parts of the physics, per env-step and as shares of the whole
(``sls-study profile``; docs/performance.md's profile tables).

cProfile sees a compiled kernel as one call, so each kernel's time lands in the part its
module names. Everything cProfile attributes to Python functions of the package and to
numpy is "Python and numpy between the compiled calls"; the profiler's own overhead
inflates that part (about 1 µs a call), which is why the table also gives the step's time
without the profiler (measured right after, so on a loaded machine the two move apart).
A moving beam's env runs a step's substeps as one compiled call
(:mod:`~sls_env.envs.moving_step`), which cProfile cannot split: the profile runs them as
separate calls, the same kernels on the same numbers, and gives the plain step's time
both ways. Under the multirate preset (``fidelity="multirate"``) it also splits the step
into its phases: the split of the bed, the near set's substeps, the far field's one step
and the rest (peak tracking over the bed, the books, the Python around them), which is
what bounds the preset's gain: the near set's substeps cost what they cost however cheap
the far field becomes.
"""

import cProfile
import pstats
import time
import warnings
from typing import NamedTuple

import numpy as np

PARTS = (
    ("conduction (RKL2 stages)", ("dem/kernels.py", "dem/integrators.py", "dem/heat.py", "dem/multirate.py")),
    ("latent heat", ("dem/latent_heat.py", "dem/melt_lanes.py")),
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


MULTIRATE_PHASES = (
    ("the split of the bed (near set and its operator)", "open_step"),
    ("the near set's substeps (conduction, melt, necks)", "substep"),
    ("the far field's step, its melt and necks, the dose completed", "close_step"),
)
"""Each phase of a multirate control step and the :class:`~sls_env.dem.multirate.MultirateStep`
method whose time (with what it calls) it is; what they leave is the rest of the step."""

MULTIRATE_REST = "the rest: peak tracking over the bed at every substep, the books, Python"


class StepProfile(NamedTuple):
    env_id: str
    difficulty: str | None
    num_envs: int
    steps: int
    rows: list
    profiled_ms_per_step: float
    plain_ms_per_step: float
    """Without the profiler, the substeps as separate calls (as profiled)."""
    fused_ms_per_step: float | None
    """Without the profiler, the substeps as one compiled call (None where a step has
    no such call: a still beam, the multirate preset)."""
    fidelity: str | None = None
    phases: list | None = None
    """Under the multirate split, its phases (:data:`MULTIRATE_PHASES` and the rest) as
    rows; else None."""


def _part_of(filename):
    path = filename.replace("\\", "/")
    for part, files in PARTS:
        if any(path.endswith(name) for name in files):
            return part
    return BETWEEN


def profile_steps(env_id="sls_env/LayerScan-v1", num_envs=8, steps=300, warm_steps=50, seed=0, difficulty=None,
                  fidelity=None):
    """Step the native vector env of ``env_id`` with ``num_envs`` members (at its default
    difficulty, or ``difficulty``; at its default fidelity preset, or ``fidelity``) by
    uniform random actions (episodes reset as they end, so resets are counted at their
    share), first ``warm_steps`` unprofiled (compiling and
    warming the caches), then ``steps`` under cProfile and ``steps`` plain. cProfile sees
    one compiled call as one function, so where the env runs its substeps as one call
    (a moving beam: :mod:`~sls_env.envs.moving_step`) it first steps ``steps`` plain
    that way, then runs them as separate calls
    (:meth:`~sls_env.envs.core.EpisodeBatch.unfuse_substeps`: the same kernels on the
    same numbers) for ``warm_steps`` more and the profiled and plain steps. The two
    plain times come one after the other, on different stretches of the episodes, not
    alternated (``python -m sls_env.accuracy.fused_substeps`` compares the two ways)."""
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the envs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        options = {} if difficulty is None else {"difficulty": difficulty}
        if fidelity is not None:
            options["fidelity"] = fidelity
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **options)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    shape = (num_envs,) + env.single_action_space.shape
    low, high = env.single_action_space.low, env.single_action_space.high

    def actions():
        return rng.uniform(low, high, shape).astype(env.single_action_space.dtype)

    def plain_s():
        started = time.perf_counter()
        for _ in range(steps):
            env.step(actions())
        return time.perf_counter() - started

    for _ in range(warm_steps):
        env.step(actions())
    batch = env.unwrapped._batch
    fused_s = plain_s() if batch.fuses_substeps else None
    if fused_s is not None:  # the separate calls load their kernels on their first steps
        batch.unfuse_substeps()
        for _ in range(warm_steps):
            env.step(actions())
    profiler = cProfile.Profile()
    started = time.perf_counter()
    profiler.enable()
    for _ in range(steps):
        env.step(actions())
    profiler.disable()
    profiled_s = time.perf_counter() - started
    unfused_s = plain_s()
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
    split = batch.splits_multirate
    return StepProfile(env_id, difficulty, num_envs, steps, rows, profiled_s / steps * 1e3, unfused_s / steps * 1e3,
                       None if fused_s is None else fused_s / steps * 1e3, fidelity,
                       _multirate_phases(stats, whole, env_steps) if split else None)


def _multirate_phases(stats, whole_s, env_steps):
    """The multirate phases' rows: each phase's method's time with its callees."""
    spent = {name: 0.0 for _, name in MULTIRATE_PHASES}
    for (filename, _line, name), (_calls, _primitive, _own_s, cumulative_s, _callers) in stats.stats.items():
        if filename.replace("\\", "/").endswith("dem/multirate.py") and name in spent:
            spent[name] += cumulative_s
    rows = [ProfileRow(phase, spent[name] / whole_s, spent[name] / env_steps * 1e6) for phase, name in MULTIRATE_PHASES]
    rest_s = whole_s - sum(spent.values())
    rows.append(ProfileRow(MULTIRATE_REST, rest_s / whole_s, rest_s / env_steps * 1e6))
    return rows


def format_profile(profile):
    """The profile as a Markdown table, its step time without the profiler in the heading."""
    fused = profile.fused_ms_per_step is not None
    separate = ", its substeps as separate compiled calls" if fused else ""
    as_stepped = (f"; {profile.fused_ms_per_step:.2f} ms with its substeps in one compiled call, as the env steps"
                  if fused else "")
    preset = "" if profile.fidelity is None else f", fidelity {profile.fidelity!r}"
    lines = [
        f"{profile.env_id}{'' if profile.difficulty is None else ' ' + profile.difficulty}{preset}, "
        f"{profile.num_envs}-member vector env, {profile.steps} steps of random power{separate}: "
        f"{profile.plain_ms_per_step:.2f} ms a vector step "
        f"({profile.plain_ms_per_step / profile.num_envs * 1e3:.0f} µs an env-step; "
        f"{profile.profiled_ms_per_step:.2f} ms under the profiler{as_stepped})",
        "",
        "| part | share | µs per env-step, profiled |",
        "|---|---|---|",
    ]
    for row in profile.rows:
        lines.append(f"| {row.part} | {row.share:.0%} | {row.us_per_env_step:.0f} |")
    if profile.phases is not None:
        lines += ["", "The multirate step by phase (each with what it calls):", "",
                  "| phase | share | µs per env-step, profiled |", "|---|---|---|"]
        for row in profile.phases:
            lines.append(f"| {row.part} | {row.share:.0%} | {row.us_per_env_step:.0f} |")
    return "\n".join(lines)
