"""Learned agents trained elsewhere than the committed ones: the benchmark plays a models
folder of the user's (``--models DIR``), records what its agents were trained on, and
the report sets each against the committed agent of its name and against every baseline
on the same episodes."""

import csv
import json
import shutil

import numpy as np
import pytest

from sls_agents.benchmark.cli import main
from sls_agents.benchmark.retrained import retrained_against_each, retraining_gains, standing, training_label
from sls_env.dem.bed_bank import bank_bed_paths, bed_name

ENV_ID, DIFFICULTY = "sls_env/LayerScan-v1", "easy"
SEEDS = "20000:20003"
TRAIN_BEDS = [bed_name(path) for path in bank_bed_paths("train")]
WITHOUT_MPC = ["--without", "mpc", "mpc-privileged", "mpc-field-hidden"]


def run_record(env_kwargs, env_id=ENV_ID):
    """A run record as sls-train writes one, cut to what says what the model was trained on."""
    return {"args": {"env_id": env_id, "difficulty": env_kwargs.get("difficulty")}, "env_kwargs": env_kwargs}


def save_model(folder, seed, env_kwargs=None):
    """An untrained PPO policy of LayerScan-v1 saved as a committed one is, with its run
    record: which model plays is what is tested, not its skill."""
    from stable_baselines3 import PPO

    from sls_agents.learning.train_ppo import make_vec_env

    folder.mkdir(parents=True, exist_ok=True)
    venv = make_vec_env(ENV_ID, 1, 0, {"difficulty": DIFFICULTY})
    PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=seed, device="cpu",
        policy_kwargs={"net_arch": [8]}).save(folder / f"seed{seed}.zip")
    venv.close()
    if env_kwargs is not None:
        (folder / f"seed{seed}.run.json").write_text(json.dumps(run_record(env_kwargs)))


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """``trained``: a models folder whose ppo was trained on the bank's train beds;
    ``committed``: the same model where committed ones lie, trained on the env's own bed."""
    root = tmp_path_factory.mktemp("models")
    trained = root / "train-bank"
    save_model(trained / "LayerScan-v1" / DIFFICULTY / "ppo", 0,
               {"difficulty": DIFFICULTY, "split": "train", "bed_bank": "train"})
    committed = root / "committed"
    (committed / "LayerScan-v1" / DIFFICULTY / "ppo").mkdir(parents=True)
    shutil.copy(trained / "LayerScan-v1" / DIFFICULTY / "ppo" / "seed0.zip",
                committed / "LayerScan-v1" / DIFFICULTY / "ppo" / "seed0.zip")
    return {"trained": trained, "committed": committed}


def evaluate(out, *extra, seeds=SEEDS, on_beds=True):
    beds = ["--beds", *(str(path) for path in bank_bed_paths("test")[:2])] if on_beds else []
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", seeds, "--out", str(out),
                 *beds, "--no-progress", *extra]) == 0
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return json.loads((out / "benchmark.json").read_text()), rows


@pytest.fixture(scope="module")
def tuned_dir(tmp_path_factory):
    """The shipped tuned file of LayerScan-v1 easy, said to be tuned on the bank's train beds."""
    from importlib import resources

    from sls_agents.controllers.tuned import tuned_file_name

    folder = tmp_path_factory.mktemp("tuned")
    name = tuned_file_name(ENV_ID, DIFFICULTY)
    table = json.loads(resources.files("sls_agents").joinpath("tuned", name).read_text())
    for record in table["baselines"].values():
        record["validation"]["beds"] = TRAIN_BEDS
    (folder / name).write_text(json.dumps(table))
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory, folders, tuned_dir):
    root = tmp_path_factory.mktemp("runs")
    beside = ["--models-root", str(folders["committed"]), "--agents", "best-constant", "ppo", *WITHOUT_MPC]
    retuned = ["--tuned", str(tuned_dir), "--agents", "best-constant", *WITHOUT_MPC]
    return {"own bed": (root / "own-bed", *evaluate(root / "own-bed", *beside, on_beds=False)),
            "beside": (root / "beside", *evaluate(root / "beside", *beside)),
            "retuned": (root / "retuned", *evaluate(root / "retuned", *retuned)),
            "trained": (root / "trained", *evaluate(root / "trained", "--models", str(folders["trained"])))}


