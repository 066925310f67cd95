"""A batch member's conductivity scale s_b: its contact conductances are s_b·G_ij, as in a
bed of material conductivity s_b·λ, and nothing else about the member changes."""

from dataclasses import replace

import numpy as np
import pytest

from sls_env.dem.domain import Box
from sls_env.dem.heat import ThermalSurroundings, padded_rows
from sls_env.dem.integrators import RKL2, make_integrator
from sls_env.dem.material import PA12
from sls_env.dem.mechanics import ContactMechanics
from sls_env.dem.paper import paper_scene
from sls_env.dem.particles import Particles
from sls_env.dem.scene import Scene
from sls_env.dem.simulator import Simulator

pytestmark = pytest.mark.xdist_group("conductivity_scale")
"""One worker for these tests: they share kernel signatures that compile for seconds each,
which two workers starting them at once on an empty cache would both compile."""

SCHEMES = {  # options, control interval (s), steps: a few ms of heating, kept short for the slow schemes
    "explicit_euler": ({}, None, 8),
    "substepped_euler": ({"max_step_s": 2.5e-4}, 1e-3, 4),
    "rkl2": ({}, 1e-3, 5),
    "backward_euler": ({}, 1e-3, 4),
    "crank_nicolson": ({}, 1e-3, 4),
    "exponential": ({}, 5e-4, 2),
}
BACKENDS = ("compiled", "numpy")
POWER_W = 1.7
SCALES = np.array([0.6, 1.0, 2.3])


def with_conductivity(scene, scale):
    """The scene with material conductivity scale·λ. The paper's contact conductance is
    λ_c = λ·2r, fixed when the scene is made (the constant model does not read λ back),
    so it is scaled with it; the walls' conductance λ_cb, also made from λ there, is
    not, as the conductivity scale leaves the walls alone."""
    material = replace(scene.material, conductivity_w_mk=scale * scene.material.conductivity_w_mk)
    return replace(scene, material=material,
                   conductance=replace(scene.conductance, constant_w_k=scale * scene.conductance.constant_w_k))


def make(scene, scheme, backend, batch_size=None):
    options, _, _ = SCHEMES[scheme]
    return Simulator(scene, integrator=make_integrator(scheme, **options), batch_size=batch_size, backend=backend)


def interval_s(scheme, scene, scales):
    """The scheme's control interval; explicit Euler's is 0.9 × the bound of the stiffest
    member (scale·G raises the conduction stiffness), which it must not exceed."""
    interval = SCHEMES[scheme][1]
    if interval is None:
        interval = 0.9 * min(Simulator(with_conductivity(scene, s)).stability_limit_s() for s in scales)
    return interval


def run(simulators, scheme, interval):
    for _ in range(SCHEMES[scheme][2]):
        for simulator in simulators:
            simulator.advance(interval, laser_power_w=POWER_W)


