"""Argument checks the commands share, made before any work so that a bad argument fails
in one line rather than after minutes of simulation."""

import sys
import tempfile
from pathlib import Path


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
        raise ValueError(f"{flag} must be a writable directory, but {str(path)!r} is not writable "
                         f"({error.strerror or error})") from None
    finally:
        for folder in missing:  # deepest first; anything written there meanwhile stays
            try:
                folder.rmdir()
            except OSError:
                break
    return path


def refuse_unwritable(prog, outputs):
    """:func:`check_out_dir` for each ``(path, flag)`` of ``outputs``: the first that fails
    ends the command in one line on stderr and exit status 2, without argparse's usage
    (the arguments parse; the folder is what is wrong)."""
    for path, flag in outputs:
        try:
            check_out_dir(path, flag)
        except ValueError as error:
            print(f"{prog}: error: {error}", file=sys.stderr)
            raise SystemExit(2) from None
