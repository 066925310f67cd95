"""The notice a terminal shows while the engine's kernels compile: once a process, for
this package's kernels only, never on a piped stream, and never when the disk cache
serves them."""

import io
import os
import pty
import select
import subprocess
import sys
import textwrap

import numba
import pytest
from numba.core import event

from sls_env.dem.compilation import NOTICE, CompileNotice


class Terminal(io.StringIO):
    def isatty(self):
        return True


def fresh_kernel(module):
    """A jitted function never compiled before, as if defined in ``module``."""
    def add_one(value):
        return value + 1

    add_one.__module__ = module
    return numba.njit(add_one)


@pytest.fixture
def listening():
    """Listeners registered for one test, unregistered after it."""
    installed = []

    def listen(listener):
        event.register("numba:compile", listener)
        installed.append(listener)
        return listener

    yield listen
    for listener in installed:
        event.unregister("numba:compile", listener)


def test_a_terminal_is_told_once_when_this_package_s_kernels_compile(listening):
    terminal = Terminal()
    notice = listening(CompileNotice(terminal))
    fresh_kernel("some_other_package.module")(1)
    assert terminal.getvalue() == ""  # another package's compilation is not ours to announce
    fresh_kernel("sls_env.dem.kernels")(1)
    fresh_kernel("sls_env.envs.tracking")(2)
    assert terminal.getvalue() == NOTICE + "\n" and notice.shown


def test_a_piped_stream_is_told_nothing(listening):
    piped = io.StringIO()
    listening(CompileNotice(piped))
    fresh_kernel("sls_env.dem.kernels")(1)
    assert piped.getvalue() == ""


def run_in_a_terminal(code, cache_dir):
    """Run ``code`` in a new interpreter whose standard error is a pseudo-terminal; its
    text, and the process's exit status."""
    leader, follower = pty.openpty()
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    process = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=follower, env=environment)
    os.close(follower)
    chunks = []
    while True:
        ready, _, _ = select.select([leader], [], [], 300)
        if not ready:
            process.kill()
            break
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(leader)
    return b"".join(chunks).decode(errors="replace"), process.wait(timeout=60)


def test_a_command_in_a_terminal_says_it_compiles_and_a_cached_start_says_nothing(tmp_path):
    """One small kernel of the beam's footprint, compiled into an empty cache, then loaded."""
    code = textwrap.dedent("""
        from sls_env.dem.beam_grid import _lens_area
        _lens_area(1e-5, 2e-5, 2e-5)
    """)
    first, status = run_in_a_terminal(code, tmp_path)
    assert status == 0, first
    assert first.count(NOTICE) == 1
    second, status = run_in_a_terminal(code, tmp_path)
    assert status == 0, second
    assert NOTICE not in second
