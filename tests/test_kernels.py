"""The compiled kernels compute what the numpy expressions compute, and book the same heat."""

from dataclasses import replace

import numba
import numpy as np
import pytest

from sls_env.dem import kernels
from sls_env.dem.heat import padded_rows, unpadded_rows
from sls_env.dem.integrators import RKL2, ExplicitEuler, SubsteppedEuler
from sls_env.dem.paper import paper_scene
from sls_env.dem.simulator import Simulator

pytestmark = pytest.mark.xdist_group("kernels")
"""One worker for these tests: they share kernel signatures that compile for seconds each,
which two workers starting them at once on an empty cache would both compile."""

SCHEMES = {
    "explicit_euler": (ExplicitEuler, 5e-4),
    "substepped_euler": (lambda: SubsteppedEuler(max_step_s=2.5e-4), 1e-3),
    "rkl2": (RKL2, 1e-3),
}


def twin_runs(scheme, batch_size, steps=12, scene=None):
    make, interval = SCHEMES[scheme]
    scene = paper_scene() if scene is None else scene
    runs = {backend: Simulator(scene, integrator=make(), batch_size=batch_size, backend=backend)
            for backend in ("compiled", "numpy")}
    powers = 1.7 if batch_size is None else np.linspace(0.0, 2.0, batch_size)
    for simulator in runs.values():
        for _ in range(steps):
            simulator.advance(interval, laser_power_w=powers)
    return runs["compiled"], runs["numpy"]


@pytest.mark.parametrize("batch_size", [None, 3, 64])
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_compiled_and_numpy_backends_agree_to_round_off(scheme, batch_size):
    compiled, reference = twin_runs(scheme, batch_size)
    heated = np.max(reference.temperature_k) - 443.15
    assert heated > 10.0  # the laser did heat the bed, so the comparison means something
    np.testing.assert_allclose(compiled.temperature_k, reference.temperature_k, rtol=0, atol=1e-9)
    assert_same_books(compiled, reference)


def assert_same_books(compiled, reference):
    """Same effects booked, each within round-off of the stored heat Σ C T (the scale the
    energy checks judge round-off against: the kernels sum the wall and convection
    flows as T_w·Σg − Σg·T, a different rounding of the same number)."""
    stored = np.max(reference.ledger.stored_heat_j(reference._temperature_k))
    assert sorted(compiled.ledger.entries_j) == sorted(reference.ledger.entries_j)
    for effect, heat in reference.ledger.entries_j.items():
        np.testing.assert_allclose(compiled.ledger.entries_j[effect], heat, rtol=1e-9, atol=1e-14 * stored)
    assert np.max(np.abs(compiled.energy_balance_error_j())) < 1e-13 * stored


@pytest.mark.parametrize("threaded", [False, True])
def test_the_threaded_pass_computes_what_the_serial_one_does(threaded):
    from sls_env.dem.integrators import _laser_arrays

    simulator = Simulator(paper_scene(), batch_size=5)
    simulator.advance(1e-3, laser_power_w=np.linspace(0.5, 2.0, 5))
    operator = simulator.heat_model.kernel_operator()
    deposit = simulator._laser_deposit_w()
    laser = _laser_arrays(deposit, 5)
    source = simulator._temperature_k
    results = []
    for mode in (None, threaded):  # None: the serial pass the envs' beds take
        out, flows = np.empty_like(source), np.zeros((4, 5))
        kernels._heat_pass(operator, *laser, source, 1e-4, True, out, flows, 1e-4, mode)
        results.append((out, flows))
    np.testing.assert_allclose(results[1][0], results[0][0], rtol=0, atol=1e-11)
    # the wall flows here are T_w·Σg − Σg·T of a bed at the wall temperature: zero up to
    # the rounding of the gross term, which the threads' summation order changes
    scalars = operator.scalars
    gross_j = 1e-4 * scalars[kernels.WALL_K] * scalars[kernels.WALL_SUM]
    np.testing.assert_allclose(results[1][1], results[0][1], rtol=1e-12, atol=1e-13 * gross_j)


