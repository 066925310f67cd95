"""Residual PPO: a learned correction on top of a tuned non-learned controller.

The policy sees the observation and the base controller's action, and its own action
a_r ∈ [−1, 1] is added to the base's, scaled:

    a = clip(a_base + RESIDUAL_SCALE · a_r, −1, 1)

(residual policy learning: Silver et al. 2018, arXiv:1812.06298; Johannink et al. 2019,
ICRA). The base is one of :data:`RESIDUAL_BASE_CANDIDATES` with the parameters tuned for
the same task × difficulty (``agents/tuned``), chosen by :func:`choose_base` on the
validation scores of that tuning and never on test episodes, and built from the same
observations, so the residual agent sees nothing the base does not: it is an
observation-only agent like the base. A trained model's run record names its base
(``residual_base``); models trained before the rule correct :data:`LEGACY_RESIDUAL_BASE`. A policy
whose output is zero is the base itself; training starts near it, with the policy's
initial standard deviation ``exp(RESIDUAL_LOG_STD_INIT)`` of an action unit.

Training wraps the vector env (:func:`residual_vec_env`); evaluation wraps a trained
policy (:class:`ResidualPPOAgent`). Both use :func:`augment` and :func:`compose`, so the
policy meets the same inputs and its action the same composition in both.
"""

import copy
import functools

import numpy as np

RESIDUAL_BASE_CANDIDATES = ("pid+feedforward", "pid", "ilc")
"""The tuned observation-only feedback baselines a residual policy may correct, in the
order that breaks a tie of validation scores (ILC at learning gain 0 is the PID +
feedforward itself, so that tie goes to the simpler controller)."""

LEGACY_RESIDUAL_BASE = "pid+feedforward"
"""The base of every residual model whose run record names none: chosen, before
:func:`choose_base` existed, by its rank on ScanTrack-v1 hard's test results
(docs/agents.md). Those models keep it, since they were trained on it."""

RESIDUAL_SCALE = 0.5
"""How far the residual can move the action, in action units (1 unit is max_power_w / 2):
half the range, so that it can undo most of a wrong base decision but not all."""

RESIDUAL_LOG_STD_INIT = -1.0
"""The policy's initial log standard deviation (SB3's ``log_std_init``; its default is
0): e⁻¹ ≈ 0.37 action units, times the scale ≈ 9 % of max_power_w, so that the first
rollouts explore around the base instead of drowning it in noise."""


def augment(observations, base_actions):
    """The residual policy's input: the observation with the base's action appended."""
    return np.concatenate([observations, np.asarray(base_actions, np.float32).reshape(len(observations), -1)],
                          axis=1).astype(np.float32)


def compose(base_actions, residual_actions):
    """The action sent to the env: the base's plus the scaled residual, clipped."""
    residual = np.clip(np.asarray(residual_actions, np.float32).reshape(np.shape(base_actions)), -1.0, 1.0)
    return np.clip(base_actions + RESIDUAL_SCALE * residual, -1.0, 1.0).astype(np.float32)


BASE_ACTION_NAME = "base_action"
"""The name of the entry :func:`augment` appends: the base controller's action."""


def augmented_names(names):
    """The residual policy's observation names: ``names`` and :data:`BASE_ACTION_NAME`."""
    return [*names, BASE_ACTION_NAME]


def augmented_space(space):
    """The residual policy's observation space: ``space`` and one action in [−1, 1]."""
    from gymnasium import spaces

    low = np.append(space.low, np.float32(-1.0)).astype(np.float32)
    high = np.append(space.high, np.float32(1.0)).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def choose_base(env_id, difficulty, directory=None):
    """The residual base of ``env_id`` at ``difficulty``: the candidate of
    :data:`RESIDUAL_BASE_CANDIDATES` with the best validation score in its tuned file
    (``directory``, or the shipped one), as ``{"name", "rule", "validation_scores"}``
    (the record a training run keeps). A ValueError names the tuning command where the
    file tunes none of them."""
    from ..controllers.tuned import tuning_command, validation_scores

    validated = validation_scores(env_id, difficulty, directory)
    scores = {name: validated[name] for name in RESIDUAL_BASE_CANDIDATES if name in validated}
    if not scores:
        raise ValueError(f"the tuned file of {env_id!r} at {difficulty!r} tunes none of the residual bases "
                         f"{RESIDUAL_BASE_CANDIDATES}; tune them with: {tuning_command(env_id, difficulty)}")
    best = max(scores, key=lambda name: (scores[name], -RESIDUAL_BASE_CANDIDATES.index(name)))
    return {"name": best, "rule": "the best validation score of the tuned file among "
            f"{list(RESIDUAL_BASE_CANDIDATES)}, ties to the first", "validation_scores": scores}


