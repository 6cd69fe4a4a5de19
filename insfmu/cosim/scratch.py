"""The process's scratch space: one temporary root per process, gone when the process is.

Everything insfmu unpacks or spills while it runs (the FMUs fmpy extracts, an ``.ssp``
archive's content, a campaign's envelope files) lives in folders under one root,
``<tmp>/insfmu_<pid>-<start>-<random>/``, made at the first use in a process. It is removed

* at a normal interpreter exit (``atexit``);
* by :func:`remove`, which the code paths that end with ``os._exit`` call first (the
  ``insfmu`` command, :func:`insfmu.cli.leave`, and the pytest session): ``os._exit`` runs
  no ``atexit`` handler;
* by the next process that makes a root, when the owner of an older root is gone (a
  process killed by a signal, or one that left by ``os._exit`` without :func:`remove`):
  the root's name holds its owner's PID and that process's start time (``/proc``), so a
  PID reused by another process does not keep a dead owner's root alive.

A forked child that needs scratch space gets a root of its own (the parent's belongs to
the parent's PID). Public: :func:`root`, :func:`folder`, :func:`remove`, :func:`remove_stale`.
"""
from __future__ import annotations

import atexit
import os
import re
import shutil
import tempfile
from pathlib import Path

PREFIX = "insfmu_"
_NAME = re.compile(rf"{PREFIX}(\d+)-(\d*)-")
#: (owner PID, root) of this process's root, once made
_ROOT: list[tuple[int, Path]] = []


def _started(pid: int) -> str:
    """Process ``pid``'s start time in clock ticks since boot (``/proc/<pid>/stat``, field
    22), '' where there is no ``/proc`` or no such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[1].split()[19]


def _alive(pid: int, started: str) -> bool:
    """Process ``pid`` exists and is the one that started at ``started`` ('' : unknown)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass   # another user's process: it exists
    return not started or _started(pid) in ("", started)


def remove_stale(base: Path | None = None) -> list[Path]:
    """Remove the roots in ``base`` (default: the temporary folder) whose owner is gone;
    the roots removed."""
    removed = []
    for path in Path(base or tempfile.gettempdir()).glob(f"{PREFIX}*-*-*"):
        match = _NAME.match(path.name)
        if match and path.is_dir() and not _alive(int(match[1]), match[2]):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def root() -> Path:
    """This process's scratch root, made (and older stale roots removed) at the first call."""
    pid = os.getpid()
    if not _ROOT or _ROOT[0][0] != pid:
        remove_stale()
        _ROOT[:] = [(pid, Path(tempfile.mkdtemp(prefix=f"{PREFIX}{pid}-{_started(pid)}-")))]
        atexit.unregister(remove)   # once per process
        atexit.register(remove)
    return _ROOT[0][1]


def folder(prefix: str) -> Path:
    """A new, empty folder under this process's root."""
    return Path(tempfile.mkdtemp(prefix=prefix, dir=root()))


def remove() -> None:
    """Remove this process's root and everything in it (a no-op if it has none)."""
    if _ROOT and _ROOT[0][0] == os.getpid():
        shutil.rmtree(_ROOT[0][1], ignore_errors=True)
        _ROOT.clear()
