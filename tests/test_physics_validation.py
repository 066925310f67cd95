"""The physical scene's validation (sls_env.validation, the sls-physics command): the
continuum solver against closed forms, the books with every effect on, the DEM bed's
surface rise within 15 % of the continuum's, the melting stall against m·L/P, an
isothermal pair against its closed form, and the command's contract."""

import subprocess
import sys

import numpy as np
import pytest

from sls_env.cli import physics as physics_cli
from sls_env.dem.decomposition import DECOMPOSED_CONVERSION
from sls_env.validation import checks, report
from sls_env.validation.continuum import HalfSpace, beam_rise_k, depth_factor_per_m, surface_disc_centre_rise_k

POWDER = HalfSpace(conductivity_w_mk=0.14, density_kg_m3=540.0, specific_heat_j_kgk=1700.0)


@pytest.mark.parametrize("time_s", [1e-3, 4e-3])
def test_a_thin_source_heats_a_disc_centre_as_the_closed_form_of_a_surface_flux(time_s):
    radius, power = 200e-6, 1.0
    # δ = 1 nm against a diffusion length √(αt) ≥ 12 µm: the source is a surface flux to
    # δ/√(παt) ≈ 1e-4
    thin = beam_rise_k(POWDER, power, radius, 1e-9, [time_s])[0]
    exact = surface_disc_centre_rise_k(POWDER, power / (np.pi * radius**2), radius, time_s)
    assert thin == pytest.approx(exact, rel=2e-4)


def test_before_heat_diffuses_the_rise_is_the_beer_lambert_deposit_over_the_heat_capacity():
    radius, power, depth, time = 200e-6, 3.0, 140e-6, 1e-7  # √(αt) ≈ 0.1 µm
    for z in (0.0, 50e-6, 200e-6):
        rise = beam_rise_k(POWDER, power, radius, depth, [time], observe_depth_m=(z, z))[0]
        expected = (power / (np.pi * radius**2) * np.exp(-z / depth) / depth * time
                    / POWDER.volumetric_heat_capacity_j_m3k)
        assert rise == pytest.approx(expected, rel=1e-3)


@pytest.mark.filterwarnings("error::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("speed_m_s", [0.0, 2.0])
def test_the_rises_at_many_times_are_the_rises_computed_one_time_at_a_time(speed_m_s):
    # the times are taken as one running integral; each must still be its own integral
    # from 0, to the quadrature's tolerance, in whatever order the times come
    radius, depth, times = 200e-6, 140e-6, np.array([4e-4, 1e-4, 2.5e-4, 0.0, 2.5e-4])
    keywords = {"speed_m_s": speed_m_s, "observe_radius_m": 100e-6, "observe_depth_m": (0.0, 60e-6)}
    together = beam_rise_k(POWDER, 1.0, radius, depth, times, **keywords)
    alone = [beam_rise_k(POWDER, 1.0, radius, depth, [time], **keywords)[0] for time in times]
    assert together[3] == 0.0 and together[2] == together[4]
    np.testing.assert_allclose(together, alone, rtol=1e-5)


def test_a_negative_time_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"times_s must be finite and at least 0 s, got -0.0001 among them"):
        beam_rise_k(POWDER, 1.0, 200e-6, 140e-6, [1e-4, -1e-4])


def test_the_depth_factor_conserves_the_source_and_stays_finite_for_a_thin_one():
    z = np.linspace(0.0, 5e-3, 200_001)
    for depth, s in ((140e-6, 1e-10), (140e-6, 1e-8), (1e-9, 1e-10)):
        values = depth_factor_per_m(z, s, depth)
        assert np.all(np.isfinite(values))
        # the half-space keeps all of the source: ∫₀^∞ Z dz = 1
        assert np.trapezoid(values, z) == pytest.approx(1.0, rel=2e-3)


@pytest.fixture(scope="module")
def energy_runs():
    return checks.energy_closure(quick=True)


