"""Tests for the SB3 adapter over natively batched Gymnasium vector envs.

Only Gymnasium's own environments (and one tiny env defined here to exercise info
layouts) are used, so these tests check the adapter's API translation independently
of the sintering environments.
"""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from sls_agents.learning.sb3_vec_env import SB3VecEnv, split_batched_info  # noqa: E402


class RecordStepObservation(gym.Wrapper):
    """Remember the last observation the wrapped env returned from ``step``/``reset``.

    Lets a test compare the adapter's ``terminal_observation`` with what the
    Gymnasium env itself produced on the final step, independently of ``final_obs``.
    """

    def __init__(self, env):
        super().__init__(env)
        self.last_step_observation = None
        self.last_reset_observation = None

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.last_reset_observation = np.array(observation, copy=True)
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.last_step_observation = np.array(observation, copy=True)
        return observation, reward, terminated, truncated, info


class CountdownEnv(gym.Env):
    """Deterministic env whose episodes last ``2 + env_id`` steps and end by termination.

    Its infos mimic what the sintering env reports: a nested ``reward_terms`` dict every
    step, an ``episode_summary`` only on the final step (so it only appears under
    Gymnasium's ``final_info``) and a ``reset_marker`` from ``reset``.
    """

    observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, env_id: int, render_mode: str | None = None):
        self.env_id = env_id
        self.render_mode = render_mode
        self.steps_taken = 0

    def render(self):
        """A 4x6 frame whose shade identifies the env (no pygame needed)."""
        return np.full((4, 6, 3), 40 * self.env_id, dtype=np.uint8)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.steps_taken = 0
        return np.zeros(2, dtype=np.float32), {"reset_marker": self.env_id}

    def step(self, action):
        self.steps_taken += 1
        episode_over = self.steps_taken == 2 + self.env_id
        info = {"reward_terms": {"progress": 1.0, "penalty": -0.5 * self.env_id}}
        if episode_over:
            info["episode_summary"] = {"length": float(self.steps_taken)}
        observation = np.array([self.steps_taken, self.env_id], dtype=np.float32)
        return observation, 1.0, episode_over, False, info


