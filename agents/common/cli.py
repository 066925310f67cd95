"""What the agent commands share to fail cleanly: checks of their arguments made before
any work, and one line instead of a traceback when the ``train`` extra is missing."""

import argparse
import functools
import math
import sys

TRAIN_EXTRA_MODULES = ("torch", "stable_baselines3", "sb3_contrib", "tensorboard", "osqp")
"""The packages of the ``train`` extra (``pip install 'sls_env[train]'``): the env needs
none of them, the agent commands do."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line, ``<prog>: error: …``, exit status 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def missing_train_extra(error):
    """The top-level module of the train extra that ``error`` (an ImportError) failed to
    import, or None if it is about something else."""
    module = (getattr(error, "name", None) or "").split(".")[0]
    return module if module in TRAIN_EXTRA_MODULES else None


def train_extra_message(prog, module):
    return (f"{prog}: error: {module} is not installed (or does not import); the agent commands need the "
            f"'train' extra: pip install 'sls_env[train]'")


def needs_train_extra(prog):
    """Decorate a command's ``main(argv)``: an import of a package of the train extra that
    fails anywhere in it becomes one line on stderr and exit status 2."""

    def decorate(main):
        @functools.wraps(main)
        def guarded(argv=None):
            try:
                return main(argv)
            except ImportError as error:
                module = missing_train_extra(error)
                if module is None:
                    raise
                print(train_extra_message(prog, module), file=sys.stderr)
                return 2

        return guarded

    return decorate


def sls_env_ids():
    import gymnasium as gym

    import sls_env  # noqa: F401  (registers the ids)

    return sorted(name for name in gym.registry if name.startswith("sls_env/"))


def takes_bed(env_id):
    """Whether ``env_id``'s envs stand on a bed of the user's (a ``bed_path``): LayerScan-v1, -v2."""
    import inspect

    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    spec = gym.spec(env_id)
    return "bed_path" in inspect.signature(load_env_creator(spec.vector_entry_point or spec.entry_point)).parameters


def check_env_id(env_id, flag="--env-id"):
    """``env_id`` is a registered sls_env id, else a ValueError naming the allowed ones."""
    known = sls_env_ids()
    if env_id not in known:
        raise ValueError(f"{flag} must be a registered sls_env id ({', '.join(known)}), got {env_id!r}")
    return env_id


def check_number(flag, value, low=None, high=None, low_open=False, high_open=False, integer=False):
    """``value`` lies in the interval given (``None``: unbounded; ``*_open``: the bound
    itself excluded) and, for a float, is finite; else a ValueError naming ``flag``."""
    finite = integer or math.isfinite(value)
    below = low is not None and (value <= low if low_open else value < low)
    above = high is not None and (value >= high if high_open else value > high)
    if finite and not below and not above:
        return value
    if low is not None and high is not None:
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    elif low is not None:
        allowed = f"{'>' if low_open else '≥'} {low:g}"
    else:
        allowed = f"{'<' if high_open else '≤'} {high:g}"
    kind = "an integer" if integer else "a finite number"
    raise ValueError(f"{flag} must be {kind} {allowed}, got {value!r}")