def test_the_books_close_with_every_effect_on_and_the_beam_is_accounted_for(energy_runs):
    for run in energy_runs:
        assert run.relative_error <= 1e-9
        # every joule delivered is absorbed by the particles or the substrate below them, or reflected
        assert run.absorbed_j + run.substrate_j + run.reflected_j == pytest.approx(run.delivered_j, rel=1e-9)
        # the substrate takes what the rays carry below the bed, less the 1 − A it reflects of
        # the rays that met no particle (for those it is the first surface)
        assert 0.0 < run.missed_j < run.transmitted_j
        assert run.substrate_j == pytest.approx(run.transmitted_j - 0.05 * run.missed_j, rel=1e-12)
        assert 0.85 <= run.absorbed_share <= 0.97
        # the absorbed heat is stored or leaves through the boundaries
        stored = run.sensible_j + run.latent_j + run.wall_j + run.convected_j + run.radiated_j
        assert stored == pytest.approx(run.absorbed_j, rel=1e-9)
        assert run.reflected_j == pytest.approx(0.05 * run.delivered_j, rel=1e-3)  # 1 − A
        assert run.latent_j > 0.0 and run.melted_particles > 0  # 15 W melts the powder


def test_the_bed_s_surface_rise_is_within_15_percent_of_the_continuum_s():
    result = checks.continuum_check()
    # the bed conducts what loose PA12 powder is measured to (0.08–0.12 W/(m·K) below
    # 170 °C, 0.24–0.31 above 180 °C; Yuan 2014, Rietzel 2011): at 172 °C between them
    assert 0.08 < result.bed.conductivity_w_mk < 0.24
    assert 0.45 < result.bed.solid_fraction < 0.6
    assert [run.name.split(",")[0] for run in result.runs] == ["static spot", "moving beam"]
    for run in result.runs:
        assert abs(run.relative_difference) <= checks.CONTINUUM_TOLERANCE, run.name


def test_a_particle_stalls_in_the_melting_range_for_its_latent_heat_over_the_power():
    run = checks.melting_plateau()
    assert run.stall_s == pytest.approx(run.latent_over_power_s, rel=1e-8)
    assert run.melted_fraction[0] == 0.0 and run.melted_fraction[-1] == 1.0


@pytest.mark.parametrize("law", ["frenkel", "childs-tontowi"])
def test_an_isothermal_pair_s_neck_follows_its_law(law):
    runs = checks.neck_growth(temperatures_c=(200.0, 230.0), duration_s=5.0, steps=10, law=law)
    for run in runs:
        assert run.largest_error <= 1e-9
    assert runs[0].rate_per_s < runs[1].rate_per_s  # hotter melt consolidates faster
    if law == "frenkel":
        cool, hot = runs
        assert hot.neck_ratio[-1] == 1.0 and cool.neck_ratio[-1] < 1.0  # 230 °C necks fully within 5 s
        # the rates measured on the simulated pairs stand as the viscosities
        measured = (hot.consolidation[0] / hot.times_s[0]) / (cool.consolidation[0] / cool.times_s[0])
        assert measured == pytest.approx(cool.viscosity_pa_s / hot.viscosity_pa_s, rel=1e-10)


def test_the_command_explains_itself():
    result = subprocess.run([sys.executable, "-m", "sls_env.cli.physics", "--help"], capture_output=True, text=True,
                            check=True)
    for word in ("--quick", "--out", "--doc", "continuum", "melting"):
        assert word in result.stdout


def test_the_quick_run_writes_the_page_and_its_figures(tmp_path, capsys):
    doc, figures = tmp_path / "physics.md", tmp_path / "figures"
    assert physics_cli.main(["--quick", "--doc", str(doc), "--out", str(figures)]) == 0
    text = doc.read_text()
    for heading in ("Energy closure", "Continuum check", "melting plateau", "Neck growth", "published measurement",
                    "Material values beside published measurements", "Sensitivity to the assumed values",
                    "Damage by the kinetics, beside the window"):
        assert heading in text
    assert "| targets above 300 °C | targets past 0.1% conversion | largest target conversion |" in text
    for name in ("continuum.png", "melting_plateau.png", "neck_growth.png"):
        assert (figures / name).stat().st_size > 1000
        assert f"figures/{name}" in text
    assert "balance error / heat moved" in capsys.readouterr().out
    assert text.splitlines()[2].startswith(
        f"Written by `sls-physics --quick --out {figures.as_posix()} --doc {doc.as_posix()}` in its quick mode")


