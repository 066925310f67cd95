"""How every command stops when it cannot finish: in one line on stderr, never a traceback.

An interrupt (Ctrl-C) ends with exit status 130, the shell's for SIGINT, and says what the
run kept: the files it had already written whole into its output folders (every file is
written under a temporary name and renamed into place, :mod:`sls_env.dem.files`, so none
is truncated), or that it kept nothing. An OS error while writing (a full disk, a folder
made read-only meanwhile) ends with exit status 1 and names the folder and the error; an
output folder that cannot be written at all is refused before any work, with status 2, by
:func:`~sls_env.cli.checks.check_out_dir`.
"""

import atexit
import contextlib
import os
import signal
import sys
import threading
import time
from pathlib import Path

INTERRUPTED = 130
"""Exit status after SIGINT: 128 + the signal's number, as shells report it."""

WRITE_FAILED = 1
"""Exit status when the work could not write its results."""

MTIME_SLACK_S = 0.05
"""How much earlier than the block's start a kept file's time may read, s: file times come
from the kernel's coarse clock, a few ms behind ``time.time()``."""

SHOWN_NAMES = 4
"""How many of the kept files an interrupt's line names before it counts the rest."""


RAISE_AGAIN_S = 0.01
"""How soon a lost interrupt is raised again, s: once the ctypes callback has returned."""

_KEEPS = "_sls_env_keeps_interrupts"


def keep_interrupts():
    """Make sure a Ctrl-C is never lost and never breaks a kernel's compile.

    numba hands LLVM a ctypes callback that keeps each compiled object for the disk cache.
    A SIGINT that arrives while LLVM generates code (most of a compile's time) is taken by
    Python at its next bytecode, which is that callback's first: the KeyboardInterrupt
    cannot propagate out of it, Python prints it as "Exception ignored", the object is not
    kept, and numba's cache then fails with "no compiled object yet" (a traceback and
    exit status 1 where the command should have said it was interrupted). So while a
    kernel compiles on the main thread (numba's ``numba:compile`` events), a SIGINT is
    only noted, and the handler it was meant for gets it once the outermost compile ends
    (the kernel whole, in this process; its disk cache entry is then left for the next
    run). Any interrupt still raised inside a callback (the cache's load, which no event
    brackets) is raised again from ordinary code a moment later. Installs process-wide,
    once, from the main thread; returns a function that undoes it (None where nothing was
    installed)."""
    if threading.current_thread() is not threading.main_thread() or getattr(sys.unraisablehook, _KEEPS, False):
        return None
    previous_hook = sys.unraisablehook

    def unraisable(report):
        if isinstance(report.exc_value, KeyboardInterrupt):
            signal.setitimer(signal.ITIMER_REAL, RAISE_AGAIN_S)
            return
        previous_hook(report)

    def raise_again(signum, frame):
        raise KeyboardInterrupt

    setattr(unraisable, _KEEPS, True)
    previous_alarm = signal.signal(signal.SIGALRM, raise_again)
    sys.unraisablehook = unraisable
    from numba.core import event  # here, not at the top: a command's --help need not import numba

    deferral = _compile_deferral(event)
    event.register("numba:compile", deferral)
    # an alarm still set when the interpreter restores its default handlers would end it with SIGALRM
    atexit.register(_disarm)

    def undo():
        _disarm()
        signal.signal(signal.SIGALRM, previous_alarm)
        sys.unraisablehook = previous_hook
        event.unregister("numba:compile", deferral)
        atexit.unregister(_disarm)

    return undo


def _disarm():
    signal.setitimer(signal.ITIMER_REAL, 0)


def _compile_deferral(event):
    """A numba ``event.Listener`` that holds SIGINT (:func:`held_interrupts`) from the
    start of a compile on the main thread to the end of the outermost one."""

    class CompileDeferral(event.Listener):
        def __init__(self):
            self.depth = 0
            self.held = None

        def on_start(self, compile_event):
            if threading.current_thread() is not threading.main_thread():
                return
            self.depth += 1
            if self.depth == 1:
                self.held = held_interrupts()
                self.held.__enter__()

        def on_end(self, compile_event):
            if threading.current_thread() is not threading.main_thread() or self.depth == 0:
                return
            self.depth -= 1
            if self.depth == 0:
                held, self.held = self.held, None
                held.__exit__(None, None, None)  # Python's default raises KeyboardInterrupt here, after the compile

    return CompileDeferral()


