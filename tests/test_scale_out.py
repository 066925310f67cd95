"""sls-benchmark's cells in this process and on Ray: the same results to the last bit,
each finished cell kept at once, a failed or killed cell reported while the others
finish, and a sweep run again redoing only what did not finish; Ray optional."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import stand_in_agents

from sls_agents.benchmark import cli as benchmark
from sls_agents.benchmark.cli import main
from sls_agents.benchmark.executors import progress_wanted
from sls_agents.benchmark.report import read_run

# one local Ray at a time: pytest-xdist keeps a group on one worker (--dist loadgroup)
pytestmark = pytest.mark.xdist_group("ray")

ENV_ID = "sls_env/ScanTrack-v1"
DIFFICULTY = "hard"
SEEDS = "20000:20003"
TESTS = Path(__file__).resolve().parent

# PPO small and short enough for a test, long enough (3 updates) that two seeds part ways
TINY_TRAINING = ("--num-envs 4 --n-steps 64 --batch-size 64 --n-epochs 2 --eval-every-steps 1024 --eval-episodes 2 "
                 "--checkpoint-every-steps 0 --net-arch 16")


def evaluate_argv(out, *extra):
    return ["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--out", str(out),
            "--models-root", str(Path(out).parent / "no-models"), "--agents", "pid", "feedforward", "--no-progress",
            *extra]


def cell_records(out):
    """``{(agent, stem): record}`` of a run folder's finished cells."""
    return {(path.parent.name, path.stem): json.loads(path.read_text())
            for path in sorted((Path(out) / "cells").glob("*/*.json"))}


def result_agents(out):
    _, rows = read_run(out)
    return {row["agent"] for row in rows}


# ------------------------------------------------------------------ the same results both ways

