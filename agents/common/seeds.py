"""Which seeds each stage uses, so that evaluation never sees a training episode.

Each env of a batch draws its episodes from its own generator seeded ``base + i``.
"""

TRAIN_SEED_BASE = 0
"""Training envs: seeds 0, 1, ... (one per parallel env)."""

VALIDATION_SEED_BASE = 10_000
"""Periodic evaluation during training and the tuning of PID gains and constant powers."""

TEST_SEED_BASE = 20_000
"""`sls-eval`'s reported numbers: seeds never used to train or tune anything."""
