"""sls-benchmark: the results table's shape, the normalised score, the bootstrap, the
report's markdown and the command line's errors, on stand-in agents and tiny runs."""

import csv
import json
import os
import re
import shutil

import numpy as np
import pytest

from sls_agents.benchmark import cli as benchmark
from sls_agents.benchmark import report
from sls_agents.benchmark.cli import main
from sls_agents.benchmark.run import REQUIRED_COLUMNS
from sls_env.envs.fixed_power import FixedPowerAgent

ENV_ID = "sls_env/ScanTrack-v1"
DIFFICULTY = "hard"
SEEDS = "20000:20003"
EPISODES = 3
TRAINING_SEEDS = (0, 1)


class StandIn(FixedPowerAgent):
    """A constant power under another baseline's name and flags: the real agents are
    slow or may not be registered, and the benchmark's bookkeeping does not care."""

    def __init__(self, power_w, max_power_w, name, privileged=False):
        super().__init__(power_w, max_power_w)
        self.name = name
        self.privileged = privileged


def stand_in_baselines(include_privileged=True):
    builders = {
        "best-constant": lambda env_id, difficulty, env: StandIn(0.6, env.max_power_w, "constant 0.6 W"),
        "pid": lambda env_id, difficulty, env: StandIn(0.75, env.max_power_w, "stand-in pid"),
    }
    if include_privileged:
        builders["mpc-privileged"] = lambda env_id, difficulty, env: StandIn(0.9, env.max_power_w, "stand-in MPC",
                                                                             privileged=True)
    return builders


@pytest.fixture(scope="module")
def models_root(tmp_path_factory):
    """Untrained PPO policies saved where committed ones would lie: loading, frame
    stacking and the per-training-seed rows are what is tested, not their skill."""
    from stable_baselines3 import PPO

    from sls_agents.learning.train_ppo import make_vec_env

    root = tmp_path_factory.mktemp("models")
    venv = make_vec_env(ENV_ID, 1, 0, {"difficulty": DIFFICULTY})
    folder = root / ENV_ID.split("/")[-1] / DIFFICULTY / "ppo"
    folder.mkdir(parents=True)
    for seed in TRAINING_SEEDS:
        PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=seed, device="cpu",
            policy_kwargs={"net_arch": [8]}).save(folder / f"seed{seed}.zip")
    venv.close()
    return root


def evaluate(out, models_root, monkeypatch, *extra, baselines=None):
    monkeypatch.setattr(benchmark, "load_baselines", lambda: stand_in_baselines() if baselines is None else baselines)
    return main(["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--out", str(out),
                 "--models-root", str(models_root), "--no-progress", *extra])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, models_root):
    out = tmp_path_factory.mktemp("run")
    with pytest.MonkeyPatch.context() as monkeypatch:
        assert evaluate(out, models_root, monkeypatch) == 0
    return out


