"""The image policy (sls-train --image-policy, the ppo-cnn agents): its features extractor
reads exactly the thermal image's pixels through the CNN and every other entry through
its own layer, on both machine-sensor versions and under a frame stack; a trained model
loads, in a fresh process too, as an agent of the benchmark; what cannot work is refused
in one line."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402

import sls_env  # noqa: E402, F401 (registers the envs)
from sls_agents.common.names import (  # noqa: E402
    LEARNED_ALGOS,
    algo_match,
    default_algos,
    frame_stack_of,
    is_recurrent,
    is_residual,
    reads_image,
    training_flags,
)
from sls_agents.common.rollouts import make_batch_env, run_episodes  # noqa: E402
from sls_agents.learning import train_ppo  # noqa: E402
from sls_agents.learning.arguments import parse_args  # noqa: E402
from sls_agents.learning.image_columns import observes_image, registered_observation_names  # noqa: E402
from sls_agents.learning.image_policy import IMAGE_FEATURES, ImageFeaturesExtractor  # noqa: E402
from sls_agents.learning.ppo_agent import PPOAgent, load_learned_agent  # noqa: E402
from sls_agents.learning.residual import augmented_names  # noqa: E402

ENV_ID, DIFFICULTY = "sls_env/ScanTrack-v2", "easy"
SHORT = ["--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--num-envs", "4", "--n-steps", "32", "--batch-size", "64",
         "--n-epochs", "1", "--total-timesteps", "256", "--eval-every-steps", "0", "--checkpoint-every-steps", "0",
         "--no-progress-bar"]


def extractor(names, frames=1):
    box = spaces.Box(-10.0, 10.0, (len(names) * frames,), np.float32)
    torch.manual_seed(0)
    return ImageFeaturesExtractor(box, names)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A short run of the image policy: its folder."""
    out = tmp_path_factory.mktemp("ppo-cnn") / "run"
    assert train_ppo.main([*SHORT, "--image-policy", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("env_id", ["sls_env/ScanTrack-v2", "sls_env/LayerScan-v2"])
def test_the_extractor_reads_the_image_pixels_row_major_and_every_other_entry_apart(env_id):
    names = registered_observation_names(env_id)
    features = extractor(names)
    observations = torch.randn(3, len(names))
    assert features(observations).shape == (3, features.features_dim) == (3, 128)
    images = features.images(observations)
    assert images.shape == (3, 1, 13, 13)
    for row, col in ((0, 0), (0, 12), (6, 6), (12, 3)):
        assert torch.equal(images[:, 0, row, col], observations[:, names.index(f"image_theta[{row},{col}]")])
    others = [column for column, name in enumerate(names) if not name.startswith("image_theta[")]
    assert torch.equal(features.others(observations), observations[:, others])


def test_a_pixel_reaches_only_the_cnn_and_another_entry_only_its_own_layer():
    names = registered_observation_names(ENV_ID)
    features = extractor(names)
    observations = torch.randn(4, len(names))
    cnn_part, other_part = slice(0, IMAGE_FEATURES), slice(IMAGE_FEATURES, None)
    with torch.no_grad():
        before = features(observations)
        for name in ("image_theta[5,7]", "image_theta[0,12]", "coax_theta", "power_share", "heading_x"):
            perturbed = observations.clone()
            perturbed[:, names.index(name)] += 3.0
            after = features(perturbed)
            pixels_changed = int((features.images(perturbed) != features.images(observations)).sum())
            others_changed = int((features.others(perturbed) != features.others(observations)).sum())
            if name.startswith("image_theta["):
                assert (pixels_changed, others_changed) == (4, 0), name
                changed, unchanged = cnn_part, other_part
            else:
                assert (pixels_changed, others_changed) == (0, 4), name
                changed, unchanged = other_part, cnn_part
            assert not torch.equal(after[:, changed], before[:, changed]), name
            assert torch.equal(after[:, unchanged], before[:, unchanged]), name


def test_a_frame_stack_is_one_channel_per_frame_and_a_residual_base_action_an_other_entry():
    names = augmented_names(registered_observation_names(ENV_ID))
    features = extractor(names, frames=3)
    observations = torch.randn(2, 3 * len(names))
    images = features.images(observations)
    assert images.shape == (2, 3, 13, 13) and features.cnn[0].in_channels == 3
    centre = names.index("image_theta[6,6]")
    for frame in range(3):
        assert torch.equal(images[:, frame, 6, 6], observations[:, frame * len(names) + centre])
    others = features.others(observations)
    assert others.shape == (2, 3 * (len(names) - 169))
    assert torch.equal(others[:, len(names) - 170], observations[:, len(names) - 1])  # the first frame's base action


def test_an_observation_without_an_image_or_of_another_width_is_refused():
    with pytest.raises(ValueError, match=r"observation_names holds no thermal image \(no 'image_theta\[r,c\]' "
                                         r"entries; got 60 entries: patch_theta\[0,0\]"):
        extractor(registered_observation_names("sls_env/ScanTrack-v1"))
    names = registered_observation_names(ENV_ID)
    box = spaces.Box(-10.0, 10.0, (len(names) + 1,), np.float32)
    with pytest.raises(ValueError, match=r"observation_space of shape \(178,\) is not a whole number of observations "
                                         "of the 177 entries"):
        ImageFeaturesExtractor(box, names)
    with pytest.raises(ValueError, match="not one square image laid out row by row"):
        extractor([name for name in names if name != "image_theta[3,4]"])


def test_the_names_of_image_agents_say_what_sls_train_trains():
    assert reads_image("ppo-cnn") and not is_residual("ppo-cnn") and frame_stack_of("ppo-cnn") == 1
    assert reads_image("ppo-cnn-residual-stack4") and is_residual("ppo-cnn-residual-stack4")
    assert frame_stack_of("ppo-cnn-residual-stack4") == 4 and not is_recurrent("ppo-cnn-residual-stack4")
    assert not any(reads_image(algo) for algo in ("ppo", "ppo-stack4", "ppo-residual", "ppo-lstm"))
    assert training_flags("ppo-cnn") == ["--frame-stack", "1", "--image-policy"]
    assert training_flags("ppo-stack4") == ["--frame-stack", "4"]
    args = parse_args(["--env-id", ENV_ID, *training_flags("ppo-cnn-residual")])
    assert args.image_policy and args.residual and args.frame_stack == 1
    with pytest.raises(ValueError, match="'ppo-lstm-cnn'.*trained with PPO only"):
        algo_match("ppo-lstm-cnn")


def test_ppo_cnn_is_a_default_learned_agent_only_where_the_task_observes_an_image():
    assert observes_image("sls_env/ScanTrack-v2") and observes_image("sls_env/LayerScan-v2")
    assert not observes_image("sls_env/ScanTrack-v1") and not observes_image("sls_env/StaticSpot-v1")
    assert default_algos(False) == LEARNED_ALGOS and "ppo-cnn" not in LEARNED_ALGOS
    assert default_algos(True) == (*LEARNED_ALGOS, "ppo-cnn")


def test_image_policy_on_an_env_without_an_image_or_with_recurrent_is_refused_in_one_line(capsys):
    with pytest.raises(SystemExit) as stop:
        parse_args(["--env-id", "sls_env/ScanTrack-v1", "--image-policy"])
    assert stop.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "sls-train: error: --image-policy needs an env that observes a thermal image (ScanTrack-v2, LayerScan-v2), "
        "got --env-id 'sls_env/ScanTrack-v1', which observes none"]
    with pytest.raises(SystemExit):
        parse_args(["--env-id", ENV_ID, "--image-policy", "--recurrent"])
    assert capsys.readouterr().err.strip().splitlines() == [
        "sls-train: error: --image-policy takes no --recurrent: the image CNN is trained with PPO only"]


def test_sls_train_image_policy_saves_a_model_the_benchmark_runs_as_an_agent(trained):
    record = json.loads((trained / "run.json").read_text())
    assert record["args"]["image_policy"] and record["features_extractor"] == "ImageFeaturesExtractor"
    env = make_batch_env(ENV_ID, 2, difficulty=DIFFICULTY, split="test")
    agent = load_learned_agent(trained / "final_model.zip", "ppo-cnn", env, ENV_ID, DIFFICULTY)
    assert isinstance(agent, PPOAgent) and agent.learned and agent.frame_stack == 1
    assert isinstance(agent.model.policy.features_extractor, ImageFeaturesExtractor)
    records = run_episodes(agent, ENV_ID, [20_000, 20_001], env=env)
    assert np.all(records.steps > 0) and np.all(np.isfinite(records.sintered_without_degradation))
    with pytest.raises(ValueError, match="holds an image-reading \\(CNN\\) policy, but its folder 'ppo' says it "
                                         "reads the flat observation"):
        load_learned_agent(trained / "final_model.zip", "ppo", env, ENV_ID, DIFFICULTY)


def test_a_saved_image_policy_loads_and_acts_in_a_fresh_process(trained):
    script = (
        "import sys, numpy as np, sls_env\n"
        "from sls_agents.common.rollouts import make_batch_env\n"
        "from sls_agents.learning.ppo_agent import load_learned_agent\n"
        f"env = make_batch_env({ENV_ID!r}, 2, difficulty={DIFFICULTY!r}, split='test')\n"
        f"agent = load_learned_agent(sys.argv[1], 'ppo-cnn', env, {ENV_ID!r}, {DIFFICULTY!r})\n"
        "agent.reset(2)\n"
        "actions = agent.act(env.reset(seed=[20000, 20001])[0])\n"
        "print(type(agent.model.policy.features_extractor).__name__, actions.shape,\n"
        "      bool(np.all(np.abs(actions) <= 1)))\n"
    )
    done = subprocess.run([sys.executable, "-c", script, str(trained / "final_model.zip")], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["ImageFeaturesExtractor", "(2,", "1)", "True"]


def test_resuming_an_image_checkpoint_without_image_policy_is_refused(trained, tmp_path, capsys):
    status = train_ppo.main([*SHORT, "--resume-from", str(trained / "final_model.zip"), "--out",
                             str(tmp_path / "on")])
    assert status == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"sls-train: error: --resume-from {str(trained / 'final_model.zip')!r} holds an image-reading (CNN) policy, "
        "but the run is not --image-policy: resume it with --image-policy"]


def test_sls_benchmark_run_refuses_ppo_cnn_on_a_task_without_an_image(tmp_path, capsys):
    from sls_agents.benchmark import cli as benchmark

    status = benchmark.main(["run", "--env-id", "sls_env/ScanTrack-v1", "--difficulty", "easy", "--out",
                             str(tmp_path / "bench"), "--algos", "ppo-cnn", "--no-progress"])
    assert status == 2
    assert "--algos: 'ppo-cnn' reads the thermal image, which sls_env/ScanTrack-v1 does not observe" in \
        capsys.readouterr().err


def test_sls_benchmark_run_trains_and_evaluates_ppo_cnn_by_its_name(tmp_path, monkeypatch):
    import csv

    from stand_in_agents import reference_stand_ins

    from sls_agents.benchmark import cli as benchmark

    # the two references the normalised score needs, as constant powers: this test is about the learned cell
    monkeypatch.setattr(benchmark, "load_baselines", reference_stand_ins)
    out = tmp_path / "bench"
    assert benchmark.main(["run", "--env-id", ENV_ID, "--difficulty", DIFFICULTY, "--seeds", "20000:20002",
                           "--out", str(out), "--models-root", str(tmp_path / "no-models"), "--train-seeds", "0:1",
                           "--algos", "ppo-cnn", "--agents", "ppo-cnn", "--total-timesteps", "32", "--no-progress",
                           "--train-args", "--num-envs 2 --n-steps 16 --batch-size 16 --n-epochs 1 "
                           "--eval-every-steps 0 --checkpoint-every-steps 0 --no-progress-bar"]) == 0
    record = json.loads((out / "models" / "ScanTrack-v2" / DIFFICULTY / "ppo-cnn" / "seed0" / "run.json").read_text())
    assert record["args"]["image_policy"] and record["features_extractor"] == "ImageFeaturesExtractor"
    with open(out / "results.csv", newline="") as table:
        rows = [row for row in csv.DictReader(table) if row["agent"] == "ppo-cnn"]
    assert [(row["training_seed"], row["seed"]) for row in rows] == [("0", "20000"), ("0", "20001")]


class ConstantBase:
    """A stateless base controller at half power: this test is about how the residual meets the image policy."""

    def reset(self, num_envs=1):
        pass

    def reset_members(self, mask):
        pass

    def act(self, observations):
        return np.zeros((len(observations), 1), np.float32)


def test_an_image_residual_reads_the_base_action_beside_the_image_and_acts_on_its_base(tmp_path, monkeypatch):
    from sls_agents.learning import ppo_agent
    from sls_agents.learning.residual import ResidualPPOAgent

    # no baseline is tuned for the v2 tasks yet: a constant base stands in for the pid+feedforward
    monkeypatch.setattr(train_ppo, "build_base", lambda env_id, difficulty, env, base=None: ConstantBase())
    monkeypatch.setattr(ppo_agent, "build_base", lambda env_id, difficulty, env, base=None: ConstantBase())
    out = tmp_path / "run"
    assert train_ppo.main([*SHORT, "--image-policy", "--residual", "--frame-stack", "2", "--num-envs", "2",
                           "--total-timesteps", "64", "--out", str(out)]) == 0
    env = make_batch_env(ENV_ID, 2, difficulty=DIFFICULTY, split="test")
    agent = load_learned_agent(out / "final_model.zip", "ppo-cnn-residual-stack2", env, ENV_ID, DIFFICULTY)
    assert isinstance(agent, ResidualPPOAgent) and agent.frame_stack == 2
    features = agent.policy.model.policy.features_extractor
    width = env.single_observation_space.shape[0] + 1
    assert features.frames == 2 and features.other_columns[-1].item() == 2 * width - 1  # the newest base action
    agent.reset(2)
    actions = agent.act(env.reset(seed=[20_000, 20_001])[0])
    assert actions.shape == (2, 1) and np.all(np.abs(actions) <= 1.0)
