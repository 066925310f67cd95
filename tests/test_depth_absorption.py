"""Beer–Lambert absorption through the bed's depth (effect ``depth_absorption``) against
closed forms: a column of spheres, two overlapping spheres, a simple-cubic bed; the beam's
power accounted for to round-off on a powder bed dropped by the engine; the ledger closed
with the effect on; and a scene without it never running its code."""

from dataclasses import replace

import numpy as np
import pytest
from helpers import RADIUS_M, assert_message_names

from sls_env.dem import absorption
from sls_env.dem import scene as scene_module
from sls_env.dem.absorption import DepthAbsorption, DepthFootprint
from sls_env.dem.beds import regular_bed_3d
from sls_env.dem.geometry import visible_fraction_from_above
from sls_env.dem.laser import Laser, LaserDeposit
from sls_env.dem.material import PA12
from sls_env.dem.packing import packed_bed_3d
from sls_env.dem.paper import paper_scene
from sls_env.dem.ray_sums import fixed_point
from sls_env.dem.simulator import Simulator

DIAMETER_M = 2.0 * RADIUS_M


def footprint(positions_m, radii_m, beam_radius_m, center_m, **parameters):
    positions_m = np.asarray(positions_m, dtype=float)
    radii_m = np.broadcast_to(np.asarray(radii_m, dtype=float), (len(positions_m),)).copy()
    laser = Laser(radius_m=beam_radius_m, center_m=tuple(center_m))
    return DepthFootprint(laser, DepthAbsorption(**parameters), positions_m, radii_m,
                          visible_fraction_from_above(positions_m, radii_m))


def column_m(count):
    """``count`` touching spheres stacked along z on the floor, their axis at x = y = r."""
    return np.stack([np.full(count, RADIUS_M), np.full(count, RADIUS_M), RADIUS_M + DIAMETER_M * np.arange(count)], 1)


def shares_by_particle(fp, center_m, count):
    particle, _, share = fp.absorbed_share(np.asarray(center_m)[None, :])
    dense = np.zeros(count)
    dense[particle] = share
    return dense


# ---------------------------------------------------------------------- oracles
def test_a_column_absorbs_each_rays_power_sphere_by_sphere_as_beer_lambert_says():
    # a beam narrower than a sphere: each ray at offset ρ from the axis crosses every
    # sphere along the chord ℓ(ρ) = 2√(r² − ρ²), so sphere k takes A·e^{−(k−1)ℓ/δ}(1 − e^{−ℓ/δ})
    count, extinction, absorptance = 10, 60e-6, 0.95
    fp = footprint(column_m(count), RADIUS_M, 10e-6, (RADIUS_M, RADIUS_M), absorptance=absorptance,
                   solid_extinction_length_m=extinction, rays_per_beam_radius=4)
    center = np.array([RADIUS_M, RADIUS_M])
    rays = fp.beam_rays_m(center)
    assert len(rays) == fp.rays_per_beam > 40
    chord = 2.0 * np.sqrt(RADIUS_M**2 - np.sum((rays - center) ** 2, axis=1))
    from_top = np.arange(count)[:, None]
    expected = absorptance * np.mean(np.exp(-from_top * chord / extinction) * (1.0 - np.exp(-chord / extinction)),
                                     axis=1)
    computed = shares_by_particle(fp, center, count)[::-1]  # particle 0 is the lowest
    np.testing.assert_allclose(computed, expected, rtol=1e-12)
    balance = fp.beam_balance(center[None, :])
    assert balance.reflected[0] == pytest.approx(1.0 - absorptance, rel=1e-13)
    assert balance.transmitted[0] == pytest.approx(absorptance * np.mean(np.exp(-count * chord / extinction)),
                                                   rel=1e-12)


