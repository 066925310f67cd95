"""The kernels' disk cache stays whole when processes compile at once: an index and the
data files it lists always belong together (numba's own save reads the index, takes the
lowest free data-file number and writes both, so two savers racing took one number)."""

import pickle
import threading
import time

import pytest
from numba.core.caching import IndexDataCacheFile

import sls_env.dem  # noqa: F401  (installs the lock)
from sls_env.dem.kernel_cache import lock_kernel_cache


def racing_saves(tmp_path, monkeypatch):
    """Two savers of one function's cache, each with its own signature, whose index reads
    are held open long enough for the other to read the same index."""
    real_load_index = IndexDataCacheFile._load_index

    def slow_load_index(self):
        overloads = real_load_index(self)
        time.sleep(0.2)  # the window in which the other saver reads the same index
        return overloads

    monkeypatch.setattr(IndexDataCacheFile, "_load_index", slow_load_index)
    caches = [IndexDataCacheFile(str(tmp_path), "kernels.advance-1.py311", "stamp") for _ in range(2)]
    savers = [threading.Thread(target=cache.save, args=(f"signature {k}", f"code for {k}"))
              for k, cache in enumerate(caches)]
    for saver in savers:
        saver.start()
    for saver in savers:
        saver.join()
    reader = IndexDataCacheFile(str(tmp_path), "kernels.advance-1.py311", "stamp")
    monkeypatch.setattr(IndexDataCacheFile, "_load_index", real_load_index)
    return {key: reader.load(key) for key in ("signature 0", "signature 1")}, reader


def test_two_savers_at_once_each_find_their_own_code(tmp_path, monkeypatch):
    assert lock_kernel_cache()
    loaded, reader = racing_saves(tmp_path, monkeypatch)
    assert loaded == {"signature 0": "code for 0", "signature 1": "code for 1"}
    with open(reader._index_path, "rb") as handle:
        pickle.load(handle)
        _, overloads = pickle.loads(handle.read())
    assert len(set(overloads.values())) == 2  # two data files, one per signature


def test_numbas_own_save_loses_a_signature_when_raced(tmp_path, monkeypatch):
    """The race the lock closes, shown on numba's save without it."""
    for name in ("save", "load"):
        monkeypatch.setattr(IndexDataCacheFile, name, getattr(IndexDataCacheFile, name).__wrapped__)
    loaded, _ = racing_saves(tmp_path, monkeypatch)
    assert loaded != {"signature 0": "code for 0", "signature 1": "code for 1"}


def test_the_lock_is_installed_once(monkeypatch):
    save = IndexDataCacheFile.save
    assert lock_kernel_cache() and lock_kernel_cache()
    assert IndexDataCacheFile.save is save
    assert not hasattr(save.__wrapped__, "__wrapped__")


@pytest.mark.parametrize("method", ["save", "load"])
def test_a_cache_folder_that_cannot_be_written_is_read_as_numba_reads_it(tmp_path, method, monkeypatch):
    cache = IndexDataCacheFile(str(tmp_path / "missing"), "kernels.advance-1.py311", "stamp")
    if method == "load":
        assert cache.load("signature") is None  # no lock file could be made: numba's load, unlocked
    else:
        with pytest.raises(OSError):
            cache.save("signature", "code")  # numba's own error for a folder that is not there


def test_the_engine_launches_numbas_threads_before_any_kernel_can_load():
    """A cached kernel that calls a parallel one segfaults when it is loaded into a process
    whose threading layer was never launched (numba issues 8578 and 9938); importing the
    engine launches the layer, so no kernel of it can run before."""
    import subprocess
    import sys

    code = "import numba, sls_env.dem; print(numba.threading_layer())"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() in ("tbb", "omp", "workqueue")
    bare = subprocess.run([sys.executable, "-c", "import numba; numba.threading_layer()"], capture_output=True,
                          text=True, timeout=60)
    assert bare.returncode != 0 and "not initialized" in bare.stderr  # what a loading process had before
