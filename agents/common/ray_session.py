"""Ray, for the commands that run their work on it: optional (``pip install
'sls_env[ray]'``) and imported only when asked for, with one message saying how to
install it."""

import contextlib
import os
import socket

RAY_EXTRA = "pip install 'sls_env[ray]'"

PROBE_TIMEOUT_S = 3.0
"""How long a cluster's head may take to accept a TCP connection before the address is
taken to have nothing listening: a head on a reachable network answers in milliseconds."""


class RayMissing(Exception):
    """Ray was asked for but does not import; the message says how to install it."""


class NothingListening(ConnectionError):
    """No process accepts connections at a Ray address; the message says what to check."""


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
    if address:
        check_listening(address)
    options = {"address": address} if address else {"num_cpus": num_cpus or os.cpu_count()}
    ray.init(**options, include_dashboard=False, log_to_driver=True, logging_level="warning")
    try:
        yield ray
    finally:
        ray.shutdown()


def check_listening(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """A :class:`NothingListening` saying so if nothing accepts a TCP connection at
    ``address`` (``host:port`` or ``ray://host:port``); ``auto`` and addresses without a
    port are left to Ray. Ray itself, given a closed port, waits and then blames what it
    tried last (often its token authentication), which sends one looking in the wrong
    place."""
    host, separator, port = address.removeprefix("ray://").rpartition(":")
    if not separator or not port.isdigit():
        return
    host = host.strip("[]")  # an IPv6 literal
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else (error.strerror or str(error)).lower()
        raise NothingListening(f"nothing answered at {address} ({reason}); check that a Ray head runs there "
                              f"('ray start --head' prints its address) and that the host and port are the ones "
                              f"it printed") from None
