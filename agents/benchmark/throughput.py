"""Training throughput for rows e and f of ``sls-bench`` and the PPO bound of ``sls-study
substeps``. It lives with the agents because it trains through their SB3 adapter; sls_env
finds these workloads through the entry points this package declares (group
``sls_env.ppo_workloads`` in pyproject.toml, read by :func:`sls_env.cli.bench.ppo_workload`)
and so never imports the agents, and loads them only where the train extra is installed."""

import sls_env  # noqa: F401  (registers the env ids)
from sls_env.accuracy.timing import interleaved_rates
from sls_env.cli.failures import held_interrupts

from ..learning.threads import one_torch_thread

PPO_SETTINGS = {"n_steps": 128, "batch_size": 256, "n_epochs": 10, "device": "cpu", "verbose": 0, "seed": 0}
"""The PPO settings of rows e and f, alike for every env (8 envs each)."""


def _training_work(model, timesteps):
    """A callable training ``model`` for ``timesteps`` more steps and returning them, after
    one rollout and update outside the timing, as the other rows warm up: the first learn()
    also builds SB3's logger and buffers and resets the envs."""
    def work():
        with held_interrupts():
            model.learn(total_timesteps=timesteps, reset_num_timesteps=False)
        return timesteps

    with held_interrupts():
        model.learn(total_timesteps=PPO_SETTINGS["n_steps"] * model.n_envs)
    return work


def pendulum_ppo_training(timesteps):
    """The baseline of rows e and f as a workload: SB3 PPO on Pendulum-v1 through SB3's own
    vector env, ``timesteps`` steps a call (torch on one thread, as every training here).
    A Ctrl-C while torch builds or trains the model takes effect once it has returned
    (:func:`~sls_env.cli.failures.held_interrupts`)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    one_torch_thread()
    with held_interrupts():
        model = PPO("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=8, seed=0), **PPO_SETTINGS)
    return _training_work(model, timesteps)


def ppo_steps_per_s(repeats, timesteps, env_ids=("sls_env/StaticSpot-v1",)):
    """SB3 PPO training steps/s on each of ``env_ids`` through
    :class:`~sls_agents.learning.sb3_vec_env.SB3VecEnv` and on Pendulum-v1 through SB3's own
    vector env, same settings, interleaved, keyed by the ids' names ("StaticSpot-v1",
    ...): rows e and f of ``sls-bench`` (:mod:`sls_env.cli.bench`)."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from ..learning.sb3_vec_env import SB3VecEnv  # imports SB3 too

    one_torch_thread()
    ours = {}
    for env_id in env_ids:
        with held_interrupts():
            vector_env = gym.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point")
            model = PPO("MlpPolicy", SB3VecEnv(vector_env), **PPO_SETTINGS)
        ours[env_id.split("/")[-1]] = _training_work(model, timesteps)
    return interleaved_rates({**ours, "Pendulum-v1": pendulum_ppo_training(timesteps)}, repeats)