def test_in_process_and_ray_runs_agree_to_the_last_bit(ray_instance, tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    monkeypatch.setattr(benchmark, "load_baselines", lambda: stand_in_agents.baselines(tmp_path / "marks"))
    here, there = tmp_path / "in-process", tmp_path / "on-ray"
    argv = ["run", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--agents", "ppo",
            "--algos", "ppo", "--train-seeds", "0:2", "--total-timesteps", "3072", "--models-root",
            str(tmp_path / "no-models"), "--no-progress", "--train-args", TINY_TRAINING]
    assert main(argv + ["--out", str(here)]) == 0
    assert main(argv + ["--out", str(there), "--ray"]) == 0

    local, remote = cell_records(here), cell_records(there)
    assert set(local) == set(remote) == {("best-constant", "baseline"), ("mpc-privileged", "baseline"),
                                         ("ppo", "seed0"), ("ppo", "seed1")}
    returns = {key: [row["episode_return"] for row in record["rows"]] for key, record in local.items()}
    for key in local:
        assert [row["episode_return"] for row in remote[key]["rows"]] == returns[key], key
        assert remote[key]["rows"] == local[key]["rows"], key
        assert remote[key]["worker"].split(":")[-1] != str(os.getpid()), "the Ray run ran in this process"
    assert returns[("ppo", "seed0")] != returns[("ppo", "seed1")]  # the training seed decides the policy
    assert (here / "results.csv").read_bytes() == (there / "results.csv").read_bytes()
    for seed in (0, 1):
        models = [PPO.load(folder / "models" / "ScanTrack-v1" / DIFFICULTY / "ppo" / f"seed{seed}" / "final_model.zip",
                           device="cpu") for folder in (here, there)]
        assert models[0].num_timesteps == models[1].num_timesteps == 3072
        for (name, a), (_, b) in zip(models[0].policy.state_dict().items(), models[1].policy.state_dict().items()):
            assert (a == b).all(), name


# ------------------------------------------------------------------ a failing cell

@pytest.mark.parametrize("where", ["in-process", "ray"])
def test_a_failing_cell_is_reported_and_the_others_finish(where, tmp_path, monkeypatch, capsys, request):
    extra = []
    if where == "ray":
        request.getfixturevalue("ray_instance")
        extra = ["--ray"]
    marks, out = tmp_path / "marks", tmp_path / "out"
    monkeypatch.setattr(benchmark, "load_baselines", lambda: stand_in_agents.baselines(marks, failing=("pid",)))
    monkeypatch.setenv("CI", "true")  # and no progress bar under CI, though it was not turned off
    argv = [word for word in evaluate_argv(out, *extra) if word != "--no-progress"]
    assert main(argv) == 1
    captured = capsys.readouterr()
    failed = [line for line in captured.out.splitlines() if "FAILED" in line]
    assert len(failed) == 1 and failed[0].startswith("[") and "pid: FAILED after" in failed[0]
    assert "ValueError: stand-in pid fails on purpose" in failed[0]
    assert "cells/s]" not in captured.err and "it/s]" not in captured.err  # no tqdm bar
    trace = (out / "cells" / "pid" / "baseline.error.txt").read_text()
    assert "Traceback" in trace and "stand-in pid fails on purpose" in trace
    assert set(cell_records(out)) == {("best-constant", "baseline"), ("mpc-privileged", "baseline"),
                                      ("feedforward", "baseline")}
    assert result_agents(out) == {"best-constant", "mpc-privileged", "feedforward"}
    header = json.loads((out / "benchmark.json").read_text())
    assert [skipped["agent"] for skipped in header["skipped"]] == ["pid"]
    assert "1 of 4 cells failed: pid" in captured.err
    assert stand_in_agents.marks_of(marks) == {"best-constant": 1, "feedforward": 1, "mpc-privileged": 1, "pid": 1}


def test_a_finished_cell_is_kept_for_the_same_cell_only(tmp_path, monkeypatch, capsys):
    marks, out = tmp_path / "marks", tmp_path / "out"
    monkeypatch.setattr(benchmark, "load_baselines", lambda: stand_in_agents.baselines(marks))
    assert main(evaluate_argv(out)) == 0
    first = (out / "results.csv").read_bytes()
    assert main(evaluate_argv(out)) == 0
    assert "4 of 4 cells finished in an earlier run" in capsys.readouterr().out
    assert (out / "results.csv").read_bytes() == first
    assert set(stand_in_agents.marks_of(marks).values()) == {1}
    # other test seeds are another run: refused, and with --force other cells
    argv = evaluate_argv(out)
    argv[argv.index("--seeds") + 1] = "20000:20002"
    assert main(argv) == 2
    assert main(argv + ["--force"]) == 0
    assert set(stand_in_agents.marks_of(marks).values()) == {2}
    _, rows = read_run(out)
    assert {row["seed"] for row in rows} == {20000, 20001}


# ------------------------------------------------------------------ killed, then run again

def test_a_killed_ray_worker_fails_its_cell_only_and_a_rerun_redoes_just_that_one(ray_instance, tmp_path, monkeypatch,
                                                                                   capsys):
    marks, out = tmp_path / "marks", tmp_path / "out"
    # pid's worker kills itself once the three other cells are kept
    monkeypatch.setattr(benchmark, "load_baselines",
                        lambda: stand_in_agents.baselines(marks, out, killing="pid", kill_after_records=3))
    assert main(evaluate_argv(out, "--ray")) == 1
    failed = [line for line in capsys.readouterr().out.splitlines() if "FAILED" in line]
    assert len(failed) == 1 and "pid: FAILED" in failed[0] and "Worker" in failed[0], failed
    assert len(cell_records(out)) == 3 and (out / "cells" / "pid" / "baseline.error.txt").is_file()

    monkeypatch.setattr(benchmark, "load_baselines", lambda: stand_in_agents.baselines(marks))
    assert main(evaluate_argv(out, "--ray")) == 0
    assert "3 of 4 cells finished in an earlier run" in capsys.readouterr().out
    assert stand_in_agents.marks_of(marks) == {"best-constant": 1, "feedforward": 1, "mpc-privileged": 1, "pid": 2}
    assert result_agents(out) == {"best-constant", "mpc-privileged", "pid", "feedforward"}
    assert not (out / "cells" / "pid" / "baseline.error.txt").exists()


def run_sweep_in_a_process(out, marks, killing=None):
    script = textwrap.dedent(f"""
        import sys
        import stand_in_agents
        from sls_agents.benchmark import cli as benchmark
        benchmark.load_baselines = lambda: stand_in_agents.baselines({str(marks)!r}, {str(out)!r},
                                                                     killing={killing!r}, kill_after_records=2)
        sys.exit(benchmark.main({evaluate_argv(out)!r}))
    """)
    path = os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180,
                          env={**os.environ, "PYTHONPATH": path})


