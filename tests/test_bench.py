"""sls-bench runs end to end on tiny sizes (the benchmark itself is not a test)."""

import re

from sls_env.cli.bench import PaperStyleSimulation, main
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator


def test_bench_quick_run_prints_every_ratio(capsys):
    assert main(["--quick"]) == 0
    table = capsys.readouterr().out
    for key in ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j", "k", "l", "order", "kernels", "region"]:
        assert re.search(rf"^\| {key} \|", table, re.MULTILINE), f"row {key} missing"


def test_paper_style_baseline_computes_the_same_physics():
    # the baseline must solve the same model, or the speed ratio compares different things
    scene = paper_scene()
    baseline = PaperStyleSimulation(scene)
    engine = Simulator(scene, integrator="explicit_euler")
    for _ in range(6):
        baseline.step(1e-3, 1.7)
        engine.advance(1e-3, laser_power_w=1.7)
    assert abs(baseline.temperature - engine.temperature_k).max() < 1e-9


def test_without_the_train_extra_row_e_is_left_out_with_one_line(monkeypatch, capsys):
    import sls_env.cli.bench as bench

    real = bench.importlib.util.find_spec
    monkeypatch.setattr(bench.importlib.util, "find_spec",
                        lambda name, *args: None if name == "stable_baselines3" else real(name, *args))
    assert main(["--quick", "--rows", "a,e,f"]) == 0
    captured = capsys.readouterr()
    assert not re.search(r"^\| [ef] \|", captured.out, re.MULTILINE)
    assert re.search(r"^\| a \|", captured.out, re.MULTILINE)
    assert "rows e and f (SB3 PPO) left out" in captured.err and "pip install 'sls_env[train]'" in captured.err


def test_repeats_must_be_positive(capsys):
    import pytest

    with pytest.raises(SystemExit) as error:
        main(["--repeats", "0"])
    assert error.value.code == 2 and "--repeats must be a whole number ≥ 1, got 0" in capsys.readouterr().err


def test_a_summary_of_runs_gives_medians_and_the_ratio_range():
    from sls_env.cli.bench import SINGLE_ENV, Row, format_summary

    runs = [[Row("a", "single env steps/s", ours, 100.0, "Pendulum-v1", SINGLE_ENV)] for ours in (20.0, 40.0, 35.0)]
    table = format_summary(runs)
    row = table.splitlines()[-1]
    assert "| 35 | 100 (Pendulum-v1) | 0.35 [0.2, 0.4] | ≥ 0.3 ✓ |" in row
    assert "last of 3 runs" in table.splitlines()[0]


def test_runs_must_be_positive(capsys):
    import pytest

    with pytest.raises(SystemExit) as error:
        main(["--runs", "0"])
    assert error.value.code == 2 and "--runs must be a whole number ≥ 1, got 0" in capsys.readouterr().err


def test_rows_picks_the_groups_measured(capsys):
    assert main(["--quick", "--rows", "a,region"]) == 0
    table = capsys.readouterr().out
    labels = re.findall(r"^\| (\w+) \|", table, re.MULTILINE)
    assert set(labels) == {"a", "region"} and labels.count("region") == 6


def test_an_unknown_row_group_is_refused(capsys):
    import pytest

    with pytest.raises(SystemExit) as error:
        main(["--rows", "a,z"])
    assert error.value.code == 2 and "--rows takes row groups among a, b, c" in capsys.readouterr().err
