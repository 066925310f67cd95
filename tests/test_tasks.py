"""The v1 tasks: damage as a cost counted where it happens, a return that does not grow
with the control rate, seeded randomisation by difficulty and split, the sensor's delay
and noise, and the fixed task that reproduces v0's physics."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401
from sls_env.tasks import randomization
from sls_env.tasks.observation import NOISY_COLUMNS, PATCH_SAMPLES, SENSED_COLUMNS, THETA_SCALE_K
from sls_env.tasks.scan_track import ScanTrackTask
from sls_env.tasks.static_spot import StaticSpotTask

IDS = ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]
TASKS = {"sls_env/StaticSpot-v1": StaticSpotTask, "sls_env/ScanTrack-v1": ScanTrackTask}


def run(env, actions_by_time, seed=0, record=None):
    """One episode with the power schedule ``actions_by_time(t_s)``; returns the last
    info, the summed reward and cost, and (if ``record``) each step's temperatures."""
    env.reset(seed=seed)
    total_reward = total_cost = 0.0
    dt = env.unwrapped.control_dt
    step = 0
    while True:
        action = np.array([actions_by_time(step * dt)], dtype=np.float32)
        _, reward, terminated, truncated, info = env.step(action)
        step += 1
        total_reward += reward
        total_cost += info["cost"]
        if record is not None:
            record.append(env.unwrapped.physics.temperature_c[0])
        if terminated or truncated:
            return info, total_reward, total_cost


@pytest.mark.parametrize("env_id", IDS)
def test_the_summed_cost_is_the_degraded_per_target_and_counts_every_particle_above_300_c(env_id):
    env = gym.make(env_id)
    info, _, cost = run(env, lambda t: -0.2)
    physics = env.unwrapped.physics
    targets = physics.targets[0].sum()
    degraded = (physics.peak_temperature_c[0] > 300.0).sum()
    assert degraded > 0
    assert cost == pytest.approx(info["degraded_per_target"], abs=1e-12)
    assert info["degraded_per_target"] * targets == pytest.approx(degraded)
    assert physics.degraded[0].sum() == degraded


def test_the_damage_key_counts_degraded_particles_per_target_and_the_old_name_holds_the_same():
    """At full power the static spot burns more of the bed than it has targets, so the
    count per target exceeds 1: it is no fraction, as its new name says."""
    env = gym.make("sls_env/StaticSpot-v1")
    info, _, cost = run(env, lambda t: 1.0)
    physics = env.unwrapped.physics
    targets, degraded = physics.targets[0].sum(), (physics.peak_temperature_c[0] > 300.0).sum()
    assert degraded > targets
    assert info["degraded_per_target"] == degraded / targets and info["degraded_per_target"] > 1.0
    assert info["degraded_fraction"] == info["degraded_per_target"]  # deprecated, kept for one version
    assert cost == pytest.approx(info["degraded_per_target"], abs=1e-12)
    vector = gym.make_vec("sls_env/StaticSpot-v1", num_envs=2, vectorization_mode="vector_entry_point")
    vector.reset(seed=[0, 1])
    while True:
        *_, terminated, truncated, vector_info = vector.step(np.ones((2, 1), np.float32))
        if (terminated | truncated).all():
            break
    final = vector_info["final_info"]
    assert np.array_equal(final["degraded_fraction"], final["degraded_per_target"])
    assert final["degraded_per_target"][0] == info["degraded_per_target"]


def test_damage_done_between_control_step_ends_is_counted():
    """On the scan the beam heats a particle past 300 °C and moves on; it has cooled
    below 300 °C by the end of the control step. Peaks are tracked at every substep."""
    env = gym.make("sls_env/ScanTrack-v1", control_dt=2e-3)
    temperatures = []
    info, _, cost = run(env, lambda t: -0.25, record=temperatures)
    physics = env.unwrapped.physics
    seen_at_step_ends = np.max(temperatures, axis=0) > 300.0
    peaked = physics.peak_temperature_c[0] > 300.0
    hidden = peaked & ~seen_at_step_ends
    assert hidden.sum() >= 5  # overshoots no observation shows
    assert cost * physics.targets[0].sum() == pytest.approx(peaked.sum())


def test_the_return_does_not_grow_with_the_control_rate():
    """The same behaviour (a constant power) at 0.5 ms and 1 ms control steps scores the
    same: events are paid once and the energy term is a mean."""
    returns = {}
    for dt in (0.5e-3, 1e-3):
        env = gym.make("sls_env/StaticSpot-v1", control_dt=dt)
        info, total, _ = run(env, lambda t: -0.75)
        returns[dt] = total
        assert info["sintered_without_degradation"] > 0.9
    assert returns[0.5e-3] == pytest.approx(returns[1e-3], abs=0.02)


