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
    """The test processes compile the engine's kernels for those tasks, single and
    batched, before their first tests, so that they are in numba's cache by the time a
    subprocess needs them: from an empty cache (a fresh clone) a command started by a test
    otherwise compiles them again itself, inside the test's time limits. With a warm cache
    this only loads them.

    The workers share the tasks out (worker i warms every n-th from the i-th), since the
    cache is on one disk: numba looks in it before it compiles a signature, but two
    workers starting on an empty cache each compile what the other has not written yet.
    When each warmed both tasks, in opposite orders, both still compiled one signature of
    18 s (a fresh clone's suite, counted by a compile listener)."""
    import gymnasium as gym
    import numpy as np

    import sls_env  # noqa: F401 (registers the envs)

    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    runs = [(env_id, difficulty, members) for env_id, difficulty in WARMED_TASKS[index::workers]
            for members in (1, 2, None)]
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
