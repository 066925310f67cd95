"""Fixtures shared by test modules."""

import os

import pytest


@pytest.fixture(scope="module")
def ray_instance():
    """A local Ray of two CPUs for one module's tests, shut down after them; the
    stand-in agents travel to its workers by value (they cannot import tests/)."""
    import ray
    import stand_in_agents

    ray.cloudpickle.register_pickle_by_value(stand_in_agents)
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")  # every worker line, not folded together
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


WARMED_TASKS = (("sls_env/ScanTrack-v1", "hard"), ("sls_env/StaticSpot-v1", "easy"))
"""The tasks the commands' interrupt tests run in subprocesses (tests/test_agent_interrupts.py)."""


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Each test process compiles the engine's kernels for those tasks, single and batched,
    before its first test, so that they are in numba's cache by the time a subprocess
    needs them: from an empty cache (a fresh clone) a command started by a test otherwise
    compiles them again itself, inside the test's time limits. With a warm cache this
    only loads them.

    Every other worker warms them in the opposite order: numba looks in its disk cache
    before it compiles a signature, so two workers starting on an empty cache each compile
    what the other has not written yet, where in the same order both compiled everything
    (two workers' warm-up 73 s → 55–60 s of wall, two alternated rounds)."""
    import gymnasium as gym
    import numpy as np

    import sls_env  # noqa: F401 (registers the envs)

    runs = [(env_id, difficulty, members) for env_id, difficulty in WARMED_TASKS for members in (1, 2, None)]
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    if worker[2:].isdigit() and int(worker[2:]) % 2:
        runs.reverse()
    for env_id, difficulty, members in runs:
        if members is None:
            single = gym.make(env_id, difficulty=difficulty)
            single.reset(seed=0)
            single.step(np.zeros(1, np.float32))
            single.close()
            continue
        env = gym.make_vec(env_id, num_envs=members, vectorization_mode="vector_entry_point", difficulty=difficulty)
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.zeros((members, 1), np.float32))
        env.close()
