"""Result files of a run: ``result.csv`` and ``summary.json``, written atomically.

``result.csv`` follows the FMI cross-check layout: a header row, first column ``time``,
then one ``Component.variable`` column per recorded output, values written so that they
read back bit for bit (``%.17g``). ``summary.json`` holds the scenario, seed, steps,
wall time and per-component call counts. Each file is written to a temporary name and
renamed, so a file with the final name is always complete (a full disk fails the write
and leaves no file of that name); a failed run writes ``result.partial.csv``, and its
folder (:mod:`insfmu.outfolder`) holds ``failure.txt`` instead of the results.
"""
from __future__ import annotations

import json
import os
import platform
import tempfile
from pathlib import Path

import fmpy
import numpy as np

from . import __version__
from .master import Result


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


def write_csv(path: Path, result: Result) -> None:
    table = np.column_stack([result.time, result.values])
    atomic_write(path, lambda s: np.savetxt(s, table, fmt="%.17g", delimiter=",",
                                       header=",".join(["time", *result.columns]), comments=""))


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Column names and values of a ``result.csv``."""
    with open(path) as stream:
        header = stream.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def summary(result: Result) -> dict:
    scenario, schedule = result.scenario, result.schedule
    return {
        "scenario": scenario.name,
        "origin": str(scenario.origin) if scenario.origin else None,
        "seed": scenario.seed,
        "start_time": float(scenario.start_time),
        "stop_time": float(scenario.stop_time),
        "base_step": float(schedule.base_step),
        "output_interval": float(schedule.record_every * schedule.base_step),
        "algorithm": "jacobi" if result.jacobi else "gauss-seidel",
        "order": list(schedule.order),
        "delayed_connections": [str(c) for c in schedule.delayed],
        "components": {
            c.name: {"fmu": str(c.source), "step_size": float(schedule.periods[c.name] * schedule.base_step),
                     "period_ticks": schedule.periods[c.name], "do_step_calls": result.step_counts[c.name],
                     "parameters": c.parameters}
            for c in scenario.components},
        "rows": len(result.time),
        "columns": len(result.columns),
        "wall_time_s": result.wall_time,
        "warnings": result.warnings,
        "versions": {"insfmu": __version__, "fmpy": fmpy.__version__, "python": platform.python_version()},
    }


def write_run(out: Path, result: Result) -> None:
    """``result.csv`` then ``summary.json`` (the summary last: its presence means done)."""
    write_csv(out / "result.csv", result)
    atomic_write(out / "summary.json", lambda s: json.dump(summary(result), s, indent=2))


def write_partial(out: Path, partial: Result | None) -> None:
    """``result.partial.csv``: the rows a failed run recorded, if any."""
    if partial is not None and len(partial.time):
        write_csv(out / "result.partial.csv", partial)
