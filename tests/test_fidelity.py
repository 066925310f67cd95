"""Fidelity presets on both envs, the fidelity knobs, and the ``sls-study`` command line."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401 (registers the envs)
from sls_env.accuracy.costs import mechanics_comparison
from sls_env.accuracy.pareto import pareto_front, tuned_euler_time_s
from sls_env.accuracy.runs import Run, ScenarioStudy
from sls_env.accuracy.scenarios import scenarios
from sls_env.accuracy.settings import Setting, preset_setting
from sls_env.cli import study
from sls_env.dem.fidelity import FIDELITY_PRESETS, fidelity_preset
from sls_env.dem.integrators import RKL2, SubsteppedEuler
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator

SHORT_EPISODE_S = 5e-3
"""Short episodes for the preset bounds, s: 5 control steps, 20 beam substeps on ScanTrack."""


@pytest.fixture(scope="module")
def short_studies():
    return [ScenarioStudy(scenario) for scenario in scenarios(SHORT_EPISODE_S)]


@pytest.mark.parametrize("name", sorted(FIDELITY_PRESETS))
def test_each_preset_keeps_its_documented_error_bound_on_a_short_episode(short_studies, name):
    preset = FIDELITY_PRESETS[name]
    for scenario_study in short_studies:
        run = scenario_study.run(preset_setting(preset), repeats=1)
        assert run.error_k <= preset.error_bound_k, scenario_study.scenario.name


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
def test_a_bad_fidelity_is_refused_with_the_keyword_value_and_choices(env_id):
    with pytest.raises(ValueError, match=r"fidelity must be one of 'fast', 'balanced', 'reference'.*got 'ultra'"):
        gym.make(env_id, fidelity="ultra")
    with pytest.raises(ValueError, match="fidelity"):
        fidelity_preset(3)


def test_the_envs_default_to_the_fast_preset_and_legacy_euler_keeps_their_first_solver():
    env = gym.make("sls_env/StaticSpot-v1")
    integrator = env.unwrapped.physics.integrator
    assert isinstance(integrator, RKL2) and integrator.max_step_s == np.inf
    env = gym.make("sls_env/StaticSpot-v1", fidelity="legacy-euler")
    integrator = env.unwrapped.physics.integrator
    assert isinstance(integrator, SubsteppedEuler) and integrator.max_step_s == 2.5e-4
    env = gym.make("sls_env/StaticSpot-v1", fidelity="balanced", integration_step_s=1e-4)
    assert env.unwrapped.physics.integrator.max_step_s == 1e-4  # the explicit step wins


def test_fidelity_none_is_the_legacy_euler_by_its_old_name_and_says_so():
    with pytest.warns(DeprecationWarning, match="fidelity='legacy-euler'"):
        env = gym.make("sls_env/StaticSpot-v1", fidelity=None)
    named = gym.make("sls_env/StaticSpot-v1", fidelity="legacy-euler")
    for one in (env, named):
        one.reset(seed=0)
    np.testing.assert_array_equal(env.step(np.array([0.5], np.float32))[0], named.step(np.array([0.5], np.float32))[0])


@pytest.mark.parametrize("name", sorted(FIDELITY_PRESETS))
def test_single_and_vector_envs_take_a_preset_and_agree_with_the_reference(name):
    readings = {}
    for fidelity in (name, "reference"):
        env = gym.make("sls_env/StaticSpot-v1", fidelity=fidelity)
        env.reset(seed=3)
        for _ in range(3):
            _, _, _, _, info = env.step(np.array([0.7], np.float32))
        readings[fidelity] = info["center_temperature_c"]
    assert abs(readings[name] - readings["reference"]) <= FIDELITY_PRESETS[name].error_bound_k
    vector = gym.make_vec("sls_env/ScanTrack-v1", num_envs=2, vectorization_mode="vector_entry_point", fidelity=name)
    vector.reset(seed=0)
    _, _, _, _, info = vector.step(np.zeros((2, 1), np.float32))
    assert np.all(np.isfinite(info["max_temperature_c"]))


def test_mechanics_on_a_static_bed_leaves_temperatures_identical():
    comparison = mechanics_comparison(window_s=8e-6)  # ten mechanical steps
    assert comparison.max_difference_k == 0.0


def test_paper_scene_resolution_keywords():
    fine = paper_scene(particle_radius_m=12.5e-6)
    assert fine.particles.count == 4800 and np.allclose(fine.box.size_m, (3e-3, 1e-3))
    assert fine.conductance.constant_w_k == pytest.approx(paper_scene().conductance.constant_w_k / 2)
    deep = paper_scene(layers=3)
    assert deep.particles.dimension == 3 and deep.particles.count == 3600
    with pytest.raises(ValueError, match="particle_radius_m must tile"):
        paper_scene(particle_radius_m=30e-6)  # 1 mm is 16.7 diameters
    with pytest.raises(ValueError, match="layers"):
        paper_scene(layers=0)


def test_study_error_reads_refined_beds_cell_by_cell():
    scenario = scenarios(1e-3)[0]
    scenario_study = ScenarioStudy(scenario)
    fine = Setting("knob", "exponential", 1e-4, particle_radius_m=12.5e-6)
    simulator = Simulator(fine.scene(scenario), integrator="exponential")
    reading = scenario_study.reading(simulator)
    # four fine particles fill each 50 µm cell of the paper bed
    assert reading.shape == (len(scenario_study.targets), 4800)
    assert np.all(np.diff(reading.indptr) == 4)


def test_pareto_front_and_tuned_euler_interpolation():
    def run(family, error, wall):
        return Run("s", Setting(family, family, 1e-4), 1, np.zeros((1, 1)), 1.0, [wall], error_k=error)

    runs = [run("substepped_euler", 1.0, 1.0), run("substepped_euler", 0.1, 10.0), run("crank_nicolson", 0.1, 2.0),
            run("rkl2", 0.5, 3.0)]
    pareto_front(runs)
    assert [r.pareto for r in runs] == [True, False, True, False]
    time_s, extrapolated = tuned_euler_time_s(runs, 0.316227766)
    assert time_s == pytest.approx(10**0.5) and not extrapolated
    time_s, extrapolated = tuned_euler_time_s(runs, 0.01)
    assert time_s == pytest.approx(100.0) and extrapolated


def test_sls_study_help_and_a_quick_run_write_csv_plot_and_report(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        study.main(["accuracy", "--help"])
    assert exit_info.value.code == 0
    assert "Pareto" in capsys.readouterr().out
    doc = tmp_path / "accuracy.md"
    assert study.main(["accuracy", "--quick", "--repeats", "1", "--no-progress", "--out", str(tmp_path),
                       "--doc", str(doc)]) == 0
    assert (tmp_path / "accuracy.csv").read_text().count("\n") > 30
    assert (tmp_path / "error_vs_time.png").stat().st_size > 10_000
    text = doc.read_text()
    assert "## Presets" in text and "## Recommendation" in text and "balanced" in text
    assert study.main(["accuracy", "--repeats", "0"]) == 2
