"""``sls-bench``: speed of the envs and the engine, side by side with public baselines.

Every figure is a ratio against a baseline measured in the same process, interleaved
with it, so that a noisy machine slows both alike; raw rates are printed beside them.

a. StaticSpot-v1 single-env steps/s ÷ Pendulum-v1 steps/s (both via ``gym.make``);
b. the native vector env with 64 envs ÷ Gymnasium's CartPoleVectorEnv with 64 envs;
c. the engine ÷ a paper-style implementation (all-pairs contact test every step, explicit
   Euler at the step that reaches the same accuracy) on the paper's scene;
d. one thermal step on 3D beds of 10⁴–10⁶ particles ÷ the memory-bandwidth floor of the
   bytes it must move (bandwidth measured in the same run), and the bed's resident memory;
e. SB3 PPO training steps/s on StaticSpot-v1 ÷ on Pendulum-v1 with the same settings;
f. the same on LayerScan-v0, the process-scale physical scene (5000 particles in 3D);
g. the ScanTrack-v1 vector env with 64 envs ÷ CartPoleVectorEnv with 64 envs;
h. LayerScan-v0 single-env steps/s ÷ Pendulum-v1 steps/s;
i. the LayerScan-v0 vector env with 8 envs ÷ CartPoleVectorEnv with 8 envs;
j. the LayerScan-v1 vector env with 8 envs, env-steps/s ÷ Pendulum-v1's single-env steps/s;
k. the same under the multirate preset (``fidelity="multirate"``, within 1 K of the exact path);
l. LayerScan-v1's 16 training envs as two member blocks of 8 on two threads, and on one, ÷ the
   same 16 envs in one batch, and row j's 8 envs as two blocks of 4 on two threads ÷ one batch
   of 8, at easy and hard (sls_env.envs.member_blocks; no target).

More rows measure design choices, with no target: a bed in cell order against the same
bed numbered at random ("order"), the compiled kernels against the numpy path
("kernels"), which is what justifies numba as a dependency, and the share of the bed an
active region would have to integrate on each task ("region", from whole-bed runs; see
sls_env.cli.region).
"""

import argparse
import importlib.util
import os
import sys
import time
from collections.abc import Sequence
from importlib.metadata import entry_points
from statistics import median
from typing import NamedTuple

import numpy as np

from ..accuracy.timing import interleaved_rates
from .failures import one_line_stops
from .region import region_shares


class Target(NamedTuple):
    """The ratio a row must reach (a speed: ``at_most`` false) or stay within (a cost)."""

    ratio: float
    at_most: bool = False

    def judge(self, ratio):
        met = ratio <= self.ratio if self.at_most else ratio >= self.ratio
        return f"{'≤' if self.at_most else '≥'} {self.ratio:g} {'✓' if met else '✗'}"


SINGLE_ENV, VECTOR_ENV, PAPER_SCENE = Target(0.3), Target(0.2), Target(1000.0)
BED_STEP, PPO_TRAINING, PPO_PHYSICAL = Target(3.0, at_most=True), Target(0.8), Target(0.5)
PHYSICAL_SINGLE_ENV = Target(0.1)
PHYSICAL_VECTOR_EXACT, PHYSICAL_VECTOR_MULTIRATE = Target(0.018), Target(0.05)
"""The targets of rows a–f, h, j and k (docs/performance.md gives where each comes from)."""


class Row(NamedTuple):
    """One line of the table: ``label`` the row's letter in docs/performance.md (or the
    design choice it measures), ``ours`` and ``baseline`` rates (or times, for a cost),
    and the target of their ratio, None for a measurement behind a design choice."""

    label: str
    measurement: str
    ours: float
    baseline: float
    baseline_name: str
    target: Target = None

    @property
    def ratio(self):
        return self.ours / self.baseline


def single_env_steps(env_id, steps):
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, 1)).astype(np.float32)

    def work():
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps

    work()  # warm caches and lazy set-up outside the timing
    return work


