"""How the agent commands stop on Ctrl-C and on a disk that refuses their files: one
line on stderr, and the exit status a shell expects."""

import signal
import sys
import threading

from sls_env.cli.failures import INTERRUPTED, WRITE_FAILED


def report_interrupt(prog, kept):
    """Say on one line where the interrupted command stopped and what it kept; returns
    :data:`INTERRUPTED`."""
    print(f"{prog}: interrupted; {kept}", file=sys.stderr)
    return INTERRUPTED


def report_write_failure(prog, folder, error, flag="--out"):
    """Say on one line that ``folder`` refused a file (full, read-only, gone); returns
    :data:`~sls_env.cli.failures.WRITE_FAILED`."""
    where = f" ({error.filename})" if getattr(error, "filename", None) else ""
    print(f"{prog}: error: cannot write into {flag} {str(folder)!r}: {error.strerror or error}{where}",
          file=sys.stderr)
    return WRITE_FAILED


class StopRequest:
    """Ctrl-C as a request to stop at the next point the work can be kept whole, for the
    ``with`` block: the first SIGINT sets :attr:`requested`, a second raises
    KeyboardInterrupt at once. Outside the main thread (where no handler can be set) a
    SIGINT stays KeyboardInterrupt."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc_info):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

