"""What a non-Python FMI host (a C program, Simulink, ...) needs on Linux to run insfmu's
FMUs with this Python (``insfmu info --host-env`` prints it; tests/test_c_host.py runs
tests/c_host/host.c with it).

A pythonfmu 0.7 FMU binary does not link libpython (``readelf -d``: no NEEDED entry for
it) but uses 45 symbols of Python's C API; Python's extension modules (numpy's,
numba's) expect those in the global symbol table too. So the host must load the shared
libpython with ``RTLD_GLOBAL`` (or ``LD_PRELOAD`` it) before the FMU binary. The FMU
then starts the interpreter itself (``Py_Initialize`` on a thread of its own, when no
interpreter runs yet; PySlaveInstance.cpp, PyState.hpp), without setting a program name
or a home, so Python finds its standard library from the first ``python3`` on ``PATH``
unless ``PYTHONHOME`` is set (with /usr/bin first on PATH here, Debian's /usr/lib/python3.11
with another build's libpython); and it sees no virtual environment, so the packages
the blocks import (numpy, scipy, numba with llvmlite) must be on ``PYTHONPATH``. The FMUs
bundle insfmu and pythonfmu themselves.
"""
from __future__ import annotations

import importlib.util
import os
import shlex
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

#: what the blocks import from outside the FMU (llvmlite: numba's compiler)
PACKAGES = ("numpy", "scipy", "numba", "llvmlite")


@dataclass(frozen=True)
class HostEnvironment:
    libpython: str | None  #: the shared libpython to load first; None if there is none
    python_home: str  #: PYTHONHOME: this Python's installation (sys.base_prefix)
    python_path: tuple[str, ...]  #: PYTHONPATH: the folders holding PACKAGES
    problems: tuple[str, ...]  #: why a non-Python host cannot run the FMUs with this Python

    def variables(self) -> dict[str, str]:
        """PYTHONHOME and PYTHONPATH, as a host's process environment takes them."""
        return {"PYTHONHOME": self.python_home, "PYTHONPATH": os.pathsep.join(self.python_path)}

    def lines(self) -> list[str]:
        """Shell lines to paste into the shell that starts the host: comments, ``export`` lines."""
        out = [f"# insfmu's FMUs in a non-Python FMI host on Linux, with Python {sys.version.split()[0]}"]
        if self.libpython:
            out += ["# the host loads libpython with RTLD_GLOBAL before any FMU binary (dlopen), or starts as",
                    f"#   LD_PRELOAD={shlex.quote(self.libpython)} HOST ...",
                    "# (not exported: every process of the shell would load it)"]
        out += ["# the standard library of the Python the FMU starts (else: that of the first python3 on PATH):",
                f"export PYTHONHOME={shlex.quote(self.python_home)}",
                f"# {', '.join(PACKAGES)} (the FMUs bundle insfmu and pythonfmu):",
                f"export PYTHONPATH={shlex.quote(self.variables()['PYTHONPATH'])}"]
        return out + [f"# PROBLEM: {problem}" for problem in self.problems]


def _libpython() -> tuple[str | None, list[str]]:
    config = sysconfig.get_config_var
    if config("Py_ENABLE_SHARED") != 1:
        return None, [f"this Python ({sys.executable}) is built without a shared libpython "
                      f"(sysconfig Py_ENABLE_SHARED = {config('Py_ENABLE_SHARED')!r}), so a non-Python host "
                      f"has no Python to load: use a Python built with --enable-shared (pyenv: "
                      f"PYTHON_CONFIGURE_OPTS=--enable-shared pyenv install {sys.version.split()[0]}; "
                      f"Debian's python3), make the .venv with it and install insfmu there"]
    libdir = Path(config("LIBDIR") or "")
    names = [name for name in (config("INSTSONAME"), config("LDLIBRARY")) if name]
    folders = [libdir] + ([libdir / config("MULTIARCH")] if config("MULTIARCH") else [])
    candidates = [folder / name for folder in folders for name in names]
    for path in candidates:
        if path.is_file():
            return str(path), []
    return None, [f"no shared libpython found: none of {', '.join(map(str, candidates))} exists "
                  f"(sysconfig LIBDIR, INSTSONAME, LDLIBRARY)"]


def host_environment() -> HostEnvironment:
    """The settings for this machine and Python, with the problems found."""
    libpython, problems = _libpython()
    folders: list[str] = []
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            problems.append(f"{name} is not installed for {sys.executable}: pip install {name}")
            continue
        folder = str(Path(list(spec.submodule_search_locations)[0]).parent)
        if folder not in folders:
            folders.append(folder)
    return HostEnvironment(libpython, sys.base_prefix, tuple(folders), tuple(problems))
