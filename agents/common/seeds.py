"""Which seeds each stage uses, so that evaluation never sees a training episode.

Each env of a batch draws its episodes from its own generator seeded ``base + i``.

Training envs: training seed k's env i draws from seed
``DISJOINT_TRAIN_SEED_BASE + k · TRAIN_SEED_STRIDE + i`` (``env_streams = "disjoint"``,
sls-train's default), so that no two training seeds share an episode stream and none
meets the validation or test seeds. Runs trained before this (the models committed
before the setting existed: their run.json has no ``env_streams``) used ``TRAIN_SEED_BASE + k + i``
(``"overlapping"``): seeds k and k + 1 of a 16-env run then share 15 of their 16 streams,
so their training runs are less independent than their count says. ``--env-streams
overlapping`` trains that way again, to reproduce such a run.
"""

TRAIN_SEED_BASE = 0
"""Training envs of the ``"overlapping"`` streams: seeds k, k + 1, ... (one per parallel env)."""

DISJOINT_TRAIN_SEED_BASE = 1_000_000
"""Training envs of the ``"disjoint"`` streams start here: above every validation and test seed."""

TRAIN_SEED_STRIDE = 1000
"""Seeds between one training seed's first env and the next's; at most this many envs."""

ENV_STREAMS = ("disjoint", "overlapping")
"""The training env seeds of a run (:func:`train_env_seed`), by name; the first is the default."""

LEGACY_ENV_STREAMS = "overlapping"
"""What a run recorded without ``env_streams`` used."""

VALIDATION_SEED_BASE = 10_000
"""Periodic evaluation during training and the tuning of PID gains and constant powers."""

TEST_SEED_BASE = 20_000
"""`sls-eval`'s reported numbers: seeds never used to train or tune anything."""


def train_env_seed(seed, env_streams=ENV_STREAMS[0]):
    """The seed of training seed ``seed``'s first env (env i: this + i)."""
    if env_streams == "disjoint":
        return DISJOINT_TRAIN_SEED_BASE + int(seed) * TRAIN_SEED_STRIDE
    if env_streams == "overlapping":
        return TRAIN_SEED_BASE + int(seed)
    raise ValueError(f"env_streams must be one of {', '.join(ENV_STREAMS)}, got {env_streams!r}")
