"""The agent commands and sls-reproduce refuse bad arguments in one line, with exit
status 2, before any work; periodic evaluation reruns the same validation episodes;
saved models carry no path of the machine; a missing train extra is one line too."""

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from dataclasses import fields
from pathlib import Path

import pytest

from sls_agents.benchmark import compare as evaluate_module
from sls_agents.learning import arguments, train_ppo
from sls_agents.learning.callbacks import reseeded_eval_callback
from sls_env.cli import reproduce

ENV_ID = "sls_env/StaticSpot-v1"


def no_work(*args, **kwargs):
    raise AssertionError("the command started its work before refusing its arguments")


def one_line_error(capsys, prog):
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{prog}: error:") and "\n" not in err, err
    return err


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "afile"
    path.write_text("not a directory\n")
    return path


# ------------------------------------------------------------------ output folders, env ids

def test_sls_eval_refuses_an_out_that_is_a_file_before_evaluating(a_file, monkeypatch, capsys):
    monkeypatch.setattr(evaluate_module, "evaluate", no_work)
    assert evaluate_module.main(["--agents", "fixed:0.3", "--episodes", "2", "--out", str(a_file)]) == 2
    err = one_line_error(capsys, "sls-eval")
    assert "--out" in err and str(a_file) in err and "directory" in err
    assert a_file.read_text() == "not a directory\n"


def test_sls_eval_refuses_an_env_id_that_is_not_sls_envs(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluate_module, "evaluate", no_work)
    assert evaluate_module.main(["--env-id", "CartPole-v1", "--agents", "fixed:0.3", "--out", str(tmp_path)]) == 2
    err = one_line_error(capsys, "sls-eval")
    assert "--env-id" in err and "'CartPole-v1'" in err and ENV_ID in err and "sls_env/ScanTrack-v1" in err


def test_sls_eval_refuses_a_missing_model_before_evaluating_the_others(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluate_module, "evaluate", no_work)
    missing = tmp_path / "missing.zip"
    assert evaluate_module.main(["--agents", "pid", f"ppo:{missing}", "--out", str(tmp_path / "o")]) == 2
    assert str(missing) in one_line_error(capsys, "sls-eval")
    assert not (tmp_path / "o").exists()


def test_sls_reproduce_refuses_an_out_under_a_file_before_running(a_file, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "planned_runs", no_work)
    assert reproduce.main(["--out", str(a_file / "sub"), "--quick"]) == 2
    err = one_line_error(capsys, "sls-reproduce")
    assert "--out" in err and str(a_file / "sub") in err and f"{str(a_file)!r} is a file" in err


def test_sls_train_refuses_an_unwritable_out_before_training(a_file, monkeypatch, capsys):
    monkeypatch.setattr(train_ppo, "make_vec_env", no_work)
    assert train_ppo.main(["--out", str(a_file / "run"), "--no-progress-bar"]) == 2
    err = one_line_error(capsys, "sls-train")
    assert "--out" in err and str(a_file / "run") in err
    assert train_ppo.main(["--out", str(a_file), "--no-progress-bar"]) == 2
    assert "is a file" in one_line_error(capsys, "sls-train")


def test_the_output_check_leaves_nothing_behind(tmp_path):
    from sls_env.cli.checks import check_out_dir

    check_out_dir(tmp_path / "a" / "b" / "c")
    assert list(tmp_path.iterdir()) == []


def test_an_env_keyword_the_env_does_not_take_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert train_ppo.main(["--env-kwargs", '{"no_such_keyword": 1}', "--out", str(out), "--no-progress-bar"]) == 2
    err = one_line_error(capsys, "sls-train")
    assert "--env-kwargs" in err and "no_such_keyword" in err
    assert not out.exists()


# ------------------------------------------------------------------ sls-train's values

