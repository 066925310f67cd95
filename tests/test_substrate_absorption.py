"""The light that leaves the physical bed's bottom is absorbed by the powder substrate
below it: the beam's energy is the particles' laser entry plus the reflected and the
substrate's shares, to round-off, and the bed (particles and substrate) absorbs
0.85–0.97 of what is delivered. The paper's monolayer, without depth absorption, books
no substrate share."""

import gymnasium as gym
import numpy as np
import pytest
from helpers import physical_spot_task

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem import physical_scene
from sls_env.dem.absorption import DepthFootprint
from sls_env.dem.material import PA12
from sls_env.dem.simulator import Simulator
from sls_env.envs.core import EpisodeBatch

ABSORBED_SHARE_RANGE = (0.85, 0.97)
CLOSURE = 1e-9


@pytest.fixture(scope="module")
def simulator():
    return Simulator(physical_scene(), integrator="rkl2")


def test_a_static_spot_s_energy_is_the_particles_the_substrate_s_and_the_reflected_share(simulator):
    simulator.reset_temperatures()
    power, step, steps = 15.0, 1e-4, 10
    for _ in range(steps):
        simulator.advance(step, laser_power_w=power)
    ledger = simulator.ledger
    delivered = power * step * steps
    particles, substrate, reflected = (float(ledger.entries_j["laser"][0]), float(ledger.substrate_j[0]),
                                       float(ledger.reflected_j[0]))
    assert particles + substrate + reflected == pytest.approx(delivered, rel=CLOSURE)
    balance = simulator.footprint.beam_balance(simulator.beam_center_m[None, :])
    # the substrate takes what leaves the bed, less 1 − A of the rays that met no particle
    bounced = (1.0 - PA12.absorptance) * float(balance.missed[0])
    assert substrate == pytest.approx((float(balance.transmitted[0]) - bounced) * delivered, rel=1e-12)
    assert reflected == pytest.approx((float(balance.reflected[0]) + bounced) * delivered, rel=1e-12)
    assert reflected == pytest.approx(0.05 * delivered, rel=1e-3)  # 1 − A, at the bed's top or the substrate's
    assert ABSORBED_SHARE_RANGE[0] <= (particles + substrate) / delivered <= ABSORBED_SHARE_RANGE[1]
    # the substrate's light heats nothing: the particles' books close without it
    moved = sum(np.abs(heat).sum() for heat in ledger.entries_j.values())
    assert abs(simulator.energy_balance_error_j()) <= CLOSURE * moved


def test_a_moving_beam_books_every_position_s_own_transmitted_share(simulator):
    simulator.reset_temperatures()
    centre = np.asarray(simulator.scene.laser.center_m)
    centres = centre + np.column_stack([np.linspace(-1e-3, 1e-3, 40), np.zeros(40)])
    for point in centres:
        simulator.advance(5e-6, laser_power_w=15.0, beam_center_m=point)
    balance = simulator.footprint.beam_balance(centres)
    taken = balance.transmitted - (1.0 - PA12.absorptance) * balance.missed
    assert float(simulator.ledger.substrate_j[0]) == pytest.approx(15.0 * 5e-6 * taken.sum(), rel=1e-12)
    assert np.ptp(balance.transmitted) > 0.01  # the share does vary along the path


def test_a_reset_opens_the_beam_s_account_afresh(simulator):
    simulator.advance(1e-4, laser_power_w=15.0)
    simulator.reset_temperatures()
    assert np.all(simulator.ledger.beam_remainder_j == 0.0)


def run_to_end(step, action):
    done = False
    while not done:
        _, _, terminated, truncated, info = step(np.array([action], np.float32))
        done = terminated or truncated
    return info


def test_over_a_layer_scan_episode_the_bed_absorbs_its_share_and_the_books_close():
    env = gym.make("sls_env/LayerScan-v0")
    env.reset(seed=0)
    info = run_to_end(env.step, 0.2)
    physics = env.unwrapped.physics
    delivered = info["energy_delivered_j"]
    assert ABSORBED_SHARE_RANGE[0] <= info["energy_absorbed_j"] / delivered <= ABSORBED_SHARE_RANGE[1]
    remainder = physics.beam_remainder_j
    assert info["energy_absorbed_substrate_j"] == float(remainder["substrate"][0])
    assert info["energy_absorbed_j"] == pytest.approx(
        float(physics.heat_booked_j["laser"][0]) + info["energy_absorbed_substrate_j"], rel=1e-12)
    assert info["energy_absorbed_j"] + float(remainder["reflected"][0]) == pytest.approx(delivered, rel=CLOSURE)
    assert 0.05 < info["energy_absorbed_substrate_j"] / delivered < 0.2


