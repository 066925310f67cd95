"""A trained PPO or recurrent PPO policy as an agent of this package (``reset``, ``act``),
loaded from a saved model and, for a residual one, put on its tuned base. A policy that
reads the thermal image (``ppo-cnn…``) is a :class:`PPOAgent` too: its saved policy keeps
the image's columns, so it acts on the flat observation like any other."""

import numpy as np

from ..common.names import frame_stack_of, is_recurrent, is_residual, reads_image
from ..common.protocol import Agent
from .algorithms import is_recurrent_model, reads_image_model
from .residual import ResidualPPOAgent, augmented_space, build_base, recorded_base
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

    def reset_members(self, mask) -> None:
        """Start the members where ``mask`` is true afresh (a vector env's autoreset): zeros
        before their next observation, as VecFrameStack fills a new episode's stack."""
        if self._frames is not None:
            self._frames[np.asarray(mask, dtype=bool)] = 0.0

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


class RecurrentPPOAgent:
    """A saved sb3-contrib RecurrentPPO policy, acting deterministically. Each member of
    the batch has its own LSTM state, zero at its episode's start, as in training:
    ``reset`` starts every member afresh, ``reset_members`` those of a mask (a vector
    env's autoreset), and the other members' states go on untouched."""

    learned = True
    privileged = False
    frame_stack = 1

    def __init__(self, model, name):
        self.model = model
        self.name = name
        self._states = None
        self._starts = None

    def reset(self, num_envs: int = 1) -> None:
        self._states = None
        self._starts = np.ones(num_envs, dtype=bool)

    def reset_members(self, mask) -> None:
        """Start the members where ``mask`` is true afresh at their next observation."""
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if self._starts is None or len(self._starts) != len(mask):
            raise ValueError(f"reset_members: mask of {len(mask)} members for a batch of "
                             f"{None if self._starts is None else len(self._starts)} (reset the batch first)")
        self._starts |= mask

    def act(self, observations: np.ndarray) -> np.ndarray:
        observations = np.atleast_2d(observations)
        if self._starts is None or len(self._starts) != len(observations):
            self.reset(len(observations))
        # RecurrentPPO zeroes the LSTM state of every member flagged as starting an episode
        actions, self._states = self.model.predict(observations, state=self._states, episode_start=self._starts,
                                                   deterministic=True)
        self._starts = np.zeros(len(observations), dtype=bool)
        return actions


def policy_agent(model, name, observation_size=None):
    """A loaded or training model as an agent: a :class:`RecurrentPPOAgent` for a
    recurrent one, else a :class:`PPOAgent` (frame-stacked if its input is a multiple of
    ``observation_size``)."""
    return RecurrentPPOAgent(model, name) if is_recurrent_model(model) else PPOAgent(model, name, observation_size)


def load_ppo_agent(path, name, env, observation_space=None) -> PPOAgent | RecurrentPPOAgent:
    """The PPO or RecurrentPPO model saved at ``path`` as an agent called ``name``, once it
    is checked to fit the single-env spaces of the vector env ``env`` (or
    ``observation_space``, where the model sees more than the env's observation); a
    recurrent model must see them exactly, stacking none."""
    model = load_model(path)
    spaces = _SingleSpaces(env)
    if observation_space is not None:
        spaces.observation_space = observation_space
    check_matches(model, spaces, path)
    if is_recurrent_model(model) and model.observation_space.shape != spaces.observation_space.shape:
        raise ValueError(f"model {str(path)!r} is recurrent and expects observations {model.observation_space.shape}, "
                         f"but the env gives {spaces.observation_space.shape}")
    return policy_agent(model, name, spaces.observation_space.shape[0])


class _SingleSpaces:
    """The single-env spaces of a vector env, under the names a model checks against."""

    def __init__(self, env):
        self.observation_space = env.single_observation_space
        self.action_space = env.single_action_space


def load_learned_agent(path, algo: str, env, env_id: str, difficulty: str) -> Agent:
    """The committed model at ``path`` as an agent on ``env``; a residual one (by its
    folder's name) on the tuned base of ``env_id`` at ``difficulty`` that its run record
    names (:func:`~sls_agents.learning.residual.recorded_base`)."""
    seen = augmented_space(env.single_observation_space) if is_residual(algo) else None
    agent = load_ppo_agent(path, algo, env, seen)
    if isinstance(agent, RecurrentPPOAgent) != is_recurrent(algo):
        kind = "a recurrent" if isinstance(agent, RecurrentPPOAgent) else "a feed-forward"
        raise ValueError(f"model {str(path)!r} holds {kind} policy, but its folder {algo!r} says "
                         f"{'recurrent' if is_recurrent(algo) else 'feed-forward'}")
    if reads_image_model(agent.model) != reads_image(algo):
        kind = "an image-reading (CNN)" if reads_image_model(agent.model) else "a flat-observation (MLP)"
        raise ValueError(f"model {str(path)!r} holds {kind} policy, but its folder {algo!r} says "
                         f"{'it reads the image' if reads_image(algo) else 'it reads the flat observation'}")
    expected = frame_stack_of(algo)
    if agent.frame_stack != expected:
        raise ValueError(f"model {str(path)!r} stacks {agent.frame_stack} observations, but its folder {algo!r} "
                         f"says {expected}")
    return on_its_base(agent, algo, env, env_id, difficulty, recorded_base(path) if is_residual(algo) else None)


def on_its_base(agent: Agent, algo: str, env, env_id: str, difficulty: str, base: str | None = None) -> Agent:
    """A learned ``agent`` as the benchmark runs it: a residual one (by its algo's name) on
    the tuned ``base`` of ``env_id`` at ``difficulty`` (None: the one
    :func:`~sls_agents.learning.residual.choose_base` chooses, as training does), any
    other as it is."""
    if not is_residual(algo):
        return agent
    return ResidualPPOAgent(agent, build_base(env_id, difficulty, env, base), algo)