def test_an_in_process_sweep_killed_midway_resumes_without_redoing_a_finished_cell(tmp_path):
    marks, out = tmp_path / "marks", tmp_path / "out"
    # the references run first; pid kills the whole sweep, so feedforward never starts
    killed = run_sweep_in_a_process(out, marks, killing="pid")
    assert killed.returncode == -9, killed.stderr
    assert set(cell_records(out)) == {("best-constant", "baseline"), ("mpc-privileged", "baseline")}
    assert not (out / "results.csv").exists()

    resumed = run_sweep_in_a_process(out, marks)
    assert resumed.returncode == 0, resumed.stderr
    assert "2 of 4 cells finished in an earlier run" in resumed.stdout
    assert stand_in_agents.marks_of(marks) == {"best-constant": 1, "mpc-privileged": 1, "pid": 2, "feedforward": 1}
    assert result_agents(out) == {"best-constant", "mpc-privileged", "pid", "feedforward"}


# ------------------------------------------------------------------ Ray's own instance, and Ray missing

def children_of(pid):
    """Processes whose parent is ``pid``, from /proc."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def test_ray_started_by_the_command_is_shut_down_with_nothing_left_running(tmp_path):
    marks, out = tmp_path / "marks", tmp_path / "out"
    script = textwrap.dedent(f"""
        import os, sys
        import ray
        import stand_in_agents
        from test_scale_out import children_of
        from sls_agents.benchmark import cli as benchmark
        ray.cloudpickle.register_pickle_by_value(stand_in_agents)
        benchmark.load_baselines = lambda: stand_in_agents.baselines({str(marks)!r})
        status = benchmark.main({evaluate_argv(out, "--ray", "--num-cpus", "2")!r})
        print("initialised after:", ray.is_initialized(), "children after:", children_of(os.getpid()))
        sys.exit(status)
    """)
    path = os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180,
                            env={**os.environ, "PYTHONPATH": path})
    assert result.returncode == 0, result.stderr
    assert "running 4 cells on Ray (1 node(s), 2 CPUs)" in result.stdout
    assert "initialised after: False children after: []" in result.stdout
    assert result_agents(out) == {"best-constant", "mpc-privileged", "pid", "feedforward"}


MISSING_RAY = [
    ("sls-benchmark", "sls_agents.benchmark.cli",
     ["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--out", "{tmp}/b", "--ray"], "--ray needs Ray"),
    ("sls-tune", "sls_agents.tuning.search", ["--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--out", "{tmp}/t"],
     "sls-tune needs Ray"),
]


@pytest.mark.parametrize("prog, module, argv, needle", MISSING_RAY, ids=[entry[0] for entry in MISSING_RAY])
def test_without_ray_the_package_works_and_asking_for_ray_is_one_line(prog, module, argv, needle, tmp_path):
    script = textwrap.dedent(f"""
        import sys
        sys.modules["ray"] = None  # as if not installed: importing it fails
        # none imports Ray until asked for it
        import sls_agents.benchmark.cells, sls_agents.benchmark.cli, sls_agents.benchmark.executors
        import sls_agents.tuning.search
        from {module} import main
        sys.exit(main({[value.format(tmp=tmp_path) for value in argv]!r}))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: {needle}") and "pip install 'sls_env[ray]'" in lines[0]
    assert list(tmp_path.iterdir()) == []


def one_line_error(capsys, prog):
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{prog}: error: ") and "\n" not in err, err
    return err


@pytest.mark.parametrize("extra, needle", [
    (["--num-cpus", "2"], "--num-cpus sizes the local Ray instance of --ray"),
    (["--ray", "--num-cpus", "0"], "--num-cpus must be a positive number"),
    (["--ray", "--ray-address", "auto"], "not allowed with argument"),
])
def test_sls_benchmark_refuses_inconsistent_ray_options(extra, needle, tmp_path, capsys):
    assert main(evaluate_argv(tmp_path / "out", *extra)) == 2
    assert needle in one_line_error(capsys, "sls-benchmark")
    assert not (tmp_path / "out").exists()


def test_progress_bars_only_on_a_terminal_outside_ci(monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    monkeypatch.delenv("CI", raising=False)
    assert progress_wanted(True) and not progress_wanted(False)
    monkeypatch.setenv("CI", "true")
    assert not progress_wanted(True)
    monkeypatch.delenv("CI")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert not progress_wanted(True)
