"""Playback of a recorded IMU log: the ImuLog block (issue 19).

A log of increments or rates in body axes — a real ISA's, another simulator's, or one of
our chain (``scenarios/replay-log/``) — stands in for the ImuSensor: the block has the
ImuSensor's outputs, so SensorCorrection (or the Strapdown) takes them as they are.

File (CSV, checked by :func:`insfmu.fmi.data_file.read_table`), one row per sample:

* ``time`` [s]: the epoch of the end of the sample;
* the increments ``dtheta_x dtheta_y dtheta_z`` [rad, or deg with ``log_angle_unit = deg``]
  and ``dv_x dv_y dv_z`` [m/s], or the rates ``omega_x omega_y omega_z`` [rad/s or deg/s]
  and ``f_x f_y f_z`` [m/s²];
* optional ``temperature`` [°C] (else the parameter ``log_temperature``), ``valid`` and
  ``saturated`` (0 or 1; default 1 and 0).

Rates become increments over each sample's interval, Δθ_k = ω_k (t_k − t_(k−1)) and
Δv_k = f_k (t_k − t_(k−1)): a rate sample is read as the mean rate over its interval,
the inverse of the ImuSensor's ``omega_meas = dtheta / interval``; the first row's
interval is the second's. The outputs ``omega_meas`` and ``f_meas`` are the increments
over the interval, ``temperature_true`` the log's temperature (a log holds no truth).

Stepping: a step ending at t + h outputs the row of time t + h (to
:data:`TIME_TOLERANCE`), with that row's time as the epoch ``t``; the log must hold a
row at every step end (a dropout is a row with ``valid = 0``). At the start time the
outputs are the row of that time, or zero increments with ``valid`` false when the log
starts later. The outputs are the same in every run.

Public: :class:`ImuLogBlock`, :data:`INCREMENTS`, :data:`RATES`, :data:`ANGLE_UNITS`.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.fmi.data_file import read_table

INCREMENTS = ("dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z")
RATES = ("omega_x", "omega_y", "omega_z", "f_x", "f_y", "f_z")
FLAGS = ("valid", "saturated")
#: log_angle_unit → radians per unit
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180}
#: a row's time and a step end are the same epoch within this [s] (relative above 1 s)
TIME_TOLERANCE = 1e-9


class ImuLogBlock:
    """The samples of an IMU log, played at the step ends (see the module docstring).

    ``outputs``: the ImuSensor's output views (name → (N, 3) or (N,) array), written in place.
    """

    def __init__(self, path: str | os.PathLike, angle_unit: str, temperature: float,
                 outputs: Mapping[str, np.ndarray]):
        self.path = Path(path)
        if angle_unit not in ANGLE_UNITS:
            raise ValueError(f"log_angle_unit = {angle_unit!r}: give one of {', '.join(ANGLE_UNITS)}")
        columns = read_table(self.path, ("time",), ("temperature", *FLAGS), (INCREMENTS, RATES))
        for flag in FLAGS:
            bad = ~np.isin(columns.get(flag, np.zeros(1)), (0.0, 1.0))
            if np.any(bad):
                k = int(np.argmax(bad))
                raise ValueError(f"{self.path}, line {int(columns['line'][k])}, column {flag!r}: "
                                 f"{float(columns[flag][k])!r}; give 0 or 1")
        self.time = columns["time"]
        interval = np.diff(self.time)
        self.interval = np.concatenate([interval[:1] if interval.size else [1.0], interval])
        scale = np.array([ANGLE_UNITS[angle_unit]] * 3 + [1.0] * 3)
        if "dtheta_x" in columns:
            increments = np.stack([columns[name] for name in INCREMENTS], -1) * scale
        else:
            increments = np.stack([columns[name] for name in RATES], -1) * scale * self.interval[:, None]
        self.dtheta, self.dv = increments[:, :3], increments[:, 3:]
        self.temperature = columns.get("temperature", np.full(self.time.shape, float(temperature)))
        self.valid = columns.get("valid", np.ones(self.time.shape)) == 1.0
        self.saturated = columns.get("saturated", np.zeros(self.time.shape)) == 1.0
        self.outputs = outputs

    def _row_at(self, t_end: float) -> int | None:
        """The row of time ``t_end`` (to the tolerance), None if there is none."""
        slack = TIME_TOLERANCE * max(1.0, abs(t_end))
        k = int(np.searchsorted(self.time, t_end - slack))
        return k if k < self.time.size and abs(self.time[k] - t_end) <= slack else None

    def _write(self, k: int) -> None:
        out = self.outputs
        out["dtheta"][...] = self.dtheta[k]
        out["dv"][...] = self.dv[k]
        out["omega_meas"][...] = self.dtheta[k] / self.interval[k]
        out["f_meas"][...] = self.dv[k] / self.interval[k]
        out["temperature_measured"][...] = self.temperature[k]
        out["temperature_true"][...] = self.temperature[k]
        out["saturated"][...] = self.saturated[k]
        out["valid"][...] = self.valid[k]
        out["t"][...] = self.time[k]

    def start(self, t0: float) -> Mapping[str, np.ndarray]:
        k = self._row_at(t0)
        if k is not None:
            self._write(k)
        else:
            if self.time[-1] < t0:
                raise ValueError(f"{self.path}: the log ends at {float(self.time[-1])!r} s, before the start time {t0!r} s")
            for name in ("dtheta", "dv", "omega_meas", "f_meas"):
                self.outputs[name][...] = 0.0
            first = int(np.searchsorted(self.time, t0))
            self.outputs["temperature_measured"][...] = self.temperature[first]
            self.outputs["temperature_true"][...] = self.temperature[first]
            self.outputs["saturated"][...] = False
            self.outputs["valid"][...] = False
            self.outputs["t"][...] = t0
        return self.outputs

    def step(self, t: float, h: float) -> Mapping[str, np.ndarray]:
        t_end = t + h
        k = self._row_at(t_end)
        if k is None:
            near = int(np.clip(np.searchsorted(self.time, t_end), 1, self.time.size - 1)) if self.time.size > 1 else 0
            raise ValueError(f"{self.path}: no row at the step end t = {float(t_end)!r} s (the log's rows near it are at "
                             f"{float(self.time[max(near - 1, 0)])!r} and {float(self.time[near])!r} s, its last at "
                             f"{float(self.time[-1])!r} s); the log needs a row at every step end: step the ImuLog at the "
                             f"log's interval, within its span")
        self._write(k)
        return self.outputs
