"""What running a moving beam's substeps as one compiled call wins: the same env stepped
with its substeps fused (:mod:`sls_env.envs.moving_step`, as the envs step) and as
separate calls from Python (:meth:`~sls_env.envs.core.EpisodeBatch.unfuse_substeps`),
in one process, in alternating blocks of steps of random power, so that a noisy machine
slows both alike.

``python -m sls_env.accuracy.fused_substeps`` prints each case's milliseconds a vector
step both ways and the loop's time over the fused one, block by block, as the median and
range over the blocks. The two give the same numbers to the bit
(tests/test_moving_step.py), so only the time differs.
"""

import argparse
import sys
import time
import warnings

import numpy as np

from ..tasks.randomization import DIFFICULTIES
from .timing import median_and_range

DEFAULT_CASES = ("sls_env/LayerScan-v1:easy:8", "sls_env/LayerScan-v1:easy:1", "sls_env/LayerScan-v1:hard:8",
                 "sls_env/ScanTrack-v2:hard:1", "sls_env/ScanTrack-v1:hard:64")
"""``env_id:difficulty:members`` of each case: the training recipe's 8-member LayerScan
vector env at a fixed and a drawn path, a single LayerScan env, a single ScanTrack env
(a cheap step, where the Python weighs most) and sls-bench row g's 64-member batch."""


class NotFused(ValueError):
    """An env whose steps do not run their substeps as one call (a still beam's steps
    are one call of their own), so that there is nothing to compare."""


def parse_case(text):
    """``(env_id, difficulty, members)`` of ``env_id:difficulty:members``, or a
    ValueError saying what is wrong."""
    parts = text.rsplit(":", 2)
    if len(parts) != 3:
        raise ValueError(f"a case is env_id:difficulty:members, e.g. sls_env/LayerScan-v1:easy:8; got {text!r}")
    env_id, difficulty, members = parts
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"a case's difficulty must be one of {', '.join(DIFFICULTIES)}, got {difficulty!r} "
                         f"in {text!r}")
    if not members.isdigit() or int(members) < 1:
        raise ValueError(f"a case's members must be a whole number of at least 1, got {members!r} in {text!r}")
    return env_id, difficulty, int(members)


def time_case(env_id, difficulty, members, blocks, seconds_a_block=0.4, warm_steps=20, seed=0):
    """``(fused_ms, looped_ms)``: each a list over ``blocks`` rounds of the milliseconds a
    vector step of two copies of the env, one stepping its substeps fused and one as
    separate calls, alternating which goes first; each block lasts about
    ``seconds_a_block``."""
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the envs)

    copies = []
    for fused in (True, False):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make_vec(env_id, num_envs=members, vectorization_mode="vector_entry_point",
                               difficulty=difficulty)
        batch = env.unwrapped._batch
        if not batch.fuses_substeps:
            raise NotFused(f"{env_id} does not fuse its substeps (a still beam steps in one call of its own); "
                           f"give an env whose beam moves")
        if not fused:
            batch.unfuse_substeps()
        env.reset(seed=seed)
        copies.append((env, np.random.default_rng(seed)))
    shape = (members, *copies[0][0].single_action_space.shape)

    def step(env, rng, count):
        actions = rng.uniform(-1.0, 1.0, (count, *shape)).astype(np.float32)
        started = time.perf_counter()
        for action in actions:
            env.step(action)
        return time.perf_counter() - started

    for env, rng in copies:
        step(env, rng, warm_steps)
    steps = max(3, int(seconds_a_block / (step(*copies[0], 5) / 5)))
    times = ([], [])
    for block in range(blocks):
        for which in ((0, 1) if block % 2 == 0 else (1, 0)):
            times[which].append(step(*copies[which], steps) / steps * 1e3)
    for env, _ in copies:
        env.close()
    return times


def report(results):
    """The Markdown table of ``[(case, fused_ms, looped_ms)]``."""
    lines = ["| case | fused, ms a vector step | loop in Python | loop ÷ fused, per block |", "|---|---|---|---|"]
    for (env_id, difficulty, members), fused, looped in results:
        ratios = [b / a for a, b in zip(fused, looped)]
        lines.append(f"| {env_id.removeprefix('sls_env/')} {difficulty}, {members} member{'s' * (members > 1)} | "
                     f"{median_and_range(fused, digits=3)} | {median_and_range(looped, digits=3)} | "
                     f"{median_and_range(ratios, digits=3)} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m sls_env.accuracy.fused_substeps",
        description="Time moving-beam envs with their substeps in one compiled call (as they step) against the "
                    "same substeps called one by one from Python, in alternating blocks in one process, and print "
                    "the median and range over the blocks (about a minute with the defaults).")
    parser.add_argument("--case", nargs="+", default=list(DEFAULT_CASES), metavar="ENV:DIFFICULTY:MEMBERS",
                        help="cases to time (default: %(default)s)")
    parser.add_argument("--blocks", type=int, default=9, help="alternated blocks a case, each way (default: 9)")
    args = parser.parse_args(argv)
    if args.blocks < 1:
        parser.error(f"--blocks must be at least 1, got {args.blocks}")
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the envs)

    try:
        cases = [parse_case(text) for text in args.case]
    except ValueError as error:
        parser.error(str(error))
    for env_id, _, _ in cases:
        if env_id not in gym.registry or not env_id.startswith("sls_env/"):
            parser.error(f"a case's env must be a registered sls_env env, got {env_id!r}")
    results = []
    for case in cases:
        try:
            fused, looped = time_case(*case, blocks=args.blocks)
        except NotFused as error:
            parser.error(str(error))
        results.append((case, fused, looped))
    print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
