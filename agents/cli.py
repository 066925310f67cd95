"""What the agent commands share to fail cleanly: checks of their arguments made before
any work."""

import tempfile
from pathlib import Path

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
