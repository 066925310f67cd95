"""Baseline agents: fixed power, PID, PPO training and evaluation end to end."""

import json

import numpy as np
import pytest

from sls_agents.benchmark.compare import main as eval_main
from sls_agents.benchmark.models import committed_model_path
from sls_agents.common.rollouts import run_episodes
from sls_agents.controllers.best_fixed import sweep_constant_powers
from sls_agents.controllers.pid import PIDAgent, stored_gains
from sls_agents.learning.train_ppo import main as train_main
from sls_env.envs.fixed_power import FixedPowerAgent

ENV_IDS = ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]
SEEDS = [20_000, 20_001, 20_002, 20_003]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_fixed_and_pid_agents_are_deterministic_for_a_seed(env_id):
    for make in (lambda: FixedPowerAgent(0.4, 2.0), lambda: PIDAgent(stored_gains(env_id), 1e-3)):
        first = run_episodes(make(), env_id, SEEDS[:2])
        second = run_episodes(make(), env_id, SEEDS[:2])
        np.testing.assert_array_equal(first.returns, second.returns)
        np.testing.assert_array_equal(first.power_w, second.power_w)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_tuned_pid_beats_the_best_constant_power(env_id):
    powers, returns = sweep_constant_powers(env_id, seeds_per_power=2, points=21)
    pid = run_episodes(PIDAgent(stored_gains(env_id), 1e-3), env_id, SEEDS)
    assert pid.returns.mean() > returns.max()


def committed_models():
    from sls_agents.benchmark.models import committed_models as find

    return [(env_id, difficulty, algo, seed, path) for env_id in ENV_IDS for difficulty in ("easy", "medium", "hard")
            for algo, seeds in find(env_id, difficulty).items() for seed, path in seeds.items()]


def test_models_are_committed_for_the_hard_scan():
    committed = {(algo, seed) for env_id, difficulty, algo, seed, _ in committed_models()
                 if (env_id, difficulty) == ("sls_env/ScanTrack-v1", "hard")}
    assert {("ppo", seed) for seed in range(5)} <= committed


@pytest.mark.parametrize("env_id, difficulty, algo, seed, path", committed_models(),
                         ids=lambda value: str(value).split("/")[-1] if isinstance(value, str) else None)
def test_every_committed_model_loads_acts_and_on_the_hard_scan_beats_the_best_constant_power(
        env_id, difficulty, algo, seed, path):
    """Right after install: each model loads and acts in [-1, 1]. On the hard scan, on test
    episodes no tuning or training saw, it also beats the tuned best constant power by the
    physical score, sintered cleanly minus degraded (docs/benchmark.md has the scores).
    The StaticSpot models do not, so nothing is claimed for them beyond acting. Residual
    models act on their tuned base, as the benchmark loads them."""
    from sls_agents.common.rollouts import make_batch_env
    from sls_agents.controllers.registry import BASELINES
    from sls_agents.learning.ppo_agent import load_learned_agent

    settings = dict(difficulty=difficulty, split="test")
    env = make_batch_env(env_id, len(SEEDS), **settings)
    agent = load_learned_agent(path, algo, env, env_id, difficulty)
    agent.reset(len(SEEDS))
    actions = agent.act(env.reset(seed=SEEDS)[0])
    assert actions.shape == (len(SEEDS), 1) and np.all(np.abs(actions) <= 1.0)
    if (env_id, difficulty) != ("sls_env/ScanTrack-v1", "hard"):
        return
    learned = run_episodes(agent, env_id, SEEDS, env_kwargs=settings)
    constant = run_episodes(BASELINES["best-constant"](env_id, difficulty, env), env_id, SEEDS, env_kwargs=settings)

    def score(records):
        return (records.sintered_without_degradation - records.degraded_per_target).mean()

    assert score(learned) > score(constant)


