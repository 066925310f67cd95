"""Ctrl-C in the agents' commands, run as the console scripts they are: one line on
stderr, exit status 130, and what finished kept, so that the same command run again
ends with the files an uninterrupted run writes. And an --out that cannot be written
(read-only, or full) stops them in one line naming the folder and the OS's reason,
leaving no half-written file behind."""

import csv
import errno
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_env_interrupts import default_interrupt

from sls_env.cli.run_folder import OWNER_FILE

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

BIN = Path(sys.executable).parent
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "CI": "true", "PYTHONWARNINGS": "ignore"}
TRAIN = ["--env-id", "sls_env/ScanTrack-v1", "--difficulty", "hard", "--num-envs", "2", "--n-steps", "32",
         "--batch-size", "32", "--n-epochs", "2", "--net-arch", "8", "--eval-every-steps", "128", "--eval-episodes",
         "2", "--checkpoint-every-steps", "256", "--total-timesteps", "1024", "--no-progress-bar"]
BENCHMARK = ["evaluate", "--env-id", "sls_env/StaticSpot-v1", "--difficulty", "easy", "--seeds", "20000:20004",
             "--agents", "pid", "--no-progress"]
BENCHMARK_LONG = [*BENCHMARK[:6], "20000:20016", *BENCHMARK[7:]]
"""sls-benchmark evaluate with 16 episodes a cell, so that the interrupt lands while the
cells after the first are running (at 4 episodes they take half a second)."""
EVAL = ["--env-id", "sls_env/ScanTrack-v1", "--agents", "best-fixed", "pid", "--episodes", "4"]
EVAL_LONG = ["--env-id", "sls_env/ScanTrack-v1", "--agents", "best-fixed", "pid", "--episodes", "24"]
"""sls-eval with its second agent busy for a second or two after the first's episodes are
kept, so that the interrupt lands within it (with 4 episodes the second agent can finish
before the signal does)."""
TUNE_PID = ["--env-id", "sls_env/StaticSpot-v1", "--difficulty", "easy", "--seeds", "1"]
COMMANDS = {"sls-train": TRAIN, "sls-benchmark": BENCHMARK, "sls-eval": EVAL, "sls-tune-pid": TUNE_PID}


def run(prog, argv, out):
    return subprocess.run([str(BIN / prog), *argv, "--out", str(out)], capture_output=True, text=True, env=ENV,
                          timeout=300)


