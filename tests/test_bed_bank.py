"""The bank of settled beds: each a settled packing of the shipped recipe, played by the
env that is given it, and spread over a benchmark run's episodes by their seeds."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from helpers import assert_message_names
from scipy.spatial import cKDTree

from sls_agents.benchmark import cli as benchmark
from sls_agents.benchmark.cells import episode_groups
from sls_agents.benchmark.cli import main
from sls_agents.common.rollouts import make_batch_env, run_episodes
from sls_env.dem.bed_bank import BANK_SEEDS, bank_bed_path, bank_bed_paths, bed_of_episode
from sls_env.dem.beds import PA12_MEDIAN_DIAMETER_M
from sls_env.dem.process_bed import bulk_solid_fraction, process_bed
from sls_env.envs.fixed_power import FixedPowerAgent

pytestmark = pytest.mark.xdist_group("bed_bank")
"""One worker for these tests: they share kernel signatures that compile for seconds each,
which two workers starting them at once on an empty cache would both compile."""

SHIPPED_SOLID_FRACTION = 0.540
"""The shipped bed's bulk solid fraction (docs/physics.md); a packing of the same recipe
lands within a few hundredths of it."""


@pytest.fixture(scope="module", params=BANK_SEEDS["test"] + BANK_SEEDS["train"])
def bank_bed(request):
    return process_bed(path=bank_bed_path(request.param))


def test_every_bank_bed_is_a_settled_packing_of_the_shipped_recipe(bank_bed):
    particles, box = bank_bed
    positions, radii = particles.positions_m, particles.radii_m
    assert len(radii) == 5000
    # at rest, as soft spheres rest: inside the bed's side planes and on its floor, and no
    # two spheres into each other, by more than 2 % of a radius (the settled packings
    # leave 1–1.2 %; a bed still falling or blown apart would not)
    lower, upper = np.asarray(box.lower_m), np.asarray(box.upper_m)
    give = 0.02 * radii
    assert np.all(positions[:, :2] - radii[:, None] >= lower[:2] - give[:, None])
    assert np.all(positions[:, :2] + radii[:, None] <= upper[:2] + give[:, None])
    assert np.all(positions[:, 2] - radii >= lower[2] - give)
    pairs = cKDTree(positions).query_pairs(2.0 * radii.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = radii[i] + radii[j] - np.linalg.norm(positions[i] - positions[j], axis=1)
    assert np.max(overlap / np.minimum(radii[i], radii[j])) < 0.02
    # the recipe's log-normal sizes, and a bulk about as dense as the shipped bed's
    assert np.median(2.0 * radii) == pytest.approx(PA12_MEDIAN_DIAMETER_M, rel=0.05)
    assert bulk_solid_fraction(particles, box) == pytest.approx(SHIPPED_SOLID_FRACTION, abs=0.02)


def test_the_bank_holds_packings_other_than_the_shipped_bed_and_each_other():
    beds = [process_bed()[0]] + [process_bed(path=path)[0] for half in ("test", "train")
                                 for path in bank_bed_paths(half)]
    heights = [np.sort(particles.positions_m[:, 2]) for particles in beds]
    for a in range(len(beds)):
        for b in range(a + 1, len(beds)):
            assert np.max(np.abs(heights[a] - heights[b])) > 1e-6


def test_a_seed_outside_the_bank_is_refused_naming_it():
    with pytest.raises(ValueError) as error:
        bank_bed_path(2026)
    assert_message_names(error, "seed", "2026", "2027")


def test_consecutive_seeds_share_the_beds_out_evenly():
    picks = [bed_of_episode(seed, 4) for seed in range(60000, 60100)]
    assert np.bincount(picks).tolist() == [25, 25, 25, 25]
    assert episode_groups((5, 6, 7), ()) == [(None, (5, 6, 7))]
    assert episode_groups((4, 5, 6, 7, 8), ("a", "b", "c")) == [("a", (6,)), ("b", (4, 7)), ("c", (5, 8))]
    with pytest.raises(ValueError) as error:
        bed_of_episode(3, 0)
    assert_message_names(error, "bed_count", "0")


def test_the_env_scans_the_bed_it_is_given():
    path = bank_bed_path(BANK_SEEDS["test"][0])
    env = gym.make("sls_env/LayerScan-v2", bed_path=path)
    try:
        env.reset(seed=0)
        scanned = env.unwrapped.physics.positions_m
        given = process_bed(path=path)[0].positions_m
        order = np.lexsort(scanned.T), np.lexsort(given.T)
        np.testing.assert_array_equal(scanned[order[0]], given[order[1]])
    finally:
        env.close()


@pytest.mark.parametrize("bed_path", ["missing.npz", "README.md"])
def test_a_file_that_is_not_a_packing_is_refused_naming_bed_path(bed_path):
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/LayerScan-v1", bed_path=bed_path)
    assert_message_names(error, "bed_path", bed_path, "process_bed")


# ------------------------------------------------------------------ a benchmark run on beds

ENV_ID, DIFFICULTY, SEEDS = "sls_env/LayerScan-v1", "easy", (20000, 20001, 20002, 20003)


class SinteringConstant(FixedPowerAgent):
    """A constant 15 W, a power that melts and burns some of the targets, so that the bed
    shows in the score."""

    name = "constant 15 W"

    def __init__(self, max_power_w):
        super().__init__(15.0, max_power_w)


@pytest.fixture(scope="module")
def run_on_beds(tmp_path_factory):
    out = tmp_path_factory.mktemp("beds") / "run"
    beds = [str(path) for path in bank_bed_paths()[:2]]
    with pytest.MonkeyPatch.context() as monkeypatch:
        def builder(env_id, difficulty, env):
            return SinteringConstant(env.max_power_w)

        monkeypatch.setattr(benchmark, "load_baselines", lambda: {"best-constant": builder})
        assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", "20000:20004",
                     "--agents", "best-constant", "--out", str(out), "--no-progress", "--beds", *beds]) == 0
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return out, beds, rows


def scores(records):
    return list(zip(records.sintered_without_degradation, records.degraded_per_target))


def test_each_episode_plays_the_bed_its_seed_picks_as_a_batch_of_that_bed_would(run_on_beds):
    out, beds, rows = run_on_beds
    assert [row["bed"] for row in rows] == ["process_bed_2027", "process_bed_2028"] * 2
    header = json.loads((out / "benchmark.json").read_text())
    assert [bed["name"] for bed in header["beds"]] == ["process_bed_2027", "process_bed_2028"]
    by_seed = {int(row["seed"]): (float(row["sintered_without_degradation"]), float(row["degraded_per_target"]))
               for row in rows}
    def play(seeds, **bed):
        env = make_batch_env(ENV_ID, len(seeds), difficulty=DIFFICULTY, split="test", **bed)
        try:
            return dict(zip(seeds, scores(run_episodes(SinteringConstant(env.max_power_w), ENV_ID, seeds, env=env))))
        finally:
            env.close()

    on_bed = {}
    for index, bed in enumerate(beds):
        on_bed.update(play(SEEDS[index::2], bed_path=bed))
    assert by_seed == on_bed
    # and the bed is what changed: the same episodes on the env's own bed score otherwise
    shipped = play(SEEDS)
    assert any(shipped[seed] != by_seed[seed] for seed in SEEDS)
    assert all(0.0 < sintered < 1.0 for sintered, _ in by_seed.values())


def test_a_row_on_another_bed_than_its_seed_picks_is_refused_by_the_report(run_on_beds, tmp_path, capsys):
    out, _, rows = run_on_beds
    copy = tmp_path / "run"
    copy.mkdir()
    (copy / "benchmark.json").write_text((out / "benchmark.json").read_text())
    rows = [dict(row) for row in rows]
    rows[1]["bed"] = rows[0]["bed"]
    with open(copy / "results.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    assert main(["report", "--runs", str(copy), "--out", str(tmp_path / "page.md")]) == 2
    error = capsys.readouterr().err
    assert "seed 20001" in error and "process_bed_2027" in error and "process_bed_2028" in error


@pytest.mark.parametrize("extra, needle", [
    (["--env-id", "sls_env/ScanTrack-v1", "--beds", "x.npz"], "plays only its own bed"),
    (["--env-id", ENV_ID, "--beds", "x.npz"], "bed_path must be an .npz"),
    (["--env-id", ENV_ID, "--beds", str(bank_bed_path(2027)), str(bank_bed_path(2027))], "more than once"),
    (["--env-id", ENV_ID, "--bed-bank", "--beds", "x.npz"], "not allowed with"),
])
def test_beds_a_run_cannot_play_are_refused_before_any_work(extra, needle, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", "--difficulty", DIFFICULTY, "--out", str(out), *extra]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("sls-benchmark: error: ") and "\n" not in error and needle in error, error
    assert not out.exists()


# ------------------------------------------------------------------ the report, bed against bed

def score_rows(name, scores, bed=None, learned=False):
    """Rows of an agent scoring ``scores`` (training seeds × episodes) on test seeds 60000…"""
    scores = np.atleast_2d(scores)
    return [{"agent": name, "learned": learned, "privileged": False, "seed": 60000 + episode,
             "training_seed": training if learned else None, "sintered_without_degradation": float(value),
             "degraded_per_target": 0.0, "bed": bed}
            for training, row in enumerate(scores) for episode, value in enumerate(row)]


def test_the_change_of_a_claim_is_the_paired_difference_of_the_two_claims_episode_by_episode():
    from sls_agents.benchmark.bed_transfer import transfer, transfer_table

    rng = np.random.default_rng(3)
    hardness = rng.uniform(0.3, 0.7, 100)
    learned = hardness + 0.02 + rng.normal(0.0, 0.001, (3, 100))
    # on the other beds every episode is 0.01 harder for pid, the learned agent loses its
    # lead there by 0.015 on every episode, and feedforward falls just as pid does
    own = score_rows("pid", hardness) + score_rows("feedforward", hardness - 0.05) + score_rows("ppo", learned,
                                                                                                 learned=True)
    beds = (score_rows("pid", hardness - 0.01, "b") + score_rows("feedforward", hardness - 0.06, "b")
            + score_rows("ppo", learned - 0.025, "b", learned=True))
    changes = {agent: (own_claim, beds_claim, change)
               for agent, own_claim, beds_claim, change in transfer(own, beds, "pid", resamples=2000)}
    ff, ppo = changes["feedforward"], changes["ppo"]
    assert ff[2] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert ppo[2] == pytest.approx((-0.015, -0.015, -0.015), abs=1e-12)
    assert ppo[0].interval[0] == pytest.approx(0.02, abs=1e-3) and ppo[1].interval[0] == pytest.approx(0.005, abs=1e-3)
    table = transfer_table([("LayerScan-v1", "hard", transfer(own, beds, "pid", resamples=2000))])
    assert "| `feedforward` | `pid` |" in table and "holds: worse: interval below 0" in table
    assert "−0.0150 [−0.0150, −0.0150]" in table


def test_a_run_on_other_beds_is_reported_only_beside_the_same_episodes_on_the_own_bed(run_on_beds, tmp_path, capsys):
    out, _, _ = run_on_beds
    assert main(["report", "--runs", str(out), "--out", str(tmp_path / "page.md")]) == 2
    assert "give the run of the same task × difficulty on the env's own bed beside it" in capsys.readouterr().err


def evaluate_on_own_bed(out, seeds):
    with pytest.MonkeyPatch.context() as monkeypatch:
        def builder(env_id, difficulty, env):
            return SinteringConstant(env.max_power_w)

        monkeypatch.setattr(benchmark, "load_baselines", lambda: {"best-constant": builder, "pid": builder})
        assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", seeds,
                     "--agents", "best-constant", "--out", str(out), "--no-progress"]) == 0


def test_the_report_takes_each_claim_on_both_beds_or_names_why_it_cannot(run_on_beds, tmp_path, capsys):
    on_beds, _, _ = run_on_beds
    evaluate_on_own_bed(tmp_path / "fewer", "20000:20003")
    assert main(["report", "--runs", str(tmp_path / "fewer"), str(on_beds), "--out", str(tmp_path / "page.md")]) == 2
    assert "must play the same episodes" in capsys.readouterr().err
    evaluate_on_own_bed(tmp_path / "own", "20000:20004")
    assert main(["report", "--runs", str(tmp_path / "own"), str(on_beds), "--out", str(tmp_path / "page.md")]) == 0
    page = (tmp_path / "page.md").read_text()
    assert "### On beds no agent was fitted on" in page and "`process_bed_2027`, `process_bed_2028`" in page


# ------------------------------------------------------------------ a bed drawn per episode

def play(env, seed, steps=15):
    observation, info = env.reset(seed=seed)
    trace = [observation]
    for _ in range(steps):
        observation, reward, *_ = env.step(np.array([0.3], dtype=np.float32))
        trace += [observation, np.array([reward], dtype=np.float32)]
    return info, np.concatenate(trace)


def test_an_episode_on_a_drawn_bed_is_the_episode_on_that_bed_and_its_seeds_draws_stay():
    banked = gym.make("sls_env/LayerScan-v1", difficulty="hard", bed_bank="test")
    on_own_bed = gym.make("sls_env/LayerScan-v1", difficulty="hard")
    names = [path.stem for path in bank_bed_paths("test")]
    drawn = {}
    for seed in range(12):
        drawn[seed] = banked.reset(seed=seed)[1]["bed"]
        assert banked.reset(seed=seed)[1]["bed"] == drawn[seed]  # the seed decides the bed
        # the bed is all the draw changes: the episode's parameters are the seed's
        assert banked.reset(seed=seed)[1]["params"] == on_own_bed.reset(seed=seed)[1]["params"]
    assert set(drawn.values()) == set(names)
    for seed in (0, 1):
        info, trace = play(banked, seed)
        single = gym.make("sls_env/LayerScan-v1", difficulty="hard", bed_path=bank_bed_path(int(info["bed"][-4:])))
        np.testing.assert_array_equal(trace, play(single, seed)[1])
        single.close()
    # one seed, later episodes without a seed: a sequence of beds the first seed decides
    beds = [banked.reset(seed=5)[1]["bed"]] + [banked.reset()[1]["bed"] for _ in range(7)]
    assert beds == [banked.reset(seed=5)[1]["bed"]] + [banked.reset()[1]["bed"] for _ in range(7)]
    banked.close()
    on_own_bed.close()


def test_vectorised_single_envs_draw_their_beds_and_a_native_vector_env_refuses_a_bank():
    envs = gym.make_vec("sls_env/LayerScan-v1", num_envs=2, vectorization_mode="sync", bed_bank="test")
    _, info = envs.reset(seed=[3, 4])
    assert all(bed.startswith("process_bed_20") for bed in info["bed"])
    observations, *_ = envs.step(np.full((2, 1), 0.2, dtype=np.float32))
    assert np.isfinite(observations).all()
    envs.close()
    with pytest.raises(ValueError) as error:
        gym.make_vec("sls_env/LayerScan-v1", num_envs=2, vectorization_mode="vector_entry_point", bed_bank="test")
    assert_message_names(error, "bed_bank", "'test'", "bed_path", "vectorization_mode='sync'")


@pytest.mark.parametrize("keywords, needle", [
    ({"bed_bank": "nope"}, "bed_bank must be a half of the shipped bank ('test', 'train')"),
    ({"bed_bank": []}, "non-empty sequence of bed files, got []"),
    ({"bed_bank": ["README.md"]}, "bed_bank: bed_path must be an .npz"),
    ({"bed_bank": "test", "bed_path": "x.npz"}, "give one of them"),
])
def test_a_bank_that_is_not_one_is_refused_naming_bed_bank(keywords, needle):
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/LayerScan-v2", **keywords)
    assert needle in str(error.value)


def test_sls_train_vectorises_single_envs_on_a_bank_and_refuses_a_residual_there():
    from sls_agents.learning.train_ppo import make_vec_env

    venv = make_vec_env("sls_env/LayerScan-v1", 2, 0, {"difficulty": "easy", "bed_bank": "test"})
    observations = venv.reset()
    assert observations.shape == (2, venv.observation_space.shape[0])
    names = {path.stem for path in bank_bed_paths("test")}
    for _ in range(60):  # an easy episode is 57 steps
        observations, _, dones, infos = venv.step(np.full((2, 1), 0.3, dtype=np.float32))
        assert np.isfinite(observations).all()
        if dones.any():
            break
    assert dones.all()  # and each env's next episode is on a bed of the bank, which its info names
    assert {info["bed"] for info in infos} <= names and all("terminal_observation" in info for info in infos)
    venv.close()
    with pytest.raises(ValueError) as error:
        make_vec_env("sls_env/LayerScan-v1", 2, 0, {"difficulty": "easy", "bed_bank": "test"}, residual=True)
    assert_message_names(error, "residual", "bed_bank='test'", "bed_path")


@pytest.mark.parametrize("difficulty", ["medium", "hard"])
def test_an_episodes_draws_are_the_same_on_every_bed(difficulty):
    """The hatch is fitted on one area whatever the packing: a path redrawn until it fits
    a bed's own box would differ between beds a few tens of µm apart (at hard, seed 60086
    did on bed 2029), and the episodes then differ by more than their bed."""
    from sls_env.tasks.layer_scan import MachineLayerScanTask

    tasks = [MachineLayerScanTask()] + [MachineLayerScanTask(bed_path=path) for half in ("test", "train")
                                        for path in bank_bed_paths(half)]
    ranges = tasks[0].ranges(difficulty, "test")
    for seed in range(60000, 60100):
        first, *others = (task.draw_parameters(ranges, np.random.default_rng(seed)) for task in tasks)
        assert all(other == first for other in others), seed


def test_a_packing_of_another_size_is_refused_naming_bed_path(tmp_path):
    from sls_env.dem.domain import Box
    from sls_env.dem.material import PA12
    from sls_env.dem.particles import Particles
    from sls_env.dem.process_bed import process_bed_box, save_bed

    particles, box = process_bed()
    stretched = Box(box.lower_m, (box.upper_m[0] + 100e-6, box.upper_m[1], box.upper_m[2]))
    path = tmp_path / "wider.npz"
    save_bed(path, Particles.spheres(particles.positions_m, particles.radii_m, PA12.density_kg_m3), stretched)
    assert process_bed_box(path).size_m[0] == pytest.approx(box.size_m[0] + 100e-6)
    with pytest.raises(ValueError) as error:
        gym.make("sls_env/LayerScan-v1", bed_path=path)
    assert_message_names(error, "bed_path", "wider.npz", "within 60 µm")
