"""Writes the replay-log scenario: logs of our own chain, navigated again (issue 19).

    python scenarios/replay-log/generate.py [--stop-time T] [--dest DIR]

1. runs the default scenario (``scenarios/aldebaran``) through the FMUs over 0–T s,
   recording the ImuSensor's and the Gnss's outputs at every INS tick;
2. writes them as the logs a real system would give: ``imu_log.csv`` (time, increments,
   temperature, valid, saturated: one row per sample) and ``gnss_log.csv`` (one row per
   fix: its time, arrival, position, velocity, validity), every value as ``%.17g`` so
   that it reads back to the same bits;
3. writes ``SystemStructure.ssd``: ImuLog → SensorCorrection → Strapdown ← GnssLog, the
   SensorCorrection and Strapdown with the default scenario's steps and parameters.

Run through any master, the scenario's navigation is the default scenario's, bit for bit
(``tests/test_log_replay.py``), which is what shows that a log — ours, a real ISA's,
another simulator's — is navigated by the same code as the simulated sensor.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
from fractions import Fraction
from pathlib import Path

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.interrupts import leave
from insfmu.cosim.master import run
from insfmu.cosim.scenario import Component, Connection, Connector, Scenario

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent / "aldebaran"
#: the logs cover the release, the first fixes (from 35 s) and the velocity updates (from 137 s)
STOP_TIME = Fraction(40)
IMU_OUTPUTS = ("dtheta", "dv", "temperature_measured", "saturated", "valid", "t")
GNSS_OUTPUTS = ("fix_r_i", "fix_v_i", "fix_t", "fix_arrival_t", "fix_count", "fix_valid")


def record(stop_time: Fraction) -> tuple[list[str], np.ndarray, Scenario]:
    """The default scenario run over 0–stop_time with the ImuSensor's, Gnss's and
    Strapdown's outputs recorded at every INS tick: (columns, values, scenario)."""
    scenario = ssp.load(DEFAULT)
    ins_step = scenario.component("ImuSensor").step
    scenario = dataclasses.replace(scenario, stop_time=stop_time, output_interval=ins_step,
                                   recorded=("ImuSensor.*", "Gnss.*", "Strapdown.*"))
    result = run(scenario)
    return result.columns, result.values, scenario


def _column(columns: list[str], values: np.ndarray, name: str) -> np.ndarray:
    return values[:, columns.index(name)]


def write_logs(columns: list[str], values: np.ndarray, dest: Path) -> tuple[Path, Path]:
    """``imu_log.csv`` and ``gnss_log.csv`` in ``dest`` from a recording of :func:`record`."""
    get = lambda name: _column(columns, values, name)  # noqa: E731
    imu = dest / "imu_log.csv"
    with open(imu, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["time", "dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z", "temperature", "valid",
                         "saturated"])
        table = np.stack([get("ImuSensor.t"), *(get(f"ImuSensor.dtheta[{k}]") for k in (1, 2, 3)),
                          *(get(f"ImuSensor.dv[{k}]") for k in (1, 2, 3)), get("ImuSensor.temperature_measured"),
                          get("ImuSensor.valid"), get("ImuSensor.saturated")], -1)
        writer.writerows([[f"{x:.17g}" for x in row] for row in table])
    count = get("Gnss.fix_count")
    new = np.flatnonzero(np.diff(count, prepend=0.0) > 0)
    if np.any(np.diff(count[new], prepend=0.0) != 1):
        raise RuntimeError("two fixes were released between recorded rows: record more often")
    gnss = dest / "gnss_log.csv"
    with open(gnss, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["time", "arrival", "x", "y", "z", "vx", "vy", "vz", "valid"])
        table = np.stack([get("Gnss.fix_t"), get("Gnss.fix_arrival_t"), *(get(f"Gnss.fix_r_i[{k}]") for k in (1, 2, 3)),
                          *(get(f"Gnss.fix_v_i[{k}]") for k in (1, 2, 3)), get("Gnss.fix_valid")], -1)[new]
        writer.writerows([[f"{x:.17g}" for x in row] for row in table])
    return imu, gnss


def scenario(default: Scenario, dest: Path, imu_log: Path, gnss_log: Path) -> Scenario:
    """ImuLog → SensorCorrection → Strapdown ← GnssLog, as the default wires the ImuSensor
    and the Gnss, with the default's SensorCorrection and Strapdown."""
    from fmpy import read_model_description
    fmus = DEFAULT.parent.parent / "fmus"
    renamed = {"ImuSensor": "ImuLog", "Gnss": "GnssLog"}
    logs = {"ImuLog": {"log_file": str(imu_log.resolve())}, "GnssLog": {"log_file": str(gnss_log.resolve())}}
    kept = {"SensorCorrection", "Strapdown"}
    links = [Connection(renamed.get(k.start_element, k.start_element), k.start_connector,
                        renamed.get(k.end_element, k.end_element), k.end_connector)
             for k in default.connections if k.end_element in kept and k.start_element in (*kept, *renamed)]
    components = []
    for name in ("ImuLog", "SensorCorrection", "GnssLog", "Strapdown"):
        base = default.component({v: k for k, v in renamed.items()}.get(name, name))
        source = fmus / f"{name}.fmu"
        variables = {v.name: v for v in read_model_description(str(source)).modelVariables}
        used = dict.fromkeys([k.start_connector for k in links if k.start_element == name] +
                             [k.end_connector for k in links if k.end_element == name])
        parameters = logs[name] if name in logs else base.parameters
        components.append(Component(name, source, step=base.step, parameters=parameters,
                                    connectors=tuple(Connector(v, variables[v].causality, variables[v].type)
                                                     for v in used)))
    return Scenario("replay-log", tuple(components), tuple(links), stop_time=default.stop_time,
                    output_interval=default.output_interval, seed=default.seed, recorded=("Strapdown.*",))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", default=str(STOP_TIME), help=f"log span [s] (default {STOP_TIME})")
    parser.add_argument("--dest", default=str(HERE), help="folder to write (default: this one)")
    args = parser.parse_args()
    dest = Path(args.dest)
    dest.mkdir(parents=True, exist_ok=True)
    columns, values, default = record(Fraction(args.stop_time))
    imu, gnss = write_logs(columns, values, dest)
    written = ssp.save(scenario(dataclasses.replace(default, output_interval=ssp.load(DEFAULT).output_interval),
                                dest, imu, gnss), dest)
    print(f"wrote {imu}, {gnss} and {written}")


if __name__ == "__main__":
    main()
    leave(0)  # no interpreter finalisation after FMUs ran (insfmu.cosim.interrupts.leave)
