"""Output folders: each holds exactly one command's outcome, whole or marked failed.

A command that writes results (``insfmu run``, ``batch``, ``report``, ``regress --update``,
the validation runner) first claims its folder with :class:`OutputFolder`, before it
simulates:

* the folder must be a folder (or creatable) and writable: the lock file and the
  ``incomplete.txt`` marker are written there first, so a file, an unwritable place or a
  full disk are refused with a message before any work (and :func:`check_free_space`
  refuses a disk with less room than the results need);
* the lock (``flock`` on ``.insfmu.lock``, held until the command ends and the file then
  removed; released by the system if the process dies) refuses a second command into the
  same folder;
* what a previous command left there (:data:`OUTCOME_FILES`: results, reports, failure
  marks, batch and validation files, temporary files) is removed, so nothing of another
  run can be mistaken for this one's; other files are left alone;
* ``incomplete.txt`` says which command started when: it is removed when the command
  finishes (:meth:`OutputFolder.done`) or replaced by ``failure.txt``
  (:meth:`OutputFolder.failed`), so a folder whose process was killed says so.

Readers (:func:`check_outcome`, used by ``insfmu report``, ``regress`` and the validation
runner's ``--rerender``) refuse a folder that holds a failure, an unfinished command or
the files of two kinds of command.

Public: :class:`OutputFolder`, :class:`OutputError`, :func:`folder_name`,
:func:`default_folder`, :func:`check_outcome`, :func:`check_free_space`, :func:`remove_files`, :data:`OUTCOME_FILES`,
:data:`KIND_FILES`.
"""
from __future__ import annotations

import fcntl
import os
import re
import shutil
import time
from pathlib import Path

LOCK = ".insfmu.lock"
INCOMPLETE = "incomplete.txt"
FAILURE = "failure.txt"
PARTIAL = "result.partial.csv"
#: kind of outcome → the files (glob patterns) a command of that kind writes
KIND_FILES = {
    "run": ("result.csv", "summary.json", "report.json", "report.html", "errors_*.png"),
    "batch": ("runs.csv", "envelopes.csv", "batch.json", "envelope_*.png"),
    "validation": ("validation.md", "validation.json"),
}
#: every file a command may leave: removed when a folder is claimed
OUTCOME_FILES = (*(p for files in KIND_FILES.values() for p in files), FAILURE, PARTIAL, INCOMPLETE,
                 ".*.tmp")


class OutputError(ValueError):
    """An output folder that cannot be used or read; the message names it and why."""


