"""A Ctrl-C that lands inside a ctypes callback (numba's LLVM hook, while the kernels
compile) is not lost: Python cannot propagate it out of the callback and only prints
"Exception ignored", so the commands raise it again from ordinary code a moment later.

Each case runs in a new interpreter: the guard is process-wide, and the test process's
own hooks (pytest's among them) must not decide the outcome."""

import subprocess
import sys
import textwrap
import time

INTERRUPTED_IN_A_CALLBACK = textwrap.dedent("""
    import ctypes, sys, time
    {guard}
    def interrupt():
        raise KeyboardInterrupt
    ctypes.CFUNCTYPE(None)(interrupt)()  # called from C: the interrupt cannot propagate
    try:
        time.sleep(5.0)  # the work that would run on
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(0)
""")


def run(guard):
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-c", INTERRUPTED_IN_A_CALLBACK.format(guard=guard)],
                            capture_output=True, text=True, timeout=60)
    return result, time.monotonic() - started


def test_an_interrupt_lost_in_a_callback_is_raised_again():
    result, elapsed = run("from sls_env.cli.failures import keep_interrupts; keep_interrupts()")
    assert result.returncode == 130, result.stderr
    assert elapsed < 4.0  # raised within the sleep, not after it
    assert "Exception ignored" not in result.stderr


def test_without_it_the_interrupt_is_lost():
    """What the commands guard against: the callback's interrupt goes nowhere."""
    result, elapsed = run("")
    assert result.returncode == 0 and elapsed >= 5.0
    assert "Exception ignored" in result.stderr and "KeyboardInterrupt" in result.stderr


def test_it_installs_once_and_undoes_cleanly():
    code = textwrap.dedent("""
        import signal, sys
        from sls_env.cli.failures import keep_interrupts
        hook, alarm = sys.unraisablehook, signal.getsignal(signal.SIGALRM)
        undo = keep_interrupts()
        assert undo is not None and keep_interrupts() is None
        undo()
        assert sys.unraisablehook is hook and signal.getsignal(signal.SIGALRM) is alarm
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