def test_a_thin_beam_down_a_column_takes_the_textbook_exponential_layer_by_layer():
    # r_l = r/100: every ray's chord is within (r_l/r)²/2 = 5e-5 of the diameter d, so the
    # shares are the ρ → 0 law to 5e-5 · (n d/δ) ≈ 5e-4
    count, extinction, reflectance = 10, 60e-6, 0.05
    fp = footprint(column_m(count), RADIUS_M, RADIUS_M / 100, (RADIUS_M, RADIUS_M), absorptance=1.0 - reflectance,
                   solid_extinction_length_m=extinction, rays_per_beam_radius=1)
    computed = shares_by_particle(fp, np.array([RADIUS_M, RADIUS_M]), count)[::-1]
    k = np.arange(1, count + 1)
    law = (1.0 - reflectance) * np.exp(-(k - 1) * DIAMETER_M / extinction) * (1.0 - np.exp(-DIAMETER_M / extinction))
    np.testing.assert_allclose(computed, law, rtol=5e-4)
    total = (1.0 - reflectance) * (1.0 - np.exp(-count * DIAMETER_M / extinction))
    assert computed.sum() == pytest.approx(total, rel=5e-5)


def test_where_two_spheres_overlap_the_shared_path_is_crossed_once():
    # two spheres 1.5 r apart along z: a ray down the axis is in solid from the top of the
    # upper to the bottom of the lower, 3.5 r, of which the upper takes its diameter 2 r
    extinction = 40e-6
    positions = [[RADIUS_M, RADIUS_M, RADIUS_M], [RADIUS_M, RADIUS_M, 2.5 * RADIUS_M]]
    fp = footprint(positions, RADIUS_M, RADIUS_M / 100, (RADIUS_M, RADIUS_M), absorptance=1.0,
                   solid_extinction_length_m=extinction, rays_per_beam_radius=1)
    lower, upper = shares_by_particle(fp, np.array([RADIUS_M, RADIUS_M]), 2)
    assert upper == pytest.approx(1.0 - np.exp(-2.0 * RADIUS_M / extinction), rel=1e-4)
    assert lower == pytest.approx(np.exp(-2.0 * RADIUS_M / extinction) - np.exp(-3.5 * RADIUS_M / extinction), rel=1e-4)


CUBIC_LAYERS = 14


@pytest.fixture(scope="module")
def cubic_bed():
    particles, box = regular_bed_3d(PA12.density_kg_m3, 20, 20, CUBIC_LAYERS)
    return particles, box


def cubic_layer_shares(particles, fp, center):
    particle, _, share = fp.absorbed_share(center[None, :])
    layer_from_top = (CUBIC_LAYERS - 1
                      - np.round((particles.positions_m[particle, 2] - RADIUS_M) / DIAMETER_M).astype(int))
    return np.bincount(layer_from_top, weights=share, minlength=CUBIC_LAYERS)


def test_a_cubic_beds_solid_path_fraction_is_its_mean_chord_over_its_depth(cubic_bed):
    # a ray through a column of L spheres at offset ρ spans (L − 1)·2r + ℓ(ρ) and is in
    # solid for L·ℓ(ρ); the mean chord over a disc is 4r/3, so φ_ray = 2L / (3L − 1)
    particles, box = cubic_bed
    fp = footprint(particles.positions_m, particles.radii_m, 200e-6, box.size_m[:2] / 2)
    assert fp.solid_path_fraction == pytest.approx(2 * CUBIC_LAYERS / (3 * CUBIC_LAYERS - 1), rel=1e-3)
    assert fp.solid_extinction_length_m == pytest.approx(fp.solid_path_fraction * 140e-6, rel=1e-15)


@pytest.mark.parametrize("penetration_m", [80e-6, 140e-6, 200e-6])
def test_a_cubic_bed_absorbs_layer_by_layer_as_its_chord_distribution_and_beer_lambert_say(cubic_bed, penetration_m):
    # A ray meets the columns with its offset ρ uniform over a disc: s = ℓ/d = √(1 − ρ²/r²)
    # has density 2s on [0, 1], and the power left after k layers is
    # f(k) = ⟨e^{−k a s}⟩ = 2(1 − e^{−ka}(1 + ka))/(ka)², a = d/δ_s. Layer k takes
    # f(k−1) − f(k) of what entered. The rays sample ρ on a grid 6 µm apart: 2.5 %.
    particles, box = cubic_bed
    center = box.size_m[:2] / 2
    fp = footprint(particles.positions_m, particles.radii_m, 200e-6, center, bed_penetration_depth_m=penetration_m)
    per_layer = cubic_layer_shares(particles, fp, center)
    a = DIAMETER_M / fp.solid_extinction_length_m
    k = np.arange(CUBIC_LAYERS + 1) * a
    left = np.ones_like(k)
    left[1:] = 2.0 * (1.0 - np.exp(-k[1:]) * (1.0 + k[1:])) / k[1:] ** 2
    expected = left[:-1] - left[1:]
    np.testing.assert_allclose(per_layer / per_layer.sum(), expected / expected.sum(), rtol=0.025)


