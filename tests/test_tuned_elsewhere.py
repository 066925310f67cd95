"""Baselines tuned on other beds than the env's own: the tuning plays each validation seed
on the bed it picks, the benchmark plays a tuned file of the user's (``--tuned DIR``),
and the report sets it against the shipped tuning on the same episodes."""

import csv
import json

import numpy as np
import pytest

from sls_agents.benchmark.cli import main
from sls_agents.benchmark.retuned import learned_against_each, retuned_claims, retuning_gains, tuning_label
from sls_agents.common.rollouts import make_batch_env, run_episodes
from sls_agents.controllers.best_fixed import physical_score, score_candidates, tune_best_constant
from sls_agents.controllers.tuned import tuned_file_name, update_tuned_file
from sls_agents.tuning.baselines import tune_baselines
from sls_env.dem.bed_bank import bank_bed_paths, bed_name
from sls_env.envs.fixed_power import FixedPowerAgent

ENV_ID, DIFFICULTY = "sls_env/LayerScan-v1", "easy"
TRAIN_KWARGS = {"difficulty": DIFFICULTY, "split": "train"}


def constant_powers(members, env):
    return FixedPowerAgent(np.array(members), env.max_power_w)


def test_each_validation_seed_is_scored_on_the_bed_it_picks_as_a_batch_of_that_bed_would():
    beds = bank_bed_paths("train")[:2]
    seeds, powers = [10000, 10001, 10002], [12.0, 16.0]
    scores = score_candidates(constant_powers, powers, ENV_ID, seeds, TRAIN_KWARGS, beds=beds)
    assert scores.seeds == seeds and scores.score.shape == (2, 3)
    for column, seed in enumerate(seeds):
        bed = beds[seed % 2]  # the bed the seed picks
        env = make_batch_env(ENV_ID, 2, **TRAIN_KWARGS, bed_path=str(bed))
        try:
            alone = physical_score(run_episodes(constant_powers(powers, env), ENV_ID, [seed, seed], env=env))
        finally:
            env.close()
        assert np.array_equal(scores.score[:, column], alone)
    # batched a candidate at a time, the same
    one_by_one = score_candidates(constant_powers, powers, ENV_ID, seeds, TRAIN_KWARGS, members_per_batch=2, beds=beds)
    assert np.array_equal(one_by_one.score, scores.score) and np.array_equal(one_by_one.returns, scores.returns)
    # and the beds are what changed: the same candidates on the env's own bed score otherwise,
    # as one batch of every candidate × seed plays them
    own = score_candidates(constant_powers, powers, ENV_ID, seeds, TRAIN_KWARGS)
    env = make_batch_env(ENV_ID, 6, **TRAIN_KWARGS)
    try:
        batch = run_episodes(constant_powers([p for p in powers for _ in seeds], env), ENV_ID, seeds * 2, env=env)
    finally:
        env.close()
    assert np.array_equal(own.score, physical_score(batch).reshape(2, 3))
    assert not np.array_equal(own.score, scores.score)
    assert np.all((scores.score > 0.0) & (scores.score < 1.0))


def test_a_tuning_on_beds_records_the_beds_its_seeds_played():
    beds = bank_bed_paths("train")
    record = tune_best_constant(ENV_ID, [10000, 10001], TRAIN_KWARGS, points=2, beds=beds)
    assert record["validation"]["beds"] == ["process_bed_2031", "process_bed_2032"]  # 10000 % 4, 10001 % 4
    assert "beds" not in tune_best_constant(ENV_ID, [10000], TRAIN_KWARGS, points=2)["validation"]


