"""sls-train --member-blocks: the training and evaluation envs as member blocks on threads,
the same model from the same run whatever the threads do, a record that says so, and a
run in one batch that reads as it did before the setting existed."""

import json
from dataclasses import asdict

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from sls_agents.learning import train_ppo  # noqa: E402
from sls_agents.learning.arguments import Args, check_args, defining_settings, recorded_args  # noqa: E402
from sls_env.envs.member_blocks import MemberBlocksVectorEnv  # noqa: E402

ENV_ID = "sls_env/StaticSpot-v1"
TINY = ["--env-id", ENV_ID, "--difficulty", "hard", "--num-envs", "4", "--n-steps", "8", "--batch-size", "16",
        "--n-epochs", "1", "--net-arch", "8", "--total-timesteps", "64", "--eval-every-steps", "32",
        "--eval-episodes", "3", "--checkpoint-every-steps", "0", "--no-progress-bar"]


def parameters(path):
    model = train_ppo.load_model(path)
    return [tensor.detach().numpy().copy() for tensor in model.policy.parameters()]


def test_member_blocks_train_the_same_model_on_two_threads_or_one_and_record_the_setting(tmp_path):
    runs = []
    for name, threads in (("two threads", []), ("one thread", ["--block-threads", "1"])):
        out = tmp_path / name
        assert train_ppo.main([*TINY, "--member-blocks", "2", *threads, "--out", str(out)]) == 0
        record = json.loads((out / "run.json").read_text())
        assert record["args"]["member_blocks"] == 2
        assert "--member-blocks 2" in record["command"]
        runs.append(parameters(out / "final_model.zip"))
    for first, second in zip(*runs, strict=True):
        np.testing.assert_array_equal(first, second)


def test_the_training_env_is_its_blocks():
    venv = train_ppo.make_vec_env(ENV_ID, 5, 0, {"difficulty": "hard"}, member_blocks=2)
    vector = venv.venv.vector_env
    assert isinstance(vector, MemberBlocksVectorEnv) and vector.sizes == [3, 2] and vector.threads == 2
    assert venv.reset().shape == (5, *vector.single_observation_space.shape)
    venv.close()
    one_thread = train_ppo.make_vec_env(ENV_ID, 5, 0, {"difficulty": "hard"}, member_blocks=2, block_threads=1)
    assert one_thread.venv.vector_env.threads == 1 and one_thread.venv.vector_env.sizes == [3, 2]
    one_thread.close()


def test_a_run_in_one_batch_reads_as_recorded_before_the_setting():
    recorded = asdict(Args(env_id=ENV_ID))
    recorded.pop("member_blocks")  # as run.json was written before the setting existed
    assert defining_settings(recorded_args(recorded)) == defining_settings(Args(env_id=ENV_ID))
    assert defining_settings(Args(env_id=ENV_ID, member_blocks=2)) != defining_settings(Args(env_id=ENV_ID))
    assert (defining_settings(Args(env_id=ENV_ID, member_blocks=2, block_threads=1))
            == defining_settings(Args(env_id=ENV_ID, member_blocks=2)))  # threads never change the run


def test_member_blocks_refuse_what_they_cannot_cut():
    with pytest.raises(ValueError, match=r"--member-blocks must be at most --num-envs \(4\) and --eval-episodes "
                                         r"\(16\).*got 5"):
        check_args(Args(env_id=ENV_ID, num_envs=4, member_blocks=5))
    with pytest.raises(ValueError, match="--member-blocks"):
        check_args(Args(env_id=ENV_ID, member_blocks=0))
    with pytest.raises(ValueError, match=r"--block-threads must be at most --member-blocks \(2\).*got 3"):
        check_args(Args(env_id=ENV_ID, member_blocks=2, block_threads=3))
    with pytest.raises(ValueError, match="--block-threads"):
        check_args(Args(env_id=ENV_ID, member_blocks=2, block_threads=0))
    with pytest.raises(ValueError, match="--member-blocks must be 1 with a bed_bank"):
        check_args(Args(env_id="sls_env/LayerScan-v1", member_blocks=2, env_kwargs='{"bed_bank": "train"}'))
    with pytest.raises(ValueError, match="member blocks are native vector envs"):
        train_ppo.make_vec_env("sls_env/LayerScan-v1", 2, 0, {"difficulty": "easy", "bed_bank": "test"},
                               member_blocks=2)


def test_a_saved_training_env_of_blocks_takes_up_where_it_stopped():
    from sls_agents.learning.env_state import dumps_vec_env, loads_vec_env

    venv = train_ppo.make_vec_env(ENV_ID, 4, 0, {"difficulty": "hard"}, member_blocks=2)
    venv.reset()
    actions = np.full((4, 1), 0.3, np.float32)
    for _ in range(3):
        venv.step(actions)  # the threads are up
    copy = loads_vec_env(dumps_vec_env(venv))
    for _ in range(4):
        np.testing.assert_array_equal(copy.step(actions)[0], venv.step(actions)[0])
    copy.close()
    venv.close()


def test_observation_baselines_build_on_blocks_and_the_mpc_refuses_them():
    import gymnasium as gym

    from sls_agents.controllers.registry import BASELINES
    from sls_env.envs.member_blocks import make_member_blocks

    env_id = "sls_env/ScanTrack-v1"
    blocked = make_member_blocks(env_id, 4, threads=2, difficulty="hard")
    batch = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point", difficulty="hard")
    observation, _ = blocked.reset(seed=3)
    for name in ("pid", "pid+feedforward", "ilc"):
        on_blocks, on_batch = BASELINES[name](env_id, "hard", blocked), BASELINES[name](env_id, "hard", batch)
        on_blocks.reset(4)
        on_batch.reset(4)
        np.testing.assert_array_equal(on_blocks.act(observation), on_batch.act(observation))
    with pytest.raises(ValueError, match="member blocks have one view a block"):
        BASELINES["mpc"](env_id, "hard", blocked)
    blocked.close()
    batch.close()