def make_cartpole_adapter(num_envs: int = 4, render_mode: str | None = None) -> SB3VecEnv:
    return SB3VecEnv(
        SyncVectorEnv(
            [lambda: RecordStepObservation(gym.make("CartPole-v1", render_mode=render_mode)) for _ in range(num_envs)],
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
    )


def make_short_pendulum_adapter(num_envs: int = 3, episode_steps: int = 5) -> SB3VecEnv:
    return SB3VecEnv(
        SyncVectorEnv(
            [lambda: RecordStepObservation(gym.make("Pendulum-v1", max_episode_steps=episode_steps))
             for _ in range(num_envs)],
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
    )


def make_countdown_adapter(num_envs: int = 3, render_mode: str | None = None) -> SB3VecEnv:
    return SB3VecEnv(
        SyncVectorEnv(
            [lambda env_id=env_id: CountdownEnv(env_id, render_mode) for env_id in range(num_envs)],
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
    )


@pytest.fixture
def single_torch_thread():
    """Keep PPO timings predictable on small CI machines, then restore the setting."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


# ---------------------------------------------------------------- spaces and shapes


def test_spaces_are_the_single_env_spaces():
    adapter = make_cartpole_adapter(num_envs=3)
    assert adapter.num_envs == 3
    assert adapter.observation_space == adapter.vector_env.single_observation_space
    assert adapter.action_space == adapter.vector_env.single_action_space
    assert adapter.observation_space.shape == (4,)
    assert isinstance(adapter.action_space, gym.spaces.Discrete)
    adapter.close()


def test_reset_and_step_return_sb3_shapes_and_dtypes():
    adapter = make_cartpole_adapter(num_envs=3)
    adapter.seed(0)
    observations = adapter.reset()
    assert isinstance(observations, np.ndarray)
    assert observations.shape == (3, 4)
    assert len(adapter.reset_infos) == 3

    observations, rewards, dones, infos = adapter.step(np.array([0, 1, 0]))
    assert observations.shape == (3, 4)
    assert observations.dtype == np.float32
    assert rewards.shape == (3,) and rewards.dtype == np.float32
    assert dones.shape == (3,) and dones.dtype == np.bool_
    assert isinstance(infos, list) and len(infos) == 3
    assert all(isinstance(info, dict) for info in infos)
    assert all(info["TimeLimit.truncated"] is False for info in infos)
    adapter.close()


def test_step_wait_without_step_async_is_an_error():
    adapter = make_cartpole_adapter(num_envs=2)
    adapter.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        adapter.step_wait()


def test_returned_observations_do_not_alias_each_other():
    adapter = make_cartpole_adapter(num_envs=2)
    adapter.seed(0)
    first = adapter.reset()
    kept = first.copy()
    adapter.step(np.array([1, 1]))
    np.testing.assert_array_equal(first, kept)


# ---------------------------------------------------------------- episode ends


def test_termination_reports_terminal_observation_and_no_time_limit():
    adapter = make_cartpole_adapter(num_envs=2)
    adapter.seed(7)
    adapter.reset()
    sub_envs = adapter.vector_env.envs
    # Pushing left forever topples the pole well before CartPole's 500-step limit.
    for _ in range(200):
        observations, _, dones, infos = adapter.step(np.zeros(2, dtype=np.int64))
        for env_index in range(2):
            if dones[env_index]:
                info = infos[env_index]
                np.testing.assert_array_equal(info["terminal_observation"], sub_envs[env_index].last_step_observation)
                assert info["TimeLimit.truncated"] is False
                # The returned observation already starts the next episode.
                np.testing.assert_array_equal(observations[env_index], sub_envs[env_index].last_reset_observation)
            else:
                assert "terminal_observation" not in infos[env_index]
        if dones.any():
            break
    assert dones.any(), "CartPole with a constant action should have terminated"


def test_time_limit_end_is_reported_as_truncation():
    episode_steps = 5
    adapter = make_short_pendulum_adapter(num_envs=3, episode_steps=episode_steps)
    adapter.seed(1)
    adapter.reset()
    sub_envs = adapter.vector_env.envs
    action = np.zeros((3, 1), dtype=np.float32)
    for _ in range(episode_steps - 1):
        _, _, dones, infos = adapter.step(action)
        assert not dones.any()
        assert all(info["TimeLimit.truncated"] is False for info in infos)
    observations, _, dones, infos = adapter.step(action)
    assert dones.all()
    for env_index, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(info["terminal_observation"], sub_envs[env_index].last_step_observation)
        np.testing.assert_array_equal(observations[env_index], sub_envs[env_index].last_reset_observation)


def test_terminal_observation_matches_gymnasium_final_obs():
    """Same seeds, same actions: the adapter must hand on exactly Gymnasium's final_obs."""
    num_envs, seed = 4, 11

    def make_vector_env():
        return SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(num_envs)],
                             autoreset_mode=AutoresetMode.SAME_STEP)

    reference = make_vector_env()
    reference.reset(seed=seed)
    adapter = SB3VecEnv(make_vector_env())
    adapter.seed(seed)
    adapter.reset()
    action_rng = np.random.default_rng(0)
    episode_ends = 0
    for _ in range(150):
        actions = action_rng.integers(0, 2, size=num_envs)
        _, _, terminated, truncated, reference_info = reference.step(actions)
        _, _, dones, infos = adapter.step(actions)
        np.testing.assert_array_equal(dones, terminated | truncated)
        for env_index in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos[env_index]["terminal_observation"],
                                          reference_info["final_obs"][env_index])
            episode_ends += 1
    assert episode_ends > num_envs, "random CartPole episodes should end several times in 150 steps"