@pytest.mark.parametrize("penetration_m", [80e-6, 140e-6, 200e-6])
def test_a_cubic_bed_absorbs_as_exp_of_minus_depth_over_the_literature_penetration_depth(cubic_bed, penetration_m):
    # the decay length fitted to the layers within 2·δ_bed of the top (where 1 − e⁻² = 86 %
    # of the power goes) is δ_bed to 5 %: δ_s = φ_ray·δ_bed matches the mean extinction.
    # Deeper down the rays with short chords dominate and the decay is slower.
    particles, box = cubic_bed
    center = box.size_m[:2] / 2
    fp = footprint(particles.positions_m, particles.radii_m, 200e-6, center, bed_penetration_depth_m=penetration_m)
    per_layer = cubic_layer_shares(particles, fp, center)
    depth = (np.arange(CUBIC_LAYERS) + 0.5) * DIAMETER_M
    top = depth <= 2.0 * penetration_m
    decay_top = -1.0 / np.polyfit(depth[top], np.log(per_layer[top]), 1)[0]
    assert decay_top == pytest.approx(penetration_m, rel=0.05)
    decay_all = -1.0 / np.polyfit(depth, np.log(per_layer), 1)[0]
    assert decay_all > 1.05 * penetration_m


# ---------------------------------------------------------------------- energy
@pytest.fixture(scope="module")
def powder_bed():
    """A polydisperse PA12 bed (log-normal radii, d50 = 60 µm, 0.36 mm wide, 0.66 mm deep,
    solid fraction 0.45) dropped by the engine's mechanics and left nearly at rest after
    30 ms: no straight gap runs through it, as in real powder."""
    particles, box, _ = packed_bed_3d(PA12, 6, 6, 8, seed=1, polydisperse=True, max_settling_time_s=0.03)
    return particles, box


def test_a_beam_on_powder_absorbs_the_absorptance_less_what_leaves_below(powder_bed):
    particles, box = powder_bed
    middle = box.size_m[:2] / 2
    centers = middle + np.array([[0.0, 0.0], [30e-6, -20e-6], [-40e-6, 35e-6]])  # 100 µm beams, all on the bed
    fp = footprint(particles.positions_m, particles.radii_m, 100e-6, middle)  # literature A and δ_bed
    balance = fp.beam_balance(centers)
    np.testing.assert_allclose(balance.absorbed + balance.reflected + balance.transmitted, 1.0, rtol=0, atol=1e-13)
    # every ray meets powder: the first surfaces reflect exactly 1 − A
    np.testing.assert_allclose(balance.reflected, 1.0 - PA12.absorptance, rtol=1e-12)
    np.testing.assert_allclose(balance.absorbed, PA12.absorptance - balance.transmitted, rtol=1e-12)
    assert np.all((0.85 <= balance.absorbed) & (balance.absorbed <= 0.97))


def test_a_beam_half_off_the_bed_loses_its_outer_half_below(powder_bed):
    particles, box = powder_bed
    edge = np.array([[0.0, box.size_m[1] / 2]])
    fp = footprint(particles.positions_m, particles.radii_m, 100e-6, box.size_m[:2] / 2)
    balance = fp.beam_balance(edge)
    assert balance.absorbed[0] + balance.reflected[0] + balance.transmitted[0] == pytest.approx(1.0, abs=1e-13)
    # a beam wholly beside the bed, and one over its corner, far out past the grid's rays
    beside = fp.beam_balance(np.array([[-1e-3, -1e-3], [-20e-6, -20e-6]]))
    assert beside.transmitted[0] == 1.0 and beside.absorbed[0] == 0.0 and beside.reflected[0] == 0.0
    assert beside.absorbed[1] + beside.reflected[1] + beside.transmitted[1] == pytest.approx(1.0, abs=1e-13)
    assert len(fp.absorbed_share(np.array([-1e-3, -1e-3]))[0]) == 0
    # no sphere reaches past x = 0: the outer half meets nothing, the inner half loses a
    # few per cent below and 1 − A at its surface
    assert 0.5 < balance.transmitted[0] < 0.55
    assert 0.5 * (1.0 - PA12.absorptance) * 0.95 < balance.reflected[0] <= 0.5 * (1.0 - PA12.absorptance) * 1.0001


