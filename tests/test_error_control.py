"""Each fidelity preset holds its own error: a step is cut when its temperature change or
radiation's curvature asks for it, and its stages are counted at the bound of its
predicted end (``RKL2``, ``Exponential`` and :mod:`sls_env.dem.kernels`).

The hard-case grid runs both tasks at max power 1 W to 10 kW (the envs' cap on
``max_power_w``) and control steps of 10 µs to 50 ms, a few steps at full power and then
one off, under every preset and ``fidelity="legacy-euler"``: temperatures stay finite, observations
stay inside the space, and
each preset stays within its documented bound of the reference preset, scaled by the
temperature rise: bound × max(1, ΔT / 100 K), ΔT the reference's largest rise above the
start over the particles and the control steps (docs/accuracy.md). The reference is
costly where the bed heats by thousands of kelvin in microseconds (it cuts its 0.1 ms
steps to microseconds there), so the default suite compares against it on the cells of
``REFERENCE_CELLS``; the whole grid against it is the ``benchmark``-marked test.
"""

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401 (registers the envs)
from sls_env.dem.fidelity import FIDELITY_PRESETS
from sls_env.dem.integrators import RKL2, Exponential, equal_steps
from sls_env.dem.kernels import SPREAD_SCALE_K
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator
from sls_env.envs.settings import MAX_POWER_W

TASKS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1")
POWERS_W = (1.0, 10.0, 100.0, 1e3, 1e4)
CONTROL_STEPS_S = (1e-5, 1e-3, 1e-2, 5e-2)
ON_STEPS, OFF_STEPS = 2, 1
FIDELITIES = ("fast", "balanced", "legacy-euler")

LEGACY_ENVELOPE_K = 5.0
"""``fidelity="legacy-euler"`` keeps the envs' first solver, substepped Euler at 0.25 ms, with no
error control (its arithmetic is what old results were computed with): the bound it is
held to here is its measured envelope on this grid, 0.78 × max(1, ΔT / 100 K) × this at
worst (docs/stability.md), not a promise."""

BOUNDS_K = {**{name: preset.error_bound_k for name, preset in FIDELITY_PRESETS.items()},
            "legacy-euler": LEGACY_ENVELOPE_K}

REFERENCE_CELLS = {
    "sls_env/StaticSpot-v1": {1e-5: POWERS_W, 1e-3: POWERS_W, 1e-2: (1.0, 1e4), 5e-2: (1.0,)},
    "sls_env/ScanTrack-v1": {1e-5: POWERS_W, 1e-3: (1.0, 100.0, 1e4), 1e-2: (1.0,)},
}
"""(task, control step, powers) where the default suite runs the reference: every power
at 10 µs and (StaticSpot) at 1 ms, the heating to radiative equilibrium at 1 ms on
ScanTrack, and the long steps where the reference is cheap."""


def scaled_bound_k(fidelity, rise_k):
    return BOUNDS_K[fidelity] * max(1.0, rise_k / SPREAD_SCALE_K)


def power_keywords(power_w):
    """The env keywords of a laser at ``power_w``, which must be within the envs' cap."""
    assert power_w <= MAX_POWER_W
    return {"max_power_w": power_w}


def episode_c(env_id, power_w, control_dt, fidelity):
    """``(start, temperatures after each step)``, °C (their differences are the errors
    and rises in K): ON_STEPS at full power, then OFF_STEPS off, every observation
    checked against the space on the way."""
    env = gym.make(env_id, control_dt=control_dt, fidelity=fidelity, max_episode_steps=ON_STEPS + OFF_STEPS,
                   episode_time=(ON_STEPS + OFF_STEPS) * control_dt, **power_keywords(power_w))
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    physics = env.unwrapped.physics
    start = physics.temperature_c
    temperatures = []
    for step in range(ON_STEPS + OFF_STEPS):
        observation, reward, _, _, _ = env.step(np.array([1.0 if step < ON_STEPS else -1.0], np.float32))
        assert env.observation_space.contains(observation), observation
        assert np.isfinite(reward)
        temperatures.append(physics.temperature_c)
    temperatures = np.array(temperatures)
    assert np.all(np.isfinite(temperatures))
    return start, temperatures