def test_a_serial_pass_leaves_the_threaded_rows_out_of_its_compiled_code():
    """A bed too small for threads passes ``threaded=None``, and the pass compiled for it
    calls the serial rows only: compiling the threaded ones as well cost 5–6 s of every
    signature's cold start."""
    from sls_env.dem.integrators import _laser_arrays, _threaded

    simulator = Simulator(paper_scene(), batch_size=2)
    source = simulator._temperature_k
    assert _threaded(source.shape[0]) is None
    out, flows = np.empty_like(source), np.zeros((4, 2))
    # compiled here, uncached: a pass loaded from the kernel cache has no LLVM code to read
    options = {name: value for name, value in kernels._heat_pass.targetoptions.items() if name != "cache"}
    fresh = numba.njit(**options)(kernels._heat_pass.py_func)
    fresh(simulator.heat_model.kernel_operator(), *_laser_arrays(None, 2), source, 1e-4, True, out, flows, 1e-4, None)
    code = fresh.inspect_llvm(fresh.signatures[0])
    assert "7kernels10_heat_rows" in code  # numba's mangled name of the serial rows
    assert "heat_rows_threaded" not in code


def test_substep_counts_match_between_backends():
    compiled, reference = twin_runs("substepped_euler", None, steps=5)
    assert compiled.integrator.substeps_taken == reference.integrator.substeps_taken == 20
    compiled, reference = twin_runs("rkl2", 2, steps=5)
    assert compiled.integrator.stages_taken == reference.integrator.stages_taken


def test_a_scene_without_radiation_packs_no_radiating_particle():
    simulator = Simulator(paper_scene(effects=("conduction", "laser", "convection")))
    operator = simulator.heat_model.kernel_operator()
    assert operator.scalars[kernels.RADIATES] == 0.0 and operator.radiation_index.size == 0
    assert np.all(operator.boundary_coefficient[:, 3] == 0.0)
    simulator.advance(1e-3, laser_power_w=1.7)
    assert "radiation" not in simulator.ledger.entries_j and "wall_conduction" not in simulator.ledger.entries_j


def test_the_deposit_heats_as_the_simulator_does_and_books_its_dense_heat_as_its_total():
    simulator = Simulator(paper_scene())
    direct = Simulator(paper_scene())
    simulator.advance(1e-3, laser_power_w=1.2)
    deposit = direct._laser_deposit_w()
    deposit.power_w = np.array([1.2])
    direct._temperature_k = direct.integrator.advance(direct.heat_model, direct._temperature_k, 1e-3, deposit,
                                                      direct.ledger)
    np.testing.assert_allclose(direct._temperature_k[:, 0], simulator.temperature_k, rtol=0, atol=1e-12)
    heat_w = np.zeros((direct.particles.count, 1))
    deposit.add_to(heat_w)
    np.testing.assert_allclose(heat_w.sum(axis=0), deposit.total_w, rtol=1e-14)


def test_equal_width_rows_reproduce_the_sparse_product():
    simulator = Simulator(paper_scene())
    matrix = simulator.heat_model.linear_operator_w_k()
    column, value = padded_rows(matrix, matrix.shape[0])
    rows_lengths = np.diff(matrix.indptr)
    assert column.shape == (rows_lengths.max(), matrix.shape[0])
    x = np.random.default_rng(0).uniform(400, 600, matrix.shape[0])
    np.testing.assert_allclose((value * x[column]).sum(axis=0), matrix @ x, rtol=1e-13)


def test_unpadded_rows_hold_the_padded_slots_in_their_order():
    matrix = Simulator(paper_scene()).heat_model.linear_operator_w_k()
    column, value = padded_rows(matrix, matrix.shape[0])
    start, row_column, row_value = unpadded_rows(matrix, matrix.shape[0])
    lengths = np.diff(start.astype(np.int64))
    assert lengths.sum() == matrix.nnz and lengths.max() == column.shape[0] > lengths.min()
    for i in range(matrix.shape[0]):
        entries = slice(start[i], start[i + 1])
        np.testing.assert_array_equal(row_column[entries], column[:lengths[i], i])
        np.testing.assert_array_equal(row_value[entries], value[:lengths[i], i])
        # the padding a single member's pass runs through adds nothing
        assert np.all(value[lengths[i]:, i] == 0.0)