def folder_name(name: str) -> str:
    """``name`` (a scenario's) as one safe path component: every run of characters other
    than letters, digits, ``.``, ``-`` and ``_`` becomes ``_`` and leading dots go, so
    ``../../x`` gives ``_.._x`` and ``/abs`` gives ``_abs``; nothing left gives ``scenario``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip(".") or "scenario"


def default_folder(out: str | None, name: str, suffix: str = "") -> Path:
    """``out`` if given, else ``results/<folder_name(name)><suffix>``."""
    return Path(out) if out else Path("results") / f"{folder_name(name)}{suffix}"


class OutputFolder:
    """A claimed output folder (a context manager): locked, checked writable, cleared of
    the files ``clear`` names (glob patterns: by default what any earlier command left)
    and, with ``marks``, marked incomplete until :meth:`done` or :meth:`failed`, an
    exception that leaves the block unfinished being written as the failure. Without
    ``marks`` (``insfmu report``, which adds to a run's folder) only the lock and the
    clearing apply. ``needs``: (bytes, what for) the command will write, refused before
    anything is cleared if the disk has less room (:func:`check_free_space`)."""

    def __init__(self, path: Path, command: str, clear: tuple[str, ...] = (), marks: bool = True,
                 needs: tuple[int, str] | None = None):
        self.path, self.command, self.marks, self.needs = Path(path), command, marks, needs
        self.clear = clear or OUTCOME_FILES
        self.lock_fd: int | None = None
        self.finished = False

    def __enter__(self) -> "OutputFolder":
        self._make()
        self._lock()
        try:
            if self.needs is not None:
                check_free_space(self.path, *self.needs)
            remove_files(self.path, self.clear)
            if self.marks:
                self._write(INCOMPLETE, f"{self.command} started at {time.strftime('%Y-%m-%d %H:%M:%S %z')} "
                                        f"(pid {os.getpid()}) and has not finished: if no process runs it, "
                                        f"it was killed and nothing here is a whole result\n")
        except BaseException:
            self._unlock()
            raise
        return self

    def __exit__(self, kind, error, trace) -> None:
        try:
            if self.marks and not self.finished:
                text = "stopped" if error is None else f"stopped by {type(error).__name__}: {error}"
                self.failed(f"{self.command} {text}")
        finally:
            self._unlock()

    def done(self) -> None:
        """The command wrote its whole outcome: the folder is no longer incomplete."""
        (self.path / INCOMPLETE).unlink(missing_ok=True)
        self.finished = True

    def failed(self, message: str) -> None:
        """Mark the folder failed with ``message`` (``failure.txt``); an outcome written
        before (e.g. ``result.partial.csv``) stays beside it."""
        self._write(FAILURE, message.rstrip("\n") + "\n")
        (self.path / INCOMPLETE).unlink(missing_ok=True)
        self.finished = True

    def _make(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(f"{self.path}: the output folder is a file; give a folder (--out DIR)")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise OutputError(f"{self.path}: cannot create the output folder ({error.strerror}); "
                              f"give a writable folder (--out DIR)") from None

    def _lock(self) -> None:
        """Hold ``.insfmu.lock`` (flock). The file is removed when the lock is released, so
        a lock taken on a file that was removed meanwhile is taken again on the new one."""
        path = self.path / LOCK
        while self.lock_fd is None:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as error:
                raise OutputError(f"{self.path}: cannot write in the output folder ({error.strerror}); "
                                  f"give a writable folder (--out DIR)") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "another command"
                os.close(fd)
                raise OutputError(f"{self.path}: {holder} is writing into this folder; wait for it to end or "
                                  f"give another folder (--out DIR)") from None
            if _same_file(fd, path):
                self.lock_fd = fd
            else:
                os.close(fd)
        os.ftruncate(self.lock_fd, 0)
        os.pwrite(self.lock_fd, f"{self.command} (pid {os.getpid()})".encode(), 0)

    def _unlock(self) -> None:
        if self.lock_fd is not None:
            (self.path / LOCK).unlink(missing_ok=True)
            os.close(self.lock_fd)  # releases the flock
            self.lock_fd = None

    def _write(self, name: str, text: str) -> None:
        from insfmu.cosim.atomic import atomic_write
        try:
            atomic_write(self.path / name, lambda stream: stream.write(text))
        except OSError as error:
            raise OutputError(f"{self.path / name}: cannot write ({error.strerror}); "
                              f"give a writable folder with free space (--out DIR)") from None


def check_free_space(folder: Path, needed: int, what: str) -> None:
    """Refuse (:class:`OutputError`) a ``folder`` whose disk has less than ``needed``
    bytes free for ``what``."""
    free = shutil.disk_usage(folder).free
    if free < needed:
        raise OutputError(f"{folder}: {what} needs up to {needed / 1e6:,.1f} MB and the disk has "
                          f"{free / 1e6:,.1f} MB free; free some space or give another folder (--out DIR)")


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def remove_files(folder: Path, patterns: tuple[str, ...] = OUTCOME_FILES) -> list[str]:
    """Remove the files matching ``patterns`` from ``folder``; returns their names."""
    removed = []
    for pattern in patterns:
        for path in Path(folder).glob(pattern):
            if path.is_file() or path.is_symlink():
                path.unlink()
                removed.append(path.name)
    return removed


def check_outcome(folder: Path, kind: str) -> None:
    """Refuse ``folder`` unless it holds one whole outcome of ``kind`` (``run``, ``batch``,
    ``validation``): no failure, no unfinished command, no files of another kind."""
    folder = Path(folder)
    failure = folder / FAILURE
    if failure.is_file():
        first = (failure.read_text(errors="replace").strip().splitlines() or ["(empty)"])[0]
        raise OutputError(f"{folder}: holds a failed run ({FAILURE}: {first}); nothing whole to read")
    if (folder / INCOMPLETE).is_file():
        raise OutputError(f"{folder}: holds a command that did not finish ({INCOMPLETE}: "
                          f"{(folder / INCOMPLETE).read_text(errors='replace').strip()})")
    if (folder / PARTIAL).is_file():
        raise OutputError(f"{folder}: holds {PARTIAL}, the rows of a run that did not finish")
    others = sorted(p.name for other, files in KIND_FILES.items() if other != kind
                    for pattern in files for p in folder.glob(pattern))
    if others:
        raise OutputError(f"{folder}: holds the files of another command ({', '.join(others[:4])}) beside "
                          f"those of a {kind}: a mix, not one outcome; run again into an empty folder")
