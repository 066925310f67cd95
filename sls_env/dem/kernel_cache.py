"""numba's disk cache made safe: for processes that compile at the same time, and for
processes that only load.

numba keeps a cached function's compiled signatures in an index file that maps each
signature to a numbered data file. To save a new signature it reads the index, takes the
lowest number the index does not list, and writes the index and then the data file
(``numba.core.caching.IndexDataCacheFile.save``). Each write is atomic, the pair is not:
two processes that compile two signatures of one function at once both read the same
index, both take the same number, and the last data file written is then listed under the
other's signature too. A later process that loads that signature runs code compiled for
other argument types, and segfaults. This happens whenever fresh kernels compile in
parallel: the test suite's workers on a new checkout, or two Ray workers of
``sls-benchmark --ray`` after an install.

:func:`lock_kernel_cache` serialises each function's cache reads and writes across
processes with an exclusive ``flock`` on a lock file beside its index, so that an index
and the data files it lists always belong together. Where no lock can be taken (no
``fcntl``, a cache folder this process cannot write) the cache works as numba's own.

A cached kernel that calls a parallel one (the conduction step's threaded heat rows) has
a second hazard: loaded from the disk cache into a process whose threading layer numba
never launched, it segfaults (numba issues 8578 and 9938: loading does not run the
parallel callee's start-up). A process that compiles launches the layer on the way, one
that only loads does not: a fresh Ray worker evaluating a baseline did, and crashed.
:func:`launch_threading_layer` launches it at the engine's import, before any kernel.
"""

import functools
import os

import numba
from numba.core.caching import IndexDataCacheFile

try:
    import fcntl
except ImportError:  # not on this platform: numba's cache as it is
    fcntl = None

_LOCKED = "_sls_env_locked"


def _serialised(method):
    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        try:
            handle = open(os.path.join(self._cache_path, self._index_name + ".lock"), "a+b")
        except OSError:  # a cache folder that cannot be written cannot be raced in either
            return method(self, *args, **kwargs)
        with handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            return method(self, *args, **kwargs)  # closing the file releases the lock

    setattr(locked, _LOCKED, True)
    return locked


def lock_kernel_cache() -> bool:
    """Make every numba cache of this process take the lock (once; later calls do
    nothing). Returns whether the cache is locked."""
    if fcntl is None:
        return False
    for name in ("save", "load"):
        method = getattr(IndexDataCacheFile, name)
        if not getattr(method, _LOCKED, False):
            setattr(IndexDataCacheFile, name, _serialised(method))
    return True


def launch_threading_layer() -> int:
    """Launch numba's threads now (a no-op once launched); returns their number."""
    return numba.get_num_threads()