def test_infos_are_split_per_env_and_final_info_is_merged():
    adapter = make_countdown_adapter(num_envs=3)
    adapter.reset()
    assert [info["reset_marker"] for info in adapter.reset_infos] == [0, 1, 2]

    _, _, dones, infos = adapter.step(np.zeros(3, dtype=np.int64))
    assert not dones.any()
    for env_index, info in enumerate(infos):
        assert info["reward_terms"] == {"progress": 1.0, "penalty": -0.5 * env_index}
        assert "episode_summary" not in info

    # Env 0 ends on its 2nd step; envs 1 and 2 are still running.
    _, _, dones, infos = adapter.step(np.zeros(3, dtype=np.int64))
    np.testing.assert_array_equal(dones, [True, False, False])
    assert infos[0]["episode_summary"] == {"length": 2.0}
    assert infos[0]["reward_terms"] == {"progress": 1.0, "penalty": 0.0}
    np.testing.assert_array_equal(infos[0]["terminal_observation"], [2.0, 0.0])
    assert infos[0]["TimeLimit.truncated"] is False
    assert adapter.reset_infos[0] == {"reset_marker": 0}
    for env_index in (1, 2):
        assert "episode_summary" not in infos[env_index]
        assert "terminal_observation" not in infos[env_index]
        assert infos[env_index]["reward_terms"] == {"progress": 1.0, "penalty": -0.5 * env_index}


def test_split_batched_info_honours_masks_and_unmasked_nested_entries():
    batched_info = {
        "power": np.array([1.5, 0.0, 2.5]),
        "_power": np.array([True, False, True]),
        # Like Gymnasium's vector RecordEpisodeStatistics: outer mask, no inner masks.
        "episode": {"r": np.array([0.0, 9.0, 0.0]), "l": np.array([0, 4, 0])},
        "_episode": np.array([False, True, False]),
        "per_env_rows": np.arange(6).reshape(3, 2),
        "shared_scalar": 3,
        "_underscored": np.array([7, 8, 9]),
    }
    per_env = split_batched_info(batched_info, num_envs=3)
    assert per_env[0] == {"power": 1.5, "per_env_rows": pytest.approx([0, 1]), "shared_scalar": 3, "_underscored": 7}
    assert "power" not in per_env[1]
    assert per_env[1]["episode"] == {"r": 9.0, "l": 4}
    assert "episode" not in per_env[0] and "episode" not in per_env[2]
    np.testing.assert_array_equal(per_env[2]["per_env_rows"], [4, 5])
    per_env[2]["per_env_rows"][0] = -1
    assert batched_info["per_env_rows"][2, 0] == 4, "rows must be copies, not views into the env's buffers"


# ---------------------------------------------------------------- seeding and options


def roll_out(adapter: SB3VecEnv, seed: int, num_steps: int = 60):
    adapter.seed(seed)
    trajectory = [adapter.reset()]
    action_rng = np.random.default_rng(123)
    for _ in range(num_steps):
        observations, rewards, dones, _ = adapter.step(action_rng.integers(0, 2, size=adapter.num_envs))
        trajectory.extend([observations, rewards, dones])
    return trajectory


def test_equal_seeds_give_identical_trajectories_and_different_seeds_differ():
    first = roll_out(make_cartpole_adapter(num_envs=3), seed=5)
    second = roll_out(make_cartpole_adapter(num_envs=3), seed=5)
    other = roll_out(make_cartpole_adapter(num_envs=3), seed=6)
    for left, right in zip(first, second, strict=True):
        np.testing.assert_array_equal(left, right)
    assert not np.array_equal(first[0], other[0])


def test_seed_follows_sb3_convention_and_is_used_once():
    seed = 42
    adapter = make_cartpole_adapter(num_envs=3)
    assert adapter.seed(seed) == [seed, seed + 1, seed + 2]
    seeded_observations = adapter.reset()

    reference = SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(3)],
                              autoreset_mode=AutoresetMode.SAME_STEP)
    reference_observations, _ = reference.reset(seed=[seed, seed + 1, seed + 2])
    np.testing.assert_array_equal(seeded_observations, reference_observations)

    # The stored seeds were consumed: the next reset continues the RNG instead of replaying.
    assert not np.array_equal(adapter.reset(), seeded_observations)