@pytest.mark.parametrize("scale", [1.0, 1.7])
def test_a_batch_pass_over_unpadded_rows_is_each_members_padded_pass_bit_for_bit(scale):
    from sls_env.dem.integrators import _laser_arrays

    members = 6  # one block of four members and two left over
    simulator = Simulator(paper_scene(), batch_size=members)
    simulator.heat_model.set_conductivity_scale(np.full(members, scale))
    simulator.advance(1e-3, laser_power_w=np.linspace(0.5, 2.0, members))
    operator = simulator.heat_model.kernel_operator()
    source = simulator._temperature_k
    assert np.ptp(source, axis=1).max() > 1.0  # the members differ
    out, flows = np.empty_like(source), np.zeros((4, members))
    kernels._heat_pass(operator, *_laser_arrays(None, members), source, 1e-4, True, out, flows, 1e-4, False)
    for b in range(members):
        column = np.ascontiguousarray(source[:, b:b + 1])
        out_b, flows_b = np.empty_like(column), np.zeros((4, 1))
        kernels._heat_pass(operator, *_laser_arrays(None, 1), column, 1e-4, True, out_b, flows_b, 1e-4, False)
        np.testing.assert_array_equal(out[:, b], out_b[:, 0])
        np.testing.assert_array_equal(flows[:, b], flows_b[:, 0])


