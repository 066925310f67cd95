"""A trained PPO policy as an agent of this package (``reset``, ``act``), loaded from a
saved model and, for a residual one, put on its tuned base."""

import numpy as np

from ..common.names import frame_stack_of, is_residual
from ..common.protocol import Agent
from .residual import ResidualPPOAgent, augmented_space, build_base
from .train_ppo import check_matches, load_model


class PPOAgent:
    """A saved stable-baselines3 PPO policy, acting deterministically. A policy trained on
    ``frame_stack`` stacked observations (its input is that many times the env's) is
    fed the last ``frame_stack`` observations, oldest first, zeros before the episode's
    first, as SB3's VecFrameStack does."""

    learned = True
    privileged = False

    def __init__(self, model, name, observation_size=None):
        self.model = model
        self.name = name
        size = model.observation_space.shape[0]
        self.frame_stack = 1 if observation_size is None else size // observation_size
        self._frames = None

    def reset(self, num_envs: int = 1) -> None:
        self._frames = None

    def act(self, observations: np.ndarray) -> np.ndarray:
        observations = np.atleast_2d(observations)
        if self.frame_stack > 1:
            if self._frames is None or len(self._frames) != len(observations):
                self._frames = np.zeros((len(observations), self.frame_stack * observations.shape[1]), np.float32)
            width = observations.shape[1]
            self._frames[:, :-width] = self._frames[:, width:]
            self._frames[:, -width:] = observations
            observations = self._frames
        return self.model.predict(observations, deterministic=True)[0]


def load_ppo_agent(path, name, env, observation_space=None) -> PPOAgent:
    """The PPO model saved at ``path`` as an agent called ``name``, once it is checked to
    fit the single-env spaces of the vector env ``env`` (or ``observation_space``, where
    the model sees more than the env's observation)."""
    model = load_model(path)
    spaces = _SingleSpaces(env)
    if observation_space is not None:
        spaces.observation_space = observation_space
    check_matches(model, spaces, path)
    return PPOAgent(model, name, spaces.observation_space.shape[0])


class _SingleSpaces:
    """The single-env spaces of a vector env, under the names a model checks against."""

    def __init__(self, env):
        self.observation_space = env.single_observation_space
        self.action_space = env.single_action_space


def load_learned_agent(path, algo: str, env, env_id: str, difficulty: str) -> Agent:
    """The committed model at ``path`` as an agent on ``env``; a residual one (by its
    folder's name) on the tuned base of ``env_id`` at ``difficulty``."""
    seen = augmented_space(env.single_observation_space) if is_residual(algo) else None
    agent = load_ppo_agent(path, algo, env, seen)
    expected = frame_stack_of(algo)
    if agent.frame_stack != expected:
        raise ValueError(f"model {str(path)!r} stacks {agent.frame_stack} observations, but its folder {algo!r} "
                         f"says {expected}")
    return on_its_base(agent, algo, env, env_id, difficulty)


def on_its_base(agent: Agent, algo: str, env, env_id: str, difficulty: str) -> Agent:
    """A learned ``agent`` as the benchmark runs it: a residual one (by its algo's name) on
    the tuned base of ``env_id`` at ``difficulty``, any other as it is."""
    return ResidualPPOAgent(agent, build_base(env_id, difficulty, env), algo) if is_residual(algo) else agent
