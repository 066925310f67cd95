"""``python -m sls_env``: what this installation holds, the environments and the commands.

It reads the commands from the installed distribution's entry points, so that the list
is the one pip put on the PATH (the agents' commands are listed whether or not their
``train`` extra is installed; each says so itself when it is missing).
"""

import argparse
import importlib.metadata
import inspect
import sys
from collections.abc import Sequence

from gymnasium.envs.registration import registry

from . import __version__


def _summary(entry_point):
    """The first line of the env class's docstring, read without building the env."""
    module_name, _, class_name = entry_point.partition(":")
    module = importlib.import_module(module_name)
    doc = inspect.getdoc(getattr(module, class_name)) or ""
    for line in doc.splitlines():
        line = line.strip().lstrip("#").strip()
        if line and line.lower() != "description":
            return line
    return ""


def _commands():
    """The names of the console scripts this distribution installed."""
    try:
        entry_points = importlib.metadata.distribution("sls_env").entry_points
    except importlib.metadata.PackageNotFoundError:  # run from a source tree that was never installed
        return []
    return sorted(entry.name for entry in entry_points if entry.group == "console_scripts")


def overview():
    """The text ``python -m sls_env`` prints."""
    lines = [f"sls_env {__version__}: a DEM thermal model of PA12 powder under a laser, as Gymnasium envs", ""]
    lines.append("Environments (gym.make(id), gym.make_vec(id, num_envs, vectorization_mode='vector_entry_point')):")
    for env_id, spec in sorted(registry.items()):
        if env_id.startswith("sls_env/"):
            lines.append(f"  {env_id:<24} {_summary(spec.entry_point)}")
    commands = _commands()
    if commands:
        lines += ["", "Commands (each explains itself with --help):"]
        lines += [f"  {name}" for name in commands]
    lines += ["", "Start with: sls-rollout (the paper's scene at 1.7 W for 6 ms)"]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sls_env",
        description="List the registered environments and the installed commands of sls_env.",
    )
    parser.parse_args(argv)
    print(overview())
    return 0


if __name__ == "__main__":
    sys.exit(main())