def vector_env_steps(env_id, num_envs, steps, blocks=None, threads=1, **env_keywords):
    """A workload of ``steps`` steps of the native vector env of ``num_envs`` envs, or, with
    ``blocks``, of that many member blocks on ``threads`` threads."""
    import gymnasium as gym

    import sls_env  # noqa: F401
    from sls_env.envs.member_blocks import make_member_blocks

    if blocks is None:
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_keywords)
    else:
        env = make_member_blocks(env_id, num_envs, threads=threads, blocks=blocks, **env_keywords)
    env.reset(seed=0)
    actions = env.action_space.sample()
    if env_id.startswith("CartPole"):
        actions = np.zeros(num_envs, dtype=np.int64)

    def work():
        for _ in range(steps):
            env.step(actions)
        return steps * num_envs

    work()
    return work


# ---------------------------------------------------------------------------- c: paper style
class PaperStyleSimulation:
    """The paper's algorithm as written (sections 3.2–3.5): every step tests all pairs for
    contact, sums the flows of eqs. 9, 11, 12 and 13, and takes one explicit Euler step.
    Vectorised with numpy (kinder than the paper's Python loops), but it redoes the
    all-pairs search and the flow assembly every step."""

    def __init__(self, scene):
        self.scene = scene
        particles = scene.particles
        self.positions = particles.positions_m
        self.radii = particles.radii_m
        self.capacity = particles.masses_kg * scene.material.specific_heat_j_kgk
        self.temperature = np.full(particles.count, float(scene.initial_temperature_k))
        from sls_env.dem.geometry import circle_overlap_area_m2

        laser = scene.laser
        distance = np.linalg.norm(self.positions - np.asarray(laser.center_m), axis=1)
        overlap_m2 = circle_overlap_area_m2(distance, self.radii, laser.radius_m)
        self.laser_share = laser.absorbed_fraction * overlap_m2 / laser.spot_area_m2
        wall_distance = scene.box.plane_distances_m(self.positions)
        self.wall_contacts = np.count_nonzero(wall_distance <= self.radii[:, None] * (1 + 1e-9), axis=1)

    def step(self, dt, power_w):
        from sls_env.dem.constants import STEFAN_BOLTZMANN_W_M2K4

        scene, surroundings = self.scene, self.scene.surroundings
        separation = np.linalg.norm(self.positions[:, None, :] - self.positions[None, :, :], axis=2)
        contact = separation <= (self.radii[:, None] + self.radii[None, :]) * (1 + 1e-9)
        np.fill_diagonal(contact, False)
        conductance = scene.conductance.constant_w_k
        flow = conductance * (contact @ self.temperature - contact.sum(axis=1) * self.temperature)
        flow += (surroundings.wall_conductance_w_k * self.wall_contacts
                 * (surroundings.wall_temperature_k - self.temperature))
        area = np.pi * self.radii**2
        ambient = surroundings.ambient_temperature_k
        flow += surroundings.convection_coefficient_w_m2k * area * (ambient - self.temperature)
        flow += scene.material.emissivity * STEFAN_BOLTZMANN_W_M2K4 * area * (ambient**4 - self.temperature**4)
        flow += power_w * self.laser_share
        self.temperature = self.temperature + dt * flow / self.capacity


def paper_scene_trace(advance, exposure_s=6e-3, samples=6):
    """Temperatures at ``samples`` evenly spaced times of a 1.7 W exposure, ``(samples, N)``."""
    out = []
    for _ in range(samples):
        out.append(advance(exposure_s / samples))
    return np.array(out)