def test_a_still_beam_on_the_physical_bed_absorbs_its_share_and_the_books_close():
    batch = EpisodeBatch.for_task(physical_spot_task(), 2, max_power_w=15.0, control_dt=1e-4, episode_time=1e-3,
                                  preheat_c=172.0)
    assert isinstance(batch.simulator.footprint, DepthFootprint)
    batch.reset(np.ones(2, dtype=bool), [np.random.default_rng(seed) for seed in (0, 1)])
    for _ in range(10):
        batch.step(np.array([15.0, 7.5]))
    summary = batch.episode_summary()
    delivered = summary["energy_delivered_j"]
    np.testing.assert_allclose(delivered, [15.0e-3, 7.5e-3], rtol=1e-12)
    share = summary["energy_absorbed_j"] / delivered
    assert np.all((share >= ABSORBED_SHARE_RANGE[0]) & (share <= ABSORBED_SHARE_RANGE[1]))
    np.testing.assert_allclose(share[0], share[1], rtol=1e-12)  # the same shares at either power
    reflected_j = batch.simulator.ledger.reflected_j
    np.testing.assert_allclose(summary["energy_absorbed_j"] + reflected_j, delivered, rtol=CLOSURE)


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
def test_the_paper_bed_books_no_substrate_share(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    info = run_to_end(env.step, 0.6)
    physics = env.unwrapped.physics
    assert info["energy_absorbed_substrate_j"] == 0.0
    assert info["energy_absorbed_j"] == float(physics.heat_booked_j["laser"][0])
    assert all(np.all(heat == 0.0) for heat in physics.beam_remainder_j.values())


def expected_beam_books_j(physics, steps):
    """(particles, substrate) J of member 0's episode at full power, summed from the
    public views alone: each lit substep's absorbed shares (the uneven bed's field
    included) and the footprint's substrate share at its centre, times P·gain·scale·Δt."""
    params = physics.params
    power = physics.max_power_w * float(params["power_gain"][0]) * float(params["absorption_scale"][0])
    held_s = physics.control_dt / physics.substeps
    on, centers = physics.laser_on(0), physics.beam_centers_m(0)
    particles = substrate = 0.0
    for step in range(steps):
        lit = np.flatnonzero(on[step])
        if not len(lit):
            continue
        remainder = physics.footprint.deposit_shares(centers[step, lit])[3]
        substrate += power * held_s * float(remainder[1].sum())
        for substep in lit:
            particles += power * held_s * float(physics.absorbed_shares(0, step, substep)[1].sum())
    return particles, substrate


@pytest.mark.parametrize("split", ["train", "test"])
def test_on_hard_layer_scans_the_books_follow_the_shares_and_the_bed_takes_less_than_it_is_given(split):
    # the hard presets scale the absorptance and lay an uneven field over the bed: the
    # particles' and the substrate's books must be what the shares say, and what they leave
    # is reflected, never less than nothing
    env = gym.make("sls_env/LayerScan-v0", difficulty="hard", split=split)
    for seed in (0, 22, 25):
        env.reset(seed=seed)
        info = run_to_end(env.step, 1.0)
        physics = env.unwrapped.physics
        particles, substrate = expected_beam_books_j(physics, int(physics.episode_steps[0]))
        assert float(physics.heat_booked_j["laser"][0]) == pytest.approx(particles, rel=1e-9)
        assert info["energy_absorbed_substrate_j"] == pytest.approx(substrate, rel=1e-9)
        delivered = info["energy_delivered_j"]
        reflected = float(physics.beam_remainder_j["reflected"][0])
        assert info["energy_absorbed_j"] + reflected == pytest.approx(delivered, rel=CLOSURE)
        assert reflected >= 0.0 and info["energy_absorbed_j"] <= delivered


def test_at_the_largest_scale_on_the_most_uneven_bed_no_particle_takes_more_than_arrives():
    # the worst case the presets allow and beyond: the cap on the field keeps every
    # particle's absorptance A·scale·field at most 1
    env = gym.make("sls_env/LayerScan-v0", randomize={"absorption_scale": (1.0 / 0.95, 1.0 / 0.95),
                                                       "absorption_patchiness": (1.5, 1.5)})
    for seed in range(4):
        env.reset(seed=seed)
        info = run_to_end(env.step, 1.0)
        reflected = float(env.unwrapped.physics.beam_remainder_j["reflected"][0])
        assert reflected >= -1e-12 * info["energy_delivered_j"]
        assert info["energy_absorbed_j"] <= info["energy_delivered_j"] * (1.0 + 1e-12)
    field = env.unwrapped.physics.absorption_field[0]
    assert field.max() == pytest.approx(1.0, rel=1e-12)  # the cap / scale of this bed is 1 exactly


def test_an_absorption_scale_beyond_one_over_the_absorptance_is_refused():
    from helpers import assert_message_names

    with pytest.raises(ValueError) as error:
        gym.make("sls_env/LayerScan-v0", randomize={"absorption_scale": (1.0, 1.2)})
    assert_message_names(error, "absorption_scale", "1.2", "at most 1.053")
    env = gym.make("sls_env/LayerScan-v0", difficulty="hard", split="test")
    assert env.unwrapped.physics.parameter_ranges["absorption_scale"] == (0.5, pytest.approx(1.0 / 0.95))
