"""Build the FMUs: every ``*_slave.py`` of the FMU folders becomes ``<dest>/<Name>.fmu``.

Each FMU bundles what it may import from this repository — the ``insfmu`` package and
the four family folders (a block of one family may use another's models, e.g. the
sensor correction inverts the sensor models of ``imu_fmu``) — so a host needs only
Python with numpy, scipy and numba (insfmu.fmi.host_env). pythonfmu loads a
slave as a module named after its script, so script names must be unique across the
folders (checked here, before anything is written).
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

from pythonfmu.builder import FmuBuilder

from insfmu.fmi.slave import BUILDING

ROOT = Path(__file__).resolve().parents[2]
#: the folders whose slaves make the product's FMUs
FAMILIES = ("trajectory_fmu", "imu_fmu", "nav_fmu", "gnss_fmu")


class BuildError(RuntimeError):
    """A slave that cannot be built; the message names it."""


def find_slaves(folders: list[Path]) -> list[Path]:
    """The slave scripts (``*_slave.py``) in ``folders``, checked for unique names."""
    scripts = sorted(script for folder in folders for script in Path(folder).glob("*_slave.py"))
    seen: dict[str, Path] = {}
    for script in scripts:
        if script.name in seen:
            raise BuildError(f"{script} and {seen[script.name]} share the script name {script.name!r}: "
                             f"pythonfmu cannot load both FMUs in one process; rename one")
        seen[script.name] = script
    return scripts


def build_fmu(script: Path, dest: Path) -> Path:
    """Build the FMU of one slave script into the folder ``dest``; returns its path."""
    script = Path(script).resolve()
    dest.mkdir(parents=True, exist_ok=True)
    os.environ[BUILDING] = "1"
    try:
        bundled = [ROOT / "insfmu", *(ROOT / family for family in FAMILIES), script.parent]
        return Path(FmuBuilder.build_FMU(script, dest=dest, project_files=list(dict.fromkeys(bundled)),
                                         needsExecutionTool="false"))
    except Exception as error:
        raise BuildError(f"{script}: pythonfmu could not build it: {type(error).__name__}: {error}") from error
    finally:
        del os.environ[BUILDING]


def build_all(dest: Path, folders: list[Path] | None = None) -> list[Path]:
    """Build every slave of ``folders`` (default: the four FMU families) into ``dest``."""
    folders = [ROOT / f for f in FAMILIES] if folders is None else folders
    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    return [build_fmu(script, Path(dest)) for script in find_slaves(folders)]
