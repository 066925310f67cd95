"""Property-based tests: random parameters over their documented ranges, random actions.

Invariants: no NaN or infinite value, no observation outside the space, the energy ledger
closes, no new extremum without a source, and the batched env agrees with single envs.
Example counts are modest so that the suite stays fast; ``deadline=None`` because one
example builds a bed.
"""

from dataclasses import replace

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_stability import boundary_range_k, env_energy_error, relative_energy_error

import sls_env  # noqa: F401  (registers the ids)
from sls_env.dem.beds import square_lattice_2d
from sls_env.dem.conductance import ContactConductance
from sls_env.dem.effects import STATIC_BED_EFFECTS
from sls_env.dem.heat import ThermalSurroundings
from sls_env.dem.laser import Laser
from sls_env.dem.material import PA12
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator

FAST = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])

actions = st.lists(st.floats(-1.0, 1.0, allow_nan=False, width=32), min_size=1, max_size=8)

env_keywords = st.fixed_dictionaries({
    "max_power_w": st.floats(0.1, 50.0),            # 50 W: the hard case's upper end
    "control_dt": st.floats(1e-4, 1e-2),            # 0.1–10 ms per step
    "preheat_c": st.floats(20.0, 179.0),            # the documented preheat range
    "integration_step_s": st.floats(1e-5, 1e-2),    # accuracy cap, up to far above the bound
})


@FAST
@given(env_id=st.sampled_from(["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]), keywords=env_keywords,
       sequence=actions, seed=st.integers(0, 2**31 - 1))
def test_env_never_emits_a_non_finite_value_or_leaves_its_space(env_id, keywords, sequence, seed):
    env = gym.make(env_id, **keywords)
    observation, _ = env.reset(seed=seed)
    assert env.observation_space.contains(observation)
    for action in sequence:
        observation, reward, _, truncated, info = env.step(np.array([action], dtype=np.float32))
        assert env.observation_space.contains(observation)
        assert np.isfinite(reward) and np.isfinite(info["max_temperature_c"])
        if truncated:
            break
    assert np.all(np.isfinite(env.unwrapped.physics.temperature_c))
    assert env_energy_error(env) <= 1e-9


scene_parameters = st.fixed_dictionaries({
    "radius_m": st.floats(5e-6, 50e-6),
    "conductance": st.sampled_from(["constant", "geometric", "necked"]),
    "constant_w_k": st.floats(1e-7, 1e-4),
    "wall_conductance_w_k": st.floats(0.0, 1e-4),
    "convection_w_m2k": st.floats(0.0, 25.0),      # free convection of gases, 2–25 W/(m²·K)
    "emissivity": st.floats(0.0, 1.0),
    "initial_k": st.floats(250.0, 2000.0),
    "surroundings_k": st.floats(250.0, 600.0),
    "power_w": st.floats(0.0, 50.0),
    "step_s": st.floats(1e-5, 5e-2),
})


def small_scene(p, laser):
    """A 10 × 6 lattice, overlapping by 2 % of the radius so the geometric model conducts."""
    positions, box = square_lattice_2d(10, 6, p["radius_m"])
    positions = positions * 0.98 + 0.02 * p["radius_m"]
    material = replace(PA12, emissivity=p["emissivity"])
    effects = STATIC_BED_EFFECTS if laser else tuple(e for e in STATIC_BED_EFFECTS if e != "laser")
    center = tuple(0.5 * np.asarray(box.upper_m))
    return Scene(
        particles=Particles.spheres(positions, p["radius_m"], material.density_kg_m3), box=box, material=material,
        surroundings=ThermalSurroundings(p["surroundings_k"], p["surroundings_k"], p["wall_conductance_w_k"],
                                         p["convection_w_m2k"]),
        initial_temperature_k=p["initial_k"], effects=effects,
        laser=Laser(radius_m=4 * p["radius_m"], center_m=center, absorbed_fraction=0.5),
        conductance=ContactConductance(p["conductance"], p["constant_w_k"]),
    )


@FAST
@given(p=scene_parameters, seed=st.integers(0, 1000))
def test_random_scenes_stay_finite_conserve_energy_and_obey_the_maximum_principle(p, seed):
    rng = np.random.default_rng(seed)
    # with the laser: finite and the books close whatever the step
    heated = Simulator(small_scene(p, laser=True))
    for _ in range(5):
        heated.advance(p["step_s"], laser_power_w=p["power_w"] * rng.uniform())
    assert np.all(np.isfinite(heated.temperature_k))
    if heated.ledger.entries_j and np.max(np.abs(list(heated.ledger.entries_j.values()))) > 0:
        assert relative_energy_error(heated) <= 1e-9
    # without it: a random start never leaves its range widened by the surroundings
    scene = small_scene(p, laser=False)
    start = p["initial_k"] + rng.uniform(-100.0, 100.0, scene.particles.count)
    cooling = Simulator(replace(scene, initial_temperature_k=np.maximum(start, 1.0)))
    low, high = boundary_range_k(scene, cooling.temperature_k)
    for _ in range(5):
        cooling.advance(p["step_s"])
        assert cooling.temperature_k.min() >= low - 1e-9 and cooling.temperature_k.max() <= high + 1e-9


@settings(max_examples=6, deadline=None)
@given(env_id=st.sampled_from(["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]),
       max_power_w=st.floats(0.5, 50.0), seeds=st.lists(st.integers(0, 10**6), min_size=2, max_size=3, unique=True),
       sequence=st.lists(st.lists(st.floats(-1.0, 1.0, width=32), min_size=3, max_size=3), min_size=1, max_size=5))
def test_batched_env_agrees_with_single_envs(env_id, max_power_w, seeds, sequence):
    count = len(seeds)
    vector = gym.make_vec(env_id, num_envs=count, vectorization_mode="vector_entry_point", max_power_w=max_power_w)
    singles = [gym.make(env_id, max_power_w=max_power_w) for _ in seeds]
    observations, _ = vector.reset(seed=seeds)
    for index, single in enumerate(singles):
        np.testing.assert_array_equal(single.reset(seed=seeds[index])[0], observations[index])
    for row in sequence:
        batch_actions = np.array(row[:count], dtype=np.float32)[:, None]
        observations, rewards, _, _, info = vector.step(batch_actions)
        for index, single in enumerate(singles):
            observation, reward, _, _, single_info = single.step(batch_actions[index])
            np.testing.assert_allclose(observations[index], observation, rtol=0, atol=1e-6)
            assert abs(rewards[index] - reward) <= 1e-12
            assert abs(info["max_temperature_c"][index] - single_info["max_temperature_c"]) <= 1e-9