def test_shares_come_beam_by_beam_once_per_particle_and_many_beams_are_the_beams_one_by_one(powder_bed):
    particles, box = powder_bed
    rng = np.random.default_rng(4)
    centers = rng.uniform(0.1e-3, box.size_m[:2] - 0.1e-3, (40, 2))
    fp = footprint(particles.positions_m, particles.radii_m, 100e-6, box.size_m[:2] / 2)
    particle, beam, share = fp.absorbed_share(centers)
    assert np.all(np.diff(beam) >= 0) and np.all(share > 0.0)
    for k in range(len(centers)):
        alone, _, alone_share = fp.absorbed_share(centers[k])
        np.testing.assert_array_equal(particle[beam == k], alone)
        np.testing.assert_array_equal(share[beam == k], alone_share)
        assert np.all(np.diff(alone) > 0)


def test_a_path_carries_its_sums_and_gives_every_beam_as_summed_afresh_bit_for_bit(powder_bed):
    # centres a tenth of a beam radius apart carry the disc's sums from one to the next
    # (adding the rays taken in, taking away those left), a jump sums afresh, and a
    # parked beam repeats: every beam must be what it is alone, to the last bit
    particles, box = powder_bed
    beam_radius_m = 100e-6
    fp = footprint(particles.positions_m, particles.radii_m, beam_radius_m, box.size_m[:2] / 2)
    start, end = np.array([0.05e-3, 0.08e-3]), box.size_m[:2] - 0.05e-3
    along = start + np.linspace(0.0, 1.0, 30)[:, None] * (end - start)
    back = end - np.linspace(0.0, 1.0, 12)[:, None] * np.array([0.6 * beam_radius_m, 0.0])
    centers = np.concatenate([along, along[-1:], back, along[:3]])  # parked, then back, then a jump
    assert np.median(np.linalg.norm(np.diff(centers, axis=0), axis=1)) < 0.25 * beam_radius_m
    particle, beam, share, remainder = fp.deposit_shares(centers)
    balance = fp.beam_balance(centers)
    for k in range(len(centers)):
        alone, _, alone_share, alone_remainder = fp.deposit_shares(centers[k])
        np.testing.assert_array_equal(particle[beam == k], alone)
        np.testing.assert_array_equal(share[beam == k], alone_share)
        np.testing.assert_array_equal(remainder[:, k], alone_remainder[:, 0])
        assert balance.missed[k] == fp.beam_balance(centers[k]).missed[0]
    np.testing.assert_allclose(balance.absorbed + balance.reflected + balance.transmitted, 1.0, rtol=0, atol=1e-13)


def test_ray_shares_are_held_in_fixed_point_to_within_two_to_the_minus_81():
    values = np.array([0.0, 1e-300, 2.0 ** -81, 1e-17, 0.05, 1.0 / 3.0, 0.95, np.nextafter(1.0, 0.0), 1.0])
    high, low = fixed_point(values)
    back = high.astype(float) * 2.0 ** -40 + low.astype(float) * 2.0 ** -80
    assert np.all(np.abs(back - values) <= 2.0 ** -81 + 4e-16 * values)
    for bad, shown in (([0.2, -0.1], "from -0.1 to 0.2"), ([0.2, 1.5], "from 0.2 to 1.5")):
        with pytest.raises(ValueError, match=rf"ray shares must lie in \[0, 1\] \(of a ray's power\); got values "
                                             rf"{shown}"):
            fixed_point(bad)


def depth_scene(layers=6, **parameters):
    """The paper's beam on a simple-cubic bed of ``layers`` layers, absorbing through its depth."""
    base = paper_scene(layers=layers, absorbed_fraction=1.0)
    return replace(base, effects=base.effects + ("depth_absorption",), depth_absorption=DepthAbsorption(**parameters))


