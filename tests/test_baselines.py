"""The registered baselines: the agent protocol on both tasks, what each may read, the
shipped tuned parameters, and the PID's edge over a constant power."""

import json
from pathlib import Path

import numpy as np
import pytest

from sls_agents.common.names import PRIVILEGED_AGENTS, TUNED_BASELINES
from sls_agents.common.rollouts import make_batch_env, run_episodes
from sls_agents.controllers.feedforward import FeedforwardAgent, speed_column
from sls_agents.controllers.open_loop import OpenLoopAgent
from sls_agents.controllers.registry import BASELINES
from sls_agents.controllers.tuned import load_tuned, tuned_parameters
from sls_agents.tuning.pid import main as tune_pid_main
from sls_env.tasks.observation import PATCH_SAMPLES, TIME_LEFT_SHARE

ENV_IDS = ["sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1"]
SHIPPED = [(env_id, difficulty) for env_id in ENV_IDS for difficulty in ("easy", "medium", "hard")]
TUNED_DIR = Path(__file__).resolve().parent.parent / "agents" / "tuned"
SHIPPED += sorted({(table["env_id"], table["difficulty"])
                   for table in (json.loads(path.read_text()) for path in TUNED_DIR.glob("*.json"))} - set(SHIPPED))
"""Every task × difficulty with a shipped tuned file: each must tune every baseline."""


@pytest.mark.parametrize("name", list(BASELINES))
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_baseline_acts_through_the_agent_protocol(env_id, name):
    # the MPCs solve a QP per member and step (seconds each): one step of the easy level
    planned = name.startswith("mpc")
    difficulty, steps = ("easy", 1) if planned else ("hard", 3)
    env = make_batch_env(env_id, 2, difficulty=difficulty, split="test", max_episode_steps=steps)
    agent = BASELINES[name](env_id, difficulty, env)
    assert isinstance(agent.name, str) and agent.learned is False and isinstance(agent.privileged, bool)
    assert agent.privileged == (name in PRIVILEGED_AGENTS)
    observations, _ = env.reset(seed=[20_000, 20_001])
    agent.reset(2)
    for _ in range(steps):
        actions = agent.act(observations)
        assert actions.shape == (2, 1) and actions.dtype == np.float32
        assert np.all((actions >= -1.0) & (actions <= 1.0))
        observations, *_ = env.step(actions)


def test_feedforward_power_is_proportional_to_the_observed_speed_above_its_floor():
    env = make_batch_env("sls_env/ScanTrack-v1", 1)
    column = speed_column(env)
    assert column == env.single_observation_space.shape[0] - 1
    agent = FeedforwardAgent.from_env(env, power_at_top_speed_w=1.2, floor_share=0.2)
    observations = np.zeros((4, env.single_observation_space.shape[0]), dtype=np.float32)
    observations[:, column] = [0.1, 0.25, 0.5, 1.0]
    np.testing.assert_allclose(agent.power_w(observations), [0.24, 0.3, 0.6, 1.2])
    np.testing.assert_allclose(agent.act(observations)[:, 0], 2.0 * np.array([0.24, 0.3, 0.6, 1.2]) / 2.0 - 1.0,
                               rtol=1e-6)
    static = FeedforwardAgent.from_env(make_batch_env("sls_env/StaticSpot-v1", 1), 0.3, 0.5)
    assert static.speed_column is None
    np.testing.assert_allclose(static.power_w(np.zeros((2, 55))), [0.3, 0.3])


def test_open_loop_actions_ignore_every_entry_but_the_time_left():
    env = make_batch_env("sls_env/ScanTrack-v1", 3)
    observations, _ = env.reset(seed=[10_000, 10_001, 10_002])
    for _ in range(7):
        observations, *_ = env.step(np.zeros((3, 1), dtype=np.float32))
    knots = np.linspace(0.1, 0.6, 16)
    agent = OpenLoopAgent(knots)
    agent.reset(3)
    actions = agent.act(observations)
    scrambled = np.random.default_rng(0).uniform(-2.0, 6.0, observations.shape).astype(np.float32)
    scrambled[:, TIME_LEFT_SHARE] = observations[:, TIME_LEFT_SHARE]
    np.testing.assert_array_equal(agent.act(scrambled), actions)
    hotter = observations.copy()
    hotter[:, :PATCH_SAMPLES] += 3.0
    np.testing.assert_array_equal(agent.act(hotter), actions)
    # the schedule runs through the knots: progress 0 is the first knot, the middle interpolates
    ends = np.zeros((2, observations.shape[1]), dtype=np.float32)
    ends[:, TIME_LEFT_SHARE] = [1.0, 0.5]
    np.testing.assert_allclose((agent.act(ends)[:, 0] + 1.0) / 2.0,
                               [knots[0], np.interp(0.5, np.linspace(0, 1, 16), knots)], rtol=1e-6)


@pytest.mark.parametrize("env_id, difficulty", SHIPPED)
def test_shipped_tuned_files_load_for_every_tuned_baseline(env_id, difficulty):
    table = load_tuned(env_id, difficulty)
    assert table["split"] == "train" and "sintered_without_degradation" in table["objective"]
    env = make_batch_env(env_id, 1, difficulty=difficulty)
    for name in TUNED_BASELINES:
        entry = table["baselines"][name]
        assert all(seed >= 10_000 and seed < 20_000 for seed in entry["validation"]["seeds"])
        assert entry["wall_time_s"] > 0 and entry["procedure"]
        assert BASELINES[name](env_id, difficulty, env).name == name