def test_a_run_of_another_models_folder_plays_its_models_alone_and_records_their_beds(runs):
    _, _, beside = runs["beside"]
    _, header, trained = runs["trained"]
    assert {row["agent"] for row in trained} == {"ppo"} and len(trained) == 3
    # the same model on the same episodes and beds: the same results, row for row
    def played(rows):
        return [(row["seed"], row["bed"], row["sintered_without_degradation"], row["degraded_per_target"])
                for row in rows if row["agent"] == "ppo"]

    assert played(trained) == played(beside)
    assert header["models"]["agents"] == {"ppo": {"beds": TRAIN_BEDS, "training_seeds": [0]}}
    # a folder outside the working folder is recorded by its name alone
    assert header["models"]["folder"] == "train-bank"
    assert training_label(header) == "trained on the train beds"


@pytest.mark.parametrize("case, needle", [
    ("missing", "--models 'MISSING' is not a directory"),
    ("empty", "--models: 'EMPTY' holds no model of sls_env/LayerScan-v1 easy (they lie at "
              "EMPTY/LayerScan-v1/easy/<algo>/seed<k>.zip)"),
    ("no record", "seed0.zip' has no run record (seed0.run.json beside it, as sls-train writes run.json): what it "
                  "was trained on is unknown"),
    ("other task", "was trained on sls_env/LayerScan-v1 hard (its run record"),
    ("mixed beds", "its models were trained on different beds (ppo seed 0: process_bed_2031, process_bed_2032, "
                   "process_bed_2033, process_bed_2034; ppo seed 1: the env's own bed): one models folder holds one "
                   "kind of training"),
    ("mixed algos", "(ppo seed 0: process_bed_2031, process_bed_2032, process_bed_2033, process_bed_2034; ppo-stack2 "
                    "seed 0: the env's own bed)"),
    ("unfinished", "is of a training that did not finish (its run record"),
    ("odd bank", "seed0.zip': its bed_bank 'everything' is neither a half of the bank ('test', 'train') nor a list of "
                 "bed files"),
    ("test beds", "were trained on process_bed_2027, process_bed_2028, process_bed_2029, process_bed_2030, which this "
                  "run plays: test episodes are played on beds no agent was trained on"),
    ("without", "--without leaves out baselines, and --models evaluates learned agents only; give --agents to choose "
                "among the agents of 'TRAINED', not --without mpc"),
    ("baseline", "--models evaluates the learned agents of 'TRAINED' only (the baselines play as they do without "
                 "it), but --agents names the baseline(s) pid"),
    ("unknown agent", "holds none of the agents --agents names (ppo-lstm); it holds ppo"),
])
def test_a_models_folder_a_run_cannot_play_is_refused_before_any_work(case, needle, folders, tmp_path, capsys):
    trained = folders["trained"]
    folder = {"missing": tmp_path / "nowhere", "baseline": trained, "unknown agent": trained,
              "without": trained}.get(case, tmp_path / "models")
    ppo = folder / "LayerScan-v1" / DIFFICULTY / "ppo"
    if case == "empty":
        folder.mkdir()
    own_bed = run_record({"difficulty": DIFFICULTY, "split": "train"})
    records = {"other task": run_record({"difficulty": "hard", "split": "train"}),
               "mixed beds": own_bed, "mixed algos": own_bed,
               "unfinished": {**own_bed, "finished": False},
               "odd bank": run_record({"difficulty": DIFFICULTY, "split": "train", "bed_bank": "everything"}),
               "test beds": run_record({"difficulty": DIFFICULTY, "split": "train", "bed_bank": "test"})}
    if case in ("no record", *records):
        ppo.mkdir(parents=True)
        shutil.copy(trained / "LayerScan-v1" / DIFFICULTY / "ppo" / "seed0.zip", ppo / "seed0.zip")
    if case in ("mixed beds", "mixed algos"):
        # seed 0 trained on the train beds, and another model of the folder on the env's own bed
        shutil.copy(trained / "LayerScan-v1" / DIFFICULTY / "ppo" / "seed0.run.json", ppo / "seed0.run.json")
        other = ppo / "seed1" if case == "mixed beds" else ppo.parent / "ppo-stack2" / "seed0"
        other.parent.mkdir(exist_ok=True)
        shutil.copy(ppo / "seed0.zip", other.with_suffix(".zip"))
        other.with_suffix(".run.json").write_text(json.dumps(records[case]))
    elif case in records:
        (ppo / "seed0.run.json").write_text(json.dumps(records[case]))
    agents = {"baseline": ["--agents", "pid", "ppo"], "unknown agent": ["--agents", "ppo-lstm"],
              "test beds": ["--bed-bank"], "without": ["--without", "mpc"]}.get(case, [])
    out = tmp_path / "out"
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--out", str(out), "--models",
                 str(folder), *agents]) == 2
    error = capsys.readouterr().err.strip()
    needle = needle.replace("MISSING", str(folder)).replace("EMPTY", str(folder)).replace("TRAINED", str(folder))
    assert error.startswith("sls-benchmark: error: ") and "\n" not in error and needle in error, error
    assert not out.exists()


