"""Writes that a reader, or a run killed half-way, never sees half done: each file or
folder is made beside its place under a temporary name, then renamed onto it (a rename
within one file system is atomic)."""

import os
import shutil
from pathlib import Path


def _partial_name(path):
    return path.with_name(f".{path.name}.{os.getpid()}.partial")


def write_text_atomically(path, text):
    """``path`` holds ``text`` whole, or keeps what it held before."""
    return write_bytes_atomically(path, text.encode())


def write_bytes_atomically(path, data):
    """``path`` holds ``data`` whole, or keeps what it held before."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = _partial_name(path)
    try:
        partial.write_bytes(data)
        os.replace(partial, path)
    except BaseException:  # a full disk, or Ctrl-C: no partial file left to be mistaken for a whole one
        partial.unlink(missing_ok=True)
        raise
    return path


def replace_folder(source, target):
    """Move the finished folder ``source`` to ``target``, replacing whatever an earlier,
    interrupted run left there. ``source`` must lie on ``target``'s file system (make it
    with :func:`partial_folder`): the move is then one rename."""
    source, target = Path(source), Path(target)
    if target.exists():
        stale = _partial_name(target).with_suffix(".stale")
        os.replace(target, stale)
        shutil.rmtree(stale)
    os.replace(source, target)
    return target


def partial_folder(target):
    """An empty folder beside ``target`` to build its contents in before
    :func:`replace_folder` moves them into place."""
    target = Path(target)
    partial = _partial_name(target)
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    return partial
