"""Ray, for the commands that run their work on it: optional (``pip install
'sls_env[ray]'``) and imported only when asked for, with one message saying how to
install it."""

import contextlib
import os

RAY_EXTRA = "pip install 'sls_env[ray]'"


class RayMissing(Exception):
    """Ray was asked for but does not import; the message says how to install it."""


def import_ray(flag="--ray"):
    """The ``ray`` module, or :class:`RayMissing` naming ``flag`` and the extra."""
    try:
        import ray
    except ImportError as error:
        raise RayMissing(f"{flag} needs Ray, which is not installed (or does not import: {error}); install it with: "
                         f"{RAY_EXTRA}") from None
    return ray


@contextlib.contextmanager
def ray_session(address=None, num_cpus=None, flag="--ray"):
    """Ray, connected: to the cluster at ``address``, else to a new local instance of
    ``num_cpus`` CPUs (default: every core), which is shut down on leaving. A Ray already
    initialised in this process (a test's, a notebook's) is used as it is and left up."""
    ray = import_ray(flag)
    if ray.is_initialized():
        yield ray
        return
    # one line per worker line: Ray's de-duplication would fold the cells' lines together
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    options = {"address": address} if address else {"num_cpus": num_cpus or os.cpu_count()}
    ray.init(**options, include_dashboard=False, log_to_driver=True, logging_level="warning")
    try:
        yield ray
    finally:
        ray.shutdown()