def test_models_and_tuned_are_one_or_the_other(folders, tmp_path, capsys):
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--out", str(tmp_path / "out"),
                 "--models", str(folders["trained"]), "--tuned", str(tmp_path)]) == 2
    assert "argument --tuned: not allowed with argument --models" in capsys.readouterr().err


def test_the_report_sets_each_retrained_agent_against_its_committed_self_and_every_baseline(runs, tmp_path, capsys):
    beside, trained = str(runs["beside"][0]), str(runs["trained"][0])
    page_path = tmp_path / "page.md"
    assert main(["report", "--runs", trained, "--out", str(page_path)]) == 2
    assert ("give the run of the same episodes with the committed models beside it, on the same beds"
            in capsys.readouterr().err)
    assert main(["report", "--runs", str(runs["own bed"][0]), beside, trained, "--out", str(page_path)]) == 0
    section = page_path.read_text()
    section = section[section.index("### Learned agents trained on other beds"):section.index("## Severity")]
    # the same model as the committed one: the same s on every episode
    assert ("| `ppo (trained on the train beds)` (learned) | `ppo` | 0.0000 [0.0000, 0.0000] | 3 ⚠ | same s on "
            "every episode |") in section
    assert "| `ppo (trained on the train beds)` (learned) | `best-constant` |" in section
    assert "with the models folder `train-bank`; beside run `" in section
    # a folder other than the shipped one is not described as the shipped one
    assert "agents/models/train-bank" not in section and "tuned on the train beds" not in section
    # with the re-tuned baselines of the same episodes beside: against those too, and the
    # severity against the re-tuned one of the best validation score
    retuned = str(runs["retuned"][0])
    assert main(["report", "--runs", str(runs["own bed"][0]), beside, retuned, trained, "--out", str(page_path)]) == 0
    section = page_path.read_text()
    section = section[section.index("### Learned agents trained on other beds"):section.index("## Severity")]
    assert "of the shipped tuning and those tuned on the train beds, none chosen" in section
    rows = [line for line in section.splitlines() if line.startswith("| LayerScan-v1 | easy |")]
    assert [line.split(" | ")[4] for line in rows] == ["`ppo`", "`best-constant`",
                                                       "`best-constant (tuned on the train beds)`"]
    assert ("Severity of the re-trained agent against the re-tuned baseline of the best validation score, paired on "
            "the same 3 episodes: `ppo (trained on the train beds)` − `best-constant (tuned on the train beds)` = "
            in section)
    assert section.count("; beside run `") == 1 and section.count("` and run `") == 1


def test_a_retrained_run_of_other_episodes_is_refused(runs, folders, tmp_path, capsys):
    other = tmp_path / "other"
    evaluate(other, "--models", str(folders["trained"]), seeds="20000:20002", on_beds=False)
    assert main(["report", "--runs", str(runs["own bed"][0]), str(other), "--out", str(tmp_path / "page.md")]) == 2
    assert "must play the same episodes to be compared: their seeds differ" in capsys.readouterr().err


