"""sls-bench runs end to end on tiny sizes (the benchmark itself is not a test)."""

import re

from sls_env.cli.bench import PaperStyleSimulation, main
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator


def test_bench_quick_run_prints_every_ratio(capsys):
    assert main(["--quick"]) == 0
    table = capsys.readouterr().out
    for key in ["a", "b", "c", "d", "e", "order", "kernels"]:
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