def _hand_on(meant_for, noted):
    """Put ``meant_for`` back as SIGINT's handler and give it the SIGINT ``noted``
    ``(signum, frame)`` while it was held, if one was (a handler set outside Python,
    ``None``, was never replaced)."""
    signal.signal(signal.SIGINT, meant_for)
    if noted is None:
        return
    if callable(meant_for):
        meant_for(*noted)
    elif meant_for == signal.SIG_DFL:
        signal.raise_signal(signal.SIGINT)


@contextlib.contextmanager
def held_interrupts():
    """Hold a Ctrl-C for the ``with`` block and give it to SIGINT's handler once the
    block has ended. For work in a library that runs Python from its C++ and cannot pass
    an exception back through it: torch, building and training SB3's PPO, aborts the
    process ("terminate called after throwing an instance of
    'pybind11::error_already_set' ... KeyboardInterrupt", status -6) when the interrupt
    lands there. Off the main thread, or where SIGINT's handler was set outside Python,
    the block runs as it is."""
    meant_for = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or meant_for is None:
        yield
        return
    noted = []
    signal.signal(signal.SIGINT, lambda signum, frame: noted.append((signum, frame)))
    try:
        yield
    finally:
        _hand_on(meant_for, noted[0] if noted else None)


class Stop:
    """How a :func:`one_line_stops` block ended: ``status`` None while it has not been
    stopped, else the exit status the command should return."""

    status = None


@contextlib.contextmanager
def one_line_stops(prog, outputs=(), kept=None):
    """Turn an interrupt or an OS error in the ``with`` block into one line on stderr; the
    block's :class:`Stop` then holds :data:`INTERRUPTED` or :data:`WRITE_FAILED`, and the
    code after the block runs only when it was stopped::

        with one_line_stops("sls-x", [("--out", args.out)]) as stop:
            ...
            return 0
        return stop.status

    ``outputs``: ``(what, folder)`` pairs, the command's output folders and how its
    messages call each (``"--out"``, ``"the --vtk series"``); a file counts as kept when
    it lies in one of them and was written since the block began. ``kept``, when given,
    says what an interrupt keeps instead (for a command that writes only to stdout)."""
    outputs = [(what, Path(folder)) for what, folder in outputs]
    stop = Stop()
    started = time.time() - MTIME_SLACK_S
    keep_interrupts()
    try:
        yield stop
    except BaseException as error:
        if is_interrupt(error):
            said = kept if kept is not None else _kept(outputs, started)
            print(f"{prog}: interrupted; {said}", file=sys.stderr)
            stop.status = INTERRUPTED
        elif isinstance(error, OSError):
            what, folder = _output_of(error, outputs)
            print(f"{prog}: error: could not write {what}: {error.strerror or error} (in {folder})", file=sys.stderr)
            stop.status = WRITE_FAILED
        else:
            raise


def is_interrupt(error: BaseException) -> bool:
    """Whether ``error`` comes of an interrupt: one that lands inside numba's dispatch of a
    compiled kernel surfaces as a SystemError caused by the KeyboardInterrupt."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return True
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return False


def _output_of(error, outputs):
    """The output ``(what, folder)`` the failed file lies in, else its own folder."""
    if error.filename is not None:
        path = Path(os.fsdecode(error.filename)).absolute()
        for what, folder in outputs:
            if path.parent == folder.absolute():
                return what, folder
        return "the output", path.parent
    return ("the output", Path.cwd()) if not outputs else outputs[0]


def _kept(outputs, started):
    """What the interrupted run leaves in its output folders, in words."""
    parts = []
    for _, folder in outputs:
        try:
            files = sorted(path.name for path in folder.iterdir() if path.is_file() and not path.name.startswith(".")
                           and path.stat().st_mtime >= started)
        except OSError:
            continue
        if files:
            names = ", ".join(files[:SHOWN_NAMES]) + (f" and {len(files) - SHOWN_NAMES} more" if
                                                       len(files) > SHOWN_NAMES else "")
            parts.append(f"{len(files)} file{'s' if len(files) > 1 else ''} written whole in {folder} ({names})")
    return "kept " + "; ".join(parts) if parts else "nothing was written"