def interrupted(prog, argv, out, begun):
    """Run ``prog`` into ``out``, send SIGINT once ``begun(lines printed so far)`` holds, and
    return ``(status, stdout lines, stderr lines)``."""
    process = subprocess.Popen([str(BIN / prog), *argv, "--out", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=ENV, preexec_fn=default_interrupt)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(process.stdout.readline, "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 240
    while not begun(lines) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert process.poll() is None, f"{prog} ended before it was interrupted: {process.stderr.read()}"
    process.send_signal(signal.SIGINT)
    stderr = process.communicate(timeout=120)[1]
    reader.join(timeout=10)
    return process.returncode, lines, without_worker_teardown(without_ray_notices(without_warnings(stderr)))


PYTHON_WARNING = re.compile(r"\.py:\d+: \w*Warning: ")
"""A line Python's warnings module prints (``file:line: Category: message``), then the
source line it quotes; Gymnasium's notice that a newer version of an env is registered
is one."""


def without_warnings(stderr):
    """``stderr``'s lines but the commands' own warnings (``prog: warning: ...``) and
    Python's (each with the source line after it, also as Ray forwards a worker's)."""
    kept, quoted = [], False
    for line in stderr.splitlines():
        if quoted:
            quoted = False
            continue
        if PYTHON_WARNING.search(line):
            quoted = True
            continue
        if ": warning:" not in line:
            kept.append(line)
    return kept


RAY_NOTICE = re.compile(r"^\[\d{4}-\d\d-\d\d [\d:,]+ I \d+ \d+\] \w+\.cc:\d+: ")
"""A notice (level I) Ray's core logs straight to standard error: the first local Ray
started under a home folder logs one as it writes its authentication token
(``authentication_token_loader.cc``: "Generated new authentication token and saved to
..."), on a fresh machine in the first test that starts a command on Ray."""


def without_ray_notices(lines):
    """``lines`` but Ray's own notices (:data:`RAY_NOTICE`); its warnings and errors
    (levels W and E) still count."""
    return [line for line in lines if not RAY_NOTICE.match(line)]


RAY_WORKER_LINE = re.compile(r"^(?:\x1b\[\d+m)?\((?P<worker>[\w.-]+ pid=\d+)\)")
"""The prefix Ray puts on a line it forwards from a worker, ``(name pid=N)``, colour codes
and all."""


def without_worker_teardown(lines):
    """``lines`` but the blocks Ray forwards from a worker it tears down with SIGTERM while
    a weak reference's callback runs: Ray's own handler then raises inside the callback and
    Python prints "Exception ignored" with its traceback (``in sigterm_handler``). A
    trial's worker can be ended so when its trial finishes, before the command has any
    Ctrl-C to answer and its output to quieten; the lines are Ray's, not the command's,
    and every other line still counts."""
    blocks, kept = [], []
    for line in lines:
        match = RAY_WORKER_LINE.match(line)
        worker = match["worker"] if match else None
        if blocks and blocks[-1][0] == worker:
            blocks[-1][1].append(line)
        else:
            blocks.append((worker, [line]))
    for worker, block in blocks:
        if worker is None or not any("in sigterm_handler" in line for line in block):
            kept.extend(block)
    return kept


def owner_written(out):
    return lambda lines: (out / OWNER_FILE).is_file()


def check_interrupt_line(prog, status, stderr):
    assert status == 130, stderr
    assert len(stderr) == 1 and stderr[0].startswith(f"{prog}: interrupted; "), stderr


# ------------------------------------------------------------------ interrupted, then run again

def test_sls_train_resumes_to_the_uninterrupted_runs_very_model(tmp_path):
    from stable_baselines3 import PPO

    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    status, lines, stderr = interrupted("sls-train", TRAIN, resumed,
                                        lambda lines: any(line.startswith("eval at step") for line in lines))
    check_interrupt_line("sls-train", status, stderr)
    assert "kept a checkpoint and run.json in" in stderr[0] and "resume with: sls-train" in stderr[0]
    record = json.loads((resumed / "run.json").read_text())
    assert not record["finished"] and 0 < record["num_timesteps"] < 1024 and (resumed / "resume_state.pkl").is_file()
    assert f"stopped at step {record['num_timesteps']} of 1024" in stderr[0]

    again = run("sls-train", TRAIN, resumed)
    assert again.returncode == 0, again.stderr
    assert f"resuming the interrupted run in {resumed} at step {record['num_timesteps']} of 1024" in again.stdout
    assert run("sls-train", TRAIN, whole).returncode == 0

    models = [PPO.load(folder / "final_model.zip", device="cpu") for folder in (whole, resumed)]
    parameters = [model.policy.state_dict() for model in models]
    assert parameters[0].keys() == parameters[1].keys()
    assert all(torch.equal(parameters[0][name], parameters[1][name]) for name in parameters[0])
    optimizers = [model.policy.optimizer.state_dict()["state"] for model in models]
    assert all(torch.equal(optimizers[0][key][part], optimizers[1][key][part])
               for key in optimizers[0] for part in ("exp_avg", "exp_avg_sq"))
    evaluations = [np.load(folder / "eval" / "evaluations.npz") for folder in (whole, resumed)]
    assert all(np.array_equal(evaluations[0][key], evaluations[1][key]) for key in ("timesteps", "results"))
    records = [json.loads((folder / "run.json").read_text()) for folder in (whole, resumed)]
    for record in records:
        del record["wall_time_s"], record["command"], record["args"]["out"]
    assert records[0] == records[1] and records[1]["finished"]
    assert not (resumed / "resume_state.pkl").exists()
    assert sorted(path.name for path in (whole / "checkpoints").iterdir()) == \
        sorted(path.name for path in (resumed / "checkpoints").iterdir())


def read_csv(path):
    with open(path, newline="") as handle:
        return list(csv.reader(handle))


def test_sls_benchmark_keeps_its_finished_cells_and_runs_only_the_rest(tmp_path):
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    status, lines, stderr = interrupted("sls-benchmark", BENCHMARK_LONG, resumed,
                                        lambda lines: any(line.startswith("[1/3]") for line in lines))
    check_interrupt_line("sls-benchmark", status, stderr)
    kept = len(list((resumed / "cells").glob("*/*.json")))
    assert 1 <= kept < 3 and f"kept the {kept} finished cell(s)" in stderr[0] and "run the same command" in stderr[0]
    again = run("sls-benchmark", BENCHMARK_LONG, resumed)
    assert again.returncode == 0 and f"{kept} of 3 cells finished in an earlier run" in again.stdout
    assert run("sls-benchmark", BENCHMARK_LONG, whole).returncode == 0
    assert read_csv(whole / "results.csv") == read_csv(resumed / "results.csv")
    headers = [json.loads((folder / "benchmark.json").read_text()) for folder in (whole, resumed)]
    for header in headers:
        del header["command"]
        for agent in header["agents"]:
            del agent["wall_time_s"]
    assert headers[0] == headers[1]


BENCHMARK_TRAINING = ["run", "--env-id", "sls_env/ScanTrack-v1", "--difficulty", "hard", "--seeds", "20000:20002",
                      "--agents", "ppo", "--algos", "ppo", "--train-seeds", "0:1", "--total-timesteps", "1024",
                      "--no-progress", "--train-args",
                      "--num-envs 2 --n-steps 32 --batch-size 32 --n-epochs 2 --net-arch 8 --eval-every-steps 128 "
                      "--eval-episodes 2 --checkpoint-every-steps 256 --no-progress-bar"]


def test_sls_benchmark_run_resumes_its_interrupted_training_cell_to_the_uninterrupted_model(tmp_path):
    from stable_baselines3 import PPO

    argv = [*BENCHMARK_TRAINING, "--models-root", str(tmp_path / "no-models")]
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    status, _, stderr = interrupted("sls-benchmark", argv, resumed,
                                    lambda lines: any(line.startswith("eval at step") for line in lines))
    check_interrupt_line("sls-benchmark", status, stderr)
    trained = [out / "models" / "ScanTrack-v1" / "hard" / "ppo" / "seed0" for out in (whole, resumed)]
    record = json.loads((trained[1] / "run.json").read_text())
    assert not record["finished"] and 0 < record["num_timesteps"] < 1024
    assert (f"the training of ppo seed 0, stopped at step {record['num_timesteps']} of 1024, in {trained[1]}; run the "
            "same command to resume") in stderr[0]
    again = run("sls-benchmark", argv, resumed)
    assert again.returncode == 0, again.stderr
    assert f"resuming the training interrupted at step {record['num_timesteps']} of 1024" in again.stdout
    assert run("sls-benchmark", argv, whole).returncode == 0
    assert read_csv(whole / "results.csv") == read_csv(resumed / "results.csv")
    parameters = [PPO.load(run / "final_model.zip", device="cpu").policy.state_dict() for run in trained]
    assert all(torch.equal(parameters[0][name], parameters[1][name]) for name in parameters[0])
    evaluations = [np.load(run / "eval" / "evaluations.npz") for run in trained]
    assert all(np.array_equal(evaluations[0][key], evaluations[1][key]) for key in ("timesteps", "results"))


def test_sls_eval_keeps_its_finished_agents_and_runs_only_the_rest(tmp_path):
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    first = resumed / "episodes" / "0.pkl"
    status, _, stderr = interrupted("sls-eval", EVAL_LONG, resumed, lambda lines: first.is_file())
    check_interrupt_line("sls-eval", status, stderr)
    kept = len(list((resumed / "episodes").glob("*.pkl")))
    assert 1 <= kept < 2 and f"kept the episodes of the {kept} of 2 agents finished" in stderr[0]
    assert "run the same command" in stderr[0] and not (resumed / "results.csv").exists()
    stamp = first.stat().st_mtime_ns
    again = run("sls-eval", EVAL_LONG, resumed)
    assert again.returncode == 0, again.stderr
    assert f"{kept} of 2 agents evaluated by an earlier run of this command" in again.stdout
    assert first.stat().st_mtime_ns == stamp  # taken up, not run again
    assert run("sls-eval", EVAL_LONG, whole).returncode == 0
    for name in ("results.csv", "results.md", "traces.png"):
        assert (whole / name).read_bytes() == (resumed / name).read_bytes(), name


def test_sls_tune_pid_stops_in_one_line_and_runs_again_whole(tmp_path):
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    reference = subprocess.Popen([str(BIN / "sls-tune-pid"), *TUNE_PID, "--out", str(whole)], env=ENV,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    status, _, stderr = interrupted("sls-tune-pid", TUNE_PID, resumed, owner_written(resumed))
    check_interrupt_line("sls-tune-pid", status, stderr)
    assert [path.name for path in resumed.glob("*.json")] == [OWNER_FILE] and not list(resumed.glob(".*.partial"))
    assert run("sls-tune-pid", TUNE_PID, resumed).returncode == 0
    assert reference.wait(timeout=300) == 0, reference.stderr.read()
    tuned = [json.loads((folder / "StaticSpot-v1-easy.json").read_text())["baselines"]["pid"]
             for folder in (whole, resumed)]
    assert tuned[0]["parameters"] == tuned[1]["parameters"] and tuned[0]["validation"] == tuned[1]["validation"]


TUNE = ["--env-id", "sls_env/ScanTrack-v1", "--difficulty", "hard", "--total-timesteps", "256", "--eval-every-steps",
        "128", "--eval-episodes", "2", "--num-envs", "2", "--trials", "2", "--time-limit-s", "300", "--num-cpus", "1"]
"""One trial at a time, so that the second is unfinished when the first's end interrupts the search."""


@pytest.mark.xdist_group("ray")  # it starts a local Ray of its own: one at a time
def test_sls_tune_resumes_its_interrupted_search_keeping_the_finished_trial(tmp_path):
    """Interrupted after its first trial ended, the search says in one line where its
    trials are and that the same command resumes it; that command trains only the
    unfinished trial (the finished one's records stay as they were) and writes the
    hyperparameters an uninterrupted search writes."""
    pytest.importorskip("ray")
    pytest.importorskip("optuna")
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    status, lines, stderr = interrupted("sls-tune", TUNE, resumed, lambda lines: any(line.startswith("[1/2]")
                                                                                       for line in lines))
    check_interrupt_line("sls-tune", status, stderr)
    assert f"the trials so far are in {resumed / 'ray_tune'}; the same command resumes the search" in stderr[0]
    assert not (resumed / "ScanTrack-v1-hard-ppo.json").exists()  # no partial best taken for a finished one
    first, = [line for line in lines if line.startswith("[1/2]")]
    trial, score = first.split()[2].rstrip(":"), first.split(" s = ")[1].split()[0]
    results = resumed / "ray_tune" / "ScanTrack-v1-hard-ppo" / f"trial_{trial}" / "result.json"
    kept = results.read_bytes()

    again = run("sls-tune", TUNE, resumed)
    assert again.returncode == 0, again.stderr
    assert "Failed to fetch metrics" not in again.stderr  # Tune's warning per unfinished trial, quietened
    said = again.stdout.splitlines()
    assert any(line.startswith("resuming the interrupted search in ") and "1 of 2 trial(s)" in line for line in said)
    assert not any(trial in line for line in said if line.startswith("[")), said  # not trained again
    assert any(line.startswith("[2/2] trial ") for line in said), said
    assert results.read_bytes() == kept
    rows = {row["trial"]: row for row in csv.DictReader(open(resumed / "trials.csv", newline=""))}
    assert len(rows) == 2 and f"{float(rows[trial]['score']):.3f}" == score

    assert run("sls-tune", TUNE, whole).returncode == 0
    best = [json.loads((out / "ScanTrack-v1-hard-ppo.json").read_text())["hyperparameters"] for out in (whole, resumed)]
    assert best[0] == best[1]
    finished = run("sls-tune", TUNE, resumed)  # run again once finished: nothing searched
    assert finished.returncode == 0 and f"{resumed} holds this search finished: nothing to search" in finished.stdout


# ------------------------------------------------------------------ an --out that refuses files

WRITERS = {**COMMANDS, "sls-tune": TUNE}
"""Every agent command with an --out; sls-tune refuses a bad one before it starts Ray."""

@pytest.fixture
def tmpfs(tmp_path):
    """A tmpfs mounted in the test's folder (``options`` as mount -o takes them),
    unmounted after the test; skipped where mounting is not permitted."""
    mounted = []

    def mount(name, options):
        folder = tmp_path / name
        folder.mkdir()
        result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                                text=True)
        if result.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({result.stderr.strip() or result.returncode})")
        mounted.append(folder)
        return folder

    yield mount
    for folder in mounted:
        subprocess.run(["umount", str(folder)], capture_output=True)


def fill(folder):
    """Write into ``folder`` until its file system is full."""
    with open(folder / "filler", "wb", buffering=0) as handle:
        try:
            while True:
                handle.write(b"\0" * 4096)
        except OSError as error:
            assert error.errno == errno.ENOSPC


@pytest.mark.parametrize("prog", list(WRITERS))
def test_a_read_only_out_is_refused_in_one_line_before_any_work(prog, tmp_path, tmpfs):
    if os.geteuid() == 0:
        out = tmpfs("read-only", "ro,size=1m")
    else:  # chmod binds all but root
        out = tmp_path / "read-only"
        out.mkdir()
        out.chmod(0o555)
    result = run(prog, WRITERS[prog], out)
    lines = [line for line in result.stderr.splitlines() if ": warning:" not in line]
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: ") and str(out) in lines[0] and "not writable" in lines[0]
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("prog", list(WRITERS))
def test_a_full_out_stops_in_one_line_naming_the_folder_and_leaves_no_half_file(prog, tmpfs):
    out = tmpfs("full", "size=256k")
    fill(out)
    result = run(prog, WRITERS[prog], out)
    lines = [line for line in result.stderr.splitlines() if ": warning:" not in line]
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: cannot write into --out {str(out)!r}")
    assert "No space left on device" in lines[0]
    assert {path.name for path in out.iterdir()} <= {"filler", ".run.lock"}
    assert (out / ".run.lock").stat().st_size == 0 if (out / ".run.lock").exists() else True


def test_a_training_stopped_by_ctrl_c_stops_sls_benchmark_run_rather_than_failing_its_cell(tmp_path, monkeypatch,
                                                                                          capsys):
    from sls_agents.benchmark import cells
    from sls_agents.benchmark import cli as benchmark
    from sls_agents.learning.train_ppo import TrainingInterrupted

    def stopped(args, command=None):
        raise TrainingInterrupted(16, 32, args.out)

    monkeypatch.setattr(benchmark, "load_baselines", dict)
    monkeypatch.setattr(cells, "train", stopped)
    out = tmp_path / "bench"
    assert benchmark.main(["run", "--env-id", "sls_env/ScanTrack-v1", "--difficulty", "hard", "--seeds",
                           "20000:20002", "--out", str(out), "--models-root", str(tmp_path / "no-models"),
                           "--train-seeds", "0:1", "--algos", "ppo", "--agents", "ppo", "--total-timesteps", "32",
                           "--no-progress"]) == 130
    lines = [line for line in capsys.readouterr().err.splitlines() if ": warning:" not in line]
    assert len(lines) == 1 and lines[0].startswith("sls-benchmark: interrupted; kept the 0 finished cell(s)")
    assert not list(out.glob("cells/*/*.error.txt"))  # not taken for a failed cell
