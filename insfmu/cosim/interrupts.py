"""SIGINT and SIGTERM as a request to stop a run between ticks.

pythonfmu 0.7 runs a slave's Python code inside the FMI calls: a ``KeyboardInterrupt``
raised there (Python's default SIGINT handler) fails whichever FMU was stepping with
fmi2Fatal, and pythonfmu's exception path once let the run end with exit code 0. So
while a command runs, :func:`caught` replaces the handlers by one that only records the
signal (:class:`StopRequest`); the master looks at it between ticks and stops with
:class:`insfmu.cosim.master.Interrupted`, and the command exits with :data:`EXIT_CODES`
(128 + the signal number, as a shell reports a process the signal killed).

A command ends by :func:`leave`, which skips the interpreter's finalisation.

Public: :func:`caught`, :class:`StopRequest`, :class:`CompilationInterrupted`, :data:`EXIT_CODES`,
:func:`leave`.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Iterator

from insfmu.cosim import scratch

#: the signals a run stops on, and the exit code that reports each
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


class StopRequest:
    """The signal received since the command started (0: none); :meth:`handle` is the
    signal handler."""

    def __init__(self) -> None:
        self.signal = 0

    def handle(self, number: int, frame) -> None:
        self.signal = number

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name


class CompilationInterrupted(Exception):
    """A signal came while numba compiled the kernels ahead of a command's first run
    (:func:`insfmu.cosim.warmup.compile_kernels`); ``signal`` is its number."""

    def __init__(self, number: int):
        self.signal = number
        super().__init__(f"interrupted by {signal.Signals(number).name} while numba compiled the kernels, before any "
                         f"run: nothing was written (the same command compiles them again)")


@contextmanager
def caught() -> Iterator[StopRequest]:
    """Record SIGINT and SIGTERM in the :class:`StopRequest` yielded instead of acting on
    them, and restore the previous handlers after. Outside the main thread (where Python
    cannot install handlers) the request is never set."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    previous = {number: signal.signal(number, request.handle) for number in EXIT_CODES}
    try:
        yield request
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def leave(code: int) -> None:
    """Exit with ``code`` without the interpreter's finalisation. pythonfmu 0.7's library
    (loaded by every FMU run) at times corrupts the heap in its static destructors after
    Python has finalised, which turns a finished run's exit code into 134; callers have
    written everything by then, and the streams are flushed here; the process's scratch
    folder (:mod:`insfmu.cosim.scratch`) is removed here, as ``os._exit`` runs no ``atexit``."""
    scratch.remove()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
