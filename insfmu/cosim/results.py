"""Result files of a run: ``result.csv`` and ``summary.json``, written atomically.

``result.csv`` follows the FMI cross-check layout: a header row, first column ``time``,
then one ``Component.variable`` column per recorded output, values written so that they
read back bit for bit (``%.17g``). ``summary.json`` holds the scenario, seed, steps,
wall time and per-component call counts. Each file is written to a temporary name and
renamed, so a file with the final name is always complete (a full disk fails the write
and leaves no file of that name); a failed run writes ``result.partial.csv``, and its
folder (:mod:`insfmu.cosim.outfolder`) holds ``failure.txt`` instead of the results.
"""
from __future__ import annotations

import fnmatch
import json
import platform
from pathlib import Path

import fmpy
import numpy as np

from insfmu import __version__
from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.master import Result
from insfmu.cosim.scenario import Scenario
from insfmu.cosim.schedule import Schedule

#: bytes per value of result.csv at most: ``%.17g`` (sign, 17 digits, point, exponent) and a comma
VALUE_BYTES = 25


def estimated_csv_bytes(scenario: Scenario, schedule: Schedule, jacobi: bool = False) -> int:
    """An upper bound of the size of ``scenario``'s ``result.csv``: rows × (columns + 1) ×
    :data:`VALUE_BYTES`, the columns counted from the FMUs' model descriptions (the
    outputs the scenario's record patterns match, or every output)."""
    from insfmu.cosim.ssp import model_description
    columns = 0
    for component in scenario.components:
        for v in model_description(component.source).modelVariables:
            name = f"{component.name}.{v.name}"
            if v.causality == "output" and v.type != "String" and (
                    not scenario.recorded or any(fnmatch.fnmatchcase(name, p) for p in scenario.recorded)):
                columns += 1
    rows = len(schedule.record_ticks(max(schedule.epoch_lags(jacobi).values(), default=0)))  # at most
    return rows * (columns + 1) * VALUE_BYTES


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
