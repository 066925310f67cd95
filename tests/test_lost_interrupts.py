"""A Ctrl-C that lands inside a ctypes callback (numba's LLVM hook, while the kernels
compile) is not lost: Python cannot propagate it out of the callback and only prints
"Exception ignored", so the commands raise it again from ordinary code a moment later;
and one that arrives while a kernel compiles waits for the compile to end, so that it
never lands there at all.

Each case runs in a new interpreter: the guard is process-wide, and the test process's
own hooks (pytest's among them) must not decide the outcome."""

import os
import subprocess
import sys
import textwrap
import time

from test_env_interrupts import default_interrupt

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


INTERRUPTED_WHILE_COMPILING = textwrap.dedent("""
    import os, signal, sys
    from numba import njit
    from numba.core import event
    from sls_env.cli.failures import keep_interrupts
    keep_interrupts()

    class Interrupt(event.Listener):  # Ctrl-C as the compile starts
        def on_start(self, compile_event):
            os.kill(os.getpid(), signal.SIGINT)
        def on_end(self, compile_event):
            pass

    @njit
    def kernel(x):
        return x * x + 1.0

    event.register("numba:compile", Interrupt())
    try:
        kernel(2.0)
    except KeyboardInterrupt:
        print("interrupted; compiled:", len(kernel.overloads))
        sys.exit(130)
    print("not interrupted")
""")


def test_an_interrupt_while_a_kernel_compiles_is_taken_once_the_compile_is_done():
    """A Ctrl-C that arrives while LLVM generates code would land in numba's cache
    callback and leave the kernel without its object ("no compiled object yet", a
    traceback); the commands hold it until the compile has ended, then raise it."""
    result = subprocess.run([sys.executable, "-c", INTERRUPTED_WHILE_COMPILING], capture_output=True, text=True,
                            timeout=120, preexec_fn=default_interrupt)
    assert result.returncode == 130, result.stderr
    assert result.stdout.strip() == "interrupted; compiled: 1" and "Exception ignored" not in result.stderr


CTRL_C_IN_THE_CACHE_CALLBACK = textwrap.dedent("""
    import os, signal, sys
    from numba.core import codegen
    kept = codegen.JITCodeLibrary._object_compiled_hook.__func__
    armed = []

    def compiled_hook(cls, ll_module, buf):  # what LLVM calls back once it has generated a kernel's code
        if armed:
            armed.clear()
            os.kill(os.getpid(), signal.SIGINT)  # Python takes it at its next bytecode: in this callback
        return kept(cls, ll_module, buf)

    codegen.JITCodeLibrary._object_compiled_hook = classmethod(compiled_hook)
    from sls_env.cli import rollout  # its import compiles some kernels, not interrupted
    armed.append(True)
    sys.exit(rollout.main(["--duration-ms", "1"]))
""")


def test_a_command_interrupted_while_its_kernels_compile_stops_in_one_line(tmp_path):
    """sls-rollout from an empty kernel cache, its Ctrl-C arriving as LLVM hands a kernel's
    code to numba's cache callback (where a Ctrl-C pressed during code generation lands):
    one line and status 130, and no numba traceback ("no compiled object yet")."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONWARNINGS": "ignore"}
    result = subprocess.run([sys.executable, "-c", CTRL_C_IN_THE_CACHE_CALLBACK], capture_output=True, text=True,
                            env=env, timeout=180, preexec_fn=default_interrupt)
    assert result.returncode == 130, result.stderr
    assert result.stderr.splitlines() == ["sls-rollout: interrupted; nothing was written"], result.stderr
    assert "1.00" not in result.stdout  # stopped before its first report


HELD_IN_A_BLOCK = textwrap.dedent("""
    import os, signal, sys
    from sls_env.cli.failures import held_interrupts
    steps = []
    try:
        with held_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            steps.append("after the signal")  # still in the block: not raised here
        steps.append("after the block")
    except KeyboardInterrupt:
        print(steps, signal.getsignal(signal.SIGINT) is signal.default_int_handler)
        sys.exit(130)
""")


def test_an_interrupt_held_for_a_block_is_raised_once_the_block_ends():
    """What torch's work runs under in the commands: a Ctrl-C there would land in Python
    that torch's C++ calls, and abort the process."""
    result = subprocess.run([sys.executable, "-c", HELD_IN_A_BLOCK], capture_output=True, text=True, timeout=60,
                            preexec_fn=default_interrupt)
    assert result.returncode == 130, result.stderr
    assert result.stdout.strip() == "['after the signal'] True"
