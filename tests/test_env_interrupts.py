"""The env package's commands, run as a user runs them (console scripts in subprocesses),
stopped by Ctrl-C and by output folders they cannot write: one line on stderr and no
traceback, exit status 130 after SIGINT, 2 for a read-only folder (found before any work)
and 1 for a disk that fills during the work, and never a truncated file. A rerun after an
interrupt writes the same files as a run that was never interrupted.

The read-only and full folders are tmpfs mounts, which need root; where mounting is not
permitted those tests skip. The full reruns of the slow commands are benchmarks."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sls_env.cli.run_folder import LOCK_FILE, OWNER_FILE

BIN = Path(sys.executable).parent

WORK_BEFORE_SIGINT_S = 3.0
"""How long a command that prints nothing early runs before the interrupt, s: past its
imports (under a second) and well before the end of its long run (5 s and more)."""


def command(prog, *argv):
    return [str(BIN / prog), *map(str, argv)]


def default_interrupt():
    """Run in the child before exec: Ctrl-C as a terminal delivers it, whatever the suite
    inherited (a shell's background job starts with SIGINT ignored, which exec keeps, and
    Python then never raises KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(words):
    environment = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
    return subprocess.Popen(words, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment,
                            preexec_fn=default_interrupt)


def interrupt(words, first_line, claimed=None):
    """Run ``words``, send SIGINT once it is at work and return its status and stderr. A
    command is at work once it has claimed its output folder ``claimed`` (its owner record
    is written after the imports and the checks, before any work), or printed its first
    line when ``first_line``; else after WORK_BEFORE_SIGINT_S."""
    process = start(words)
    if claimed is not None:
        deadline = time.monotonic() + 120
        while not (claimed / OWNER_FILE).exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # into the work itself
    elif first_line:
        assert process.stdout.readline(), "the command ended before printing"
    else:
        time.sleep(WORK_BEFORE_SIGINT_S)
    assert process.poll() is None, "the command ended before the interrupt"
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    return process.returncode, stderr


def run_to_end(words):
    process = start(words)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    return stdout


def assert_one_line(stderr, prefix, status=None):
    """The one line of ``stderr``, which must start with ``prefix``; ``status``, where
    given, is named in the failure (an empty stderr says nothing of how the command ended:
    seen once, not reproduced, for sls-reproduce's Ctrl-C on a cold kernel cache)."""
    lines = stderr.strip().splitlines()
    said = f"exit status {status}, stderr {stderr!r}"
    assert "Traceback" not in stderr, said
    assert len(lines) == 1 and lines[0].startswith(prefix), said
    return lines[0]


def files(folder):
    """Every file under ``folder``, relative path -> bytes, with the folder's own path
    (which a page that names its command holds) written as ``<out>``."""
    return {str(path.relative_to(folder)): path.read_bytes().replace(str(folder).encode(), b"<out>")
            for path in sorted(folder.rglob("*")) if path.is_file()}


def csv_rows(data, dropped):
    rows = list(csv.reader(data.decode("utf-8").splitlines()))
    kept = [index for index, name in enumerate(rows[0]) if name not in dropped]
    return [[row[index] for index in kept] for row in rows]


def same_bytes(rerun, fresh):
    assert files(rerun) == files(fresh)


def same_but_timings(dropped):
    """Same file names, and CSVs equal but for the columns that hold wall times (and what
    is decided from them); the reports, full of timings, only by name."""
    def compare(rerun, fresh):
        ours, theirs = files(rerun), files(fresh)
        assert sorted(ours) == sorted(theirs)
        for name, data in ours.items():
            assert data or Path(name).name == LOCK_FILE, f"{name} is empty"  # the lock is emptied at the end
            if name.endswith(".csv"):
                assert csv_rows(data, dropped) == csv_rows(theirs[name], dropped), name
    return compare


ROLLOUT_LONG = ("--duration-ms", 3000, "--report-every-ms", 10)
ROLLOUT_SHORT = ("--duration-ms", 40, "--report-every-ms", 10)
ACCURACY_TIMINGS = {"wall_s_median", "wall_s_repeats", "cpu_s_median", "pareto"}
SUBSTEP_TIMINGS = {"step_ms"}


def rollout(out, long=False):
    return command("sls-rollout", *(ROLLOUT_LONG if long else ROLLOUT_SHORT), "--vtk", out / "frames")


def accuracy(out, long=False):
    return command("sls-study", "accuracy", *(() if long else ("--quick",)), "--repeats", 1, "--no-progress",
                   "--out", out / "figures", "--doc", out / "accuracy.md")


def substeps(out, long=False):
    return command("sls-study", "substeps", *(() if long else ("--quick",)), "--repeats", 1, "--no-progress",
                   "--out", out / "figures", "--doc", out / "substeps.md")


def reproduce(out, long=False):
    return command("sls-reproduce", *(("--physical",) if long else ("--quick",)), "--out", out)


def physics(out, long=False):
    return command("sls-physics", *(() if long else ("--quick",)), "--out", out / "figures", "--doc",
                   out / "physics.md")


def bench(out, long=False):
    return command("sls-bench", "--quick")


COMMANDS = {
    # name: (argv builder, prog, whether it prints before its work ends, how reruns compare, slow);
    # a builder's long run (the one interrupted) lasts well beyond WORK_BEFORE_SIGINT_S
    "sls-rollout": (rollout, "sls-rollout", True, same_bytes, False),
    "sls-study accuracy": (accuracy, "sls-study accuracy", False, same_but_timings(ACCURACY_TIMINGS), False),
    "sls-study substeps": (substeps, "sls-study substeps", False, same_but_timings(SUBSTEP_TIMINGS), False),
    "sls-reproduce": (reproduce, "sls-reproduce", False, same_bytes, False),
    "sls-physics": (physics, "sls-physics", False, same_bytes, False),
    "sls-bench": (bench, "sls-bench", False, None, True),
}


CLAIMED = {"sls-rollout": "frames", "sls-study accuracy": "figures", "sls-study substeps": "figures",
           "sls-reproduce": ".", "sls-physics": "figures"}
"""The output folder each command claims under its ``out`` (sls-bench writes none)."""


def claimed(name, out):
    return None if name not in CLAIMED else out / CLAIMED[name]


def _stopped_in_one_line(name, out):
    """Interrupt the long run of ``name`` into ``out``: one line on stderr that says what
    it kept, exit status 130, no partial file left; returns the line."""
    build, prog, prints, _, _ = COMMANDS[name]
    status, stderr = interrupt(build(out, long=True), first_line=prints, claimed=claimed(name, out))
    line = assert_one_line(stderr, f"{prog}: interrupted; ", status)
    assert status == 130, stderr
    assert "kept" in line or "nothing" in line
    assert not [path for path in out.rglob(".*partial*")], "a partial file was left"
    return line


@pytest.mark.parametrize("name", [name for name, (*_, slow) in COMMANDS.items() if slow])
def test_ctrl_c_stops_a_command_in_one_line_with_status_130(name, tmp_path):
    # the other commands' Ctrl-C is the first half of their rerun test below
    _stopped_in_one_line(name, tmp_path)


def _rerun_after_interrupt(name, tmp_path):
    build, prog, prints, compare, _ = COMMANDS[name]
    interrupted, fresh = tmp_path / "interrupted", tmp_path / "fresh"
    folder = claimed(name, interrupted)
    line = _stopped_in_one_line(name, interrupted)
    rerun = build(interrupted)
    # an interrupt that lands before the run has written a file (its kernels compiling on
    # a cold cache) leaves no run in the folder: it is gone, and the rerun is a fresh one
    nothing_kept = folder is not None and not (folder / OWNER_FILE).exists()
    if nothing_kept:
        assert "nothing" in line, line
    if name != "sls-rollout" and not nothing_kept:
        # the interrupted run is a full one, the rerun a quick one: another run, which the
        # folder's owner refuses unless --force replaces it (a rollout's series is defined
        # by its power and step, which the two share)
        process = start(rerun)
        _, stderr = process.communicate(timeout=120)
        assert "holds another run" in assert_one_line(stderr, f"{prog}: error: ") and process.returncode == 2, stderr
        rerun = [*rerun, "--force"]
    run_to_end(rerun)
    run_to_end(build(fresh))
    if compare is not None:
        compare(interrupted, fresh)


@pytest.mark.parametrize("name", [name for name, (*_, slow) in COMMANDS.items() if not slow])
def test_ctrl_c_stops_in_one_line_and_a_rerun_writes_what_an_uninterrupted_run_writes(name, tmp_path):
    _rerun_after_interrupt(name, tmp_path)


@pytest.mark.benchmark
@pytest.mark.parametrize("name", [name for name, (*_, slow) in COMMANDS.items() if slow])
def test_a_slow_command_reruns_after_an_interrupt_to_what_an_uninterrupted_run_writes(name, tmp_path):
    _rerun_after_interrupt(name, tmp_path)


def _tmpfs(request, folder, options):
    if shutil.which("mount") is None:
        pytest.skip("no mount command here")
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                             text=True)
    if mounted.returncode != 0:
        pytest.skip(f"mounting a tmpfs is not permitted here: {mounted.stderr.strip()}")
    request.addfinalizer(lambda: subprocess.run(["umount", "-l", str(folder)], check=False))
    return folder