def test_one_tuned_file_holds_one_kind_of_tuning(tmp_path):
    own = {"parameters": {"power_w": 12.0}, "validation": {"score": 0.6}}
    banked = {"parameters": {"power_w": 13.0}, "validation": {"score": 0.6, "beds": ["process_bed_2031"]}}
    update_tuned_file(tmp_path, ENV_ID, DIFFICULTY, {"best-constant": own})
    update_tuned_file(tmp_path, ENV_ID, DIFFICULTY, {"feedforward": own})  # the same kind: kept beside it
    with pytest.raises(ValueError, match=r"holds 'best-constant' tuned on the env's own bed, and 'pid' was tuned on "
                                         r"the beds process_bed_2031: one tuned file holds one kind of tuning"):
        update_tuned_file(tmp_path, ENV_ID, DIFFICULTY, {"pid": banked})
    # re-tuned on beds, every baseline replaces its own entry; then a tuning on other
    # beds of the bank (fewer seeds, fewer beds) is the same kind
    update_tuned_file(tmp_path, ENV_ID, DIFFICULTY, {"best-constant": banked, "feedforward": banked})
    two_beds = {**banked, "validation": {"score": 0.6, "beds": ["process_bed_2031", "process_bed_2032"]}}
    update_tuned_file(tmp_path, ENV_ID, DIFFICULTY, {"pid": two_beds})
    table = json.loads((tmp_path / tuned_file_name(ENV_ID, DIFFICULTY)).read_text())
    assert list(table["baselines"]) == ["best-constant", "feedforward", "pid"]


def test_a_bank_tuning_of_an_env_that_plays_only_its_own_bed_is_refused_naming_bed_bank(tmp_path):
    with pytest.raises(ValueError, match=r"bed_bank='train': sls_env/ScanTrack-v1 plays only its own bed; the envs "
                                         r"that take another are sls_env/LayerScan-v1, sls_env/LayerScan-v2"):
        tune_baselines("sls_env/ScanTrack-v1", "hard", tmp_path, bed_bank="train", progress=None)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("bank", ["test", "both", ["x.npz"]])
def test_tuning_on_anything_but_the_train_beds_is_refused_naming_bed_bank(bank, tmp_path):
    with pytest.raises(ValueError, match=r"bed_bank must be None .* or 'train'.*held out") as raised:
        tune_baselines(ENV_ID, DIFFICULTY, tmp_path, bed_bank=bank, progress=None)
    assert repr(bank) in str(raised.value)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ the benchmark, --tuned DIR

SEEDS = "20000:20003"


@pytest.fixture(scope="module")
def tuned_dir(tmp_path_factory):
    """The shipped tuned file of LayerScan-v1 easy with a PID of four times the gain,
    said to be tuned on the bank's train beds."""
    folder = tmp_path_factory.mktemp("tuned")
    from importlib import resources

    table = json.loads(resources.files("sls_agents").joinpath("tuned", tuned_file_name(ENV_ID, DIFFICULTY)).read_text())
    table["baselines"]["pid"]["parameters"]["kp"] *= 4.0
    for record in table["baselines"].values():
        record["validation"]["beds"] = [bed_name(bed) for bed in bank_bed_paths("train")]
    (folder / tuned_file_name(ENV_ID, DIFFICULTY)).write_text(json.dumps(table))
    return folder


def evaluate(out, *extra):
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--agents",
                 "best-constant", "pid", "--without", "mpc", "mpc-privileged", "mpc-field-hidden", "--out", str(out),
                 "--no-progress", *extra]) == 0
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return json.loads((out / "benchmark.json").read_text()), rows


@pytest.fixture(scope="module")
def runs(tmp_path_factory, tuned_dir):
    root = tmp_path_factory.mktemp("runs")
    beds = ["--beds", *(str(path) for path in bank_bed_paths("test")[:2])]
    return {"shipped": (root / "shipped", *evaluate(root / "shipped")),
            "retuned": (root / "retuned", *evaluate(root / "retuned", "--tuned", str(tuned_dir))),
            "beds": (root / "beds", *evaluate(root / "beds", *beds)),
            "beds retuned": (root / "beds-retuned", *evaluate(root / "beds-retuned", *beds, "--tuned", str(tuned_dir)))}


def test_a_run_of_another_tuning_plays_its_parameters_and_records_the_file(runs, tuned_dir):
    _, _, shipped = runs["shipped"]
    _, header, retuned = runs["retuned"]
    def scores(rows, agent):
        return [(row["sintered_without_degradation"], row["degraded_per_target"]) for row in rows
                if row["agent"] == agent]

    # the constant power is tuned alike in both files, the PID is not
    assert scores(retuned, "best-constant") == scores(shipped, "best-constant")
    assert scores(retuned, "pid") != scores(shipped, "pid")
    tuned = header["tuned"]
    # a file outside the working folder is recorded by its name alone, naming no folder of this machine
    assert tuned["file"] == tuned_file_name(ENV_ID, DIFFICULTY)
    assert tuned["baselines"]["pid"]["beds"] == [bed_name(bed) for bed in bank_bed_paths("train")]
    assert tuned["baselines"]["pid"]["validation_score"] == pytest.approx(0.6845, abs=1e-4)