def test_the_ledger_closes_and_books_what_the_rays_deposit():
    simulator = Simulator(depth_scene(), batch_size=2)
    powers = np.array([1.7, 3.0])
    simulator.set_laser(power_w=powers)
    duration = 0.0
    for _ in range(4):
        simulator.advance(1e-3)
        duration += 1e-3
    particle, _, share = simulator.footprint.absorbed_share(simulator.beam_center_m[:1])
    entries = simulator.ledger.entries_j
    np.testing.assert_allclose(entries["laser"], share.sum() * powers * duration, rtol=1e-12)
    moved = sum(np.abs(heat) for heat in entries.values())
    assert np.all(np.abs(simulator.energy_balance_error_j()) <= 1e-9 * moved)
    # the rays heat the five layers below the top; the surface footprint heats the top only
    top_z = simulator.particles.positions_m[:, 2].max()
    assert np.count_nonzero(simulator.particles.positions_m[particle, 2] < top_z - RADIUS_M) > 200
    plain = Simulator(paper_scene(layers=6, absorbed_fraction=1.0))
    lit, _, _ = plain.footprint.absorbed_share(plain.beam_center_m[None, :])
    np.testing.assert_array_equal(plain.particles.positions_m[lit, 2], top_z)


def test_the_envs_step_path_advances_as_the_public_path_with_the_effect_on():
    scene = depth_scene()
    public, stepped = Simulator(scene), Simulator(scene)
    particle, _, share = stepped.footprint.absorbed_share(np.asarray(scene.laser.center_m)[None, :])
    deposit = LaserDeposit(particle, np.zeros_like(particle), share, np.array([1.7]))
    for _ in range(3):
        public.advance(1e-3, laser_power_w=1.7)
        stepped.advance_deposit(1e-3, deposit)
    np.testing.assert_array_equal(stepped.temperature_k, public.temperature_k)
    assert stepped.energy_balance_error_j() == pytest.approx(public.energy_balance_error_j(), abs=1e-15)


