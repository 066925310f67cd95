"""The paper's fixed-power experiment through the public env, and the sls-reproduce CLI."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401  (registers the envs)
from sls_env.cli import reproduce, reproduce_physical
from sls_env.dem.calibration import CONVERGED_STEP_S, center_temperature_history_c
from sls_env.dem.material import PA12
from sls_env.dem.paper import CALIBRATED_ABSORBED_FRACTION, PAPER_PREHEAT_C, paper_scene
from sls_env.dem.simulator import Simulator
from sls_env.envs.fixed_power import FixedPowerAgent

MAX_POWER_W = 2.0
SEED = 0  # fixes the env's ±2 K preheat jitter


def centre_after_6_steps_c(power_w):
    env = gym.make("sls_env/StaticSpot-v1", max_power_w=MAX_POWER_W, control_dt=1e-3)
    agent = FixedPowerAgent.from_env(env, power_w)
    observation, _ = env.reset(seed=SEED)
    for _ in range(6):
        observation, _, _, _, info = env.step(agent.act(observation))
    env.close()
    return info["center_temperature_c"]


def engine_centre_at_6_ms_c(scene, power_w):
    return center_temperature_history_c(scene, 6e-3, CONVERGED_STEP_S, power_w=power_w)[1][-1]


@pytest.mark.parametrize("power_w, action", [(0.0, -1.0), (1.0, 0.0), (2.0, 1.0), (1.7, 0.7), (0.9, -0.1), (0.6, -0.4)])
def test_agent_maps_power_to_action_exactly(power_w, action):
    act = FixedPowerAgent(power_w, MAX_POWER_W).act(np.zeros(54, dtype=np.float32))
    assert act.dtype == np.float32 and act.shape == (1,)
    assert act[0] == np.float32(2.0 * power_w / MAX_POWER_W - 1.0)
    assert act[0] == pytest.approx(action, abs=1e-7)
    # and the env's own mapping P = max·(a + 1)/2 turns it back into the power
    assert MAX_POWER_W * (float(act[0]) + 1.0) / 2.0 == pytest.approx(power_w, abs=1e-6)


@pytest.mark.parametrize("power_w", [-0.1, 2.1, float("nan"), float("inf")])
def test_agent_rejects_powers_outside_zero_to_max(power_w):
    with pytest.raises(ValueError, match=r"power_w.*\[0, 2\] W"):
        FixedPowerAgent(power_w, MAX_POWER_W)


def test_agent_reads_max_power_from_the_env():
    env = gym.make("sls_env/StaticSpot-v1", max_power_w=4.0)
    agent = FixedPowerAgent.from_env(env, 1.0)
    assert agent.max_power_w == 4.0 and agent.act(None)[0] == np.float32(-0.5)
    env.close()


def test_env_at_1_7_w_reads_the_papers_316_c_after_6_ms():
    assert centre_after_6_steps_c(1.7) == pytest.approx(316.0, abs=8.0)


def test_env_at_0_9_w_reads_about_the_papers_250_c():
    assert centre_after_6_steps_c(0.9) == pytest.approx(250.0, abs=15.0)


def test_env_at_0_6_w_matches_the_engine_not_the_papers_200_c():
    # the paper's 200 °C is out of reach of a linear model at 6 ms (≈ 222 °C); the env
    # must agree with its own engine, up to the seed's jitter and its default substep
    assert centre_after_6_steps_c(0.6) == pytest.approx(engine_centre_at_6_ms_c(paper_scene(), 0.6), abs=2.0)


def test_grounded_3d_bed_heats_more_within_the_derived_band():
    # The 3D bed's top layer is the calibrated monolayer (same particles, lateral contacts,
    # beam and side walls) with extra sinks beneath it (more layers, a bottom plane at
    # preheat), absorbing 0.95 / η ≈ 9.3 times the power. Upper bound: in a model linear
    # but for radiation, extra paths to cooler particles only take heat away, and
    # radiation grows faster than T, so the rise is at most 9.3 times the monolayer's.
    # Lower bound: in 6 ms heat diffuses √(α t) ≈ 43 µm (α = λ_c·d²/C ≈ 3.2e-7 m²/s), less
    # than one 50 µm layer, so the top particle shares its heat with at most about one
    # particle's mass beneath it: the rise is at least half of 9.3 times.
    power_ratio = PA12.absorptance / CALIBRATED_ABSORBED_FRACTION
    calibrated = engine_centre_at_6_ms_c(paper_scene(), 1.7) - PAPER_PREHEAT_C
    grounded = engine_centre_at_6_ms_c(reproduce.grounded_scene_3d(), 1.7) - PAPER_PREHEAT_C
    assert 0.5 * power_ratio < grounded / calibrated < power_ratio


def test_run_reaching_time_interpolates_between_samples():
    run = reproduce.Run("r", 0.6, 1e-3, np.array([0.0, 1e-3, 2e-3]), np.array([170.0, 190.0, 210.0]))
    assert run.time_reaching_s(200.0) == pytest.approx(1.5e-3)
    assert run.time_reaching_s(300.0) is None


def test_cli_quick_writes_csv_figures_and_table(tmp_path, capsys):
    assert reproduce.main(["--out", str(tmp_path), "--quick"]) == 0
    printed = capsys.readouterr().out
    for name in reproduce.OUTPUT_NAMES.values():
        assert (tmp_path / name).stat().st_size > 0
        assert f"wrote {tmp_path / name}" in printed
    header = (tmp_path / reproduce.OUTPUT_NAMES["csv"]).read_text().splitlines()[0]
    assert header == "run,power_w,step_s,time_ms,center_temperature_c"
    assert (tmp_path / reproduce.OUTPUT_NAMES["fig10"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (tmp_path / reproduce.OUTPUT_NAMES["table"]).read_text()
    assert "| 1.7 | 316 | 316.0 |" in table
    assert "0.6 W reaches the paper's 200 °C after 3." in table


# ---------------------------------------------------------------------- --physical
@pytest.fixture(scope="module")
def paper_spot_runs():
    """The paper's 1.7 W spot for its 6 ms on the physical bed and the calibrated monolayer."""
    scenes = reproduce_physical.spot_scenes(1.7)
    return {label: reproduce_physical.run_spot(label, scene, 1.7, 6e-3) for label, scene in scenes.items()}