def test_sls_train_runs_saves_resumes_and_sls_eval_loads_the_result(tmp_path):
    run = tmp_path / "run"
    common = ["--env-id", "sls_env/StaticSpot-v1", "--num-envs", "4", "--n-steps", "64", "--batch-size", "64",
              "--n-epochs", "1", "--eval-every-steps", "256", "--eval-episodes", "2", "--checkpoint-every-steps", "256",
              "--no-progress-bar"]
    assert train_main(common + ["--total-timesteps", "512", "--out", str(run)]) == 0
    record = json.loads((run / "run.json").read_text())
    assert record["num_timesteps"] >= 512
    checkpoints = sorted((run / "checkpoints").glob("*.zip"))
    assert checkpoints and (run / "eval" / "evaluations.npz").is_file() and any((run / "tensorboard").iterdir())
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(next((run / "tensorboard").glob("*/events*"))))
    events.Reload()
    assert {"sintering/sintered_without_degradation", "sintering/degraded_per_target",
            "sintering/energy_delivered_j"} <= set(events.Tags()["scalars"])
    resumed = tmp_path / "resumed"
    assert train_main(common + ["--total-timesteps", "256", "--out", str(resumed),
                                "--resume-from", str(checkpoints[-1])]) == 0
    assert json.loads((resumed / "run.json").read_text())["num_timesteps"] > record["num_timesteps"] - 1

    out = tmp_path / "eval"
    assert eval_main(["--env-id", "sls_env/StaticSpot-v1", "--agents", "fixed:0.3", "pid",
                      f"ppo:{run / 'final_model.zip'}", "--episodes", "2", "--out", str(out)]) == 0
    table = (out / "results.md").read_text()
    assert "pid" in table and "fixed:0.3" in table and "ppo:" in table
    assert (out / "traces.png").stat().st_size > 0


def test_a_corrupt_or_mismatched_model_is_a_one_line_error(tmp_path, capsys):
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a model")
    assert eval_main(["--agents", f"ppo:{corrupt}", "--episodes", "2", "--out", str(tmp_path / "eval")]) == 2
    message = capsys.readouterr().err.strip()
    assert message.startswith("sls-eval: error:") and "corrupt.zip" in message and "\n" not in message
    # the ScanTrack model observes 60 numbers, StaticSpot gives 55 (told to cross-evaluate, it gets that far)
    mismatched = committed_model_path("sls_env/ScanTrack-v1", "hard")
    assert eval_main(["--env-id", "sls_env/StaticSpot-v1", "--agents", f"ppo:{mismatched}", "--episodes", "2",
                      "--out", str(tmp_path / "eval"), "--cross-evaluate"]) == 2
    message = capsys.readouterr().err.strip()
    assert "expects observations" in message and "\n" not in message
    assert train_main(["--resume-from", str(corrupt), "--out", str(tmp_path / "r"), "--no-progress-bar"]) == 2
    assert "not a loadable PPO model" in capsys.readouterr().err


def test_bad_agent_specs_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default --out, runs/eval, must not be whatever a checkout holds
    assert eval_main(["--agents", "fixed:lots", "--episodes", "2"]) == 2
    assert "fixed needs a power" in capsys.readouterr().err
    assert eval_main(["--agents", "genius", "--episodes", "2"]) == 2
    assert "unknown agent" in capsys.readouterr().err
    assert eval_main(["--agents", "fixed:9", "--episodes", "2"]) == 2
    assert "power_w" in capsys.readouterr().err


def test_the_training_report_draws_every_committed_task_and_explains_itself(tmp_path, capsys, monkeypatch):
    from sls_agents.benchmark import training_curves as report

    monkeypatch.chdir(tmp_path)  # --help once wrote a folder of that name where it ran
    with pytest.raises(SystemExit) as exit_info:
        report.main(["--help"])
    assert exit_info.value.code == 0 and "training wall times" in " ".join(capsys.readouterr().out.split())
    assert not any(tmp_path.iterdir())
    assert report.main(["--out", str(tmp_path / "figures")]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "figures" / "training_curves.png").stat().st_size > 10_000
    assert "| LayerScan-v0 | easy | ppo | 200,000 | 5 |" in out
