"""Files written whole or not at all.

Public: :func:`atomic_write`.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write(path: Path, write, binary: bool = False) -> None:
    """``write(stream)`` into a temporary file beside ``path``, flushed to the disk, then
    renamed to ``path``: a failure (a full disk) leaves no file of that name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with (os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="")) as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())  # a full disk may only say so here (delayed allocation)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
