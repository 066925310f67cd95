"""What ``sls-benchmark`` checks of its command line before any work, and how it says so."""

import os
import re
import sys
from pathlib import Path

from sls_env.cli.checks import check_out_dir as shared_check_out_dir

from ..common.seeds import TEST_SEED_BASE

PROG = "sls-benchmark"


class UsageError(Exception):
    """A bad command line: reported as one line and exit status 2, before any work."""


def parse_seed_range(text, option="--seeds", minimum=TEST_SEED_BASE):
    """``"A:B"`` → ``range(A, B)`` (half-open), with ``minimum ≤ A < B``."""
    allowed = f"A:B with integers {minimum} ≤ A < B (half-open: seeds A … B−1)"
    match = re.fullmatch(r"\s*(-?\d+)\s*:\s*(-?\d+)\s*", str(text))
    if not match:
        raise UsageError(f"{option} must be {allowed}, got {text!r}")
    start, stop = int(match.group(1)), int(match.group(2))
    if start < minimum or stop <= start:
        raise UsageError(f"{option} must be {allowed}, got {text!r}")
    return range(start, stop)


def check_out_dir(path, option="--out"):
    """``path`` is, or can be made, a writable directory (the commands' shared check), as
    a usage error."""
    try:
        return shared_check_out_dir(path, option)
    except ValueError as error:
        raise UsageError(str(error)) from None


def check_out_file(path, option="--out"):
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} {str(path)!r} is a directory; give the markdown file to write")
    check_out_dir(path.parent, option)
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{option} {str(path)!r} is not writable")
    return path


def warn(message):
    print(f"{PROG}: warning: {message}", file=sys.stderr)