def test_degraded_per_target_agrees_across_control_rates_for_one_power_schedule():
    """ScanTrack: the same power schedule in time at 0.25 ms and 1 ms steps degrades the
    same particles to within 2 % of the targets."""
    schedule = lambda t: -0.1 + 0.4 * np.sin(2 * np.pi * np.floor(t / 1e-3) * 1e-3 / 0.03)  # noqa: E731
    per_target = {}
    for dt in (0.25e-3, 1e-3):
        info, _, _ = run(gym.make("sls_env/ScanTrack-v1", control_dt=dt), schedule)
        per_target[dt] = info["degraded_per_target"]
    assert per_target[1e-3] > 0.05
    assert per_target[0.25e-3] == pytest.approx(per_target[1e-3], abs=0.02)


@pytest.mark.parametrize("env_id", IDS)
def test_easy_reproduces_v0s_temperatures(env_id):
    """The first versions' numbers for the same seed and schedule (recorded from v0:
    mean and hottest bed temperature, °C, after 40 and 97 steps)."""
    steps, mean_c, hottest_c = {
        "sls_env/StaticSpot-v1": (40, 183.61336412592655, 413.4492043606765),
        "sls_env/ScanTrack-v1": (97, 196.44547009129997, 365.94558589046096),
    }[env_id]
    power = -0.45 if "Static" in env_id else -0.15
    env = gym.make(env_id)
    _, info = env.reset(seed=7)
    ranges = env.unwrapped.physics.parameter_ranges
    assert info["params"] == randomization.draw(ranges, None, TASKS[env_id].parameter_names)
    for k in range(steps):
        env.step(np.array([power + 0.3 * np.sin(0.3 * k)], np.float32))
    temperature = env.unwrapped.physics.temperature_c
    assert temperature.mean() == pytest.approx(mean_c, abs=1e-9)
    assert temperature.max() == pytest.approx(hottest_c, abs=1e-9)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("difficulty", ["medium", "hard"])
def test_draws_are_seeded_and_lie_in_their_split_s_ranges(env_id, difficulty):
    task = TASKS[env_id]()
    for split in ("train", "test"):
        ranges = task.ranges(difficulty, split)
        draws = [task.draw_parameters(ranges, np.random.default_rng(seed)) for seed in range(200)]
        again = [task.draw_parameters(ranges, np.random.default_rng(seed)) for seed in range(3)]
        assert again == draws[:3]
        for name, (low, high) in ranges.items():
            values = np.array([draw[name] for draw in draws])
            assert np.all((values >= low) & (values <= high)), name
            if low < high:
                assert len(np.unique(values)) > 1, name
    train, test = task.ranges(difficulty, "train"), task.ranges(difficulty, "test")
    for name in train:
        assert test[name][0] <= train[name][0] and test[name][1] >= train[name][1], name
    wider = [name for name in randomization.NOMINAL if test[name] != train[name] and name != "sensor_delay_steps"]
    assert len(wider) >= 4


@pytest.mark.parametrize("env_id", IDS)
def test_the_env_reports_what_each_episode_drew(env_id):
    env = gym.make(env_id, difficulty="hard", split="test")
    _, first = env.reset(seed=3)
    _, again = env.reset(seed=3)
    _, other = env.reset(seed=4)
    assert first["params"] == again["params"] != other["params"]
    ranges = env.unwrapped.physics.parameter_ranges
    assert all(ranges[name][0] <= value <= ranges[name][1] for name, value in first["params"].items())
    vector = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", difficulty="hard", split="test")
    _, info = vector.reset(seed=[3, 4])
    assert {name: values[0] for name, values in info["params"].items()} == pytest.approx(first["params"])


def test_the_sensor_delays_the_camera_and_adds_noise_of_the_drawn_size():
    exact = gym.make("sls_env/StaticSpot-v1")
    delayed = gym.make("sls_env/StaticSpot-v1", randomize={"sensor_delay_steps": 2})
    noisy = gym.make("sls_env/StaticSpot-v1", randomize={"sensor_noise_k": 3.0})
    observations = {name: [env.reset(seed=1)[0]]
                    for name, env in (("exact", exact), ("delayed", delayed), ("noisy", noisy))}
    for _ in range(30):
        for name, env in (("exact", exact), ("delayed", delayed), ("noisy", noisy)):
            observations[name].append(env.step(np.array([-0.6], np.float32))[0])
    exact_obs, delayed_obs, noisy_obs = (np.array(observations[name]) for name in ("exact", "delayed", "noisy"))
    np.testing.assert_array_equal(delayed_obs[2:, SENSED_COLUMNS], exact_obs[:-2, SENSED_COLUMNS])
    np.testing.assert_array_equal(delayed_obs[:2, SENSED_COLUMNS], exact_obs[[0, 0]][:, SENSED_COLUMNS])
    own = np.setdiff1d(np.arange(exact_obs.shape[1]), SENSED_COLUMNS)
    np.testing.assert_array_equal(delayed_obs[:, own], exact_obs[:, own])  # power, time: no delay
    residual = (noisy_obs - exact_obs)[:, NOISY_COLUMNS[:PATCH_SAMPLES]]
    assert residual.std() * THETA_SCALE_K == pytest.approx(3.0, rel=0.1)