def build_base(env_id, difficulty, env, base=None):
    """The tuned residual base ``base`` of ``env_id`` at ``difficulty``, on ``env`` (None:
    the one :func:`choose_base` chooses). The controller knows its own name as
    ``residual_base_name`` and how it was chosen as ``residual_base_choice`` (what a
    training run records)."""
    # imported here: the registry builds the MPC baselines too, which solve with osqp (the
    # train extra), and a residual policy's base needs none of it
    from ..controllers.registry import BASELINES

    choice = choose_base(env_id, difficulty) if base is None else {"name": base}
    name = choice["name"]
    if name not in RESIDUAL_BASE_CANDIDATES:
        raise ValueError(f"residual base must be one of {RESIDUAL_BASE_CANDIDATES}, got {name!r}")
    controller = BASELINES[name](env_id, difficulty, env)
    controller.residual_base_name, controller.residual_base_choice = name, choice
    return controller


def recorded_base(model):
    """The residual base the model file ``model`` was trained on, as its run record names
    it: :data:`LEGACY_RESIDUAL_BASE` where the record predates the rule and names none,
    the one :func:`choose_base` would choose (None) where the model has no record at all."""
    from .run_records import read_run_record

    found = read_run_record(model)
    if found is None:
        return None
    base = found[0].get("residual_base")
    return base["name"] if isinstance(base, dict) and "name" in base else LEGACY_RESIDUAL_BASE


def base_of(venv):
    """How the residual base inside the (possibly frame-stacked) SB3 vector env ``venv``
    was chosen (:func:`build_base`'s ``residual_base_choice``); None where it holds no
    residual wrapper."""
    while venv is not None:
        base = getattr(venv, "base", None)
        if base is not None and hasattr(base, "residual_base_choice"):
            return base.residual_base_choice
        venv = getattr(venv, "venv", None)
    return None


def residual_vec_env(venv, base):
    """``venv`` (an SB3 VecEnv) as the residual policy meets it: observations augmented
    with ``base``'s action, actions composed with it. An ended member's base state is
    reset before it acts on the next episode's first observation (SB3 vector envs
    return that observation in the step that ended the episode)."""
    return residual_vec_env_class()(venv, base)


@functools.cache
def residual_vec_env_class():
    """The class of :func:`residual_vec_env`'s wrappers."""
    # one class for every wrapped env (SB3's EvalCallback warns when the training and
    # evaluation envs differ in type), made on first use: SB3 comes with the train extra
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ResidualVecEnv(VecEnvWrapper):
        def __init__(self, venv, base):
            super().__init__(venv, observation_space=augmented_space(venv.observation_space))
            self.base = base
            self._base_actions = None

        def _augment(self, observations):
            self._base_actions = self.base.act(observations)
            return augment(observations, self._base_actions)

        def reset(self):
            observations = self.venv.reset()
            self.base.reset(self.num_envs)
            return self._augment(observations)

        def step_async(self, actions):
            self.venv.step_async(compose(self._base_actions, actions))

        def step_wait(self):
            observations, rewards, dones, infos = self.venv.step_wait()
            if np.any(dones):
                self._augment_terminal_observations(observations, dones, infos)
                self.base.reset_members(np.asarray(dones, dtype=bool))
            return self._augment(observations), rewards, dones, infos

        def _augment_terminal_observations(self, observations, dones, infos):
            # SB3 bootstraps a truncated episode's value from its terminal observation, so
            # the policy must see it augmented too: with the action the base would have
            # taken next, from a copy of the base (its real state is reset instead)
            ended = [index for index in np.flatnonzero(dones) if "terminal_observation" in infos[index]]
            if not ended:
                return
            batch = np.array(observations, dtype=np.float32, copy=True)
            for index in ended:
                batch[index] = infos[index]["terminal_observation"]
            actions = copy.deepcopy(self.base).act(batch)
            for index in ended:
                infos[index]["terminal_observation"] = augment(batch[index:index + 1], actions[index:index + 1])[0]

    return ResidualVecEnv


class ResidualPPOAgent:
    """A trained residual policy (a :class:`sls_agents.learning.ppo_agent.PPOAgent` on augmented
    observations, frame-stacked or not, or a recurrent one) acting on top of its base."""

    learned = True
    privileged = False

    def __init__(self, policy, base, name="ppo-residual"):
        self.policy = policy
        self.base = base
        self.name = name
        self.frame_stack = policy.frame_stack

    def reset(self, num_envs: int = 1) -> None:
        self.base.reset(num_envs)
        self.policy.reset(num_envs)

    def reset_members(self, mask) -> None:
        """Start the members where ``mask`` is true afresh, base and policy alike."""
        self.base.reset_members(mask)
        self.policy.reset_members(mask)

    def act(self, observations: np.ndarray) -> np.ndarray:
        observations = np.atleast_2d(observations)
        base_actions = self.base.act(observations)
        return compose(base_actions, self.policy.act(augment(observations, base_actions)))
