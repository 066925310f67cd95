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
