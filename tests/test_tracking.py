"""The compiled episode bookkeeping equals the numpy expressions it replaces."""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401
from sls_env.dem.units import ZERO_CELSIUS_K
from sls_env.envs.tracking import (
    COUNTER_NAMES,
    SETTING_NAMES,
    STAT_NAMES,
    EpisodeBook,
    count_events,
    pack_settings,
    summarise,
    track,
)
from sls_env.tasks.observation import (
    PATCH_SAMPLES,
    THETA_CENTER_C,
    THETA_HIGH,
    THETA_LOW,
    THETA_SCALE_K,
    patch_layout,
)
from sls_env.tasks.reward import REWARD_TERMS, SINTERING_WINDOW_C, RewardWeights
from sls_env.tasks.static_spot import StaticSpotTask

LOW_C, HIGH_C = SINTERING_WINDOW_C


def theta(temperature_c):
    """The observed temperature as sls_env.tasks.observation documents it, written out here
    so that the compiled observation is checked against the formula, not against itself."""
    return np.clip((np.asarray(temperature_c) - THETA_CENTER_C) / THETA_SCALE_K, THETA_LOW, THETA_HIGH)


def random_state(members, seed, rows=300, patch=PATCH_SAMPLES):
    rng = np.random.default_rng(seed)
    temperature_k = ZERO_CELSIUS_K + rng.uniform(100.0, 450.0, (rows, members))
    active = rng.random((rows, members)) < 0.1
    targets = active | (rng.random((rows, members)) < 0.05)
    reached = rng.random((rows, members)) < 0.5
    exceeded = reached & (rng.random((rows, members)) < 0.3)
    if members > 1:
        active[:, -1] = targets[:, -1] = False  # a member with no targets at all
    patch_index = rng.integers(0, rows, (members, patch))
    return temperature_k, np.stack([active, targets, reached, exceeded]), patch_index, rng


@pytest.mark.parametrize("members", [1, 4])
def test_track_marks_peaks_and_first_crossings_and_count_events_totals_them(members):
    temperature_k, masks, _, rng = random_state(members, 0)
    _, targets, reached, exceeded = (mask.copy() for mask in masks)
    peak_k = temperature_k - rng.uniform(-20.0, 20.0, temperature_k.shape)
    expected_peak = np.maximum(peak_k, temperature_k)
    celsius = temperature_k - ZERO_CELSIUS_K
    now_reached = reached | (celsius >= LOW_C)
    now_exceeded = exceeded | (celsius > HIGH_C)
    hottest = np.zeros(members)
    assert track(temperature_k, masks, peak_k, LOW_C, HIGH_C, hottest)
    np.testing.assert_array_equal(masks[2], now_reached)
    np.testing.assert_array_equal(masks[3], now_exceeded)
    np.testing.assert_array_equal(peak_k, expected_peak)
    np.testing.assert_allclose(hottest, celsius.max(axis=0), rtol=1e-15)
    counters = np.zeros((len(COUNTER_NAMES), members), np.int64)
    watched = np.flatnonzero((masks[0] | masks[1]).any(axis=1))
    count_events(masks, watched, counters)
    np.testing.assert_array_equal(counters, np.stack([
        (now_reached & targets).sum(axis=0), now_exceeded.sum(axis=0), (now_exceeded & targets).sum(axis=0)]))