def test_reset_options_are_passed_to_the_vector_env():
    adapter = make_cartpole_adapter(num_envs=2)
    # CartPole draws its initial state uniformly from [low, high].
    adapter.set_options({"low": 0.03, "high": 0.03})
    np.testing.assert_allclose(adapter.reset(), np.full((2, 4), 0.03), rtol=1e-6)
    # Options, like seeds, apply to one reset only.
    assert not np.allclose(adapter.reset(), 0.03)

    adapter.set_options([{"low": 0.01, "high": 0.01}, {"low": 0.02, "high": 0.02}])
    with pytest.raises(ValueError, match="one reset-options dict"):
        adapter.reset()


# ---------------------------------------------------------------- autoreset mode


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_unsupported_autoreset_modes_are_refused(mode):
    vector_env = SyncVectorEnv([lambda: gym.make("CartPole-v1")], autoreset_mode=mode)
    with pytest.raises(ValueError, match=mode.name) as error:
        SB3VecEnv(vector_env)
    assert "SAME_STEP" in str(error.value)


@pytest.mark.parametrize("mode", ["NextStep", "Disabled"])
def test_the_native_vector_env_in_another_mode_is_refused_and_same_step_accepted(mode):
    import sls_env  # noqa: F401  (registers the ids)

    make = lambda **kwargs: gym.make_vec("sls_env/StaticSpot-v1", num_envs=2,  # noqa: E731
                                         vectorization_mode="vector_entry_point", **kwargs)
    with pytest.raises(ValueError, match=AutoresetMode(mode).name) as error:
        SB3VecEnv(make(autoreset_mode=mode))
    assert "autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP" in str(error.value)
    assert SB3VecEnv(make()).metadata["autoreset_mode"] is AutoresetMode.SAME_STEP


def test_missing_autoreset_mode_is_refused():
    vector_env = SyncVectorEnv([lambda: gym.make("CartPole-v1")], autoreset_mode=AutoresetMode.SAME_STEP)
    del vector_env.metadata["autoreset_mode"]
    with pytest.raises(ValueError, match="NEXT_STEP"):
        SB3VecEnv(vector_env)


def test_single_env_is_refused_with_a_pointer_to_dummy_vec_env():
    with pytest.raises(TypeError, match="DummyVecEnv"):
        SB3VecEnv(gym.make("CartPole-v1"))


# ---------------------------------------------------------------- attributes, rendering, close


def test_attribute_access_delegates_to_the_vector_env():
    adapter = make_cartpole_adapter(num_envs=3)
    assert adapter.get_attr("num_envs") == [3, 3, 3]
    assert adapter.get_attr("num_envs", indices=[0, 2]) == [3, 3]
    assert adapter.get_attr("render_mode", indices=1) == [None]
    assert adapter.has_attr("single_action_space")
    assert not adapter.has_attr("no_such_attribute")

    adapter.set_attr("experiment_tag", "run-7")
    assert adapter.vector_env.experiment_tag == "run-7"
    with pytest.raises(ValueError, match="shared"):
        adapter.set_attr("experiment_tag", "partial", indices=[0])

    expected = [adapter.vector_env.get_attr("np_random_seed")]
    assert adapter.env_method("get_attr", "np_random_seed", indices=[1]) == expected
    assert len(adapter.env_method("get_attr", "np_random_seed")) == 3

    assert adapter.env_is_wrapped(gym.Wrapper) == [False, False, False]
    assert adapter.env_is_wrapped(gym.Wrapper, indices=[2]) == [False]


def test_render_tiles_rgb_frames_and_is_none_without_render_mode():
    rendering = make_countdown_adapter(num_envs=4, render_mode="rgb_array")
    rendering.reset()
    frames = rendering.get_images()
    assert [frame[0, 0, 0] for frame in frames] == [0, 40, 80, 120]
    image = rendering.render()
    # SB3 tiles 4 frames of 4x6 into a 2x2 grid, the single frame VecVideoRecorder expects.
    assert image.shape == (8, 12, 3)
    assert rendering.metadata["render_fps"] == 4
    rendering.close()

    silent = make_cartpole_adapter(num_envs=2)
    silent.reset()
    assert silent.render() is None


