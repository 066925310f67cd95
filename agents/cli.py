"""What the agent commands share to fail cleanly: checks of their arguments made before
any work, and one line instead of a traceback when the ``train`` extra is missing."""

import argparse
import functools
import math
import sys
import tempfile
from pathlib import Path

TRAIN_EXTRA_MODULES = ("torch", "stable_baselines3", "tensorboard", "osqp")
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


def check_env_id(env_id, flag="--env-id"):
    """``env_id`` is a registered sls_env id, else a ValueError naming the allowed ones."""
    known = sls_env_ids()
    if env_id not in known:
        raise ValueError(f"{flag} must be a registered sls_env id ({', '.join(known)}), got {env_id!r}")
    return env_id


def check_out_dir(path, flag="--out"):
    """``path`` is, or can be made, a directory this process can write to: tried by
    creating it and a file in it, then removing what the try created. A ValueError
    naming ``flag`` says why not."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} must be a directory (existing or to be created), but {str(path)!r} is a file")
    missing = [folder for folder in (path, *path.parents) if not folder.exists()]
    ancestor = path.parents[len(missing) - 1] if missing else path
    if ancestor.exists() and not ancestor.is_dir():
        raise ValueError(f"{flag} must be a directory (existing or to be created), but {str(path)!r} cannot be "
                         f"one: {str(ancestor)!r} is a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise ValueError(f"{flag} must be a writable directory, but {str(path)!r} is not "
                         f"({error.strerror or error})") from None
    finally:
        for folder in missing:  # deepest first; anything written there meanwhile stays
            try:
                folder.rmdir()
            except OSError:
                break
    return path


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