def test_physical_bed_melts_the_papers_spot_through_its_top_layer_within_6_ms(paper_spot_runs):
    physical = paper_spot_runs[reproduce_physical.PHYSICAL]
    monolayer = paper_spot_runs[reproduce_physical.MONOLAYER]
    # absorbing ≈ 0.95 of the beam instead of η ≈ 0.10 of it, the bed's centre crosses the
    # whole 175–198 °C melting range before the paper's 6 ms and ends hotter than the
    # monolayer's calibrated 316 °C in spite of the latent heat it took up
    assert physical.first_time_s(physical.center_melted, 1.0) < 6e-3
    final, calibrated = physical.state_at(6e-3), monolayer.state_at(6e-3)
    assert calibrated.center_c == pytest.approx(316.0, abs=0.1) and final.center_c > calibrated.center_c
    # the beam is absorbed through an optical depth of 140 µm, so the melt goes below the
    # top layer of d50 = 60 µm particles
    assert final.melt_depth_m > 2 * 60e-6 and final.molten_share_by_depth[0] == 1.0
    assert monolayer.center_melted is None and calibrated.molten_count is None  # no melting in the paper scene
    # the reflectance 1 − A caps what the bed can absorb; the monolayer absorbs η of the covered beam
    assert 0.5 * PA12.absorptance * 1.7 < final.absorbed_w < PA12.absorptance * 1.7
    assert calibrated.absorbed_w < CALIBRATED_ABSORBED_FRACTION * 1.7


def test_physical_spot_books_close_and_the_melt_is_paid_for_by_the_absorbed_heat(paper_spot_runs):
    for state in paper_spot_runs[reproduce_physical.PHYSICAL].states:
        assert abs(state.balance_error_j) <= 1e-9 * state.heat_moved_j
    # the molten particles' sensible rise and latent heat together cannot exceed what the
    # beam put into the bed by 6 ms; and in 6 ms conduction carries heat only some 40 µm,
    # under one particle, so most of it is still in the particles that melted
    scene = reproduce_physical.spot_scenes(1.7)[reproduce_physical.PHYSICAL]
    simulator = Simulator(scene, integrator="explicit_euler")
    for _ in range(600):
        simulator.advance(CONVERGED_STEP_S, laser_power_w=1.7)
    molten = simulator.melted_fraction >= 1.0
    masses = simulator.particles.masses_kg[molten]
    stored = np.sum(masses * (scene.material.specific_heat_j_kgk
                              * (simulator.temperature_k[molten] - scene.initial_temperature_k)
                              + scene.latent_heat.latent_heat_j_kg))
    absorbed = float(np.sum(simulator.ledger.entries_j["laser"]))
    assert 0.5 * absorbed < stored < absorbed


def test_cli_physical_quick_prints_its_table_and_writes_its_figure(tmp_path, capsys):
    assert reproduce.main(["--out", str(tmp_path), "--quick", "--physical"]) == 0
    printed = capsys.readouterr().out
    for name in (*reproduce.OUTPUT_NAMES.values(), *reproduce.PHYSICAL_OUTPUT_NAMES.values()):
        assert (tmp_path / name).stat().st_size > 0 and f"wrote {tmp_path / name}" in printed
    assert (tmp_path / reproduce.PHYSICAL_OUTPUT_NAMES["physical_figure"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (tmp_path / reproduce.PHYSICAL_OUTPUT_NAMES["physical_table"]).read_text()
    assert table in printed  # the printed table is the written one
    assert "| 1.7 | calibrated_monolayer | 0.138 | 194.5 | 243.3 | 316.0 |" in table
    assert "| 1.7 | physical_bed |" in table and "20 ms" not in table  # --quick stops at 6 ms
    header = (tmp_path / reproduce.PHYSICAL_OUTPUT_NAMES["physical_csv"]).read_text().splitlines()[0]
    assert header == "scene,power_w,time_ms,center_temperature_c,center_melted_fraction,center_consolidation"


def test_physical_is_off_by_default_and_its_help_names_its_outputs():
    parser = reproduce.build_parser()
    assert parser.get_default("physical") is False
    assert "--physical" in parser.format_help() and "physical_vs_calibrated.png" in parser.format_help()
