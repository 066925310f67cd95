"""The residual agent is its base plus a scaled correction, in training as in evaluation:
a zero residual reproduces the tuned pid+feedforward exactly, across autoresets."""

import json

import gymnasium as gym
import numpy as np
import pytest

import sls_env  # noqa: F401 (registers the envs)
from sls_agents.common.rollouts import make_batch_env, run_episodes
from sls_agents.controllers.pid import PIDAgent, PIDGains
from sls_agents.learning.residual import RESIDUAL_SCALE, ResidualPPOAgent, augment, build_base, compose

ENV_ID, DIFFICULTY = "sls_env/ScanTrack-v1", "hard"
SEEDS = [10_000, 10_001, 10_002]


def test_compose_adds_the_scaled_residual_and_clips():
    base = np.array([[0.2], [0.9], [-0.9]], np.float32)
    composed = compose(base, np.array([[1.0], [1.0], [-3.0]]))
    np.testing.assert_allclose(composed[:, 0], [0.2 + RESIDUAL_SCALE, 1.0, -1.0], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(compose(base, np.zeros((3, 1))), base)
    assert augment(np.zeros((3, 5), np.float32), base).shape == (3, 6)


def test_pid_reset_members_starts_a_member_afresh():
    gains = PIDGains("patch_max", -0.5, 1.0, 30.0, kd=0.01)
    observations = np.random.default_rng(0).uniform(-1, 1, (2, 55)).astype(np.float32)
    running = PIDAgent(gains, 1e-3)
    running.reset(2)
    for _ in range(5):
        running.act(observations)
    running.reset_members(np.array([True, False]))
    fresh = PIDAgent(gains, 1e-3)
    fresh.reset(2)
    kept = running._integral[1]
    np.testing.assert_allclose(running.act(observations)[0], fresh.act(observations)[0], rtol=0, atol=1e-7)
    assert running._integral[1] != 0.0 and kept != 0.0


class _ZeroPolicy:
    frame_stack = 1

    def reset(self, num_envs=1):
        pass

    def act(self, observations):
        return np.zeros((len(observations), 1), np.float32)


def test_a_zero_residual_agent_is_its_base():
    env = make_batch_env(ENV_ID, len(SEEDS), difficulty=DIFFICULTY, split="train")
    base = run_episodes(build_base(ENV_ID, DIFFICULTY, env), ENV_ID, SEEDS, env=env)
    residual = run_episodes(ResidualPPOAgent(_ZeroPolicy(), build_base(ENV_ID, DIFFICULTY, env)), ENV_ID, SEEDS,
                            env=env)
    np.testing.assert_array_equal(residual.sintered_without_degradation, base.sintered_without_degradation)
    np.testing.assert_array_equal(residual.power_w, base.power_w)


def test_the_training_wrapper_with_a_zero_residual_replays_the_base_across_autoresets():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    from sls_agents.learning.residual import residual_vec_env
    from sls_agents.learning.sb3_vec_env import SB3VecEnv

    vector = gym.make_vec(ENV_ID, num_envs=len(SEEDS), vectorization_mode="vector_entry_point",
                          difficulty=DIFFICULTY, split="train")
    venv = residual_vec_env(VecMonitor(SB3VecEnv(vector)), build_base(ENV_ID, DIFFICULTY, vector))
    venv.seed(SEEDS[0])  # member i: SEEDS[0] + i
    observations = venv.reset()
    assert observations.shape == (len(SEEDS), vector.single_observation_space.shape[0] + 1)
    finals = {}
    for _ in range(400):
        observations, _, dones, infos = venv.step(np.zeros((len(SEEDS), 1), np.float32))
        for member in np.flatnonzero(dones):
            finals.setdefault(member, []).append(infos[member]["sintered_without_degradation"])
            # the base acted on the new episode's first observation as a fresh controller
            fresh = build_base(ENV_ID, DIFFICULTY, vector)
            fresh.reset(1)
            first_action = fresh.act(observations[member:member + 1, :-1])
            assert observations[member, -1] == pytest.approx(float(first_action[0, 0]), abs=1e-6)
            assert venv.base._integral[member] == pytest.approx(fresh._integral[0], abs=1e-12)
        if all(len(finals.get(member, [])) >= 2 for member in range(len(SEEDS))):
            break
    # each member's first episode is the base agent's on the same seed
    base_env = make_batch_env(ENV_ID, 1, difficulty=DIFFICULTY, split="train")
    for member in range(len(SEEDS)):
        first = run_episodes(build_base(ENV_ID, DIFFICULTY, base_env), ENV_ID, [SEEDS[member]], env=base_env)
        assert finals[member][0] == pytest.approx(first.sintered_without_degradation[0], abs=1e-12)
    assert all(len(values) >= 2 for values in finals.values())


def test_truncated_episodes_bootstrap_from_an_augmented_terminal_observation(tmp_path):
    # StaticSpot truncates after 50 steps: SB3 then evaluates the value of the terminal
    # observation, which must have the policy's input size
    pytest.importorskip("stable_baselines3")
    from sls_agents.learning.train_ppo import main

    assert main(["--env-id", "sls_env/StaticSpot-v1", "--difficulty", "hard", "--residual", "--num-envs", "2",
                 "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1", "--total-timesteps", "128",
                 "--eval-every-steps", "0", "--checkpoint-every-steps", "0", "--no-progress-bar",
                 "--out", str(tmp_path / "run")]) == 0


def test_sls_train_residual_saves_a_model_the_benchmark_loads_as_a_residual_agent(tmp_path):
    pytest.importorskip("stable_baselines3")
    from sls_agents.common.names import is_residual, training_flags
    from sls_agents.learning.ppo_agent import load_learned_agent
    from sls_agents.learning.residual import choose_base
    from sls_agents.learning.train_ppo import main

    assert is_residual("ppo-residual") and is_residual("ppo-residual-stack4") and not is_residual("ppo-stack4")
    assert training_flags("ppo-residual-stack4") == ["--frame-stack", "4", "--residual"]
    out = tmp_path / "run"
    assert main(["--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--residual", "--num-envs", "4", "--n-steps", "32",
                 "--batch-size", "64", "--n-epochs", "1", "--total-timesteps", "128", "--eval-every-steps", "0",
                 "--checkpoint-every-steps", "0", "--no-progress-bar", "--out", str(out)]) == 0
    env = make_batch_env(ENV_ID, 2, difficulty=DIFFICULTY, split="test")
    agent = load_learned_agent(out / "final_model.zip", "ppo-residual", env, ENV_ID, DIFFICULTY)
    assert isinstance(agent, ResidualPPOAgent)
    # the run record names the base it trained on and the validation scores that chose it
    chosen = json.loads((out / "run.json").read_text())["residual_base"]
    assert chosen == choose_base(ENV_ID, DIFFICULTY) and agent.base.residual_base_name == chosen["name"]
    np.testing.assert_allclose(agent.policy.model.policy.log_std.detach().numpy(), -1.0, atol=0.05)
    agent.reset(2)
    actions = agent.act(env.reset(seed=[20_000, 20_001])[0])
    assert actions.shape == (2, 1) and np.all(np.abs(actions) <= 1.0)
    with pytest.raises(ValueError, match="expects observations"):
        load_learned_agent(out / "final_model.zip", "ppo", env, ENV_ID, DIFFICULTY)


def test_the_behaviour_figure_builds_committed_residual_agents():
    pytest.importorskip("stable_baselines3")
    from sls_agents.benchmark.behaviour import build

    env = make_batch_env(ENV_ID, 1, difficulty=DIFFICULTY, split="test")
    assert isinstance(build("ppo-residual", ENV_ID, DIFFICULTY, env), ResidualPPOAgent)
    with pytest.raises(ValueError, match="neither a registered baseline nor a committed model"):
        build("ppo-nothing", ENV_ID, DIFFICULTY, env)


def _tuned_file(directory, scores):
    from sls_agents.controllers.tuned import update_tuned_file

    records = {name: {"parameters": {}, "validation": {"score": score}} for name, score in scores.items()}
    update_tuned_file(directory, ENV_ID, DIFFICULTY, records)


def test_the_residual_base_is_the_best_validation_score_ties_to_the_simpler(tmp_path):
    from sls_agents.learning.residual import choose_base

    _tuned_file(tmp_path, {"best-constant": 0.99, "pid": 0.91, "pid+feedforward": 0.93, "ilc": 0.95})
    chosen = choose_base(ENV_ID, DIFFICULTY, tmp_path)
    # best-constant scores higher, but it is no feedback controller and not a candidate
    assert chosen["name"] == "ilc" and chosen["validation_scores"] == {"pid+feedforward": 0.93, "pid": 0.91,
                                                                       "ilc": 0.95}
    _tuned_file(tmp_path, {"pid": 0.93, "ilc": 0.93})
    assert choose_base(ENV_ID, DIFFICULTY, tmp_path)["name"] == "pid+feedforward"
    _tuned_file(tmp_path, {"pid+feedforward": 0.90})
    assert choose_base(ENV_ID, DIFFICULTY, tmp_path)["name"] == "pid"


def test_a_tuned_file_without_a_feedback_baseline_names_the_tuning_command(tmp_path):
    from sls_agents.learning.residual import choose_base

    _tuned_file(tmp_path, {"best-constant": 0.8})
    with pytest.raises(ValueError, match="tunes none of the residual bases.*tune_baselines"):
        choose_base(ENV_ID, DIFFICULTY, tmp_path)


def test_the_shipped_tuned_files_choose_by_their_validation_scores():
    from sls_agents.controllers.tuned import load_tuned
    from sls_agents.learning.residual import RESIDUAL_BASE_CANDIDATES, choose_base

    for env_id, difficulty in (("sls_env/ScanTrack-v1", "hard"), ("sls_env/ScanTrack-v1", "medium"),
                               ("sls_env/LayerScan-v1", "hard")):
        scores = {name: record["validation"]["score"]
                  for name, record in load_tuned(env_id, difficulty)["baselines"].items()
                  if name in RESIDUAL_BASE_CANDIDATES}
        chosen = choose_base(env_id, difficulty)["name"]
        assert scores[chosen] == max(scores.values())
        assert all(RESIDUAL_BASE_CANDIDATES.index(chosen) <= RESIDUAL_BASE_CANDIDATES.index(name)
                   for name, score in scores.items() if score == scores[chosen])


def test_a_model_acts_on_the_base_its_run_record_names(tmp_path):
    from sls_agents.controllers.feedforward import PIDFeedforwardAgent
    from sls_agents.learning.residual import LEGACY_RESIDUAL_BASE, recorded_base

    model = tmp_path / "seed0.zip"
    assert recorded_base(model) is None  # no record: the rule chooses, as for a fresh training run
    record = {"args": {"env_id": ENV_ID, "difficulty": DIFFICULTY}}
    (tmp_path / "seed0.run.json").write_text(json.dumps(record))
    assert recorded_base(model) == LEGACY_RESIDUAL_BASE == "pid+feedforward"
    (tmp_path / "seed0.run.json").write_text(json.dumps({**record, "residual_base": {"name": "pid"}}))
    assert recorded_base(model) == "pid"
    env = make_batch_env(ENV_ID, 1, difficulty=DIFFICULTY, split="train")
    pid = build_base(ENV_ID, DIFFICULTY, env, "pid")
    assert isinstance(pid, PIDAgent) and not isinstance(pid, PIDFeedforwardAgent)
    with pytest.raises(ValueError, match="residual base must be one of .*got 'best-constant'"):
        build_base(ENV_ID, DIFFICULTY, env, "best-constant")
