"""The bare FMI 2.0 functions of an fmpy FMU, for the master's loop.

fmpy's ``FMU2Slave`` calls each FMI function through ctypes with ``argtypes``, which
convert every argument at every call; the master calls the C functions themselves with
arguments built once (the conversion was half a call's cost: BENCHMARKS.md).
This is the one place that reads fmpy's private attributes (``FMU2Slave._functions``, its
library's ``_FuncPtr``): an fmpy that renames them breaks here, and only here.

Public: :func:`bare_function`.
"""
from __future__ import annotations

import ctypes
from typing import Callable

from fmpy.fmi2 import FMU2Slave


def bare_function(fmu: FMU2Slave, name: str) -> Callable:
    """The C function ``name`` (``"fmi2DoStep"``, ``"fmi2GetReal"``, …) of ``fmu``, without
    ``argtypes``: its arguments must be ctypes values of the right types."""
    return fmu.dll._FuncPtr(ctypes.cast(fmu._functions[name], ctypes.c_void_p).value)