def compare_with_paper_style(repeats, target_error_k, reference_step_s=None):
    """Wall time of the engine and of the paper-style code at equal error (c), the error
    against explicit Euler at ``reference_step_s`` (default a tenth of the converged
    step)."""
    from sls_env.dem.calibration import CONVERGED_STEP_S
    from sls_env.dem.fidelity import FIDELITY_PRESETS
    from sls_env.dem.paper import paper_scene
    from sls_env.dem.simulator import Simulator

    scene = paper_scene()
    power = scene.laser.power_w
    reference = Simulator(scene, integrator="explicit_euler")
    reference_step_s = CONVERGED_STEP_S / 10 if reference_step_s is None else reference_step_s
    reference_trace = paper_scene_trace(lambda d: _advance_fixed(reference, d, reference_step_s, power))
    targets = Simulator(scene).footprint.particles_within(scene.laser.center_m, scene.laser.radius_m)[0]

    def error(trace):
        return float(np.max(np.abs(trace[:, targets] - reference_trace[:, targets])))

    # explicit Euler's error is first order: measure it at the paper's 1 ms and scale the step
    paper_error = error(_paper_style_trace(scene, 1e-3, power))
    paper_step = 1e-3 * min(1.0, target_error_k / paper_error)
    paper_steps_per_ms = int(np.ceil(1e-3 / paper_step))
    paper_step = 1e-3 / paper_steps_per_ms
    paper_trace_error = error(_paper_style_trace(scene, paper_step, power))

    engine_choice, engine_error = None, None
    for name in ("fast", "balanced", "reference"):
        preset = FIDELITY_PRESETS[name]
        trial = Simulator(scene, integrator=preset.make_integrator())
        trial_error = error(paper_scene_trace(lambda d, trial=trial: _advance_once(trial, d, power)))
        if trial_error <= paper_trace_error:
            engine_choice, engine_error = preset, trial_error
            break
    if engine_choice is None:
        raise RuntimeError("no preset reaches the paper-style run's error")

    def engine_work():
        simulator = Simulator(scene, integrator=engine_choice.make_integrator())
        paper_scene_trace(lambda d: _advance_once(simulator, d, power))
        return 1

    def paper_work():
        _paper_style_trace(scene, paper_step, power)
        return 1

    rates = interleaved_rates({"engine": engine_work, "paper": paper_work}, repeats)
    return {
        "engine_preset": engine_choice.name, "engine_error_k": engine_error,
        "paper_step_s": paper_step, "paper_error_k": paper_trace_error,
        "engine_runs_per_s": rates["engine"], "paper_runs_per_s": rates["paper"],
        "ratio": rates["engine"] / rates["paper"],
    }


def _advance_fixed(simulator, duration, step, power):
    for _ in range(int(round(duration / step))):
        simulator.advance(step, laser_power_w=power)
    return simulator.temperature_k


def _advance_once(simulator, duration, power):
    simulator.advance(duration, laser_power_w=power)
    return simulator.temperature_k


def _paper_style_trace(scene, step, power):
    simulation = PaperStyleSimulation(scene)

    def advance(duration):
        for _ in range(int(round(duration / step))):
            simulation.step(step, power)
        return simulation.temperature.copy()

    return paper_scene_trace(advance)


