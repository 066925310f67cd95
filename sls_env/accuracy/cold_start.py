"""What a fresh install's first step costs: the envs' first steps in a new process with
an empty kernel cache, and again with the cache that process filled.

``python -m sls_env.accuracy.cold_start`` starts, for each run, one Python process on an
empty numba cache folder of its own and then a second on the folder the first filled.
Each makes, resets and steps the envs named (in that order, as one process would), and
reports the seconds from ``gym.make`` to the end of the first step, and of them the
seconds numba spent compiling (its outermost compilations, from its compile events).
It prints each figure's median and range over the runs. The kernels are the same in
both processes, so the gap between the two is what the disk cache saves.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

from .timing import median_and_range

DEFAULT_ENVS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v2", "sls_env/LayerScan-v2")

_PROBE = r"""
import json, sys, time
from numba.core import event

compiling = [0.0]


class Outermost(event.Listener):
    def __init__(self):
        self.open = []

    def on_start(self, compile_event):
        self.open.append(time.perf_counter())

    def on_end(self, compile_event):
        started = self.open.pop()
        if not self.open:
            compiling[0] += time.perf_counter() - started


event.register("numba:compile", Outermost())
import gymnasium as gym
import numpy as np
import sls_env  # noqa: F401

for env_id, members in json.loads(sys.argv[1]):
    start, compiled = time.perf_counter(), compiling[0]
    env = gym.make_vec(env_id, num_envs=members, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    env.step(np.zeros((members, *env.single_action_space.shape), env.single_action_space.dtype))
    env.close()
    print(json.dumps([env_id, members, time.perf_counter() - start, compiling[0] - compiled]), flush=True)
"""


def first_steps(runs, cache_dir):
    """``[(env_id, members, seconds, compiling_s)]`` of one process that makes, resets and
    steps each ``(env_id, members)`` of ``runs`` in turn, its numba cache in ``cache_dir``
    (None: the cache this process uses)."""
    environment = dict(os.environ)
    if cache_dir is not None:
        environment["NUMBA_CACHE_DIR"] = str(cache_dir)
    environment.setdefault("PYTHONWARNINGS", "ignore")
    result = subprocess.run([sys.executable, "-c", _PROBE, json.dumps([list(run) for run in runs])],
                            capture_output=True, text=True, env=environment)
    if result.returncode != 0:
        raise RuntimeError(f"the first-step process failed ({result.returncode}):\n{result.stderr[-2000:]}")
    return [tuple(json.loads(line)) for line in result.stdout.splitlines() if line.startswith("[")]


def cold_and_warm(runs, repeats):
    """``{"cold": [...], "warm": [...]}``, each a list over ``repeats`` of
    :func:`first_steps`: cold on a new empty cache folder, warm on the folder it filled."""
    samples = {"cold": [], "warm": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="sls-cold-start-") as cache:
            samples["cold"].append(first_steps(runs, cache))
            samples["warm"].append(first_steps(runs, cache))
    return samples


def report(samples):
    """The table :func:`cold_and_warm`'s samples make: one line per env and members."""
    lines = ["first step (make, reset, step), seconds: median [min, max] over the runs",
             f"{'env':32s} {'members':>7s}  {'cold':>22s}  {'of it compiling':>22s}  {'warm':>22s}"]
    cold, warm = samples["cold"], samples["warm"]

    def row(label, members, seconds, compiling_s, warm_s):
        return (f"{label:32s} {members:>7}  {median_and_range(seconds):>22s}  {median_and_range(compiling_s):>22s}  "
                f"{median_and_range(warm_s):>22s}")

    for k, (env_id, members, _, _) in enumerate(cold[0]):
        lines.append(row(env_id, members, [run[k][2] for run in cold], [run[k][3] for run in cold],
                         [run[k][2] for run in warm]))
    lines.append(row("all, in one process", "", [sum(step[2] for step in run) for run in cold],
                     [sum(step[3] for step in run) for run in cold], [sum(step[2] for step in run) for run in warm]))
    return "\n".join(lines)


def _members(text):
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"members must be at least 1, got {value}")
    return value


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m sls_env.accuracy.cold_start",
        description="Time the envs' first step in a fresh process on an empty kernel cache (what a fresh "
                    "install pays once) and on the cache it filled, and how much of it is numba compiling.")
    parser.add_argument("--env-id", nargs="+", default=list(DEFAULT_ENVS), metavar="ID",
                        help="envs to step, in this order, in one process (default: %(default)s)")
    parser.add_argument("--members", nargs="+", type=_members, default=[1], metavar="B",
                        help="batch sizes of each env's vector env, each stepped in turn (default: 1)")
    parser.add_argument("--runs", type=int, default=3, help="cold and warm processes each (default: 3)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs must be at least 1, got {args.runs}")
    runs = [(env_id, members) for env_id in args.env_id for members in args.members]
    print(report(cold_and_warm(runs, args.runs)))


if __name__ == "__main__":
    main()
