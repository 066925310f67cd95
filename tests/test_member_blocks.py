"""A vector env of member blocks (sls_env.envs.member_blocks) against its blocks stepped
alone: the same members, seeds and numbers to the bit, threads or not, in every autoreset
mode, with the infos of an episode that ends in one block only; and its refusals."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import sls_env  # noqa: F401  (registers the ids)
from sls_env.envs.member_blocks import MemberBlocksVectorEnv, block_sizes, concatenate_infos, make_member_blocks
from sls_env.envs.still_step import still_step

# ScanTrack's hard scans (one short vector of a drawn length and speed) end after different
# numbers of steps, so an episode ends in one block while the other's go on
ENDS_APART = ("sls_env/ScanTrack-v1", dict(difficulty="hard", randomize={"line_count": 1,
                                                                          "line_length_m": (0.2e-3, 0.6e-3)}))
SIZES = (3, 2)


def blocks_and_alone(env_id, kwargs, sizes=SIZES, threads=2, mode=AutoresetMode.SAME_STEP):
    def native(size):
        return gym.make_vec(env_id, num_envs=size, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                            **kwargs)

    return MemberBlocksVectorEnv([native(size) for size in sizes], threads=threads), [native(size) for size in sizes]


def assert_info_is_the_blocks(merged, alone_infos, sizes):
    """Each block's rows of every merged entry are that block's own entry, and zeros (False
    for a mask) where the block did not report it; nested dicts alike."""
    start = 0
    for info, size in zip(alone_infos, sizes, strict=True):
        rows = slice(start, start + size)
        _assert_nested(merged, info, rows)
        assert set(info) <= set(merged)
        start += size


def _assert_nested(merged, own, rows):
    for key, value in merged.items():
        if isinstance(value, dict):
            _assert_nested(value, None if own is None else own.get(key), rows)
        elif own is not None and key in own:
            np.testing.assert_array_equal(value[rows], own[key], err_msg=key)
        else:
            assert not value[rows].any(), f"{key} reported for a block that did not report it"


def run_side_by_side(env_id, kwargs, mode, threads, steps=30, seed=7):
    blocked, alone = blocks_and_alone(env_id, kwargs, threads=threads, mode=mode)
    observation, info = blocked.reset(seed=seed)
    starts = np.cumsum([0, *SIZES])
    results = [env.reset(seed=seed + int(start)) for env, start in zip(alone, starts)]
    np.testing.assert_array_equal(observation, np.concatenate([result[0] for result in results]))
    assert_info_is_the_blocks(info, [result[1] for result in results], SIZES)
    rng = np.random.default_rng(0)
    ends_in_one_block_only = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (sum(SIZES), 1)).astype(np.float32)
        if mode is AutoresetMode.DISABLED:
            ended = blocked._ended.copy()
            if ended.any():
                observation, info = blocked.reset(options={"reset_mask": ended})
                for env, part in zip(alone, blocked.slices):
                    if ended[part].any():
                        env.reset(options={"reset_mask": ended[part].copy()})
        step = blocked.step(actions)
        parts = [env.step(actions[part]) for env, part in zip(alone, blocked.slices)]
        for index in range(4):
            np.testing.assert_array_equal(step[index], np.concatenate([part[index] for part in parts]))
        assert_info_is_the_blocks(step[4], [part[4] for part in parts], SIZES)
        reported = ["final_info" in part[4] or "sintered_without_degradation" in part[4] for part in parts]
        ends_in_one_block_only += sum(reported) == 1
    blocked.close()
    return ends_in_one_block_only


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_members_are_their_blocks_bit_for_bit_in_every_autoreset_mode(mode, threads):
    assert run_side_by_side(*ENDS_APART, mode, threads=threads) > 0  # the one-block-only fill is exercised


def test_layer_scan_blocks_on_threads_are_their_blocks_alone():
    kwargs = dict(difficulty="hard")
    blocked, alone = blocks_and_alone("sls_env/LayerScan-v1", kwargs, sizes=(2, 2))
    blocked.reset(seed=[11, 14, 12, 13])
    alone[0].reset(seed=[11, 14])
    alone[1].reset(seed=[12, 13])
    rng = np.random.default_rng(3)
    for _ in range(6):
        actions = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        observation, reward, *_ = blocked.step(actions)
        parts = [env.step(actions[part]) for env, part in zip(alone, blocked.slices)]
        np.testing.assert_array_equal(observation, np.concatenate([part[0] for part in parts]))
        np.testing.assert_array_equal(reward, np.concatenate([part[1] for part in parts]))
    blocked.close()


def test_an_integer_seed_gives_member_i_the_seed_s_plus_i_as_one_batch_does():
    # on the paper's monolayer at easy a member's numbers do not depend on its batch
    blocked = make_member_blocks("sls_env/StaticSpot-v1", 5, threads=2)
    batch = gym.make_vec("sls_env/StaticSpot-v1", num_envs=5, vectorization_mode="vector_entry_point")
    np.testing.assert_array_equal(blocked.reset(seed=40)[0], batch.reset(seed=40)[0])
    actions = np.linspace(-1, 1, 5, dtype=np.float32)[:, None]
    for _ in range(3):
        np.testing.assert_array_equal(blocked.step(actions)[0], batch.step(actions)[0])
    assert [block.num_envs for block in blocked.blocks] == [3, 2]
    blocked.close()


def test_a_masked_reset_resets_the_masked_members_alone():
    blocked, alone = blocks_and_alone(*ENDS_APART)
    blocked.reset(seed=0)
    for env, start in zip(alone, (0, 3)):
        env.reset(seed=start)
    actions = np.zeros((5, 1), np.float32)
    blocked.step(actions)
    for env, part in zip(alone, blocked.slices):
        env.step(actions[part])
    mask = np.array([False, True, False, False, False])
    observation, info = blocked.reset(seed=[None, 90, None, None, None], options={"reset_mask": mask})
    fresh, fresh_info = alone[0].reset(seed=[None, 90, None], options={"reset_mask": mask[:3]})
    kept = alone[1].step(actions[3:])[0]  # the untouched block's last observation, one step on
    np.testing.assert_array_equal(observation[:3], fresh)
    assert_info_is_the_blocks(info, [fresh_info, {}], SIZES)
    np.testing.assert_array_equal(blocked.step(actions)[0][3:], kept)
    blocked.close()


def test_a_refused_action_steps_no_block():
    blocked, alone = blocks_and_alone(*ENDS_APART)
    blocked.reset(seed=5)
    for env, start in zip(alone, (0, 3)):
        env.reset(seed=5 + start)
    bad = np.zeros((5, 1), np.float32)
    bad[4] = np.nan
    with pytest.raises(ValueError, match="action must be finite"):
        blocked.step(bad)
    with pytest.raises(ValueError, match=r"shape \(5, 1\) or \(5,\)"):
        blocked.step(np.zeros((3, 1), np.float32))
    actions = np.full((5,), 0.2, np.float32)
    observation = blocked.step(actions)[0]
    np.testing.assert_array_equal(observation, np.concatenate([env.step(actions[part])[0]
                                                               for env, part in zip(alone, blocked.slices)]))
    blocked.close()


def test_spaces_and_the_task_are_the_blocks():
    blocked = make_member_blocks("sls_env/StaticSpot-v1", 5, threads=2, max_power_w=3.0)
    single = blocked.blocks[0]
    assert blocked.num_envs == 5 and blocked.sizes == [3, 2]
    assert blocked.single_observation_space == single.single_observation_space
    assert blocked.observation_space.shape == (5, *single.single_observation_space.shape)
    assert blocked.action_space.shape == (5, 1)
    assert blocked.max_power_w == 3.0 and blocked.control_dt == single.control_dt
    assert blocked.task.name == single.task.name
    assert blocked.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    with pytest.raises(gym.error.ResetNeeded):
        blocked.step(np.zeros((5, 1), np.float32))
    with pytest.raises(gym.error.ResetNeeded):
        blocked.reset(options={"reset_mask": np.ones(5, bool)})
    blocked.close()


def test_a_blocked_env_pickles_with_its_threads_up():
    blocked = make_member_blocks("sls_env/StaticSpot-v1", 4, threads=2)
    blocked.reset(seed=1)
    blocked.step(np.zeros((4, 1), np.float32))  # the pool is up
    compiled = len(still_step.signatures)
    copy = pickle.loads(pickle.dumps(blocked))  # exact copies go through sls_agents' env_state (its tests)
    assert copy.step(np.zeros((4, 1), np.float32))[0].shape == (4, *copy.single_observation_space.shape)
    assert len(still_step.signatures) == compiled  # the copy's arrays are typed as the original's: nothing compiled
    copy.close()
    blocked.close()


@pytest.mark.parametrize("threads", [1, 2])
def test_a_failed_block_step_asks_for_a_reset_and_names_every_failure(threads, monkeypatch):
    blocked, alone = blocks_and_alone(*ENDS_APART, threads=threads)
    blocked.reset(seed=2)
    actions = np.zeros((5, 1), np.float32)

    def broken(block):
        def step(actions):
            raise RuntimeError(f"block of {block.num_envs} broke")
        return step

    monkeypatch.setattr(blocked.blocks[0], "step", broken(blocked.blocks[0]))
    monkeypatch.setattr(blocked.blocks[1], "step", broken(blocked.blocks[1]))
    with pytest.raises(RuntimeError, match="block of 3 broke") as failure:
        blocked.step(actions)
    assert any("block 1 failed too" in note and "block of 2 broke" in note for note in failure.value.__notes__)
    monkeypatch.undo()
    with pytest.raises(gym.error.ResetNeeded):
        blocked.step(actions)
    observation, _ = blocked.reset(seed=2)
    expected = np.concatenate([env.reset(seed=2 + start)[0] for env, start in zip(alone, (0, 3))])
    np.testing.assert_array_equal(observation, expected)
    blocked.close()
    with pytest.raises(gym.error.ClosedEnvironmentError):
        blocked.step(actions)


def test_block_sizes_cut_evenly_larger_first():
    assert block_sizes(16, 2) == [8, 8]
    assert block_sizes(10, 4) == [3, 3, 2, 2]
    assert block_sizes(1, 1) == [1]
    with pytest.raises(ValueError, match="blocks must be at most num_envs \\(3\\).*got 4"):
        block_sizes(3, 4)
    with pytest.raises(ValueError, match="blocks"):
        block_sizes(3, 0)


def test_refusals_name_what_is_wrong():
    with pytest.raises(ValueError, match="blocks must hold at least one"):
        MemberBlocksVectorEnv([])
    with pytest.raises(ValueError, match="threads"):
        make_member_blocks("sls_env/StaticSpot-v1", 2, threads=0)
    with pytest.raises(ValueError, match="native sls_env vector envs"):
        MemberBlocksVectorEnv([gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")])
    same_step = gym.make_vec("sls_env/StaticSpot-v1", num_envs=1, vectorization_mode="vector_entry_point")
    next_step = gym.make_vec("sls_env/StaticSpot-v1", num_envs=1, vectorization_mode="vector_entry_point",
                             autoreset_mode="NextStep")
    with pytest.raises(ValueError, match="share their env class, task, autoreset mode"):
        MemberBlocksVectorEnv([same_step, next_step])
    stronger = gym.make_vec("sls_env/StaticSpot-v1", num_envs=1, vectorization_mode="vector_entry_point",
                            max_power_w=3.0)
    with pytest.raises(ValueError, match="max_power_w=3.0"):
        MemberBlocksVectorEnv([same_step, stronger])
    with pytest.raises(ValueError, match="distinct envs"):
        MemberBlocksVectorEnv([same_step, same_step])
    with pytest.raises(ValueError, match="render_mode 'human'"):
        make_member_blocks("sls_env/StaticSpot-v1", 2, render_mode="human")
    with pytest.raises(ValueError, match=r"threads must be at most num_envs \(1\).*got 2"):
        make_member_blocks("sls_env/StaticSpot-v1", 1, threads=2)


def test_an_unreported_key_is_filled_as_gymnasium_fills_it():
    merged = concatenate_infos([{"a": np.ones(2), "_a": np.ones(2, bool), "nested": {"b": np.ones((2, 3))}}, {}],
                               [2, 1])
    np.testing.assert_array_equal(merged["a"], [1, 1, 0])
    np.testing.assert_array_equal(merged["_a"], [True, True, False])
    assert merged["nested"]["b"].shape == (3, 3) and not merged["nested"]["b"][2].any()
    np.testing.assert_array_equal(merged["_nested"], [True, True, False])  # made where no block gave one
    assert "_b" not in merged["nested"]  # the dict's mask says where its entries are
    unmasked = concatenate_infos([{"a": np.ones(1)}, {"a": np.ones(2), "_a": np.array([True, False])}], [1, 2])
    np.testing.assert_array_equal(unmasked["_a"], [True, True, False])
    assert "_a" not in concatenate_infos([{"a": np.ones(1)}, {"a": np.ones(2)}], [1, 2])
    with pytest.raises(TypeError, match="info\\['c'\\] must be an array"):
        concatenate_infos([{"c": 1.0}], [1])


def test_rgb_frames_are_the_members_in_order():
    blocked = make_member_blocks("sls_env/StaticSpot-v1", 3, threads=2, render_mode="rgb_array")
    blocked.reset(seed=0)
    frames = blocked.render()
    assert len(frames) == 3
    np.testing.assert_array_equal(frames[2], blocked.blocks[1].render()[0])
    blocked.close()
