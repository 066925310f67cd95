"""A one-line notice when the engine's numba kernels compile.

The kernels are compiled on first use and cached on disk (``cache=True``), so a new
install, an upgrade or a change of numba makes the first steps wait, 26-65 s measured on
two cores, where a cached start takes a fraction of a second. numba announces every
compilation that its disk cache could not serve as a ``numba:compile`` event (cache hits
send none), so the notice shows exactly when that wait happens, once per process.

It goes to an interactive terminal only: a piped or captured stream (a log, a test, a
subprocess read by another program) gets nothing, so that one-line error messages stay
one line.
"""

import sys
from typing import TextIO

from numba.core import event

NOTICE = ("sls_env: compiling the numba kernels (once after an install or upgrade, about a minute; "
          "cached for later runs)")
"""What the terminal shows when the first of this package's kernels compiles."""


class CompileNotice(event.Listener):
    """Writes :data:`NOTICE` to ``stream`` (standard error when None) the first time a
    kernel of a module under ``package`` compiles, if the stream is a terminal."""

    def __init__(self, stream: TextIO | None = None, package: str = "sls_env") -> None:
        self.stream = stream
        self.package = package
        self.shown = False

    def on_start(self, compile_event: event.Event) -> None:
        if self.shown:
            return
        function = getattr(compile_event.data.get("dispatcher"), "py_func", None)
        module = getattr(function, "__module__", None) or ""
        if module != self.package and not module.startswith(self.package + "."):
            return
        stream = sys.stderr if self.stream is None else self.stream
        if not getattr(stream, "isatty", lambda: False)():
            return
        print(NOTICE, file=stream, flush=True)
        self.shown = True

    def on_end(self, compile_event: event.Event) -> None:
        pass


_installed: CompileNotice | None = None


def announce_compilation() -> CompileNotice:
    """Install the process's notice (once; later calls return the same listener)."""
    global _installed
    if _installed is None:
        _installed = CompileNotice()
        event.register("numba:compile", _installed)
    return _installed