def test_tuned_pid_beats_the_best_constant_power_on_easy_scan_track_test_seeds():
    env_id, seeds = "sls_env/ScanTrack-v1", [20_000, 20_001, 20_002, 20_003]
    env = make_batch_env(env_id, len(seeds), split="test")
    scores = {}
    for name in ("pid", "best-constant"):
        records = run_episodes(BASELINES[name](env_id, "easy", env), env_id, seeds, env=env)
        scores[name] = float(np.mean(records.sintered_without_degradation - records.degraded_per_target))
    # measured: pid 1.000, best constant 0.894 (0.45 W)
    assert scores["pid"] > scores["best-constant"] + 0.05


def test_a_missing_tuned_file_or_entry_is_a_value_error_naming_the_tuning_command(tmp_path):
    env = make_batch_env("sls_env/ScanTrack-v1", 1)
    with pytest.raises(ValueError, match=r"ScanTrack-v1-medium\.json does not exist.*tune_baselines"):
        BASELINES["pid"]("sls_env/ScanTrack-v1", "medium", env, tuned_dir=tmp_path)
    (tmp_path / "ScanTrack-v1-easy.json").write_text(json.dumps(
        {"env_id": "sls_env/ScanTrack-v1", "difficulty": "easy", "baselines": {}}))
    with pytest.raises(ValueError, match=r"no tuned parameters for baseline 'feedforward'.*tune_baselines"):
        BASELINES["feedforward"]("sls_env/ScanTrack-v1", "easy", env, tuned_dir=tmp_path)
    with pytest.raises(ValueError, match="difficulty must be one of"):
        BASELINES["pid"]("sls_env/ScanTrack-v1", "extreme", env)
    with pytest.raises(ValueError, match="StaticSpot"):
        BASELINES["pid"]("sls_env/ScanTrack-v1", "easy", make_batch_env("sls_env/StaticSpot-v1", 1))


def test_sls_tune_pid_writes_a_file_the_registry_loads_and_keeps_other_entries(tmp_path):
    env_id = "sls_env/StaticSpot-v1"
    path = tmp_path / "StaticSpot-v1-easy.json"
    path.write_text(json.dumps({"env_id": env_id, "difficulty": "easy", "baselines": {
        "best-constant": {"parameters": {"power_w": 0.1}}}}))
    assert tune_pid_main(["--env-id", env_id, "--difficulty", "easy", "--seeds", "1", "--out", str(tmp_path)]) == 0
    gains = tuned_parameters(env_id, "easy", "pid", tmp_path)
    assert set(gains) == {"measurement", "setpoint_theta", "kp", "ki", "kd"}
    assert tuned_parameters(env_id, "easy", "best-constant", tmp_path) == {"power_w": 0.1}


def test_the_controllers_read_a_machine_sensor_versions_observation_by_name():
    from sls_agents.controllers.open_loop import OpenLoopAgent
    from sls_agents.controllers.pid import PIDAgent, PIDGains, measure, measurement_columns
    from sls_env.tasks.observation import observation_names

    env = make_batch_env("sls_env/ScanTrack-v2", 2, difficulty="hard")
    names = observation_names(env.unwrapped.task)
    columns = measurement_columns(env)
    assert set(columns) == {"coax", "image_center", "image_max"}
    assert [names[c] for c in columns["coax"]] == ["coax_theta"] and names[columns["image_center"][0]] == \
        "image_theta[6,6]"
    observations = np.zeros((2, len(names)), dtype=np.float32)
    observations[:, names.index("coax_theta")] = [0.5, -0.25]
    observations[1, columns["image_max"][-1]] = 2.0
    np.testing.assert_allclose(measure(observations, "coax", columns), [0.5, -0.25])
    np.testing.assert_allclose(measure(observations, "image_max", columns), [0.0, 2.0])
    # one gain per member, each on its own reading
    agent = PIDAgent([PIDGains("coax", 0.0, 1.0, 0.0), PIDGains("image_max", 0.0, 1.0, 0.0)], 1e-3, columns)
    np.testing.assert_allclose(agent.act(observations)[:, 0], [-0.5, -1.0])
    with pytest.raises(ValueError, match="PID measurement must be one of .*'coax'.* got 'patch_center'"):
        PIDAgent(PIDGains("patch_center", 0.0, 1.0, 0.0), 1e-3, columns)
    observations[:, names.index("time_left_share")] = [1.0, 0.0]
    schedule = OpenLoopAgent.from_env(env, [0.2, 0.6])
    np.testing.assert_allclose((schedule.act(observations)[:, 0] + 1.0) / 2.0, [0.2, 0.6], rtol=1e-6)
    with pytest.raises(ValueError, match="observation-only MPC reads the patch camera"):
        BASELINES["mpc"]("sls_env/ScanTrack-v2", "hard", env)


def test_a_machine_sensor_version_tunes_its_own_readings_on_setpoints_below_the_patch_cameras():
    from sls_agents.controllers.pid import MACHINE_SETPOINTS_BELOW, TUNING_GRID, with_measurements

    patch = with_measurements(TUNING_GRID, make_batch_env("sls_env/ScanTrack-v1", 1, difficulty="hard"))
    assert patch is TUNING_GRID
    machine = with_measurements(TUNING_GRID, make_batch_env("sls_env/ScanTrack-v2", 1, difficulty="hard"))
    assert machine["measurement"] == ("coax", "image_center", "image_max")
    assert machine["setpoint_theta"] == MACHINE_SETPOINTS_BELOW + TUNING_GRID["setpoint_theta"]
    assert {name: machine[name] for name in ("kp", "ki", "kd")} == {name: TUNING_GRID[name]
                                                                     for name in ("kp", "ki", "kd")}