@pytest.mark.parametrize(
    "randomize, message",
    [({"absorbtion_scale": (1, 2)}, "unknown parameter 'absorbtion_scale'"),
     ({"power_gain": (1.2, 1.1)}, r"randomize\['power_gain'\] must satisfy"),
     ({"sensor_delay_steps": (0, 5)}, r"randomize\['sensor_delay_steps'\] must satisfy"),
     ({"sensor_delay_steps": (0, 1.5)}, "whole numbers"),
     ({"conductivity_scale": "lots"}, r"randomize\['conductivity_scale'\] must be a number or a \(low, high\) pair"),
     ("hard", "randomize must be a mapping")],
)
def test_a_bad_randomize_mapping_names_the_parameter(randomize, message):
    with pytest.raises(ValueError, match=message):
        gym.make("sls_env/StaticSpot-v1", randomize=randomize)


@pytest.mark.parametrize("keyword, value", [("difficulty", "extreme"), ("split", "validation")])
def test_an_unknown_preset_is_refused(keyword, value):
    with pytest.raises(ValueError, match=f"{keyword} must be one of"):
        gym.make("sls_env/ScanTrack-v1", **{keyword: value})


def test_a_scan_ends_terminally_after_its_path_and_a_step_limit_truncates_it():
    env = gym.make("sls_env/ScanTrack-v1", difficulty="hard")
    env.reset(seed=5)
    steps = env.unwrapped.physics.episode_steps[0]
    for _step in range(steps):
        _, _, terminated, truncated, _ = env.step(np.array([-1.0], np.float32))
    assert terminated and not truncated
    limited = gym.make("sls_env/ScanTrack-v1", episode_time=10e-3)
    limited.reset(seed=0)
    for _ in range(10):
        _, _, terminated, truncated, info = limited.step(np.array([-1.0], np.float32))
    assert truncated and not terminated and "degraded_per_target" in info


def test_hard_scan_paths_vary_and_fit_the_bed():
    task = ScanTrackTask()
    ranges = task.ranges("hard", "test")
    lines, rasters = set(), set()
    for seed in range(40):
        params = task.draw_parameters(ranges, np.random.default_rng(seed))
        lower, upper = task.layout(params).extent_m(task.beam_radius_m)
        assert np.all(lower > 0) and upper[0] < 3e-3 and upper[1] < 1e-3
        lines.add(params["line_count"])
        rasters.add(params["raster"])
    assert lines == {2, 3, 4} and rasters == {0, 1}


def test_an_uneven_bed_has_mean_one_and_the_drawn_spread_and_scales_each_particle_s_uptake():
    from sls_env.dem.laser import LaserDeposit
    from sls_env.dem.paper import paper_scene
    from sls_env.dem.simulator import Simulator
    from sls_env.tasks.patches import absorption_field

    xy = paper_scene().particles.positions_m[:, :2]
    fields = np.array([absorption_field(xy, 0.5, np.random.default_rng(seed), np.empty(len(xy))) for seed in range(60)])
    assert np.log(fields).std() == pytest.approx(0.5, rel=0.1)
    assert fields.mean() == pytest.approx(1.0, abs=0.05)
    assert np.all(absorption_field(xy, 0.0, None, np.empty(len(xy))) == 1.0)  # nothing drawn for an even bed

    # the envs fold the field into each member's absorbed shares (their beam schedule)
    even = Simulator(paper_scene(), integrator="rkl2", batch_size=2)
    uneven = Simulator(paper_scene(), integrator="rkl2", batch_size=2)
    center = np.asarray(paper_scene().laser.center_m)
    particle, member, share = even.footprint.absorbed_share(np.stack([center, center]))
    field = np.where(member == 1, fields[0][particle], 1.0)
    for simulator, shares in ((even, share), (uneven, share * field)):
        for _ in range(2):
            simulator.advance_deposit(1e-3, LaserDeposit(particle, member, shares, np.full(2, 1.7)))
    temperature_even, temperature_uneven = even.temperature_k, uneven.temperature_k
    np.testing.assert_array_equal(temperature_uneven[0], temperature_even[0])  # a field of ones changes nothing
    assert not np.allclose(temperature_uneven[1], temperature_even[1])
    moved = sum(np.abs(heat) for heat in uneven.ledger.entries_j.values())
    assert np.all(np.abs(uneven.energy_balance_error_j()) <= 1e-9 * moved)