def check_cell(env_id, control_dt, power_w, against_reference):
    """Every fidelity on one cell; with ``against_reference``, each one's error within
    its scaled bound. Returns {fidelity: (error, scaled bound)}."""
    runs = {fidelity: episode_c(env_id, power_w, control_dt, fidelity) for fidelity in FIDELITIES}
    if not against_reference:
        return {}
    start, reference = episode_c(env_id, power_w, control_dt, "reference")
    rise = float(np.max(reference - start.max()))
    errors = {}
    for fidelity, (_, temperatures) in runs.items():
        error = float(np.max(np.abs(temperatures - reference)))
        errors[fidelity] = (error, scaled_bound_k(fidelity, rise))
        assert error <= scaled_bound_k(fidelity, rise), (env_id, control_dt, power_w, fidelity, error, rise)
    return errors


@pytest.mark.parametrize("control_dt", CONTROL_STEPS_S)
@pytest.mark.parametrize("env_id", TASKS)
def test_hard_case_grid(env_id, control_dt):
    compared = REFERENCE_CELLS[env_id].get(control_dt, ())
    for power_w in POWERS_W:
        check_cell(env_id, control_dt, power_w, power_w in compared)


@pytest.mark.benchmark
@pytest.mark.parametrize("control_dt", CONTROL_STEPS_S)
@pytest.mark.parametrize("env_id", TASKS)
def test_whole_hard_case_grid_against_the_reference(env_id, control_dt):
    for power_w in POWERS_W:
        errors = check_cell(env_id, control_dt, power_w, True)
        print(env_id, control_dt, power_w, {str(k): f"{e:.3g}/{b:.3g}" for k, (e, b) in errors.items()})


def test_the_reported_case_stays_finite_and_close_to_the_reference():
    # max_power_w=300 at 10 ms steps: the second step's single super-step went unstable
    # (its stages were counted at the start's bound, radiation stiffened within the step)
    start, fast = episode_c("sls_env/StaticSpot-v1", 300.0, 1e-2, "fast")
    _, reference = episode_c("sls_env/StaticSpot-v1", 300.0, 1e-2, "reference")
    rise = float(np.max(reference - start.max()))
    assert rise > 5000.0
    assert np.max(np.abs(fast - reference)) <= scaled_bound_k("fast", rise)


@pytest.mark.parametrize("name", sorted(FIDELITY_PRESETS))
def test_far_beyond_the_grid_the_presets_stay_finite(name):
    # 100 MW on the paper's bed (beyond what the envs accept): radiative equilibrium near
    # 2·10⁵ K, reached within nanoseconds, then 1 ms off
    simulator = Simulator(paper_scene(), integrator=FIDELITY_PRESETS[name].make_integrator())
    steps_s = (1e-3, 1e-3, 1e-3) if name != "reference" else (2e-5, 2e-5)
    hottest = 0.0
    for step_s, power in zip(steps_s, (1e8, 1e8, 0.0)):
        simulator.advance(step_s, laser_power_w=power)
        assert np.all(np.isfinite(simulator.temperature_k))
        hottest = max(hottest, simulator.temperature_k.max())
    assert hottest > 1e5


@pytest.mark.parametrize("env_id", TASKS)
def test_at_the_envs_defaults_no_step_is_cut(env_id):
    # 2 W at 1 ms: "fast" takes one super-step per control step (per beam substep on
    # ScanTrack), "balanced" its 0.25 ms steps, "reference" its 0.1 ms ones, as they did
    # before their error control
    for fidelity in FIDELITY_PRESETS:
        env = gym.make(env_id, fidelity=fidelity)
        env.reset(seed=0)
        physics = env.unwrapped.physics
        per_call, _ = equal_steps(physics.control_dt / physics.tracked_substeps, FIDELITY_PRESETS[fidelity].max_step_s)
        for step in range(20 if fidelity != "reference" else 4):
            env.step(np.array([1.0 if step % 10 < 7 else -1.0], np.float32))
        assert physics.integrator.steps_taken == physics.step_count[0] * physics.tracked_substeps * per_call