@pytest.mark.parametrize("members", [1, 4])
def test_summarise_equals_the_numpy_expressions(members):
    temperature_k, masks, patch_index, rng = random_state(members, 1)
    active, targets, _, _ = masks
    weights = RewardWeights(sintered=1.0, degraded=2.0, energy=0.05, severity=0.7)
    severity_scale_k_s = 0.04
    max_power_w, preheat_c = 2.0, 170.0
    episode_steps = rng.integers(20, 60, members)
    step_count = rng.integers(0, 20, members)
    power_w = rng.uniform(0, max_power_w, members)
    target_count = targets.sum(axis=0)
    counters = np.stack([rng.integers(0, 40, members), rng.integers(0, 30, members), rng.integers(0, 10, members)])
    credited = np.stack([counters[0] - rng.integers(0, 5, members), counters[1] - rng.integers(0, 5, members)])
    credited_before = credited.copy()
    samples = patch_index.shape[1]
    observation = np.zeros((members, samples + 6), dtype=np.float32)
    stats = np.zeros((members, len(STAT_NAMES)))
    terms = np.zeros((members, len(REWARD_TERMS)))
    reward, cost = np.zeros(members), np.zeros(members)
    hottest = rng.uniform(200, 400, members)
    step_severity = rng.uniform(0.0, 0.1, members)
    values = dict(window_low_c=LOW_C, window_high_c=HIGH_C, preheat_c=preheat_c, max_power_w=max_power_w,
                  theta_center_c=THETA_CENTER_C, theta_scale_k=THETA_SCALE_K, theta_low=THETA_LOW,
                  theta_high=THETA_HIGH, sintered_weight=weights.sintered, degraded_weight=weights.degraded,
                  energy_weight=weights.energy, severity_weight=weights.severity,
                  severity_scale_k_s=severity_scale_k_s, settle_sintering=0.0)
    watched = np.flatnonzero((active | targets).any(axis=1))
    book = EpisodeBook(masks=masks, settings=pack_settings(**values), counters=counters, credited=credited,
                       target_count=target_count, episode_steps=episode_steps, step_count=step_count, hottest=hottest,
                       step_severity=step_severity, observation=observation, stats=stats, terms=terms, reward=reward,
                       cost=cost, columns=patch_layout(StaticSpotTask()).columns)
    summarise(temperature_k, book, watched, patch_index, power_w)

    celsius = (temperature_k - ZERO_CELSIUS_K).T  # (B, N), the layout the numpy form reads
    active_t, targets_t = active.T, targets.T
    count = np.maximum(target_count, 1)
    window = (active_t & (celsius >= LOW_C) & (celsius <= HIGH_C)).sum(axis=1) / np.maximum(active_t.sum(axis=1), 1)
    max_target = np.where(targets_t, celsius, -np.inf).max(axis=1)
    max_target = np.where(np.isfinite(max_target), max_target, preheat_c)
    np.testing.assert_allclose(stats[:, 0], window, rtol=1e-15)
    np.testing.assert_allclose(stats[:, 1], max_target, rtol=1e-15)
    np.testing.assert_array_equal(stats[:, 2], hottest)
    np.testing.assert_allclose(stats[:, 3],
                               np.take_along_axis(celsius, patch_index[:, samples // 2:samples // 2 + 1], axis=1)[:, 0])
    sintered_now = counters[0] - credited_before[0]
    degraded_now = counters[1] - credited_before[1]
    expected_terms = np.stack([weights.sintered * sintered_now / count, -weights.degraded * degraded_now / count,
                               -weights.energy * power_w / max_power_w / episode_steps,
                               -weights.severity * step_severity / severity_scale_k_s / count], axis=1)
    np.testing.assert_allclose(terms, expected_terms, rtol=1e-15, atol=1e-17)
    np.testing.assert_allclose(reward, expected_terms.sum(axis=1), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(cost, degraded_now / count, rtol=1e-15)
    np.testing.assert_array_equal(credited, counters[:2])
    patch = theta(np.take_along_axis(celsius, patch_index, axis=1))
    unsintered = np.where(target_count > 0, (count - counters[0]) / count, 0.0)
    scalars = np.stack([power_w / max_power_w, 1.0 - step_count / episode_steps, window, unsintered,
                        np.minimum(counters[1] / count, 1.0), theta(max_target)], axis=1)
    np.testing.assert_allclose(observation, np.concatenate([patch, scalars], axis=1).astype(np.float32), rtol=1e-6)
    if members > 1:
        assert stats[-1, 1] == preheat_c and stats[-1, 0] == 0.0


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"])
def test_a_non_finite_temperature_raises_instead_of_reaching_an_observation(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    simulator = env.unwrapped._batch.simulator  # what a physics bug would leave behind
    simulator._temperature_k[7, 0] = np.nan
    with pytest.raises(FloatingPointError, match="non-finite"):
        env.step(np.zeros(1, np.float32))
    simulator._temperature_k[7, 0] = np.inf
    with pytest.raises(FloatingPointError, match="non-finite"):
        simulator.advance(1e-3)


@pytest.mark.parametrize("env_id, num_envs", [("sls_env/StaticSpot-v1", 3), ("sls_env/ScanTrack-v1", 2)])
def test_every_particle_under_a_lit_beam_is_counted_among_the_targets(env_id, num_envs):
    """The compiled passes look only at the rows of the members' targets: those must hold
    every particle under a lit beam, and the window share counts all of them."""
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", difficulty="hard",
                       randomize={"conductivity_scale": 1.0})
    env.reset(seed=0)
    physics = env.unwrapped.physics
    actions = np.full((num_envs, 1), 0.2, np.float32)
    for _ in range(120):  # past an episode's end, so through the autoreset too
        _, _, terminated, truncated, info = env.step(actions)
        under_beam, celsius = physics.under_beam, physics.temperature_c
        assert not (under_beam.any(axis=0) & ~physics.targets.any(axis=0)).any()
        in_window = under_beam & (celsius >= LOW_C) & (celsius <= HIGH_C)
        share = in_window.sum(axis=1) / np.maximum(under_beam.sum(axis=1), 1)
        # an ended member's info is its last step's, its physics the next episode's
        going_on = ~(terminated | truncated)
        np.testing.assert_array_equal(info["window_fraction"][going_on], share[going_on])


def test_settings_are_packed_by_name_and_every_name_is_needed():
    values = {name: float(index) for index, name in enumerate(SETTING_NAMES)}
    np.testing.assert_array_equal(pack_settings(**values), np.arange(len(SETTING_NAMES), dtype=float))
    with pytest.raises(TypeError, match="missing \\['energy_weight'\\]"):
        pack_settings(**{name: value for name, value in values.items() if name != "energy_weight"})
    with pytest.raises(TypeError, match="unknown \\['power_w'\\]"):
        pack_settings(**values, power_w=1.0)


def dose_state(members, seed, rows=300):
    """Temperatures of which some lie above the decomposition gate at either end of the
    substep, and rates of the last substep's end computed for some particles only."""
    from sls_env.dem.decomposition import PA12_KINETICS

    rng = np.random.default_rng(seed)
    gate_k = PA12_KINETICS.gate_k(0.05)
    previous_k = gate_k + rng.uniform(-150.0, 40.0, (rows, members))
    temperature_k = previous_k + rng.uniform(-30.0, 30.0, (rows, members))
    temperature_k[:rows // 2] -= 200.0  # whole rows cold at both ends, as most of a bed is
    previous_k[:rows // 2] -= 200.0
    previous_rate = np.where(previous_k > gate_k, PA12_KINETICS.rate_per_s(previous_k), -1.0)
    previous_rate[rng.random((rows, members)) < 0.2] = -1.0  # not yet computed (after a reset)
    previous_rate[(previous_k < gate_k) & (rng.random((rows, members)) < 0.3)] = 0.5  # left from a hot substep
    dose = rng.uniform(0.0, 1e-3, (rows, members))
    return temperature_k, previous_k, previous_rate, dose, gate_k, rng


@pytest.mark.parametrize("members", [1, 5, 8])
@pytest.mark.parametrize("edge_above_gate_k", [10.0, -60.0])
def test_track_dose_equals_track_then_accumulate_dose_to_the_bit(members, edge_above_gate_k):
    """... and adds each particle's clipped excess above the window's upper edge, whether
    that edge lies above the dose's gate or below it (one member, a batch, and the eight
    members that have a pass of their own)."""
    from sls_env.dem.decomposition import PA12_KINETICS, accumulate_dose
    from sls_env.envs.tracking import (
        CONSTANT_NAMES,
        HOTTEST_ROW,
        OPEN_SEVERITY_ROW,
        PARTICLE_NAMES,
        REPORT_NAMES,
        dose_tracker,
    )

    track_dose = dose_tracker(members)
    temperature_k, previous_k, previous_rate, dose, gate_k, rng = dose_state(members, 2)
    _, masks, _, _ = random_state(members, 3, rows=len(temperature_k))
    peak_k = temperature_k + rng.uniform(-20.0, 20.0, temperature_k.shape)
    step_s = 2e-5
    high_c = gate_k - ZERO_CELSIUS_K + edge_above_gate_k
    values = dict(window_low_c=LOW_C, window_high_c=high_c, gate_k=gate_k, log_prefactor=PA12_KINETICS.log_prefactor,
                  activation_k=PA12_KINETICS.activation_k, substep_s=step_s, control_dt=1e-3, path_start=55.0,
                  substeps_per_beam=1.0)
    constants = np.array([values.get(name, -1.0) for name in CONSTANT_NAMES])  # the layout's columns: unread
    severity = rng.uniform(0.0, 1e-3, temperature_k.shape)
    high_k = high_c + ZERO_CELSIUS_K
    assert ((previous_k > high_k) | (temperature_k > high_k)).any()
    # the clipped excess of T linear over the substep, written out: the trapezoid of the
    # two ends' excesses where both are above, the triangle above the edge where one is
    first, second = previous_k - high_k, temperature_k - high_k
    above, below = np.maximum(first, second), np.minimum(first, second)
    crossing = step_s * 0.5 * above**2 / np.where(above > below, above - below, 1.0)
    added = np.where(below >= 0.0, step_s * 0.5 * (first + second), np.where(above > 0.0, crossing, 0.0))
    expected_severity = severity + added
    particles = np.stack([peak_k, dose, previous_k, previous_rate, severity])
    assert len(particles) == len(PARTICLE_NAMES)
    fused_masks = masks.copy()
    report = np.zeros((len(REPORT_NAMES), members))
    fused_hottest = report[HOTTEST_ROW]
    assert track_dose(temperature_k, fused_masks, particles, report, constants)
    np.testing.assert_allclose(particles[-1], expected_severity, rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(report[OPEN_SEVERITY_ROW], added.sum(axis=0), rtol=1e-12)

    hottest = np.zeros(members)
    assert track(temperature_k, masks, peak_k, LOW_C, high_c, hottest)
    hot = accumulate_dose(temperature_k, previous_k, previous_rate, dose, gate_k, PA12_KINETICS.log_prefactor,
                          PA12_KINETICS.activation_k, step_s)
    assert hot
    np.testing.assert_array_equal(fused_masks, masks)
    np.testing.assert_array_equal(fused_hottest, hottest)
    for fused, expected in zip(particles[:-1], [peak_k, dose, previous_k, previous_rate], strict=True):
        np.testing.assert_array_equal(fused, expected)
    temperature_k[1, 0] = np.nan
    assert not track_dose(temperature_k, fused_masks, particles, report, constants)


def test_reset_books_opens_the_masked_members_books_and_leaves_the_others():
    from sls_env.envs.tracking import ENERGY_ROW, FIRST_COUNTER, REPORT_NAMES, STATE_NAMES, TERMINAL_END, reset_books

    members, rows = 4, 50
    rng = np.random.default_rng(4)
    masks = rng.random((4, rows, members)) < 0.5
    particles = rng.uniform(300.0, 600.0, (5, rows, members))
    state = rng.integers(1, 9, (len(STATE_NAMES) + 1, members))
    report = rng.uniform(0.0, 1.0, (len(REPORT_NAMES) + 2, members))
    power_w = rng.uniform(0.0, 2.0, members)
    start_k = rng.uniform(440.0, 450.0, (members, rows))
    chosen = np.array([True, False, True, False])
    before = [array.copy() for array in (masks, particles, state, report, power_w)]
    reset_books(chosen, start_k, masks, particles, state, power_w, report)
    kept = ~chosen
    for after, was in zip((masks, particles, state, report, power_w), before, strict=True):
        np.testing.assert_array_equal(after[..., kept], was[..., kept])
    assert not masks[..., chosen].any()
    np.testing.assert_array_equal(particles[0][:, chosen], start_k[chosen].T)
    np.testing.assert_array_equal(particles[1][:, chosen], 0.0)
    np.testing.assert_array_equal(particles[2][:, chosen], start_k[chosen].T)
    np.testing.assert_array_equal(particles[3][:, chosen], -1.0)
    np.testing.assert_array_equal(particles[4][:, chosen], 0.0)
    np.testing.assert_array_equal(state[0, chosen], 0)
    np.testing.assert_array_equal(state[FIRST_COUNTER:TERMINAL_END][:, chosen], 0)
    # the episode's length, its targets, its end and its beam columns are the reset's to set
    np.testing.assert_array_equal(state[[1, 2, TERMINAL_END, TERMINAL_END + 1]][:, chosen],
                                  before[2][[1, 2, TERMINAL_END, TERMINAL_END + 1]][:, chosen])
    np.testing.assert_array_equal(power_w[chosen], 0.0)
    np.testing.assert_array_equal(report[ENERGY_ROW:ENERGY_ROW + 5, chosen], 0.0)


def test_plan_lit_reads_each_members_step_of_the_schedule():
    from sls_env.envs.tracking import CONSTANT_NAMES, FIRST_COLUMN, FIRST_LIT_ROW, STATE_NAMES, plan_lit

    members, steps, beams, per_beam = 3, 5, 2, 3
    rng = np.random.default_rng(5)
    lit_share = rng.uniform(0.0, 1.0, (members, steps, beams))
    state = np.zeros((len(STATE_NAMES) + beams, members), dtype=np.int64)
    state[0] = [0, 3, 9]  # the last is past its plan's end: held at the last step
    report = np.zeros((FIRST_LIT_ROW + beams + 1, members))
    constants = np.zeros(len(CONSTANT_NAMES))
    constants[CONSTANT_NAMES.index("substeps_per_beam")] = per_beam
    plan_lit(state, report, lit_share, constants)
    step = np.minimum(state[0], steps - 1)
    on = lit_share[np.arange(members), step]  # (B, beams)
    np.testing.assert_array_equal(report[FIRST_LIT_ROW:FIRST_LIT_ROW + beams], on.T)
    np.testing.assert_array_equal(state[FIRST_COLUMN:], (step[:, None] * beams + np.arange(beams)).T)
    total = np.zeros(members)
    for beam in range(beams):
        for _ in range(per_beam):
            total += on[:, beam]
    np.testing.assert_array_equal(report[FIRST_LIT_ROW + beams], total)
