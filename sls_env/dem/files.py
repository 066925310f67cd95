"""Files written whole or not at all: each is written under a hidden temporary name beside
its place and renamed onto it once complete, so that an interrupt or a full disk never
leaves a truncated file that looks like a finished one."""

import contextlib
import os
import shutil
from pathlib import Path

PARTIAL_MARK = ".partial"
"""What a file's temporary name adds before its suffix: ``.fig.partial.png`` for ``fig.png``,
so that writers which pick a format from the suffix (matplotlib, meshio) still do."""


def partial_path(path):
    """The hidden temporary name :func:`write_whole` writes ``path`` under."""
    path = Path(path)
    return path.with_name(f".{path.stem}{PARTIAL_MARK}{path.suffix}")


def write_whole(path, write):
    """``write(partial_path)`` into :func:`partial_path`, renamed onto ``path`` only once it
    is complete; on any failure (an interrupt included) the partial file is removed and the
    error raised. Returns ``path``."""
    path = Path(path)
    partial = partial_path(path)
    try:
        write(partial)
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return path


def write_bytes_whole(path, data):
    """``data`` into ``path``, whole or not at all."""
    return write_whole(path, lambda partial: Path(partial).write_bytes(data))


def write_text_whole(path, text):
    """``text`` into ``path`` as UTF-8 (newlines as given), whole or not at all."""
    return write_bytes_whole(path, text.encode("utf-8"))


@contextlib.contextmanager
def open_whole(path, newline=None):
    """A text file opened for writing that appears at ``path`` only when the ``with``
    block ends without an error (as :func:`write_whole`)."""
    path = Path(path)
    partial = partial_path(path)
    try:
        with open(partial, "w", encoding="utf-8", newline=newline) as handle:
            yield handle
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def partial_folder(target):
    """An empty folder beside ``target`` to build its contents in before
    :func:`replace_folder` moves them into place."""
    partial = partial_path(target)
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    return partial


def replace_folder(source, target):
    """Move the finished folder ``source`` to ``target``, replacing whatever an earlier,
    interrupted run left there. ``source`` must lie on ``target``'s file system (make it
    with :func:`partial_folder`): the move is then one rename."""
    source, target = Path(source), Path(target)
    if target.exists():
        # renamed aside first, so that ``target`` is never a half-deleted folder
        stale = target.with_name(f".{target.name}.stale")
        os.replace(target, stale)
        shutil.rmtree(stale)
    os.replace(source, target)
    return target