def hot_batch(backend, powers_w, tolerance_k=1.0, steps=4, step_s=1e-3):
    simulator = Simulator(paper_scene(), integrator=RKL2(tolerance_k=tolerance_k), batch_size=len(powers_w),
                          backend=backend)
    for _ in range(steps):
        simulator.advance(step_s, laser_power_w=powers_w)
    simulator.advance(step_s, laser_power_w=0.0)
    return simulator


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_a_member_cuts_its_steps_alone(backend):
    # the 1 kW member cuts its steps into hundreds of pieces; its 0.5 W neighbour takes
    # one step per call, exactly as when alone
    batch = hot_batch(backend, [1e3, 0.5])
    alone = hot_batch(backend, [0.5])
    assert batch.temperature_k[0].max() > 5000.0
    assert alone.integrator.steps_taken == 5 and batch.integrator.steps_taken > 20
    np.testing.assert_allclose(batch.temperature_k[1], alone.temperature_k[0], rtol=0, atol=1e-10)


def test_the_backends_cut_the_same_steps():
    compiled, numpy_path = (hot_batch(backend, [1e3, 0.5, 30.0]) for backend in ("compiled", "numpy"))
    assert compiled.integrator.steps_taken == numpy_path.integrator.steps_taken > 20
    assert compiled.integrator.stages_taken == numpy_path.integrator.stages_taken
    np.testing.assert_allclose(compiled.temperature_k, numpy_path.temperature_k, rtol=1e-10, atol=0)


@pytest.mark.parametrize("integrator", [RKL2(tolerance_k=1.0), RKL2(tolerance_k=0.05, max_step_s=2.5e-4),
                                        Exponential(tolerance_k=1e-3)], ids=["fast", "balanced", "reference"])
def test_cut_steps_keep_the_ledger_exact(integrator):
    simulator = Simulator(paper_scene(), integrator=integrator)
    for power in (1e3, 1e3, 0.0):
        simulator.advance(1e-4, laser_power_w=power)
    entries = simulator.ledger.entries_j
    throughput = sum(np.abs(heat) for heat in entries.values())
    assert integrator.steps_taken > 3
    assert abs(simulator.energy_balance_error_j()) <= 1e-9 * throughput[0]


def test_the_reference_holds_its_own_bound_on_a_heating_transient():
    # 100 W at 1 ms: the spot heats by 2800 K in 2 ms; the reference against itself with
    # a tenth of the tolerance and a quarter of the step
    def run(integrator):
        simulator = Simulator(paper_scene(), integrator=integrator)
        start = simulator.temperature_k.max()
        temperatures = []
        for power in (100.0, 100.0, 0.0):
            simulator.advance(1e-3, laser_power_w=power)
            temperatures.append(simulator.temperature_k)
        return np.array(temperatures) - start

    preset = FIDELITY_PRESETS["reference"]
    rise = run(preset.make_integrator())
    finer = run(Exponential(max_step_s=preset.max_step_s / 4, tolerance_k=preset.error_bound_k / 10))
    assert finer.max() > 2000.0
    assert np.max(np.abs(rise - finer)) <= preset.error_bound_k * finer.max() / SPREAD_SCALE_K


@pytest.mark.parametrize("make", [RKL2, Exponential])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_bad_tolerance_names_the_keyword_the_value_and_what_is_allowed(make, bad):
    with pytest.raises(ValueError, match=r"tolerance_k must be a positive number of kelvin \(or None.*got"):
        make(tolerance_k=bad)