def read_rows(out):
    with open(out / "results.csv", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        return header, [dict(zip(header, row)) for row in reader]


def test_results_have_the_eight_columns_and_one_row_per_agent_training_seed_and_episode(run_dir):
    header, rows = read_rows(run_dir)
    assert tuple(header[:8]) == REQUIRED_COLUMNS
    assert header[8:] == ["training_seed", "decomposed_per_target", "params", "severity_k_s", "peak_excess_k",
                          "power_swing_w", "bed"]
    assert {row["bed"] for row in rows} == {""}  # no beds given: every episode on the env's own
    # every agent and training seed played the same episodes: the same draws per test seed
    draws = {}
    for row in rows:
        draws.setdefault(row["seed"], set()).add(row["params"])
    assert all(len(texts) == 1 for texts in draws.values()) and len(set.union(*draws.values())) == EPISODES
    params = json.loads(rows[0]["params"])
    assert {"absorption_scale", "line_count", "top_speed_m_s"} <= set(params)
    assert json.loads((run_dir / "benchmark.json").read_text())["train_ranges"]["absorption_scale"] == [0.6, 1.5]
    # damage by the kinetics is measured on every episode, and never where the window sees none
    assert all(float(row["decomposed_per_target"]) >= 0.0 for row in rows)
    assert all(float(row["decomposed_per_target"]) <= float(row["degraded_per_target"]) for row in rows)
    # severity and peak excess are measured where the damage count is, and only there
    for row in rows:
        degraded = float(row["degraded_per_target"]) > 0.0
        assert (float(row["severity_k_s"]) > 0.0) == degraded == (float(row["peak_excess_k"]) > 0.0)
        assert float(row["power_swing_w"]) >= 0.0
    counts = {}
    for row in rows:
        key = (row["agent"], row["training_seed"])
        counts.setdefault(key, []).append(int(row["seed"]))
    expected = {("best-constant", ""), ("pid", ""), ("mpc-privileged", "")} | {("ppo", str(s)) for s in TRAINING_SEEDS}
    assert set(counts) == expected
    assert all(seeds == [20000, 20001, 20002] for seeds in counts.values())
    assert len(rows) == len(expected) * EPISODES


def test_learned_and_privileged_are_written_true_or_false(run_dir):
    _, rows = read_rows(run_dir)
    assert {row["learned"] for row in rows} | {row["privileged"] for row in rows} == {"true", "false"}
    flags = {row["agent"]: (row["learned"], row["privileged"]) for row in rows}
    assert flags == {"best-constant": ("false", "false"), "pid": ("false", "false"),
                     "mpc-privileged": ("false", "true"), "ppo": ("true", "false")}


def test_normalized_score_is_zero_at_the_best_constant_and_one_at_the_privileged_mpc(run_dir):
    _, rows = read_rows(run_dir)

    def mean_of(agent, column):
        return np.mean([float(row[column]) for row in rows if row["agent"] == agent])

    assert mean_of("best-constant", "normalized_score") == pytest.approx(0.0, abs=1e-12)
    assert mean_of("mpc-privileged", "normalized_score") == pytest.approx(1.0, abs=1e-12)
    # and every row is the same affine map of its own physical score
    constant = (mean_of("best-constant", "sintered_without_degradation")
                - mean_of("best-constant", "degraded_per_target"))
    privileged = (mean_of("mpc-privileged", "sintered_without_degradation")
                  - mean_of("mpc-privileged", "degraded_per_target"))
    for row in rows:
        score = float(row["sintered_without_degradation"]) - float(row["degraded_per_target"])
        assert float(row["normalized_score"]) == pytest.approx((score - constant) / (privileged - constant))
    record = json.loads((run_dir / "benchmark.json").read_text())
    assert record["normalized_score"]["available"] and record["env_id"] == ENV_ID


def test_a_missing_reference_leaves_the_score_empty_and_says_so_once(tmp_path, models_root, monkeypatch, capsys):
    out = tmp_path / "out"
    assert evaluate(out, models_root, monkeypatch, "--agents", "pid", baselines=stand_in_baselines(False)) == 0
    _, rows = read_rows(out)
    assert rows and all(row["normalized_score"] == "" for row in rows)
    assert {row["agent"] for row in rows} == {"pid", "best-constant"}
    notes = [line for line in capsys.readouterr().err.splitlines() if "normalized_score left empty" in line]
    assert len(notes) == 1 and "mpc-privileged" in notes[0]


def markdown_tables(text):
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    return tables


def cells(line):
    return re.split(r"(?<!\\)\|", line.strip())[1:-1]


def test_the_report_tables_render_and_state_the_verdicts(run_dir, tmp_path):
    out = tmp_path / "docs" / "benchmark.md"
    assert main(["report", "--runs", str(run_dir), "--out", str(out), "--resamples", "2000"]) == 0
    text = out.read_text()
    tables = markdown_tables(text)
    for table in tables:
        header, delimiter, *rows = table
        assert len(cells(header)) == len(cells(delimiter))
        assert all(re.fullmatch(r"\s*-+:?\s*", c) for c in cells(delimiter))
        assert all(len(cells(row)) == len(cells(header)) for row in rows)
    # the paired differences come first: every agent but the reference, on 3 episodes, each marked as few
    paired = tables[0]
    assert [c.strip() for c in cells(paired[0])][:2] == ["task", "difficulty"] and len(paired) - 2 == 3
    assert all(cells(row)[6].strip() == "3 ⚠" for row in paired[2:])
    assert text.index("## Paired differences") < text.index("## ScanTrack-v1, hard")
    means = [table for table in tables if cells(table[0])[0].strip() == "agent"]
    assert len(means) == 1 and len(means[0]) - 2 == 4
    assert [c.strip() for c in cells(means[0][0])][4:] == ["sintered without degradation", "degraded per target",
                                                           "decomposed per target (kinetics)", "energy (mJ)",
                                                           "normalized score"]
    assert "**Paired against `" in text and "Task needs feedback" in text and "non-overlapping" not in text
    # the run records each episode's draws, so its episodes are split by distribution
    assert "ScanTrack-v1 hard: " in text and "recorded draws against the train ranges recorded in the run" in text
    figure = tmp_path / "docs" / "figures" / "benchmark" / "ScanTrack-v1-hard.png"
    assert figure.stat().st_size > 0 and "(figures/benchmark/ScanTrack-v1-hard.png)" in text
    # reproducible: a second report is the same text and the same figure
    first_figure = figure.read_bytes()
    assert main(["report", "--runs", str(run_dir), "--out", str(out), "--resamples", "2000"]) == 0
    assert out.read_text() == text and figure.read_bytes() == first_figure
    assert "## What the agents do" not in text  # no behaviour figure drawn yet
    # how badly and how smoothly: after the paired differences, a row per agent
    severity = [table for table in tables if "peak excess (K)" in table[0]]
    assert len(severity) == 1 and len(severity[0]) - 2 == 4
    assert [c.strip() for c in cells(severity[0][0])][3:] == ["severity (K·s above 300 °C)", "peak excess (K)",
                                                              "power swing per step (mW)", "energy (mJ)"]
    assert text.index("## Paired differences") < text.index("## Severity and smoothness") < text.index(
        "## ScanTrack-v1, hard")


def test_a_run_written_before_the_severity_columns_reports_without_their_table(run_dir, tmp_path):
    old = tmp_path / "old-run"
    shutil.copytree(run_dir, old)
    header, rows = read_rows(old)
    kept = [name for name in header if name not in ("severity_k_s", "peak_excess_k", "power_swing_w")]
    with open(old / "results.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(kept)
        writer.writerows([[row[name] for name in kept] for row in rows])
    out = tmp_path / "docs" / "benchmark.md"
    assert main(["report", "--runs", str(old), "--out", str(out), "--resamples", "2000"]) == 0
    text = out.read_text()
    assert "## Paired differences" in text and "Severity and smoothness" not in text and "peak excess" not in text


def test_the_report_shows_the_behaviour_figure_where_one_is_drawn(run_dir, tmp_path):
    from sls_agents.benchmark.report import BEHAVIOUR_FIGURE

    out = tmp_path / "docs" / "benchmark.md"
    behaviour = tmp_path / "docs" / "figures" / "benchmark" / BEHAVIOUR_FIGURE
    behaviour.parent.mkdir(parents=True)
    behaviour.write_bytes(b"png")
    assert main(["report", "--runs", str(run_dir), "--out", str(out), "--resamples", "2000"]) == 0
    text = out.read_text()
    assert "## What the agents do" in text and f"(figures/benchmark/{BEHAVIOUR_FIGURE})" in text
    assert "(agents.md#what-the-agents-actually-do)" in text


def one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("sls-benchmark: error: ") and "\n" not in err, err
    return err


@pytest.mark.parametrize("change, needle", [
    ({"--env-id": "sls_env/Nope-v9"}, "--env-id must be a registered sls_env id"),
    ({"--seeds": "20000"}, "--seeds must be A:B"),
    ({"--seeds": "5:10"}, "20000 ≤ A < B"),
    ({"--seeds": "20010:20000"}, "half-open"),
    ({"--seeds": "a:b"}, "--seeds"),
    ({"--agents": "pid nonsense"}, "unknown agent(s) 'nonsense'"),
    ({"--difficulty": "brutal"}, "invalid choice"),
])
def test_bad_inputs_are_one_line_errors_with_status_two(change, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "load_baselines", stand_in_baselines)
    options = {"--env-id": ENV_ID, "--difficulty": DIFFICULTY, "--seeds": SEEDS, "--out": str(tmp_path / "out"),
               **change}
    argv = ["evaluate"] + [part for key, value in options.items() for part in [key, *value.split()]]
    assert main(argv) == 2
    assert needle in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_an_out_that_is_a_file_or_unwritable_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    def refuse(*args):
        raise AssertionError("no agent may be built for a bad --out")

    monkeypatch.setattr(benchmark, "load_baselines", lambda: {"pid": refuse})
    a_file = tmp_path / "file.csv"
    a_file.write_text("x")
    base = ["evaluate", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", SEEDS, "--out"]
    assert main(base + [str(a_file)]) == 2
    assert "is a file" in one_line_error(capsys)
    assert main(base + [str(a_file / "below")]) == 2
    assert "is a file" in one_line_error(capsys)
    assert main(["report", "--runs", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "is a directory" in one_line_error(capsys)
    assert main(["report", "--runs", str(tmp_path / "none"), "--out", str(tmp_path / "b.md")]) == 2
    assert "not a directory" in one_line_error(capsys)
    assert main(["report", "--runs", str(tmp_path), "--out", str(tmp_path / "b.md")]) == 2
    assert "holds no results.csv" in one_line_error(capsys)
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        assert main(base + [str(locked / "out")]) == 2
        assert "not writable" in one_line_error(capsys)


@pytest.mark.parametrize("command", ["evaluate", "report", "run"])
def test_every_subcommand_explains_itself(command, capsys):
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert f"sls-benchmark {command}" in text and len(text) > 400


def test_run_trains_what_is_missing_then_evaluates_and_reuses_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "load_baselines", stand_in_baselines)
    out = tmp_path / "out"
    argv = ["run", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", "20000:20002", "--out", str(out),
            "--models-root", str(tmp_path / "no-models"), "--train-seeds", "3:4", "--algos", "ppo-stack2",
            "--total-timesteps", "32", "--no-progress",
            "--train-args", "--num-envs 2 --n-steps 16 --batch-size 16 --n-epochs 1 --eval-every-steps 0 "
                            "--checkpoint-every-steps 0 --no-progress-bar --net-arch 8"]
    assert main(argv) == 0
    model = out / "models" / "ScanTrack-v1" / DIFFICULTY / "ppo-stack2" / "seed3" / "final_model.zip"
    assert model.is_file() and "training 32 steps" in capsys.readouterr().out
    _, rows = read_rows(out)
    learned = [row for row in rows if row["agent"] == "ppo-stack2"]
    assert len(learned) == 2 and {row["training_seed"] for row in learned} == {"3"}
    assert all(row["learned"] == "true" for row in learned)
    assert main(argv) == 0
    assert "training 32 steps" not in capsys.readouterr().out
    assert main(argv[:-2] + ["--train-args", "--seed 4"]) == 2
    assert "may not set --seed" in one_line_error(capsys)
    assert main(argv[:-2] + ["--train-args", "--num-envs many"]) == 2
    assert "invalid int value" in one_line_error(capsys)


def summary(name, score, learned=False, privileged=False, sintered=None):
    intervals = {"score": score, "sintered_without_degradation": sintered or score}
    return report.AgentSummary(name, learned, privileged, 1, 20, intervals)


def score_rows(name, scores, learned=False, privileged=False):
    """Rows of an agent scoring ``scores`` (training seeds × episodes, or episodes)."""
    scores = np.atleast_2d(scores)
    return [{"agent": name, "learned": learned, "privileged": privileged, "seed": 20000 + episode,
             "training_seed": training if learned else None, "sintered_without_degradation": float(value),
             "degraded_per_target": 0.0, "energy_delivered_j": 0.03, "normalized_score": None,
             "decomposed_per_target": None}
            for training, row in enumerate(scores) for episode, value in enumerate(row)]


def test_the_claims_are_the_paired_intervals_of_each_agent_against_the_best_non_learned_one():
    rng = np.random.default_rng(6)
    hardness = rng.uniform(0.5, 0.9, 120)  # episodes that differ much more than the agents do
    jitter = rng.normal(0.0, 0.01, 120)
    jitter -= jitter.mean() + 1e-4  # a mean 1e-4 below pid's, ten times less than the jitter's standard error
    rows = (score_rows("pid", hardness) + score_rows("feedforward", hardness - 0.01)
            + score_rows("best-constant", hardness + jitter)
            + score_rows("ppo", hardness + 0.005 + rng.normal(0, 0.002, (3, 120)), learned=True)
            + score_rows("mpc-privileged", np.minimum(hardness + 0.1, 1.0), privileged=True))
    summaries = report.summarise(rows, resamples=2000)
    reference, best_learned = report.references(summaries)
    assert (reference, best_learned) == ("pid", "ppo")
    # the agents' own intervals overlap: the episodes' spread is ±0.02 on their means
    (_, _, pid_high), (_, ppo_low, _) = (next(s for s in summaries if s.name == name).intervals["score"]
                                         for name in ("pid", "ppo"))
    assert ppo_low < pid_high
    differences = {d.agent: d for d in report.paired_differences(rows, reference, best_learned, resamples=2000)}
    assert set(differences) == {"feedforward", "best-constant", "ppo", "mpc-privileged"}
    assert report.claim(differences["ppo"]) == "better: interval above 0" and differences["ppo"].best_learned
    assert report.claim(differences["feedforward"]) == "worse: interval below 0"
    assert report.claim(differences["best-constant"]) == "not separated: interval includes 0"
    text = report.comparison_statement(list(differences.values()), summaries)
    assert text.startswith("**Paired against `pid`**") and "on the same 120 episodes" in text and "⚠" not in text
    assert "Best learned against best non-learned: `ppo` against `pid`" in text
    assert "The privileged `mpc-privileged` against `pid`" in text
    # on fewer than 100 of the same episodes, every claim carries the warning
    few = [row for row in rows if row["seed"] < 20050]
    differences = report.paired_differences(few, reference, best_learned, resamples=500)
    assert "⚠ These claims rest on 50 episodes, fewer than 100" in report.comparison_statement(differences, summaries)
    assert all(cells(line)[6].strip() == "50 ⚠" for line in
               report.difference_table([("ScanTrack-v1", "hard", "all", differences)]).splitlines()[2:])
    same = report.paired_differences(score_rows("pid", hardness) + score_rows("feedforward", hardness), "pid")
    assert [report.claim(d) for d in same] == ["same s on every episode"]


def test_whether_feedback_is_needed():
    open_loop = [summary("best-constant", (0.7, 0.6, 0.8)), summary("open-loop-cem", (0.79, 0.7, 0.85)),
                 summary("pid", (0.95, 0.9, 0.99))]
    assert "Task needs feedback: yes" in report.feedback_statement(open_loop)
    open_loop[1] = summary("open-loop-cem", (0.81, 0.75, 0.86))
    assert "Task needs feedback: not shown" in report.feedback_statement(open_loop)
    assert "cannot be made" in report.feedback_statement(open_loop[2:])


def test_below_the_threshold_feedback_is_needed_only_where_a_feedback_agent_beats_the_open_loop():
    # no agent reaches 80 %: the verdict rests on the best feedback agent against the best
    # open-loop one, paired on the same episodes
    hardness = np.random.default_rng(3).uniform(0.5, 0.7, 100)
    rows = score_rows("open-loop-cem", hardness) + score_rows("pid", hardness - 0.01)
    rows += score_rows("ppo", [hardness + 0.02, hardness + 0.03], learned=True)
    summaries = report.summarise(rows, resamples=500)
    text = report.feedback_statement(summaries, rows, resamples=500)
    assert text.startswith("**Task needs feedback: yes.**")
    assert "`ppo`, against the best open-loop one, `open-loop-cem`" in text and "Δs = +0.0250" in text
    without_ppo = [row for row in rows if row["agent"] != "ppo"]
    text = report.feedback_statement(report.summarise(without_ppo, resamples=500), without_ppo, resamples=500)
    assert text.startswith("**Task needs feedback: not shown.**") and "no feedback agent beats the open loop" in text
    assert "`pid`, against the best open-loop one" in text and "worse: interval below 0" in text


def test_without_leaves_baselines_out_even_the_references(tmp_path, models_root, monkeypatch, capsys):
    out = tmp_path / "run"
    assert evaluate(out, models_root, monkeypatch, "--agents", "pid", "--without", "mpc-privileged") == 0
    header = json.loads((out / "benchmark.json").read_text())
    assert {row["agent"] for row in csv.DictReader((out / "results.csv").open())} == {"pid", "best-constant"}
    assert header["normalized_score"]["available"] is False
    assert evaluate(tmp_path / "other", models_root, monkeypatch, "--without", "mpc-everything") == 2
    assert "--without: unknown baseline(s) 'mpc-everything'" in capsys.readouterr().err


def test_a_headline_task_counts_as_run_in_either_observed_version_and_v0_covers_none():
    from sls_agents.benchmark.report import _headline_missing

    everything = ["LayerScan easy", "LayerScan medium", "LayerScan hard", "ScanTrack hard"]
    assert _headline_missing({}) == everything
    # the first release's scene is no headline task, and an easier ScanTrack level is a sanity task
    assert _headline_missing({("sls_env/LayerScan-v0", "easy"): None, ("sls_env/ScanTrack-v2", "medium"): None}) \
        == everything
    assert _headline_missing({("sls_env/ScanTrack-v2", "hard"): None, ("sls_env/LayerScan-v1", "hard"): None}) \
        == ["LayerScan easy", "LayerScan medium"]


def test_the_reference_is_picked_by_its_validation_score_not_on_the_test_episodes():
    rng = np.random.default_rng(7)
    hardness = rng.uniform(0.5, 0.9, 100)
    rows = (score_rows("pid", hardness) + score_rows("pid+feedforward", hardness + 0.01)
            + score_rows("ppo", hardness + 0.02, learned=True))
    summaries = report.summarise(rows, resamples=500)
    # on the test episodes pid+feedforward is better, but its tuning found pid the better
    assert report.references(summaries) == ("pid+feedforward", "ppo")
    validation = {"pid": 0.95, "pid+feedforward": 0.94, "ppo": 0.99}  # a learned agent's score is never read
    assert report.references(summaries, validation) == ("pid", "ppo")
    differences = report.paired_differences(rows, "pid", "ppo", resamples=500)
    text = report.comparison_statement(differences, summaries, validation["pid"])
    assert text.startswith("**Paired against `pid`**, the best non-learned observation-only agent by its "
                           "validation score (s = 0.950 on the tuning's validation episodes, not these; s = ")
    assert "(the best by mean of 1 learned" not in text
    # an agent without a validation score is not a candidate while another has one
    assert report.references(summaries, {"pid+feedforward": 0.5}) == ("pid+feedforward", "ppo")
    assert report.validation_scores("sls_env/ScanTrack-v2", "hard")["pid+feedforward"] == pytest.approx(0.9595,
                                                                                                         abs=1e-4)
    assert report.validation_scores("sls_env/ScanTrack-v1", "nonexistent") == {}


def test_the_best_learned_agents_severity_is_paired_against_the_references():
    hardness = np.random.default_rng(4).uniform(0.5, 0.7, 100)
    rows = score_rows("pid", hardness) + score_rows("ppo", [hardness + 0.02, hardness + 0.03], learned=True)
    for row in rows:  # ppo overheats about twice as long as pid on every episode
        row.update(severity_k_s=(2.0 if row["agent"] == "ppo" else 1.0) * row["sintered_without_degradation"],
                   peak_excess_k=1.0, power_swing_w=0.1)
    text = report.severity_statement(rows, "pid", "ppo", resamples=500)
    assert "`ppo` − `pid` = +0.6" in text and "more severe: interval above 0" in text
    assert report.severity_statement([{**row, "severity_k_s": None} for row in rows], "pid", "ppo") == ""