NONSENSE = [
    ("--total-timesteps", "-5"), ("--total-timesteps", "0"), ("--seed", "-1"), ("--num-envs", "0"),
    ("--n-steps", "0"), ("--batch-size", "1"), ("--n-epochs", "0"), ("--learning-rate", "0"),
    ("--learning-rate", "nan"), ("--gamma", "2"), ("--gamma", "0"), ("--gae-lambda", "1.5"),
    ("--gae-lambda", "-0.1"), ("--clip-range", "0"), ("--ent-coef", "-0.01"), ("--ent-coef", "inf"),
    ("--eval-every-steps", "-1"), ("--eval-episodes", "0"), ("--checkpoint-every-steps", "-1"),
    ("--frame-stack", "0"), ("--net-arch", "0"), ("--net-arch", "64,-1"), ("--net-arch", "64,,64"),
    ("--net-arch", ""), ("--env-kwargs", "[1, 2]"), ("--env-kwargs", "{max_power_w: 3}"),
    ("--env-kwargs", '{"difficulty": "hard"}'), ("--env-id", "CartPole-v1"), ("--difficulty", "insane"),
]


@pytest.mark.parametrize("flag, value", NONSENSE, ids=[f"{flag}={value}" for flag, value in NONSENSE])
def test_sls_train_refuses_nonsense_naming_the_flag_and_value(flag, value, monkeypatch, capsys):
    monkeypatch.setattr(train_ppo, "train", no_work)
    with pytest.raises(SystemExit) as exit:
        train_ppo.main([flag, value])
    assert exit.value.code == 2
    err = one_line_error(capsys, "sls-train")
    forms = [value, repr(value)]
    if flag not in ("--net-arch", "--env-kwargs", "--env-id", "--difficulty"):
        forms.append(repr(float(value)))  # argparse has turned "2" into 2.0
    assert err.startswith(f"sls-train: error: {flag} ") and any(f"got {form}" in err for form in forms), err


def test_sls_train_accepts_the_edges_of_each_range():
    args = arguments.parse_args(["--gamma", "1", "--gae-lambda", "0", "--ent-coef", "0", "--eval-every-steps", "0",
                                 "--checkpoint-every-steps", "0", "--seed", "0", "--net-arch", "8, 4",
                                 "--env-kwargs", '{"max_power_w": 3.0}'])
    assert arguments.net_arch_layers(args.net_arch) == [8, 4]


def test_every_numeric_flag_of_sls_train_has_limits():
    numeric = {spec.name for spec in fields(arguments.Args) if spec.type in (int, float, "int", "float")}
    assert numeric == set(arguments.NUMERIC_LIMITS)


# ------------------------------------------------------------------ a tiny run, and resuming it