@pytest.mark.parametrize("extra, needle", [
    (["--tuned", "nowhere"], "--tuned: no tuned parameters for 'sls_env/LayerScan-v1' at difficulty 'easy': "
                             "nowhere/LayerScan-v1-easy.json does not exist; tune them with: python -c \"from "
                             "sls_agents.tuning.baselines import tune_baselines; "
                             "tune_baselines('sls_env/LayerScan-v1', 'easy', 'nowhere')\""),
    (["--tuned", "TUNED", "--agents", "pid", "ppo"], "--tuned evaluates tuned baselines only (a learned residual was "
                                                     "trained on the shipped tuning's base), but --agents names the "
                                                     "learned agent(s) ppo"),
    (["--tuned", "TUNED", "--agents", "pid", "mpc"], "--agents names mpc, which tune nothing"),
    (["--tuned", "PARTIAL"], "PARTIAL/LayerScan-v1-easy.json tunes no ilc, open-loop-cem (it tunes best-constant, "
                             "feedforward, pid, pid+feedforward); leave them out with --without or --agents"),
])
def test_a_tuning_a_run_cannot_play_is_refused_before_any_work(extra, needle, tuned_dir, tmp_path, capsys):
    out = tmp_path / "out"
    partial = tmp_path / "partial"
    partial.mkdir()
    table = json.loads((tuned_dir / tuned_file_name(ENV_ID, DIFFICULTY)).read_text())
    del table["baselines"]["ilc"], table["baselines"]["open-loop-cem"]
    (partial / tuned_file_name(ENV_ID, DIFFICULTY)).write_text(json.dumps(table))
    extra = [{"TUNED": str(tuned_dir), "PARTIAL": str(partial)}.get(value, value) for value in extra]
    needle = needle.replace("PARTIAL", str(partial))
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--out", str(out), *extra]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("sls-benchmark: error: ") and "\n" not in error and needle in error, error
    assert not out.exists()


def test_the_report_sets_each_retuned_baseline_against_its_shipped_tuning(runs, tmp_path, capsys):
    shipped, retuned = str(runs["shipped"][0]), str(runs["retuned"][0])
    assert main(["report", "--runs", retuned, "--out", str(tmp_path / "page.md")]) == 2
    assert "give the run of the same episodes with the shipped tuning beside it" in capsys.readouterr().err
    assert main(["report", "--runs", shipped, retuned, "--out", str(tmp_path / "page.md")]) == 0
    page = (tmp_path / "page.md").read_text()
    section = page[page.index("### Baselines tuned on other beds"):]
    assert "| `best-constant (tuned on the train beds)` (non-learned) | `best-constant` |" in section
    assert "same s on every episode" in section
    # the reference of the second table is the re-tuned baseline of the best validation score
    assert "| `best-constant` (non-learned) | `pid (tuned on the train beds)` |" in section


def test_a_retuned_run_on_beds_is_set_against_the_shipped_tuning_on_the_same_beds(runs, tmp_path, capsys):
    shipped, beds, retuned = (str(runs[name][0]) for name in ("shipped", "beds", "beds retuned"))
    assert main(["report", "--runs", shipped, retuned, "--out", str(tmp_path / "page.md")]) == 2
    assert "with the shipped tuning beside it, on the same beds" in capsys.readouterr().err
    assert main(["report", "--runs", shipped, beds, retuned, "--out", str(tmp_path / "page.md")]) == 0
    page = (tmp_path / "page.md").read_text()
    section = page[page.index("### Baselines tuned on other beds"):]
    assert "on `process_bed_2027`, `process_bed_2028`" in section and "beside run `" in section
    assert "| `pid (tuned on the train beds)` (non-learned) | `pid` |" in section
    on_beds = {(row["agent"], row["seed"]): row["sintered_without_degradation"] for row in runs["beds"][2]}
    retuned_rows = runs["beds retuned"][2]
    assert all(on_beds[("best-constant", row["seed"])] == row["sintered_without_degradation"]
               for row in retuned_rows if row["agent"] == "best-constant")
    assert [row["bed"] for row in retuned_rows] == [row["bed"] for row in runs["beds"][2]]