# ---------------------------------------------------------------------- contracts
@pytest.fixture
def absorption_forbidden(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("depth absorption ran in a scene without it")

    for name in ("check_scene", "DepthFootprint", "_count_crossings", "_follow_rays", "gather_beams"):
        monkeypatch.setattr(absorption, name, refuse)
    monkeypatch.setattr(scene_module, "check_depth_absorption", refuse)


@pytest.mark.parametrize("scene", [paper_scene(), paper_scene(layers=3)], ids=["paper", "paper 3D"])
def test_a_scene_without_the_effect_never_runs_its_code(absorption_forbidden, scene):
    simulator = Simulator(scene)
    particle, member, share = simulator.footprint.absorbed_share(np.asarray(scene.laser.center_m)[None, :])
    deposit = LaserDeposit(particle, member, share, np.array([1.7]))
    for _ in range(3):
        simulator.advance(1e-3, laser_power_w=1.7)
        simulator.advance_deposit(1e-3, deposit)
    assert simulator.temperature_k.max() > scene.initial_temperature_k + 10.0
    runs, skips = simulator.describe().split("skips:")
    assert "depth_absorption" in skips and "depth_absorption" not in runs


def test_describe_says_the_depth_absorption_runs_and_with_what():
    runs, skips = Simulator(depth_scene(bed_penetration_depth_m=100e-6)).describe().split("skips:")
    line = next(line for line in runs.splitlines() if "depth_absorption" in line)
    for part in ("A = 0.95", "δ_bed = 100 µm", "δ_s", "φ_ray", "a beam"):
        assert part in line
    assert "depth_absorption" not in skips


@pytest.mark.parametrize(
    "make, parts",
    [
        (lambda: replace(paper_scene(absorbed_fraction=1.0), effects=("laser", "depth_absorption"),
                         depth_absorption=DepthAbsorption()), ("depth_absorption", "2D", "3D bed")),
        (lambda: replace(paper_scene(layers=2, absorbed_fraction=1.0), effects=("laser", "depth_absorption")),
         ("depth_absorption", "DepthAbsorption(")),
        (lambda: replace(paper_scene(layers=2, absorbed_fraction=1.0), effects=("conduction", "depth_absorption"),
                         depth_absorption=DepthAbsorption()), ("'depth_absorption'", "'laser'")),
        (lambda: replace(depth_scene(layers=2), laser=Laser(radius_m=200e-6, center_m=(1.5e-3, 0.5e-3),
                                                             absorbed_fraction=0.10254)),
         ("absorbed_fraction", "1.0", "0.10254", "0.95")),
        (lambda: replace(depth_scene(layers=2), laser=Laser(radius_m=200e-6, center_m=(1.5e-3, 0.5e-3),
                                                             footprint="centre")),
         ("footprint", "'exact'", "'centre'")),
        (lambda: replace(depth_scene(layers=2), depth_absorption=0.95),
         ("depth_absorption", "DepthAbsorption", "float")),
        (lambda: DepthAbsorption(absorptance=1.2), ("absorptance", "1.2", "[0.0, 1.0]")),
        (lambda: DepthAbsorption(bed_penetration_depth_m=-1e-4),
         ("bed_penetration_depth_m", "-0.0001", "positive", "m")),
        (lambda: DepthAbsorption(solid_extinction_length_m=0.0), ("solid_extinction_length_m", "0.0", "positive")),
        (lambda: DepthAbsorption(bed_penetration_depth_m=1e-4, solid_extinction_length_m=5e-5),
         ("bed_penetration_depth_m", "solid_extinction_length_m", "not both")),
        (lambda: DepthAbsorption(rays_per_beam_radius=0), ("rays_per_beam_radius", "0", "1 to 200")),
        (lambda: DepthAbsorption(rays_per_beam_radius=2.5), ("rays_per_beam_radius", "2.5", "whole number")),
        # two spheres 10 mm apart under a ray every micrometre: 4e7 rays
        (lambda: footprint([[RADIUS_M, RADIUS_M, RADIUS_M], [10e-3, RADIUS_M, RADIUS_M]], RADIUS_M, 200e-6,
                           (RADIUS_M, RADIUS_M), rays_per_beam_radius=200), ("rays_per_beam_radius=200", "fewer")),
    ],
)
def test_a_scene_that_cannot_absorb_through_its_depth_is_refused_saying_why(make, parts):
    with pytest.raises(ValueError) as error:
        make()
    assert_message_names(error, *parts)


def test_a_monolayer_box_is_no_substitute_for_a_3d_bed():
    # the footprint itself refuses (x, y) positions even when built by hand
    positions = np.array([[RADIUS_M, RADIUS_M]])
    laser = Laser(radius_m=100e-6, center_m=(RADIUS_M, RADIUS_M))
    with pytest.raises(ValueError) as error:
        DepthFootprint(laser, DepthAbsorption(), positions, np.array([RADIUS_M]), np.ones(1))
    assert_message_names(error, "3D bed", "(1, 2)")


def test_the_substrate_reflects_its_share_of_the_light_that_met_no_particle():
    # a beam beside the bed meets nothing: the substrate's powder is its first surface, so
    # 1 − A is reflected there and A absorbed
    from sls_env.dem import physical_scene
    from sls_env.dem.simulator import Simulator

    simulator = Simulator(physical_scene(), integrator="rkl2")
    footprint = simulator.footprint
    lower = np.asarray(simulator.scene.box.lower_m[:2])
    beside = lower - 3.0 * simulator.scene.laser.radius_m
    balance = footprint.beam_balance(beside[None, :])
    assert balance.missed[0] == 1.0 and balance.transmitted[0] == 1.0
    _, _, share, remainder = footprint.deposit_shares(beside[None, :])
    assert len(share) == 0
    np.testing.assert_allclose(remainder[:, 0], [1.0 - PA12.absorptance, PA12.absorptance], rtol=1e-15)
    # on the bed hardly a ray misses, and every share still adds up to the beam
    center = np.asarray(simulator.scene.laser.center_m)[None, :]
    on_bed = footprint.beam_balance(center)
    assert on_bed.missed[0] < 1e-2
    _, _, share, remainder = footprint.deposit_shares(center)
    assert share.sum() + remainder[:, 0].sum() == pytest.approx(1.0, abs=1e-13)