@pytest.mark.parametrize("distinct", [False, True])
@pytest.mark.parametrize("members", [8, 13])
def test_a_members_heat_pass_does_not_depend_on_its_place_in_the_batch(members, distinct):
    """A batch's first eight members run in eight vector lanes of their own, the rest four
    at a time and one by one: the same members in the reverse order, with the same
    conductivity scales, give the same rates and books to round-off (the vector lanes
    may fuse a radiated heat's multiply-add where the scalar code does not: a few ulp)."""
    from sls_env.dem.integrators import _laser_arrays

    def heat_pass(order):
        simulator = Simulator(paper_scene(), batch_size=members)
        scale = np.linspace(0.8, 1.6, members) if distinct else np.full(members, 1.3)
        simulator.heat_model.set_conductivity_scale(scale[order])
        simulator.advance(1e-3, laser_power_w=np.linspace(0.5, 2.0, members)[order])
        source = simulator._temperature_k
        out, flows = np.empty_like(source), np.zeros((4, members))
        kernels._heat_pass(simulator.heat_model.kernel_operator(), *_laser_arrays(None, members), source, 1e-4,
                           True, out, flows, 1e-4, False)
        return source, out, flows

    forward, reverse = np.arange(members), np.arange(members)[::-1]
    source, out, flows = heat_pass(forward)
    assert np.ptp(source, axis=1).max() > 1.0  # the members differ
    source_r, out_r, flows_r = heat_pass(reverse)
    np.testing.assert_array_equal(source_r[:, reverse], source)
    np.testing.assert_allclose(out_r[:, reverse], out, rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(flows_r[:, reverse], flows, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("members", [1, 3, 6, 8])
def test_member_extremes_and_hottest_are_numpys_column_extremes(members):
    rng = np.random.default_rng(members)
    values = rng.normal(450.0, 30.0, (1201, members))
    out = np.empty((2, members))
    kernels.member_extremes(values, out)
    np.testing.assert_array_equal(out, [values.max(axis=0), values.min(axis=0)])
    operator = Simulator(paper_scene()).heat_model.kernel_operator()
    temperature = rng.normal(450.0, 30.0, (operator.inverse_capacity.shape[0], members))
    hottest = np.empty(members)
    kernels.member_hottest_k(temperature, operator, hottest)
    ambient = operator.scalars[kernels.AMBIENT_FOURTH] ** 0.25
    expected = np.maximum(temperature[operator.radiation_index].max(axis=0), ambient)
    assert operator.radiation_index.size and np.any(expected > ambient)
    np.testing.assert_array_equal(hottest, expected)


def test_a_batchs_stability_limits_are_each_members_own():
    operator = Simulator(paper_scene()).heat_model.kernel_operator()
    hottest = np.array([450.0, 900.0, 1500.0, 3000.0, 460.0, 2200.0])  # a block of four and two left over
    limits = np.empty(hottest.size)
    kernels.member_limits_at_s(hottest, operator, limits)
    for b in range(hottest.size):
        alone = np.empty(1)
        kernels.member_limits_at_s(hottest[b:b + 1], operator, alone)
        np.testing.assert_allclose(limits[b], alone[0], rtol=1e-15, atol=0)
    assert np.all(np.diff(limits[:4]) < 0)  # hotter members radiate faster: shorter bounds


def test_all_finite_finds_any_nan_or_infinity():
    values = np.full((50, 3), 443.15)
    assert kernels.all_finite(values)
    for bad in (np.nan, np.inf, -np.inf):
        broken = values.copy()
        broken[17, 2] = bad
        assert not kernels.all_finite(broken)
        assert not kernels.all_finite(np.asfortranarray(broken))


def test_unknown_backend_names_the_choices():
    with pytest.raises(ValueError) as error:
        Simulator(paper_scene(), backend="fortran")
    assert "backend" in str(error.value) and "'fortran'" in str(error.value) and "'compiled'" in str(error.value)


def test_backends_agree_on_a_3d_bed_with_walls_on_every_side():
    from sls_env.dem.beds import regular_bed_3d
    from sls_env.dem.material import PA12

    base = paper_scene()
    particles, box = regular_bed_3d(PA12.density_kg_m3, 12, 8, 4)
    scene = replace(base, particles=particles, box=box,
                    laser=replace(base.laser, center_m=(0.3e-3, 0.2e-3), radius_m=100e-6))
    compiled, reference = twin_runs("substepped_euler", 2, steps=6, scene=scene)
    assert np.count_nonzero(compiled.wall_conductance_w_k) < particles.count  # walls touch only some
    np.testing.assert_allclose(compiled.temperature_k, reference.temperature_k, rtol=0, atol=1e-9)
    assert_same_books(compiled, reference)


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_an_rkl2_member_takes_its_own_stages_whatever_its_batch(backend):
    # a 60 W member heats to thousands of kelvin, where radiation shortens the bound and
    # RKL2 needs more stages; its 0.5 W neighbour must not take them too
    scene = paper_scene()
    batch = Simulator(scene, integrator=RKL2(), batch_size=2, backend=backend)
    alone = Simulator(scene, integrator=RKL2(), backend=backend)
    for _ in range(30):
        batch.advance(1e-3, laser_power_w=[60.0, 0.5])
        alone.advance(1e-3, laser_power_w=0.5)
    assert batch.temperature_k[0].max() > 2000.0
    assert batch.integrator.stages_taken > alone.integrator.stages_taken == 60
    np.testing.assert_allclose(batch.temperature_k[1], alone.temperature_k, rtol=0, atol=1e-10)


def test_backends_agree_when_members_need_different_stage_counts():
    scene = paper_scene()
    runs = {backend: Simulator(scene, integrator=RKL2(), batch_size=3, backend=backend)
            for backend in ("compiled", "numpy")}
    for simulator in runs.values():
        for _ in range(20):
            simulator.advance(1e-3, laser_power_w=[60.0, 0.5, 10.0])
    compiled, reference = runs["compiled"], runs["numpy"]
    assert compiled.integrator.stages_taken == reference.integrator.stages_taken > 40
    np.testing.assert_allclose(compiled.temperature_k, reference.temperature_k, rtol=1e-12, atol=1e-9)
    assert_same_books(compiled, reference)


def test_scalars_are_packed_by_name_in_the_kernels_order():
    values = {name: float(index) for index, name in enumerate(kernels.SCALAR_NAMES)}
    scalars = kernels.pack_scalars(**dict(reversed(list(values.items()))))
    assert scalars[kernels.WALL_K] == values["wall_temperature_k"]
    assert scalars[kernels.RADIATIVE_RATE_MAX] == values["radiative_rate_max"]
    np.testing.assert_array_equal(scalars, np.arange(len(kernels.SCALAR_NAMES)))
    with pytest.raises(ValueError, match="missing: radiates"):
        kernels.pack_scalars(**{name: value for name, value in values.items() if name != "radiates"})
    with pytest.raises(ValueError, match="unknown scalars emissivity; the kernels' scalars are wall_temperature_k"):
        kernels.pack_scalars(**values, emissivity=0.9)