def stored_heat_j(simulator):
    return np.max(simulator.ledger.stored_heat_j(simulator.temperatures_k_view()))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_a_scaled_member_is_a_bed_of_scaled_conductivity(scheme, backend):
    scene = paper_scene(power_w=POWER_W)
    scale = 1.7
    interval = interval_s(scheme, scene, [scale])
    scaled = make(scene, scheme, backend)
    scaled.set_conductivity_scale(scale)
    reference = make(with_conductivity(scene, scale), scheme, backend)
    unscaled = make(scene, scheme, backend)
    run([scaled, reference, unscaled], scheme, interval)
    assert np.max(reference.temperature_k) - 443.15 > 10.0  # the laser heated the bed
    # the scale did change the result, by far more than the tolerance
    assert np.max(np.abs(scaled.temperature_k - unscaled.temperature_k)) > 1e-3
    np.testing.assert_allclose(scaled.temperature_k, reference.temperature_k, rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_members_at_different_scales_each_match_their_own_bed(scheme, backend):
    scene = paper_scene(power_w=POWER_W)
    interval = interval_s(scheme, scene, SCALES)
    batch = make(scene, scheme, backend, batch_size=len(SCALES))
    batch.set_conductivity_scale(SCALES)
    alone = [make(with_conductivity(scene, s), scheme, backend) for s in SCALES]
    run([batch, *alone], scheme, interval)
    stored = stored_heat_j(batch)
    for member, reference in enumerate(alone):
        np.testing.assert_allclose(batch.temperature_k[member], reference.temperature_k, rtol=0, atol=1e-9)
        # every boundary flow is booked as in the member's own bed
        for effect, heat_j in reference.ledger.entries_j.items():
            np.testing.assert_allclose(batch.ledger.entries_j[effect][member], heat_j[0], rtol=1e-9,
                                       atol=1e-14 * stored)
    hottest = batch.temperature_k.max(axis=1)
    assert hottest[0] > hottest[1] > hottest[2]  # the better conductor spreads the heat


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_the_ledger_closes_with_members_at_different_scales(scheme, backend):
    # conduction moves heat between particles and books nothing, at any scale
    scene = paper_scene(power_w=POWER_W)
    batch = make(scene, scheme, backend, batch_size=4)
    batch.set_conductivity_scale([0.3, 1.0, 2.0, 3.1])
    run([batch], scheme, interval_s(scheme, scene, [3.1]))
    assert np.max(np.abs(batch.energy_balance_error_j())) < 1e-13 * stored_heat_j(batch)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_all_ones_is_bit_identical_to_never_setting_it(scheme, backend):
    scene = paper_scene(power_w=POWER_W)
    interval = interval_s(scheme, scene, [1.0])
    never = make(scene, scheme, backend, batch_size=3)
    ones = make(scene, scheme, backend, batch_size=3)
    ones.set_conductivity_scale(1.0)
    run([never, ones], scheme, interval)
    np.testing.assert_array_equal(ones.temperatures_k_view(), never.temperatures_k_view())
    for effect, heat_j in never.ledger.entries_j.items():
        np.testing.assert_array_equal(ones.ledger.entries_j[effect], heat_j)
    np.testing.assert_array_equal(ones.conductivity_scale, np.ones(3))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scheme", ["explicit_euler", "substepped_euler", "rkl2", "exponential"])
def test_returning_to_all_ones_gives_back_the_unscaled_arithmetic(scheme, backend):
    # a run through distinct and shared scales, then all ones again, steps exactly as a
    # simulator that never had a scale, from the same temperatures (not so the θ-method:
    # a factorisation it keeps carries the radiative Jacobian of the temperatures it was
    # made at, so its bits depend on its history with or without a scale)
    scene = paper_scene(power_w=POWER_W)
    interval = interval_s(scheme, scene, [2.0])
    been_scaled = make(scene, scheme, backend, batch_size=3)
    for scale in ([0.5, 2.0, 1.0], 1.7, [1.0, 1.0, 1.3]):
        been_scaled.set_conductivity_scale(scale)
        been_scaled.advance(interval, laser_power_w=POWER_W)
    been_scaled.set_conductivity_scale([1.0, 1.0, 1.0])
    never = make(scene, scheme, backend, batch_size=3)
    start = been_scaled.temperature_k
    for simulator in (been_scaled, never):
        simulator.reset_temperatures(temperature_k=start)
    run([been_scaled, never], scheme, interval)
    np.testing.assert_array_equal(been_scaled.temperatures_k_view(), never.temperatures_k_view())
    for effect, heat_j in never.ledger.entries_j.items():
        np.testing.assert_array_equal(been_scaled.ledger.entries_j[effect], heat_j)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rkl2_stays_stable_for_a_member_at_three_times_the_conductivity_at_10_ms_steps(backend):
    # scale 3 triples the conduction stiffness: the member needs more stages (8 against
    # 6 at 10 ms), and a bound blind to the scale would take too few and blow up
    scene = paper_scene(power_w=POWER_W)
    batch = Simulator(scene, integrator=RKL2(), batch_size=2, backend=backend)
    batch.set_conductivity_scale([1.0, 3.0])
    alone = {s: Simulator(with_conductivity(scene, s), integrator=RKL2(), backend=backend) for s in (1.0, 3.0)}
    fine = Simulator(with_conductivity(scene, 3.0), integrator=RKL2(max_step_s=1e-4), backend=backend)
    for step in range(20):
        power = POWER_W if step < 10 else 0.0  # 100 ms of heating, 100 ms of cooling
        for simulator in (batch, *alone.values(), fine):
            simulator.advance(1e-2, laser_power_w=power)
        heated = batch.temperature_k[1] - 443.15
        assert heated.min() > -1e-6  # no undershoot below the preheat
        assert np.max(np.abs(batch.temperature_k[1] - fine.temperature_k)) < 0.05 * heated.max()
    assert alone[3.0].integrator.stages_taken > alone[1.0].integrator.stages_taken
    assert batch.integrator.stages_taken == alone[3.0].integrator.stages_taken
    np.testing.assert_allclose(batch.temperature_k[1], alone[3.0].temperature_k, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.temperature_k[0], alone[1.0].temperature_k, rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_each_member_s_stability_bound_is_that_of_its_own_bed(backend):
    scene = paper_scene(power_w=POWER_W)
    batch = Simulator(scene, batch_size=len(SCALES), backend=backend)
    batch.set_conductivity_scale(SCALES)
    batch.advance(1e-4, laser_power_w=[5.0, 20.0, 60.0])  # hot surfaces: the radiative part counts too
    model = batch.heat_model
    limits = model.member_stability_limits_s(batch.temperatures_k_view())
    for member, scale in enumerate(SCALES):
        alone = Simulator(with_conductivity(scene, scale), backend=backend)
        alone.reset_temperatures(temperature_k=batch.temperature_k[member])
        np.testing.assert_allclose(limits[member], alone.stability_limit_s(), rtol=1e-12)
    assert limits[2] < limits[1] < limits[0]
    assert batch.stability_limit_s() == limits.min()


def test_the_mask_sets_only_the_members_it_names_and_resets_keep_the_scales():
    simulator = Simulator(paper_scene(), integrator=RKL2(), batch_size=4)
    np.testing.assert_array_equal(simulator.conductivity_scale, np.ones(4))
    simulator.set_conductivity_scale([2.0, 3.0, 4.0, 5.0], members=np.array([False, True, False, True]))
    np.testing.assert_array_equal(simulator.conductivity_scale, [1.0, 3.0, 1.0, 5.0])
    simulator.set_conductivity_scale(0.5, members=np.array([True, False, False, False]))
    np.testing.assert_array_equal(simulator.conductivity_scale, [0.5, 3.0, 1.0, 5.0])
    # or one value per masked member, in member order
    simulator.set_conductivity_scale([6.0, 7.0], members=np.array([False, True, False, True]))
    np.testing.assert_array_equal(simulator.conductivity_scale, [0.5, 6.0, 1.0, 7.0])
    simulator.set_conductivity_scale([3.0, 5.0], members=np.array([False, True, False, True]))
    returned = simulator.conductivity_scale
    returned[:] = 9.0  # a copy: writing to it changes nothing
    np.testing.assert_array_equal(simulator.conductivity_scale, [0.5, 3.0, 1.0, 5.0])
    simulator.advance(1e-3, laser_power_w=POWER_W)
    simulator.reset_temperatures(np.array([True, True, False, False]))
    simulator.reset_temperatures()
    np.testing.assert_array_equal(simulator.conductivity_scale, [0.5, 3.0, 1.0, 5.0])
    # and the physics still follows them after the resets, changed in part as an env does
    simulator.set_conductivity_scale(np.full(4, 2.0), members=np.array([False, False, True, False]))
    scales = simulator.conductivity_scale
    alone = [Simulator(with_conductivity(paper_scene(), s), integrator=RKL2()) for s in scales]
    for other in (simulator, *alone):
        for _ in range(3):
            other.advance(1e-3, laser_power_w=POWER_W)
    for member, reference in enumerate(alone):
        np.testing.assert_allclose(simulator.temperature_k[member], reference.temperature_k, rtol=0, atol=1e-9)


def test_without_a_batch_the_scale_is_one_value():
    simulator = Simulator(paper_scene(), integrator=RKL2())
    simulator.set_conductivity_scale(np.array([2.0]))
    np.testing.assert_array_equal(simulator.conductivity_scale, [2.0])
    simulator.set_conductivity_scale(2.5)
    np.testing.assert_array_equal(simulator.conductivity_scale, [2.5])


BAD_SCALES = [np.nan, 0.0, -1.0, np.inf, -np.inf, [1.0, 2.0], [1.0, np.nan, 2.0], [1.0, 0.0, 2.0],
              [[1.0, 1.0, 1.0]], "fast", None, [1.0, 2.0, 3.0, 4.0]]


@pytest.mark.parametrize("bad", BAD_SCALES, ids=repr)
def test_a_bad_scale_is_refused_and_changes_nothing(bad):
    scene = paper_scene(power_w=POWER_W)
    simulator = Simulator(scene, integrator=RKL2(), batch_size=3)
    simulator.set_conductivity_scale([0.5, 1.0, 2.0])
    with pytest.raises(ValueError) as error:
        simulator.set_conductivity_scale(bad)
    message = str(error.value)
    assert "conductivity_scale" in message and repr(bad) in message and "positive" in message and "(3,)" in message
    np.testing.assert_array_equal(simulator.conductivity_scale, [0.5, 1.0, 2.0])
    untouched = Simulator(scene, integrator=RKL2(), batch_size=3)
    untouched.set_conductivity_scale([0.5, 1.0, 2.0])
    for other in (simulator, untouched):  # still usable, and stepping as if never asked
        other.advance(1e-3, laser_power_w=POWER_W)
    np.testing.assert_array_equal(simulator.temperatures_k_view(), untouched.temperatures_k_view())


@pytest.mark.parametrize("mask", [np.array([True, False]), np.array([1, 0, 1]), [True, False, True, False]], ids=repr)
def test_a_bad_member_mask_is_refused_and_changes_nothing(mask):
    simulator = Simulator(paper_scene(), batch_size=3)
    with pytest.raises(ValueError) as error:
        simulator.set_conductivity_scale(2.0, members=mask)
    assert "members" in str(error.value) and "boolean mask" in str(error.value)
    np.testing.assert_array_equal(simulator.conductivity_scale, np.ones(3))


def test_with_a_mask_values_of_neither_batch_nor_mask_length_are_refused():
    simulator = Simulator(paper_scene(), batch_size=4)
    mask = np.array([True, False, True, False])
    with pytest.raises(ValueError) as error:
        simulator.set_conductivity_scale([2.0, 3.0, 4.0], members=mask)
    assert "conductivity_scale" in str(error.value) and "(4,)" in str(error.value) and "(2,)" in str(error.value)
    with pytest.raises(ValueError, match="conductivity_scale"):
        simulator.set_conductivity_scale([2.0, -3.0], members=mask)
    np.testing.assert_array_equal(simulator.conductivity_scale, np.ones(4))


def test_the_walls_convection_radiation_and_laser_are_not_scaled():
    # a bed without contacts has nothing to scale: every member steps as if at 1
    scene = paper_scene(power_w=POWER_W, effects=("wall_conduction", "convection", "radiation", "laser"))
    scaled = Simulator(scene, integrator=RKL2(), batch_size=2)
    scaled.set_conductivity_scale([0.5, 4.0])
    plain = Simulator(scene, integrator=RKL2(), batch_size=2)
    for simulator in (scaled, plain):
        for _ in range(3):
            simulator.advance(1e-3, laser_power_w=POWER_W)
    np.testing.assert_array_equal(scaled.temperatures_k_view(), plain.temperatures_k_view())
    np.testing.assert_array_equal(scaled.conductivity_scale, [0.5, 4.0])


def test_the_split_operator_gives_back_m_exactly():
    # −diag(g + hA) and −L laid out in M's own entries: their sum is M bit for bit, so a
    # shared scale of 1 would be M itself, and −L alone is the conduction Laplacian
    model = Simulator(paper_scene()).heat_model
    parts = model._conduction_parts()
    matrix = model.linear_operator_w_k()
    np.testing.assert_array_equal(parts["boundary"] + 1.0 * parts["conduction"], matrix.data)
    assert abs(parts["conduction_matrix"] + model.laplacian).max() == 0.0
    column, conduction, boundary = model._padded_parts()
    unit_column, unit_value = padded_rows(matrix, matrix.shape[0])
    np.testing.assert_array_equal(column, unit_column)
    np.testing.assert_array_equal(boundary + conduction, unit_value)
    np.testing.assert_array_equal(model.linear_operator_w_k(1.0).data, matrix.data)
    doubled = model.linear_operator_w_k(2.0) - matrix  # the extra −L, to the rounding of the subtraction
    laplacian = model.laplacian.toarray()
    np.testing.assert_allclose(doubled.toarray(), -laplacian, rtol=0, atol=1e-12 * np.abs(laplacian).max())


def test_distinct_scales_have_no_single_operator():
    simulator = Simulator(paper_scene(), batch_size=2)
    simulator.set_conductivity_scale([1.0, 2.0])
    groups = simulator.heat_model.conductivity_groups()
    assert [scale for scale, _ in groups] == [1.0, 2.0] and [list(m) for _, m in groups] == [[0], [1]]
    with pytest.raises(ValueError, match="conductivity_scale"):
        simulator.heat_model.linear_operator_w_k()


def test_a_scale_set_for_one_batch_size_is_refused_for_another():
    simulator = Simulator(paper_scene(), integrator=RKL2(), batch_size=2)
    simulator.set_conductivity_scale([1.0, 2.0])
    three = np.full((simulator.particles.count, 3), 443.15)
    with pytest.raises(ValueError, match="conductivity scale was set for 2"):
        simulator.integrator.advance(simulator.heat_model, three, 1e-3, None, simulator.ledger)


def moving_pair_scene(conductance_w_k=1.4e-5):
    """Two spheres thrown at each other, one hot: conduction while they touch."""
    radius = 25e-6
    particles = Particles.spheres([[1e-4, 2e-4], [1e-4 + 2 * radius + 1e-7, 2e-4]], radius, PA12.density_kg_m3)
    particles.velocities_m_s[:] = [[0.01, 0.0], [-0.01, 0.0]]
    return Scene(
        particles=particles,
        box=Box((0.0, 0.0), (4e-4, 4e-4)),
        material=PA12,
        surroundings=ThermalSurroundings(300.0, 300.0),
        initial_temperature_k=np.array([400.0, 300.0]),
        effects=("contact_forces", "conduction"),
        mechanics=ContactMechanics(normal_stiffness_n_m=50.0, friction_coefficient=0.0),
        conductance=replace(paper_scene().conductance, constant_w_k=conductance_w_k),
    )


def test_a_moving_bed_keeps_its_scale_through_every_re_assembly():
    scaled = Simulator(moving_pair_scene())
    scaled.set_conductivity_scale(2.5)
    reference = Simulator(moving_pair_scene(2.5 * 1.4e-5))
    plain = Simulator(moving_pair_scene())
    for simulator in (scaled, reference, plain):
        simulator.advance(2e-5)
    assert np.ptp(plain.temperature_k) < 100.0 - 1e-3  # they touched and exchanged heat
    np.testing.assert_allclose(scaled.temperature_k, reference.temperature_k, rtol=0, atol=1e-9)
    assert np.max(np.abs(scaled.temperature_k - plain.temperature_k)) > 1e-4
