"""The agents' names for :mod:`sls_env.dem.files`, the one way this project writes a file
or a folder whole or not at all. These also make the file's folder, which the agents'
callers (a hyperparameter or tuned-gains file in a folder of its own) rely on."""

from pathlib import Path

from sls_env.dem.files import partial_folder, replace_folder, write_bytes_whole, write_text_whole

__all__ = ["partial_folder", "replace_folder", "write_bytes_atomically", "write_text_atomically"]


def write_text_atomically(path, text):
    """``path`` holds ``text`` whole, or keeps what it held before."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_text_whole(path, text)


def write_bytes_atomically(path, data):
    """``path`` holds ``data`` whole, or keeps what it held before."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_bytes_whole(path, data)