def test_close_closes_the_vector_env():
    adapter = make_cartpole_adapter(num_envs=2)
    adapter.reset()
    adapter.close()
    assert adapter.vector_env.closed


# ---------------------------------------------------------------- SB3 integration


class CollectEpisodeInfos(BaseCallback):
    """Gather the infos SB3 hands to callbacks at episode ends."""

    def __init__(self):
        super().__init__()
        self.episode_end_infos = []

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done:
                self.episode_end_infos.append(info)
        return True


def test_ppo_learns_through_the_adapter_and_sees_episode_stats(single_torch_thread):
    """PPO runs end to end; episode stats from final_info reach SB3's callbacks and logger."""
    adapter = SB3VecEnv(
        SyncVectorEnv(
            [lambda: gym.wrappers.RecordEpisodeStatistics(gym.make("CartPole-v1")) for _ in range(4)],
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
    )
    callback = CollectEpisodeInfos()
    model = PPO("MlpPolicy", adapter, n_steps=64, batch_size=64, n_epochs=2, device="cpu", seed=0)
    model.learn(total_timesteps=2000, callback=callback)
    assert model.num_timesteps >= 2000
    assert callback.episode_end_infos, "CartPole episodes should end within 2000 steps"
    for info in callback.episode_end_infos:
        assert "terminal_observation" in info
        assert {"r", "l", "t"} <= set(info["episode"])
    # SB3 fills ep_info_buffer from info["episode"], which only exists via final_info.
    assert len(model.ep_info_buffer) > 0
    adapter.close()


def test_adapter_stacks_under_sb3_vec_env_wrappers(single_torch_thread):
    adapter = make_short_pendulum_adapter(num_envs=2, episode_steps=20)
    wrapped = VecNormalize(VecMonitor(adapter))
    model = PPO("MlpPolicy", wrapped, n_steps=32, batch_size=64, n_epochs=1, device="cpu", seed=0)
    model.learn(total_timesteps=128)
    assert len(model.ep_info_buffer) > 0
    wrapped.close()


def mean_first_episode_return(adapter: SB3VecEnv, choose_actions, seed: int) -> float:
    """Average return of the first episode of every sub-env (CartPole caps it at 500)."""
    adapter.seed(seed)
    observations = adapter.reset()
    running_returns = np.zeros(adapter.num_envs)
    first_returns = np.full(adapter.num_envs, np.nan)
    while np.isnan(first_returns).any():
        observations, rewards, dones, _ = adapter.step(choose_actions(observations))
        running_returns += rewards
        for env_index in np.flatnonzero(dones & np.isnan(first_returns)):
            first_returns[env_index] = running_returns[env_index]
        running_returns[dones] = 0.0
    return float(first_returns.mean())


def test_ppo_trained_through_the_adapter_beats_a_random_policy(single_torch_thread):
    """A/B check that the adapter feeds PPO correct transitions: learning must happen.

    20k CartPole steps with RL-Zoo-style hyperparameters take about 5 s on one core and
    usually reach returns in the hundreds; a random policy averages about 20.
    """
    training_env = make_cartpole_adapter(num_envs=8)
    model = PPO(
        "MlpPolicy",
        training_env,
        n_steps=32,
        batch_size=256,
        n_epochs=20,
        gamma=0.98,
        gae_lambda=0.8,
        ent_coef=0.0,
        learning_rate=1e-3,
        device="cpu",
        seed=0,
    )
    model.learn(total_timesteps=20_000)

    evaluation_env = make_cartpole_adapter(num_envs=8)
    action_rng = np.random.default_rng(0)
    random_return = mean_first_episode_return(
        evaluation_env, lambda observations: action_rng.integers(0, 2, size=len(observations)), seed=1000
    )
    trained_return = mean_first_episode_return(
        evaluation_env, lambda observations: model.predict(observations, deterministic=True)[0], seed=1000
    )
    assert trained_return > 2 * random_return, f"trained {trained_return:.1f} vs random {random_return:.1f}"
