"""``python -m sls_env`` says what the installation holds."""

import subprocess
import sys

import gymnasium as gym

import sls_env  # noqa: F401  (registers the ids)


def test_python_m_sls_env_lists_the_envs_and_the_commands():
    result = subprocess.run([sys.executable, "-m", "sls_env"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    env_ids = [env_id for env_id in gym.registry if env_id.startswith("sls_env/")]
    assert env_ids
    for env_id in env_ids:
        assert f"  {env_id} " in result.stdout
    for command in ("sls-rollout", "sls-train", "sls-benchmark"):
        assert f"  {command}\n" in result.stdout