# ---------------------------------------------------------------------------- d: large beds
def memory_bandwidth_bytes_per_s(size_bytes=256 * 2**20, repeats=5):
    """Read + write bandwidth of a large copy (the floor's denominator): the faster of
    numpy's single-threaded copy and a copy shared by numba's threads, so that a
    threaded kernel is not judged against a one-core floor."""
    from numba import njit, prange

    @njit(parallel=True, cache=False)
    def threaded_copy(source, target):
        for k in prange(source.shape[0]):
            target[k] = source[k]

    source = np.ones(size_bytes // 8)
    target = np.empty_like(source)
    threaded_copy(source, target)
    best = np.inf
    for _ in range(repeats):
        for copy in (np.copyto, lambda a, b: threaded_copy(b, a)):
            started = time.perf_counter()
            copy(target, source)
            best = min(best, time.perf_counter() - started)
    return 2 * source.nbytes / best


def resident_bytes():
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def large_bed_scene(side_columns, layers, shuffled=False, seed=0):
    """A regular 3D bed under the laser; ``shuffled`` numbers its particles at random
    (what a bed from a generator that ignores locality looks like)."""
    from sls_env.dem.beds import regular_bed_3d
    from sls_env.dem.heat import ThermalSurroundings
    from sls_env.dem.laser import Laser
    from sls_env.dem.material import PA12
    from sls_env.dem.particles import Particles
    from sls_env.dem.scene import Scene

    particles, box = regular_bed_3d(PA12.density_kg_m3, side_columns, side_columns, layers)
    if shuffled:
        order = np.random.default_rng(seed).permutation(particles.count)
        particles = Particles(particles.positions_m[order], particles.velocities_m_s[order],
                              particles.radii_m[order], particles.masses_kg[order])
    center = tuple(np.asarray(box.size_m[:2]) / 2)
    return Scene(
        particles=particles, box=box, material=PA12,
        surroundings=ThermalSurroundings(443.15, 443.15), initial_temperature_k=443.15,
        effects=("conduction", "wall_conduction", "convection", "radiation", "laser"),
        laser=Laser(radius_m=200e-6, center_m=center, power_w=1.0, absorbed_fraction=0.95),
        name=f"{particles.count} particles",
    )


def large_bed_step(side_columns, layers, repeats, bandwidth, scene=None, backend="compiled"):
    """Time of one thermal step on a 3D bed, against the bytes it must move."""
    from sls_env.dem.integrators import ExplicitEuler
    from sls_env.dem.simulator import Simulator

    before = resident_bytes()
    scene = large_bed_scene(side_columns, layers) if scene is None else scene
    simulator = Simulator(scene, integrator=ExplicitEuler(), backend=backend)
    resident = resident_bytes() - before
    step = 0.9 * simulator.stability_limit_s()
    model = simulator.heat_model
    laser_w = simulator._laser_deposit_w()
    temperature = simulator._temperature_k
    temperature = simulator.integrator.advance(model, temperature, step, laser_w, simulator.ledger)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        temperature = simulator.integrator.advance(model, temperature, step, laser_w, simulator.ledger)
        times.append(time.perf_counter() - started)
    matrix = model.laplacian
    # the floor: the conduction matrix once (values and column indices), T read and written,
    # the heat capacities read
    floor_bytes = matrix.data.nbytes + matrix.indices.nbytes + matrix.indptr.nbytes + 3 * temperature.nbytes
    floor_s = floor_bytes / bandwidth
    return {"particles": scene.particles.count, "step_s": median(times), "floor_s": floor_s,
            "ratio": median(times) / floor_s, "resident_bytes": resident, "contact_pairs": simulator.contact_pairs}


def particle_order_effect(side_columns, layers, repeats):
    """One thermal step of a bed numbered at random ÷ the same bed in cell order, and
    the share of contact pairs within 64 entries in each."""
    from dataclasses import replace

    from sls_env.dem.ordering import near_pair_share, sort_by_cell

    shuffled = large_bed_scene(side_columns, layers, shuffled=True)
    ordered_particles, _ = sort_by_cell(shuffled.particles)
    ordered = replace(shuffled, particles=ordered_particles)
    results = {}
    for name, scene in (("shuffled", shuffled), ("cell order", ordered)):
        bed = large_bed_step(side_columns, layers, repeats, 1.0, scene=scene)
        results[name] = (bed["step_s"], near_pair_share(bed["contact_pairs"]))
    return results


def backend_speedups(repeats, large_bed=(50, 40)):
    """Compiled kernels ÷ the numpy path: a paper-scene RKL2 control step (one env, and 64,
    timed in turns) and one explicit step of a large 3D bed (10⁵ particles by default)."""
    from sls_env.dem.integrators import RKL2
    from sls_env.dem.paper import paper_scene
    from sls_env.dem.simulator import Simulator

    rows = []
    for members in (None, 64):
        engines = {backend: Simulator(paper_scene(), integrator=RKL2(), batch_size=members, backend=backend)
                   for backend in ("compiled", "numpy")}
        steps = 200 if members is None else 20

        def work(simulator, steps=steps):
            def run():
                for _ in range(steps):
                    simulator.advance(1e-3, laser_power_w=1.0)
                return steps
            run()
            return run

        rates = interleaved_rates({name: work(engine) for name, engine in engines.items()}, repeats)
        rows.append(Row("kernels", f"compiled kernels: paper scene RKL2 control steps/s, {members or 1} member(s)",
                        rates["compiled"] * (members or 1), rates["numpy"] * (members or 1), "numpy path"))
    columns, layers = large_bed
    steps = {backend: large_bed_step(columns, layers, repeats, 1.0, backend=backend)["step_s"]
             for backend in ("compiled", "numpy")}
    rows.append(Row("kernels", f"compiled kernels: explicit steps/s of a {columns * columns * layers:.0e}-particle "
                    "3D bed", 1.0 / steps["compiled"], 1.0 / steps["numpy"], "numpy path"))
    return rows


# ---------------------------------------------------------------------------- report
GROUPS = ("a", "b", "c", "d", "order", "kernels", "e", "f", "g", "h", "i", "j", "k", "l", "region")
"""The row groups ``--rows`` may pick, in the order a run measures them."""


def run(quick=False, repeats=5, groups=GROUPS):
    rows = []
    steps = 50 if quick else 2000
    if "a" in groups:
        rates = interleaved_rates({"StaticSpot-v1": single_env_steps("sls_env/StaticSpot-v1", steps),
                                   "Pendulum-v1": single_env_steps("Pendulum-v1", steps * 10)}, repeats)
        rows.append(Row("a", "single env steps/s", rates["StaticSpot-v1"], rates["Pendulum-v1"], "Pendulum-v1",
                        SINGLE_ENV))
    envs = 4 if quick else 64
    if "b" in groups:
        rates = interleaved_rates({"ours": vector_env_steps("sls_env/StaticSpot-v1", envs, steps // 10),
                                   "cartpole": vector_env_steps("CartPole-v1", envs, steps)}, repeats)
        rows.append(Row("b", f"vector env ({envs}) env-steps/s", rates["ours"], rates["cartpole"], "CartPoleVectorEnv",
                        VECTOR_ENV))
    if "c" in groups:
        rows.append(paper_scene_row(quick, repeats))
    if "d" in groups:
        rows += bed_step_rows(quick, repeats)
    if "order" in groups:
        rows.append(order_row(quick, repeats))
    if "kernels" in groups:
        rows += backend_speedups(1 if quick else repeats, (10, 10) if quick else (50, 40))
    ppo_steps_per_s = ppo_workload("ppo_steps_per_s") if "e" in groups or "f" in groups else None
    if ppo_steps_per_s is not None:
        env_ids = ("sls_env/StaticSpot-v1",) * ("e" in groups) + ("sls_env/LayerScan-v0",) * ("f" in groups)
        rates = ppo_steps_per_s(1 if quick else repeats, 256 if quick else 4096, env_ids)
        if "e" in groups:
            rows.append(Row("e", "SB3 PPO training steps/s", rates["StaticSpot-v1"], rates["Pendulum-v1"],
                            "Pendulum-v1", PPO_TRAINING))
        if "f" in groups:
            rows.append(Row("f", "SB3 PPO training steps/s on LayerScan-v0", rates["LayerScan-v0"],
                            rates["Pendulum-v1"], "Pendulum-v1", PPO_PHYSICAL))
    if "g" in groups:
        rates = interleaved_rates({"ours": vector_env_steps("sls_env/ScanTrack-v1", envs, steps // 40),
                                   "cartpole": vector_env_steps("CartPole-v1", envs, steps)}, repeats)
        rows.append(Row("g", f"ScanTrack-v1 vector env ({envs}) env-steps/s", rates["ours"], rates["cartpole"],
                        "CartPoleVectorEnv"))
    if "h" in groups:
        layer_steps = 5 if quick else 200
        rates = interleaved_rates({"LayerScan-v0": single_env_steps("sls_env/LayerScan-v0", layer_steps),
                                   "Pendulum-v1": single_env_steps("Pendulum-v1", layer_steps * 100)}, repeats)
        rows.append(Row("h", "LayerScan-v0 single env steps/s", rates["LayerScan-v0"], rates["Pendulum-v1"],
                        "Pendulum-v1", PHYSICAL_SINGLE_ENV))
    if "i" in groups:
        layer_envs, layer_steps = (2, 3) if quick else (8, 40)
        rates = interleaved_rates({"ours": vector_env_steps("sls_env/LayerScan-v0", layer_envs, layer_steps),
                                   "cartpole": vector_env_steps("CartPole-v1", layer_envs, layer_steps * 400)}, repeats)
        rows.append(Row("i", f"LayerScan-v0 vector env ({layer_envs}) env-steps/s", rates["ours"], rates["cartpole"],
                        "CartPoleVectorEnv"))
    if "j" in groups:
        layer_envs, layer_steps = (2, 3) if quick else (8, 40)
        rates = interleaved_rates({"ours": vector_env_steps("sls_env/LayerScan-v1", layer_envs, layer_steps),
                                   "Pendulum-v1": single_env_steps("Pendulum-v1", layer_steps * 400)}, repeats)
        rows.append(Row("j", f"LayerScan-v1 vector env ({layer_envs}) env-steps/s", rates["ours"],
                        rates["Pendulum-v1"], "Pendulum-v1 single env", PHYSICAL_VECTOR_EXACT))
    if "k" in groups:
        layer_envs, layer_steps = (2, 3) if quick else (8, 40)
        rates = interleaved_rates({"ours": vector_env_steps("sls_env/LayerScan-v1", layer_envs, layer_steps,
                                                            fidelity="multirate"),
                                   "Pendulum-v1": single_env_steps("Pendulum-v1", layer_steps * 400)}, repeats)
        rows.append(Row("k", f"LayerScan-v1 vector env ({layer_envs}), multirate preset, env-steps/s", rates["ours"],
                        rates["Pendulum-v1"], "Pendulum-v1 single env", PHYSICAL_VECTOR_MULTIRATE))
    if "l" in groups:
        rows += member_block_rows(quick, repeats)
    if "region" in groups:
        rows += region_rows(quick)
    return rows


def member_block_rows(quick, repeats):
    """Row l: the training recipe's 16 LayerScan-v1 envs as two member blocks on two threads
    and on one, against one batch of 16, and row j's 8 envs as two blocks on two threads
    against one batch of 8, interleaved, at easy and hard."""
    (envs, steps), (few, few_steps) = ((4, 2), (2, 2)) if quick else ((16, 30), (8, 40))
    rows = []
    for difficulty in ("easy",) if quick else ("easy", "hard"):
        rates = interleaved_rates({
            "one batch": vector_env_steps("sls_env/LayerScan-v1", envs, steps, difficulty=difficulty),
            "two threads": vector_env_steps("sls_env/LayerScan-v1", envs, steps, 2, 2, difficulty=difficulty),
            "one thread": vector_env_steps("sls_env/LayerScan-v1", envs, steps, 2, 1, difficulty=difficulty)},
            repeats)
        for threads in ("two threads", "one thread"):
            rows.append(Row("l", f"LayerScan-v1 {difficulty}, {envs} envs as 2 member blocks on {threads}, "
                            "env-steps/s", rates[threads], rates["one batch"], f"one batch of {envs}"))
        rates = interleaved_rates({
            "one batch": vector_env_steps("sls_env/LayerScan-v1", few, few_steps, difficulty=difficulty),
            "two threads": vector_env_steps("sls_env/LayerScan-v1", few, few_steps, 2, 2, difficulty=difficulty)},
            repeats)
        rows.append(Row("l", f"LayerScan-v1 {difficulty}, {few} envs as 2 member blocks on two threads, "
                        "env-steps/s", rates["two threads"], rates["one batch"], f"one batch of {few}"))
    return rows


def paper_scene_row(quick, repeats):
    # --quick checks that the row runs: a 1 K target against the converged step's run, not
    # 0.1 K against a run at a tenth of it (13 of its 15 s)
    from sls_env.dem.calibration import CONVERGED_STEP_S

    comparison = (compare_with_paper_style(1, target_error_k=1.0, reference_step_s=CONVERGED_STEP_S) if quick
                  else compare_with_paper_style(repeats, target_error_k=0.1))
    return Row("c", f"paper scene runs/s at equal error ({comparison['engine_preset']} "
               f"{comparison['engine_error_k']:.3f} K vs paper-style Δt = {comparison['paper_step_s'] * 1e3:.3g} ms, "
               f"{comparison['paper_error_k']:.3f} K)", comparison["engine_runs_per_s"], comparison["paper_runs_per_s"],
               "paper-style", PAPER_SCENE)


def bed_step_rows(quick, repeats):
    rows = []
    bandwidth = memory_bandwidth_bytes_per_s(32 * 2**20 if quick else 256 * 2**20)
    sizes = [(10, 10)] if quick else [(25, 16), (50, 40), (100, 100)]
    for columns, layers in sizes:
        bed = large_bed_step(columns, layers, repeats, bandwidth)
        rows.append(Row("d", f"3D bed, {bed['particles']:.0e} particles: step {bed['step_s'] * 1e3:.2f} ms, "
                        f"floor {bed['floor_s'] * 1e3:.2f} ms at {bandwidth / 1e9:.1f} GB/s, resident "
                        f"{bed['resident_bytes'] / 2**20:.0f} MiB", bed["step_s"], bed["floor_s"], "bandwidth floor",
                        BED_STEP))
    return rows


def order_row(quick, repeats):
    columns, layers = (10, 10) if quick else (50, 40)
    order = particle_order_effect(columns, layers, repeats)
    (shuffled_s, shuffled_near), (ordered_s, ordered_near) = order["shuffled"], order["cell order"]
    return Row("order", f"3D bed, {columns * columns * layers:.0e} particles, one step: cell order "
               f"({ordered_near:.0%} of contacts within 64 entries) vs numbered at random ({shuffled_near:.0%})",
               1.0 / ordered_s, 1.0 / shuffled_s, "random order")


REGION_TOLERANCE_K = 0.05
"""The tolerance the region rows measure at, K: the default an active region would hold."""


def region_rows(quick):
    """The share of the bed an active region would integrate over an episode, for both
    far fields of :mod:`sls_env.cli.region`, on every task (median over seeds)."""
    rows = []
    seeds = (0,) if quick else (0, 1, 2, 3, 4)
    for env_id in ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1", "sls_env/LayerScan-v0"):
        shares = region_shares(env_id, REGION_TOLERANCE_K, seeds)
        reach = int(median(shares["reach"]))
        for far_field in ("frozen", "superposition"):
            mean = median(share.mean for share in shares[far_field]["halo"])
            end = median(share.end for share in shares[far_field]["halo"])
            rows.append(Row("region", f"{env_id.split('/')[1]}: share of the bed an active region holds at "
                            f"{REGION_TOLERANCE_K:g} K over a random-power episode, far field {far_field} "
                            f"(halo {reach} contacts; {end:.0%} at the episode's end)", mean, 1.0, "whole bed"))
    return rows


TRAINING_MODULES = ("torch", "stable_baselines3")
"""What rows e and f train with: the ``train`` extra (``pip install 'sls_env[train]'``)."""


def training_available():
    return all(importlib.util.find_spec(name) is not None for name in TRAINING_MODULES)


PPO_WORKLOADS = "sls_env.ppo_workloads"
"""The entry-point group through which the agents package (``sls_agents``, in
pyproject.toml) lends rows e and f and ``sls-study substeps`` their PPO training: it
trains through the agents' SB3 adapter, so sls_env finds it by name and imports nothing
of the agents."""


def ppo_workload(name):
    """The PPO workload ``name`` of :data:`PPO_WORKLOADS`, loaded; None without the train
    extra, or where no installed package declares it."""
    if not training_available():
        return None
    declared = entry_points(group=PPO_WORKLOADS, name=name)
    return next(iter(declared)).load() if declared else None


def _bound(target, ratio):
    return "–" if target is None else target.judge(ratio)


def format_rows(rows):
    lines = ["| | measurement | ours | baseline | ratio | target |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row.label} | {row.measurement} | {row.ours:.4g} | {row.baseline:.4g} ({row.baseline_name}) | "
                     f"{row.ratio:.3g} | {_bound(row.target, row.ratio)} |")
    return "\n".join(lines)


def format_summary(runs):
    """One table over several whole runs (lists of rows in the same order): each figure
    as the median over the runs and the ratio's range, ``median [min, max]``; the
    measurement text is the last run's, the target judged on the median."""
    lines = [f"| | measurement (last of {len(runs)} runs) | ours, median | baseline, median | "
             f"ratio, median [min, max] | target |", "|---|---|---|---|---|---|"]
    for same_row in zip(*runs):
        last = same_row[-1]
        ratios = [row.ratio for row in same_row]
        ours = median(row.ours for row in same_row)
        baseline = median(row.baseline for row in same_row)
        ratio = median(ratios)
        lines.append(f"| {last.label} | {last.measurement} | {ours:.4g} | {baseline:.4g} ({last.baseline_name}) | "
                     f"{ratio:.3g} [{min(ratios):.3g}, {max(ratios):.3g}] | {_bound(last.target, ratio)} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    summary, *rows = __doc__.split("\n\n")
    parser = argparse.ArgumentParser(
        prog="sls-bench",
        description=summary.replace("``sls-bench``: s", "S").rstrip(".") + ", printed as a Markdown table (about "
        "3 minutes on two cores; docs/performance.md explains each row).",
        epilog="\n\n".join(rows),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes, one repeat: checks that it runs")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats per figure (default: %(default)s)")
    parser.add_argument("--runs", type=int, default=1,
                        help="whole runs, one after the other; more than 1 prints each figure as the median over "
                        "the runs and each ratio's range (default: %(default)s)")
    parser.add_argument("--rows", default=",".join(GROUPS),
                        help="comma-separated row groups to measure, of " + ", ".join(GROUPS) + " (default: all)")
    args = parser.parse_args(argv)
    groups = tuple(name.strip() for name in args.rows.split(",") if name.strip())
    unknown = [name for name in groups if name not in GROUPS]
    if unknown or not groups:
        parser.error(f"--rows takes row groups among {', '.join(GROUPS)}; got {args.rows!r}")
    if args.repeats < 1:
        parser.error(f"--repeats must be a whole number ≥ 1, got {args.repeats}")
    if args.runs < 1:
        parser.error(f"--runs must be a whole number ≥ 1, got {args.runs}")
    if ("e" in groups or "f" in groups) and ppo_workload("ppo_steps_per_s") is None:
        print("sls-bench: rows e and f (SB3 PPO) left out: torch and stable-baselines3 come with the 'train' extra, "
              "pip install 'sls_env[train]'", file=sys.stderr)
    kept = "nothing was printed" if args.runs == 1 else "the whole runs printed above"
    with one_line_stops("sls-bench", kept=kept) as stop:
        runs = []
        for index in range(args.runs):
            runs.append(run(quick=args.quick, repeats=1 if args.quick else args.repeats, groups=groups))
            if args.runs > 1:
                print(f"run {index + 1} of {args.runs}:\n{format_rows(runs[-1])}\n", flush=True)
        print(format_rows(runs[0]) if args.runs == 1 else format_summary(runs))
        return 0
    return stop.status


if __name__ == "__main__":
    sys.exit(main())