# ------------------------------------------------------------------ the claims, on rows of known scores

def rows_of(name, scores, learned=False, training_seeds=(None,)):
    return [{"agent": name, "learned": learned, "privileged": False, "seed": 60000 + episode, "bed": None,
             "training_seed": seed, "sintered_without_degradation": float(value), "degraded_per_target": 0.0}
            for seed in training_seeds for episode, value in enumerate(scores)]


def test_each_retrained_agent_is_set_against_its_committed_self_and_every_baseline_of_both_tunings():
    hardness = np.random.default_rng(7).uniform(0.4, 0.7, 100)
    beside = (rows_of("pid", hardness) + rows_of("pid (tuned on the train beds)", hardness + 0.02)
              + rows_of("ppo", hardness + 0.01, learned=True, training_seeds=(0, 1)))
    trained = rows_of("ppo", hardness + 0.03, learned=True, training_seeds=(0, 1))
    label = "trained on the train beds"
    gains = retraining_gains(beside, trained, label, resamples=2000)
    assert [(gain.agent, gain.against) for gain in gains] == [("ppo (trained on the train beds)", "ppo")]
    assert gains[0].interval == pytest.approx((0.02, 0.02, 0.02), abs=1e-12)
    against = retrained_against_each(beside, trained, label, resamples=2000)
    assert [(difference.against, round(difference.interval[0], 12)) for difference in against] == [
        ("pid", 0.03), ("pid (tuned on the train beds)", 0.01)]
    assert standing(against) == ("`ppo (trained on the train beds)` beats every one of the 2 baselines, each interval "
                                 "above 0.")
    # each agent's training seeds are drawn apart: the committed seeds score 0.01 and 0.05
    # above the PID, the re-trained ones 0.03 and 0.07, so a shared draw would leave the
    # difference at 0.02 in every resample, and apart draws spread it by the seeds' 0.04
    seeded = (rows_of("pid", hardness) + rows_of("ppo", hardness + 0.01, learned=True, training_seeds=(0,))
              + rows_of("ppo", hardness + 0.05, learned=True, training_seeds=(1,)))
    seeded_trained = (rows_of("ppo", hardness + 0.03, learned=True, training_seeds=(0,))
                      + rows_of("ppo", hardness + 0.07, learned=True, training_seeds=(1,)))
    (gain,) = retraining_gains(seeded, seeded_trained, label, resamples=2000)
    mean, low, high = gain.interval
    assert mean == pytest.approx(0.02, abs=1e-12)
    assert low == pytest.approx(-0.02, abs=1e-9) and high == pytest.approx(0.06, abs=1e-9)
    # a learned agent above one baseline and level with another is said to beat the one, not the other
    level = rows_of("ppo", hardness + 0.02, learned=True, training_seeds=(0, 1))
    assert standing(retrained_against_each(beside, level, label, resamples=2000)) == (
        "`ppo (trained on the train beds)` beats 1 of the 2 baselines; not `pid (tuned on the train beds)`.")
    below = rows_of("ppo", hardness - 0.01, learned=True, training_seeds=(0, 1))
    assert standing(retrained_against_each(beside, below, label, resamples=2000)) == (
        "`ppo (trained on the train beds)` beats none of the 2 baselines, no interval above 0.")


def test_a_run_of_a_models_folder_resumes_as_itself_and_no_other_run_takes_its_folder(runs, folders, capsys):
    out, header, rows = runs["trained"]
    capsys.readouterr()
    # the same command again: every cell is kept, the results the same
    assert evaluate(out, "--models", str(folders["trained"]))[1] == rows
    assert "1 of 1 cells finished in an earlier run: skipping them" in capsys.readouterr().out
    # the committed models into the same folder: another run, refused without --force
    assert main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--out", str(out),
                 "--beds", *(str(path) for path in bank_bed_paths("test")[:2]), "--agents", "ppo", "--no-progress",
                 "--models-root", str(folders["committed"])]) == 2
    assert "give --force" in capsys.readouterr().err