def test_a_retuned_run_of_other_episodes_is_refused(runs, tuned_dir, tmp_path, capsys):
    other = tmp_path / "other"
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", "20000:20002", "--agents",
                 "best-constant", "--without", "mpc", "mpc-privileged", "mpc-field-hidden", "--out", str(other),
                 "--no-progress", "--tuned", str(tuned_dir)]) == 0
    assert main(["report", "--runs", str(runs["shipped"][0]), str(other), "--out", str(tmp_path / "page.md")]) == 2
    assert "must play the same episodes to be compared: their seeds differ" in capsys.readouterr().err


# ------------------------------------------------------------------ the claims, on rows of known scores

def rows_of(name, scores, learned=False):
    return [{"agent": name, "learned": learned, "privileged": False, "seed": 60000 + episode, "bed": None,
             "training_seed": 0 if learned else None, "sintered_without_degradation": float(value),
             "degraded_per_target": 0.0} for episode, value in enumerate(scores)]


def test_a_tie_on_validation_goes_to_the_first_baseline_in_the_benchmarks_order():
    rows = rows_of("ilc", np.full(100, 0.5)) + rows_of("pid+feedforward", np.full(100, 0.5))
    header = {"tuned": {"baselines": {"ilc": {"validation_score": 0.6, "beds": []},
                                      "pid+feedforward": {"validation_score": 0.6, "beds": []}}}}
    reference, _ = retuned_claims(rows, header, rows, "re-tuned", resamples=2000)
    assert reference == "pid+feedforward (re-tuned)"


def test_the_reference_is_the_retuned_baseline_of_the_best_validation_score_not_of_these_episodes():
    hardness = np.random.default_rng(5).uniform(0.4, 0.7, 100)
    shipped = rows_of("pid", hardness) + rows_of("open-loop-cem", hardness + 0.01) + rows_of("ppo", hardness + 0.03,
                                                                                             learned=True)
    retuned = rows_of("pid", hardness + 0.02) + rows_of("open-loop-cem", hardness + 0.025)
    # the PID validated best, though the schedule scores more on these episodes
    header = {"tuned": {"baselines": {"pid": {"validation_score": 0.71, "beds": []},
                                      "open-loop-cem": {"validation_score": 0.70, "beds": []}}}}
    label = tuning_label(header)
    assert label == "re-tuned"
    reference, differences = retuned_claims(shipped, header, retuned, label, resamples=2000)
    assert reference == "pid (re-tuned)"
    by_agent = {difference.agent: difference.interval for difference in differences}
    assert by_agent["ppo"] == pytest.approx((0.01, 0.01, 0.01), abs=1e-12)
    assert by_agent["pid"] == pytest.approx((-0.02, -0.02, -0.02), abs=1e-12)
    assert by_agent["open-loop-cem (re-tuned)"] == pytest.approx((0.005, 0.005, 0.005), abs=1e-12)
    against_each = learned_against_each(shipped, retuned, "ppo", label, resamples=2000)
    assert [(difference.agent, difference.against) for difference in against_each] == [
        ("ppo", "pid (re-tuned)"), ("ppo", "open-loop-cem (re-tuned)")]
    assert against_each[1].interval == pytest.approx((0.005, 0.005, 0.005), abs=1e-12)
    gains = {difference.agent: difference.interval for difference in retuning_gains(shipped, retuned, label, 2000)}
    assert sorted(gains) == ["open-loop-cem (re-tuned)", "pid (re-tuned)"]
    assert gains["pid (re-tuned)"] == pytest.approx((0.02, 0.02, 0.02), abs=1e-12)
    assert gains["open-loop-cem (re-tuned)"] == pytest.approx((0.015, 0.015, 0.015), abs=1e-12)
