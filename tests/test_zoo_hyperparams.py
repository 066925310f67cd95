"""hyperparams/ppo.yml, rl-baselines3-zoo's file, holds the recipe of the committed models
it names: every PPO setting of each entry equals what the models' run records say."""

import json
from pathlib import Path

import gymnasium as gym
import pytest

import sls_env  # noqa: F401  (registers the ids)

yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "agents" / "models"
ZOO_FILE = ROOT / "hyperparams" / "ppo.yml"
SETTINGS = ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef")


@pytest.fixture(scope="module")
def entries():
    return yaml.safe_load(ZOO_FILE.read_text())


def test_every_registered_env_has_an_entry(entries):
    registered = sorted(env_id for env_id in gym.registry if env_id.startswith("sls_env/"))
    assert sorted(entries) == registered


@pytest.mark.parametrize("env_id", ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1", "sls_env/LayerScan-v0"])
def test_an_entry_is_its_committed_models_recipe(entries, env_id):
    entry = entries[env_id]
    difficulty = entry["env_kwargs"]["difficulty"]
    records = sorted((MODELS / env_id.split("/")[1] / difficulty / "ppo").glob("seed*.run.json"))
    assert records, f"no committed PPO model of {env_id} at {difficulty}"
    for record in records:
        run = json.loads(record.read_text())
        args = run["args"]
        assert run["env_kwargs"] == entry["env_kwargs"], record.name
        assert entry["n_envs"] == args["num_envs"], record.name
        for name in SETTINGS:
            assert entry[name] == args[name], f"{record.name}: {name}"
        net_arch = [int(width) for width in args["net_arch"].split(",")]
        assert entry["policy_kwargs"] == f"dict(net_arch={net_arch})", record.name
