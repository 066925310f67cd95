"""The learned agents: PPO trained through the SB3 adapter of the native vector envs
(``sls-train``), the residual policy on a tuned controller, the hyperparameter files,
torch's thread pinning, and a saved policy loaded as an agent."""