@pytest.fixture
def read_only(request, tmp_path):
    return _tmpfs(request, tmp_path / "read-only", "ro,size=1m")


@pytest.fixture
def full(request, tmp_path):
    folder = _tmpfs(request, tmp_path / "full", "size=256k")
    with open(folder / "filler", "wb", buffering=0) as filler:
        try:
            while True:
                filler.write(b"\0" * 4096)
        except OSError:  # the disk is full: what the test wants
            pass
    return folder


WRITERS = [name for name in COMMANDS if name != "sls-bench"]  # sls-bench prints its table and writes no file


@pytest.mark.parametrize("name", WRITERS)
def test_a_read_only_output_folder_is_refused_in_one_line_before_any_work(name, read_only):
    build, prog, *_ = COMMANDS[name]
    process = start(build(read_only / "out"))
    _, stderr = process.communicate(timeout=60)
    line = assert_one_line(stderr, f"{prog}: error: ")
    assert process.returncode == 2, stderr
    assert "Read-only file system" in line and str(read_only) in line
    assert files(read_only) == {}


@pytest.mark.parametrize("name", [name for name in WRITERS if not COMMANDS[name][4]]
                         + [pytest.param(name, marks=pytest.mark.benchmark) for name in WRITERS if COMMANDS[name][4]])
def test_a_disk_that_fills_during_the_work_ends_in_one_line_and_leaves_no_truncated_file(name, full):
    build, prog, *_ = COMMANDS[name]
    process = start(build(full / "out"))
    _, stderr = process.communicate(timeout=300)
    line = assert_one_line(stderr, f"{prog}: error: could not write ")
    assert process.returncode == 1, stderr
    assert "No space left on device" in line and str(full) in line
    assert list(files(full)) == ["filler"]