def test_by_default_the_command_writes_nothing_into_docs():
    """Run from a checkout, a default run (a --quick one above all) must leave the tracked
    page alone: regenerating docs/physics.md takes --doc docs/physics.md."""
    args = physics_cli.build_parser().parse_args(["--quick"])
    for path in (args.out, args.doc):
        assert not path.is_absolute() and path.parts[0] == "runs", path


@pytest.mark.parametrize("flag", ["--out", "--doc"])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys, monkeypatch, flag):
    def no_work(*args, **kwargs):
        raise AssertionError("a check ran for a refused output")

    monkeypatch.setattr(checks, "energy_closure", no_work)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    outputs = {"--out": str(tmp_path / "figures"), "--doc": str(tmp_path / "physics.md")}
    outputs[flag] = str(blocker / "inside")  # under a file: no folder can be made there
    with pytest.raises(SystemExit) as exit_info:
        physics_cli.main(["--quick", "--out", outputs["--out"], "--doc", outputs["--doc"]])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith(f"sls-physics: error: {flag}")


def test_the_hatch_across_the_energy_density_window_melts_more_and_deeper_with_more_energy():
    low, high = checks.energy_density_scan(quick=True)
    assert (low.energy_density_j_mm2, high.energy_density_j_mm2) == checks.PROCESS_WINDOW_J_MM2
    assert low.power_w == pytest.approx(10.0) and high.power_w == pytest.approx(20.0)  # E·v·h at 2 m/s, 0.25 mm
    assert 0.0 < low.melted_through_share < high.melted_through_share <= 1.0
    assert low.melt_depth_m <= high.melt_depth_m and low.hottest_c < high.hottest_c
    # a layer melts through to the one below inside the window (machines spread 0.1–0.15 mm)
    assert high.melt_depth_m >= checks.LAYER_THICKNESS_M
    # the kinetics on the same runs: the window's lower end flags targets above 300 °C that
    # decompose by less than the mark, and more energy decomposes more
    assert low.degraded_share > 0.0 and low.decomposed_share == 0.0
    assert 0.0 < low.max_target_conversion < DECOMPOSED_CONVERSION
    assert low.max_target_conversion < high.max_target_conversion <= 1.0
    assert high.decomposed_share <= high.degraded_share


def test_the_energy_density_section_shows_the_kinetics_beside_the_window_s_edge():
    runs = [checks.HatchRun(0.02, 10.0, 0.4, 1.8e-4, 393.0, 0.028, 0.0, 1.1e-7),
            checks.HatchRun(0.04, 20.0, 0.9, 3e-4, 671.0, 0.324, 0.012, 0.033)]
    lines = report.energy_density_section(runs)
    table = [line for line in lines if line.startswith("|")]
    header = [cell.strip() for cell in table[0].strip("|").split("|")]
    assert header[5:] == ["targets above 300 °C", "targets past 0.1% conversion", "largest target conversion"]
    assert all(line.count("|") == table[0].count("|") for line in table)
    assert table[2].endswith("| 2.8% | 0.0% | 1.1e-07 |") and table[3].endswith("| 32.4% | 1.2% | 3.3e-02 |")
    verdict = lines[-2]
    assert "2.8%, 32.4% of the targets pass 300 °C, the kinetics take 0.0%, 1.2% of them past 0.1%" in verdict
    assert "from 0.04 J/mm² on" in verdict
    cold = [runs[0], checks.HatchRun(0.04, 20.0, 0.9, 3e-4, 671.0, 0.324, 0.0, 4e-4)]
    assert "the kinetics leave every target below 0.1% conversion (the largest, 4.0e-04, at 0.04 J/mm²)" in (
        report.energy_density_section(cold)[-2])


def test_the_hatch_scanned_as_machines_run_it_takes_its_energy_density_on_the_vectors_only():
    from sls_env.tasks.layer_scan import MachineLayerScanTask

    (first,) = checks.energy_density_scan(energy_densities_j_mm2=(0.03,))
    (machine,) = checks.energy_density_scan(energy_densities_j_mm2=(0.03,), task=MachineLayerScanTask())
    assert machine.power_w == first.power_w == pytest.approx(15.0)
    # no lit links and no braking with the laser on: the vector ends no longer overheat
    assert machine.hottest_c < first.hottest_c and machine.degraded_share < first.degraded_share
    assert 0.0 < machine.melted_through_share < first.melted_through_share
