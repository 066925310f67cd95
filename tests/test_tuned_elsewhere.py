"""Baselines tuned on other beds than the env's own: the tuning plays each validation seed
on the bed it picks, the benchmark plays a tuned file of the user's (``--tuned DIR``),
and the report sets it against the shipped tuning on the same episodes."""

import csv
import json

import numpy as np
import pytest

from sls_agents.benchmark.cli import main
from sls_agents.benchmark.retuned import retuned_claims, retuning_gains, tuning_label
from sls_agents.common.rollouts import make_batch_env, run_episodes
from sls_agents.controllers.best_fixed import physical_score, score_candidates, tune_best_constant
from sls_agents.controllers.tuned import tuned_file_name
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
    # and the beds are what changed: the same candidates on the env's own bed score otherwise
    own = score_candidates(constant_powers, powers, ENV_ID, seeds, TRAIN_KWARGS)
    assert not np.array_equal(own.score, scores.score)
    assert np.all((scores.score > 0.0) & (scores.score < 1.0))


def test_a_tuning_on_beds_records_them():
    beds = bank_bed_paths("train")
    record = tune_best_constant(ENV_ID, [10000, 10001], TRAIN_KWARGS, points=2, beds=beds)
    assert record["validation"]["beds"] == [bed_name(bed) for bed in beds]
    assert "beds" not in tune_best_constant(ENV_ID, [10000], TRAIN_KWARGS, points=2)["validation"]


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
    return {"shipped": (root / "shipped", *evaluate(root / "shipped")),
            "retuned": (root / "retuned", *evaluate(root / "retuned", "--tuned", str(tuned_dir)))}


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
    assert tuned["file"] == str(tuned_dir / tuned_file_name(ENV_ID, DIFFICULTY))
    assert tuned["baselines"]["pid"]["beds"] == [bed_name(bed) for bed in bank_bed_paths("train")]
    assert tuned["baselines"]["pid"]["validation_score"] == pytest.approx(0.6845, abs=1e-4)


@pytest.mark.parametrize("extra, needle", [
    (["--tuned", "nowhere"], "--tuned: no tuned parameters for 'sls_env/LayerScan-v1' at difficulty 'easy': "
                             "nowhere/LayerScan-v1-easy.json does not exist"),
    (["--tuned", "TUNED", "--agents", "pid", "ppo"], "--tuned evaluates baselines only"),
])
def test_a_tuning_a_run_cannot_play_is_refused_before_any_work(extra, needle, tuned_dir, tmp_path, capsys):
    out = tmp_path / "out"
    extra = [str(tuned_dir) if value == "TUNED" else value for value in extra]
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
    gains = {difference.agent: difference.interval for difference in retuning_gains(shipped, retuned, label, 2000)}
    assert sorted(gains) == ["open-loop-cem (re-tuned)", "pid (re-tuned)"]
    assert gains["pid (re-tuned)"] == pytest.approx((0.02, 0.02, 0.02), abs=1e-12)
    assert gains["open-loop-cem (re-tuned)"] == pytest.approx((0.015, 0.015, 0.015), abs=1e-12)
