"""Playback of a recorded GNSS log: the GnssLog block (issue 19).

A log of fixes stands in for the Gnss block, with its outputs (``fix_r_i fix_v_i fix_t
fix_arrival_t fix_count fix_valid``), so the Strapdown takes them as they are.

File (CSV, checked by :func:`insfmu.fmi.data_file.read_table`), one row per fix:
``time`` (the fix's epoch) [s], ``x y z`` [m] and ``vx vy vz`` [m/s] in ECI; optional
``arrival`` [s] (when the fix reaches the navigation; else ``time`` + the parameter
``latency``), ``valid`` (0 or 1, default 1), and ``sigma_r`` [m], ``sigma_v`` [m/s] — the
receiver's stated accuracy, read and checked but not used by the uncoupled
hybridisation designs, which do not weight fixes.

Release, as the Gnss block's (:meth:`gnss_fmu.gnss.GnssBlock.step`): at a step ending at
t + h every fix whose arrival is at most t + h (to :data:`gnss_fmu.gnss.TIME_TOLERANCE`)
is released in order: ``fix_count`` counts it, ``fix_t``, ``fix_arrival_t`` and
``fix_valid`` are its own, ``fix_r_i`` and ``fix_v_i`` its values when it is valid (an
invalid fix keeps the previous values). Before the first release every output is zero.

Public: :class:`GnssLogBlock`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

import numpy as np

from gnss_fmu.gnss import TIME_TOLERANCE
from insfmu.fmi.data_file import read_table

POSITION, VELOCITY = ("x", "y", "z"), ("vx", "vy", "vz")


class GnssLogBlock:
    """The fixes of a GNSS log, released at their arrival (see the module docstring);
    ``outputs``: the Gnss block's output views, written in place."""

    def __init__(self, path: str | os.PathLike, latency: float, outputs: Mapping[str, np.ndarray]):
        self.path = Path(path)
        columns = read_table(self.path, ("time", *POSITION, *VELOCITY), ("arrival", "valid", "sigma_r", "sigma_v"))
        for name, bad in (("valid", ~np.isin(columns.get("valid", np.ones(1)), (0.0, 1.0))),
                          ("sigma_r", columns.get("sigma_r", np.zeros(1)) < 0),
                          ("sigma_v", columns.get("sigma_v", np.zeros(1)) < 0)):
            if np.any(bad):
                k = int(np.argmax(bad))
                raise ValueError(f"{self.path}, line {int(columns['line'][k])}, column {name!r}: {float(columns[name][k])!r}; "
                                 f"{'give 0 or 1' if name == 'valid' else 'a standard deviation is not negative'}")
        self.time = columns["time"]
        self.arrival = columns.get("arrival", self.time + float(latency))
        early = self.arrival < self.time
        if np.any(early):
            k = int(np.argmax(early))
            raise ValueError(f"{self.path}, line {int(columns['line'][k])}, column 'arrival': {float(self.arrival[k])!r} is "
                             f"before the fix's time {float(self.time[k])!r}")
        if np.any(np.diff(self.arrival) < 0):
            k = int(np.argmax(np.diff(self.arrival) < 0)) + 1
            raise ValueError(f"{self.path}, line {int(columns['line'][k])}, column 'arrival': {float(self.arrival[k])!r} "
                             f"comes before the previous fix's arrival; fixes arrive in order")
        self.r_i = np.stack([columns[name] for name in POSITION], -1)
        self.v_i = np.stack([columns[name] for name in VELOCITY], -1)
        self.valid = columns.get("valid", np.ones(self.time.shape)) == 1.0
        self.outputs = outputs
        self.released = 0

    def _release(self, now: float) -> None:
        out = self.outputs
        while self.released < self.time.size and self.arrival[self.released] <= now + TIME_TOLERANCE:
            k = self.released
            out["fix_t"][...] = self.time[k]
            out["fix_arrival_t"][...] = self.arrival[k]
            out["fix_valid"][...] = self.valid[k]
            if self.valid[k]:
                out["fix_r_i"][...] = self.r_i[k]
                out["fix_v_i"][...] = self.v_i[k]
            out["fix_count"] += 1
            self.released += 1

    def start(self, t0: float) -> Mapping[str, np.ndarray]:
        self._release(float(t0))
        return self.outputs

    def step(self, t: float, h: float) -> Mapping[str, np.ndarray]:
        self._release(float(t) + float(h))
        return self.outputs