TINY_RUN = ["--env-id", ENV_ID, "--num-envs", "4", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
            "--eval-every-steps", "256", "--eval-episodes", "2", "--checkpoint-every-steps", "256", "--no-progress-bar"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("tiny") / "run"
    assert train_ppo.main(TINY_RUN + ["--total-timesteps", "256", "--out", str(run)]) == 0
    return run


def test_resuming_says_it_trains_on_with_the_checkpoints_settings(tiny_run, tmp_path, capsys):
    resumed = tmp_path / "resumed"
    assert train_ppo.main(TINY_RUN + ["--total-timesteps", "128", "--gamma", "0.5", "--net-arch", "16",
                                      "--out", str(resumed), "--resume-from", str(tiny_run / "final_model.zip")]) == 0
    out = capsys.readouterr().out
    assert f"resuming from {tiny_run / 'final_model.zip'} at step 256" in out and "128 more steps" in out
    assert "gamma=0.99" in out and "net_arch=64,64" in out and "--gamma 0.5" in out and "--net-arch 16" in out
    assert "--n-steps" not in out.split("ignored")[-1]  # the flag given agrees with the checkpoint
    model = train_ppo.load_model(resumed / "final_model.zip")
    assert model.gamma == 0.99 and model.num_timesteps >= 256 + 128
    assert json.loads((resumed / "run.json").read_text())["hyperparameters"]["gamma"] == 0.99


def test_the_help_says_what_resuming_keeps(capsys):
    with pytest.raises(SystemExit) as exit:
        arguments.parse_args(["--help"])
    assert exit.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "its own hyperparameters are kept, whatever --n-steps" in text
    assert "with --resume-from, the steps trained on top of the checkpoint's" in text


# ------------------------------------------------------------------ periodic evaluation

def test_every_evaluation_reruns_the_same_validation_episodes(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from sls_agents.common.seeds import VALIDATION_SEED_BASE

    settings = {"difficulty": "easy", "split": "train"}
    training = train_ppo.make_vec_env(ENV_ID, 1, 0, settings)
    model = PPO("MlpPolicy", training, n_steps=16, batch_size=16, seed=0, device="cpu", policy_kwargs={"net_arch": [8]})
    model.set_logger(configure(None, []))
    evaluation = train_ppo.make_vec_env(ENV_ID, 2, VALIDATION_SEED_BASE, settings)
    callback = reseeded_eval_callback(evaluation, VALIDATION_SEED_BASE, n_eval_episodes=2, eval_freq=1,
                                                log_path=str(tmp_path), deterministic=True, verbose=0)
    callback.init_callback(model)
    callback.on_step()
    callback.on_step()  # the same policy, a second evaluation
    first, second = callback.evaluations_results
    assert first == second and callback.evaluations_length[0] == callback.evaluations_length[1]
    assert first[0] != first[1]  # two different validation episodes, not one seen twice
    training.close()
    evaluation.close()


# ------------------------------------------------------------------ saved models

def saved_data(path):
    with zipfile.ZipFile(path) as archive:
        return archive.read("data").decode()


def test_saved_models_carry_no_tensorboard_folder(tiny_run):
    saved = [tiny_run / "final_model.zip", tiny_run / "eval" / "best_model.zip",
             *sorted((tiny_run / "checkpoints").glob("*.zip"))]
    assert len(saved) == 3
    for path in saved:
        data = saved_data(path)
        assert json.loads(data).get("tensorboard_log") is None and str(tiny_run.parent) not in data, path
        train_ppo.load_model(path)
    logs = list((tiny_run / "tensorboard").glob("ppo_*/events.out.tfevents.*"))
    assert logs, "training no longer logs to TensorBoard"


# ------------------------------------------------------------------ defaults

REPO = Path(__file__).resolve().parent.parent


def test_default_outputs_lie_under_runs_which_git_ignores(capsys):
    from sls_agents.tuning import pid

    assert evaluate_module.build_parser().get_default("out") == Path("runs/eval")
    assert reproduce.build_parser().get_default("out") == Path("runs/reproduction")
    with pytest.raises(SystemExit):
        pid.main(["--help"])
    assert "(default: ./runs/tuned;" in " ".join(capsys.readouterr().out.split())
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    outputs = [f"runs/{name}/results.md" for name in ("eval", "reproduction", "tuned")]
    ignored = subprocess.run(["git", "check-ignore", *outputs], cwd=REPO, capture_output=True, text=True)
    assert ignored.stdout.split() == outputs, ignored


# ------------------------------------------------------------------ the train extra missing

BLOCKED = [
    ("sls-train", "sls_agents.learning.train_ppo", ["torch"], ["--out", "{tmp}/run", "--no-progress-bar"]),
    ("sls-eval", "sls_agents.benchmark.compare", ["osqp"],
     ["--agents", "fixed:0.3", "--episodes", "2", "--out", "{tmp}/e"]),
    ("sls-tune-pid", "sls_agents.tuning.pid", ["osqp"], ["--out", "{tmp}/t"]),
    ("sls-benchmark", "sls_agents.benchmark.cli", ["stable_baselines3", "torch"],
     ["evaluate", "--env-id", "sls_env/ScanTrack-v1", "--difficulty", "hard", "--out", "{tmp}/b"]),
]


@pytest.mark.parametrize("prog, module, blocked, argv", BLOCKED, ids=[entry[0] for entry in BLOCKED])
def test_a_missing_train_extra_is_one_line_and_status_2(prog, module, blocked, argv, tmp_path):
    script = textwrap.dedent(f"""
        import sys
        sys.modules.update(dict.fromkeys({blocked!r}))  # as if not installed: importing them fails
        from {module} import main
        sys.exit(main({[value.format(tmp=tmp_path) for value in argv]!r}))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                            cwd=tmp_path, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    lines = [line for line in result.stderr.splitlines() if f"{prog}: warning:" not in line]
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: {blocked[0]}") and "pip install 'sls_env[train]'" in lines[0]
    assert list(tmp_path.iterdir()) == []
