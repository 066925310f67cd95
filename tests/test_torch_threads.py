"""The agents train with one torch thread, and keep it once numba's threads are up.

torch's CPU build and numba's OpenMP threading layer share one OpenMP runtime; numba
launching its threads sets that runtime's thread count to every core, which undid the
one thread sls-train had given torch before its first env step (sls_agents.learning.threads).
Each check runs in a new interpreter, where numba's threads are not yet launched, as in
a fresh Ray worker."""

import os
import subprocess
import sys

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

needs_two_cores = pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="numba launches one thread on one core: "
                                                                         "nothing could reset torch's count")


def fresh_interpreter(code, tmp_path):
    environment = dict(os.environ, NUMBA_NUM_THREADS=str(max(2, os.cpu_count() or 1)))
    environment.pop("OMP_NUM_THREADS", None)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env=environment, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@needs_two_cores
def test_launching_numba_s_threads_resets_torch_s_count_which_one_torch_thread_prevents(tmp_path):
    # the fact the helper exists for: once torch has run a parallel op (a policy's first
    # updates do), numba's launch undoes its one thread, unless numba was launched first
    torch_at_work = "import torch, numba; torch.ones(1_000_000).sum(); "
    plain = fresh_interpreter(torch_at_work + "torch.set_num_threads(1); numba.get_num_threads(); "
                              "torch.ones(4).sum(); print(torch.get_num_threads())", tmp_path)
    guarded = fresh_interpreter(torch_at_work + "from sls_agents.learning.threads import one_torch_thread; "
                                "one_torch_thread(); numba.get_num_threads(); torch.ones(4).sum(); "
                                "print(torch.get_num_threads())", tmp_path)
    assert plain == [str(max(2, os.cpu_count()))] and guarded == ["1"]


@needs_two_cores
def test_sls_train_s_updates_run_on_one_torch_thread_from_the_first_run_of_a_process(tmp_path):
    code = (
        "import torch\n"
        "from stable_baselines3 import PPO\n"
        "from sls_agents.learning import arguments, train_ppo\n"
        "seen = []\n"
        "train = PPO.train\n"
        "def watched(self):\n"
        "    seen.append(torch.get_num_threads())\n"
        "    return train(self)\n"
        "PPO.train = watched\n"
        "args = arguments.parse_args(['--total-timesteps', '64', '--num-envs', '2', '--n-steps', '16', "
        "'--batch-size', '16', '--n-epochs', '1', '--eval-every-steps', '0', '--out', 'run', '--no-progress-bar'])\n"
        "train_ppo.train(args)\n"
        "print(*seen)\n"
    )
    threads = fresh_interpreter(code, tmp_path)
    assert threads and set(threads) == {"1"}, threads
