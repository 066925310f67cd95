"""What the commands write and print: no default output under docs/ (the tracked pages
are rewritten only when a command is told to), one unit for episode energies in every
command's output, and one line, quickly, for a Ray address where nothing listens."""

import argparse
import importlib
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomllib

REPO = Path(__file__).resolve().parent.parent
SCRIPTS = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
MODULE_COMMANDS = {f"python -m {name}": f"{name}:main" for name in (
    "sls_agents.benchmark.training_curves", "sls_agents.benchmark.behaviour", "sls_agents.benchmark.scale_out")}
COMMANDS = {**SCRIPTS, **MODULE_COMMANDS}


class Parsed(Exception):
    """Raised in place of parsing: the parser the command built is what is tested."""


def command_parsers(target, monkeypatch):
    """Every parser (sub-commands' too) that the command ``target`` (``module:function``) builds."""
    built = []

    def capture(parser, *args, **kwargs):
        built.append(parser)
        raise Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", capture)
    module, function = target.split(":")
    with pytest.raises(Parsed):
        getattr(importlib.import_module(module), function)([])
    parsers, index = list(built), 0
    while index < len(parsers):
        for action in parsers[index]._actions:
            if isinstance(action, argparse._SubParsersAction):
                parsers += list(action.choices.values())
        index += 1
    return parsers


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_no_command_writes_under_docs_unless_told_to(command, monkeypatch):
    defaults = [(parser.prog, action.dest, action.default) for parser in command_parsers(COMMANDS[command], monkeypatch)
                for action in parser._actions if isinstance(action.default, (str, Path))]
    under_docs = [entry for entry in defaults if Path(entry[2]).parts[:1] == ("docs",)]
    assert defaults or command in ("sls-bench",), command
    assert under_docs == []


def energy_units(text):
    """The units episode energies are given in: 'energy (mJ)' column titles and
    'energy 12.3 mJ' lines."""
    titled = re.findall(r"energ\w*[^|\n]{0,20}?\((k?m?µ?J)\)", text)
    quoted = re.findall(r"energy\s+[-\d.]+\s+(k?m?µ?J)\b", text)
    stated = re.findall(r"Energies in (k?m?µ?J)\b", text)
    return set(titled + quoted + stated)


def test_every_command_gives_episode_energies_in_millijoules(tmp_path):
    from sls_agents.benchmark import behaviour, compare
    from sls_agents.common.rollouts import EpisodeRecords

    steps = np.zeros((2, 3))
    records = EpisodeRecords(seeds=np.array([20000, 20001]), returns=np.ones(2), costs=np.zeros(2),
                             steps=np.full(2, 3), window_fraction=np.ones(2), sintered_without_degradation=np.ones(2),
                             degraded_per_target=np.zeros(2), peak_temperature_c=np.full(2, 250.0),
                             energy_j=np.array([0.0123, 0.0125]), time_s=steps, power_w=steps,
                             center_temperature_c=steps, max_temperature_c=steps, params={})
    evaluation = compare.write_table({"pid": records}, "sls_env/StaticSpot-v1", 2, tmp_path)
    assert "| 12.40 ± 0.10 |" in evaluation  # 12.3 and 12.5 mJ
    outputs = {
        "sls-eval": evaluation,
        "sls-benchmark report": (REPO / "docs" / "benchmark.md").read_text(),
        "sls-physics": (REPO / "docs" / "physics.md").read_text(),
        "behaviour": "energy 12.3 mJ" if "* 1e3:.1f} mJ" in Path(behaviour.__file__).read_text() else "",
    }
    units = {name: energy_units(text) for name, text in outputs.items()}
    assert units == dict.fromkeys(outputs, {"mJ"})


def closed_port():
    """A local port with nothing listening on it: bound, then let go."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_ray_address_where_nothing_listens_is_one_line_quickly(tmp_path):
    pytest.importorskip("ray")
    address = f"127.0.0.1:{closed_port()}"
    started = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "sls_agents.benchmark.cli", "evaluate", "--env-id",
                             "sls_env/StaticSpot-v1", "--difficulty", "easy", "--agents", "pid", "--out",
                             str(tmp_path / "out"), "--ray-address", address], capture_output=True, text=True,
                            timeout=60)
    elapsed = time.perf_counter() - started
    error = result.stderr.strip()
    assert result.returncode == 2 and elapsed < 10.0, (elapsed, error)
    assert error == (f"sls-benchmark: error: --ray-address: nothing answered at {address} (connection refused); "
                     "check that a Ray head runs there ('ray start --head' prints its address) and that the host "
                     "and port are the ones it printed")
    assert "token" not in error.lower() and not (tmp_path / "out").exists()
