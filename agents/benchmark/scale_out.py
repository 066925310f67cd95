"""How much faster a sweep runs on Ray than in this process: ``python -m sls_agents.benchmark.scale_out``.

Times the same sweep of PPO training cells (one per training seed, each trained and
then evaluated on the test seeds as ``sls-benchmark run`` does) in this process, one
cell after the other, and on a new local Ray instance, the two interleaved for
``--repeats`` rounds so that both meet the same load from other work. Each Ray round
starts its instance before the timer (its start is printed apart) and shuts it down
after; the timed part includes the workers' own start-up and imports. Prints each
round, the median and spread of the speed-up, and the load average, and checks that
both ways give the same rows. A measurement, not a test: nothing is asserted about time.
"""

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Sequence

from ..common.ray_session import ray_session
from ..common.seeds import TEST_SEED_BASE
from ..learning.arguments import parse_args
from .cells import Cell, model_folder
from .executors import InProcess, OnRay, run_sweep

ENV_ID = "sls_env/ScanTrack-v1"
DIFFICULTY = "hard"


def sweep_cells(out, training_seeds, total_timesteps, test_seeds):
    """One PPO cell per training seed, trained with sls-train's defaults into ``out``."""
    cells = []
    for seed in training_seeds:
        folder = model_folder(out, ENV_ID, DIFFICULTY, "ppo", seed)
        args = parse_args(["--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seed", str(seed), "--total-timesteps",
                           str(total_timesteps), "--out", str(folder), "--no-progress-bar"])
        cells.append(Cell(ENV_ID, DIFFICULTY, "test", tuple(test_seeds), "ppo", training_seed=seed, training=args,
                          model_source=str(folder)))
    return cells


def timed_sweep(cells, out, executor):
    started = time.perf_counter()
    records, failures = run_sweep(cells, out, executor, progress=False)
    if failures:
        raise RuntimeError(f"cells failed: {', '.join(outcome['error'] for outcome in failures.values())}")
    return time.perf_counter() - started, {key: record["rows"] for key, record in records.items()}


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sls_agents.benchmark.scale_out",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=4, help="training seeds, one cell each (default: %(default)s)")
    parser.add_argument("--total-timesteps", type=int, default=98_304,
                        help="env steps each cell trains (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds of both sweeps (default: %(default)s)")
    parser.add_argument("--num-cpus", type=int, default=2, help="CPUs of the Ray instance (default: %(default)s)")
    args = parser.parse_args(argv)
    test_seeds = range(TEST_SEED_BASE, TEST_SEED_BASE + 20)
    ratios, local_times, ray_times = [], [], []
    print(f"{args.cells} cells of PPO on {ENV_ID} {DIFFICULTY}, {args.total_timesteps} training steps each "
          f"(sls-train's defaults otherwise) and 20 test episodes; Ray with {args.num_cpus} CPUs; "
          f"{os.cpu_count()} cores here")
    for repeat in range(1, args.repeats + 1):
        load_before = os.getloadavg()[0]
        with tempfile.TemporaryDirectory(prefix="scale-out-bench-") as scratch:
            local_out, ray_out = os.path.join(scratch, "in-process"), os.path.join(scratch, "ray")
            local_s, local_rows = timed_sweep(sweep_cells(local_out, range(args.cells), args.total_timesteps,
                                                          test_seeds), local_out, InProcess())
            started = time.perf_counter()
            with ray_session(num_cpus=args.num_cpus) as ray:
                start_s = time.perf_counter() - started
                ray_s, ray_rows = timed_sweep(sweep_cells(ray_out, range(args.cells), args.total_timesteps, test_seeds),
                                              ray_out, OnRay(ray))
        same = "same rows" if ray_rows == local_rows else "ROWS DIFFER"
        ratios.append(local_s / ray_s)
        local_times.append(local_s)
        ray_times.append(ray_s)
        print(f"round {repeat}: in this process {local_s:.1f} s, on Ray {ray_s:.1f} s (+ {start_s:.1f} s to start it): "
              f"{ratios[-1]:.2f}×, or {local_s / (ray_s + start_s):.2f}× with the start; {same}; load average "
              f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after", flush=True)
    print(f"speed-up over {args.repeats} rounds: median {statistics.median(ratios):.2f}×, spread "
          f"{min(ratios):.2f}–{max(ratios):.2f}× (in this process median {statistics.median(local_times):.1f} s, on "
          f"Ray {statistics.median(ray_times):.1f} s)")


if __name__ == "__main__":
    main()
