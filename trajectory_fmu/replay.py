"""Replay of recorded position and velocity (and optionally attitude) as a truth motion.

The source validated its INS on 10 Hz flight data of a real orbit (DESIGN §4): position
and velocity interpolated by cubic splines, acceleration by differentiation. Here:

* position r_i(t): :class:`scipy.interpolate.CubicSpline` of x, y, z (not-a-knot);
* velocity v_i(t): cubic spline of vx, vy, vz; acceleration a_i = dv_i/dt and jerk
  d²v_i/dt² from the same spline (continuous, as a sensor model wants);
* attitude: with q0..q3 (q_bi, scalar first) a :class:`scipy.spatial.transform.RotationSpline`
  of C_ib, whose first and second derivatives are ω_ib_b and dω_ib_b/dt; without them,
  the velocity frame (body x along v_i, z along r_i × v_i,
  :func:`insfmu.physics.attitude.velocity_frame`).

Error of the interpolation: for data of a function f ∈ C⁴ at spacing h, the cubic
spline satisfies |f − s| ≤ 5/384 h⁴ max|f⁽⁴⁾| and |f' − s'| ≤ 1/24 h³ max|f⁽⁴⁾|
(Hall & Meyer, J. Approx. Theory 16, 1976, for the complete spline; the not-a-knot end
conditions give the same order away from the ends).

File format: CSV, a header line naming the columns ``time, x, y, z, vx, vy, vz`` and
optionally ``q0, q1, q2, q3`` (any order), then one line per sample, SI units, ECI.
Times strictly increasing, at least :data:`MIN_ROWS` rows, every value finite,
quaternions of unit norm within :data:`QUATERNION_NORM_TOLERANCE` (then normalised).
Anything else raises :class:`ReplayFileError` naming the file, row, column, value and
what is valid. Evaluation outside [first time, last time] raises too.

Public: :class:`Replay`, :func:`read_replay_csv`, :class:`ReplayFileError`.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from insfmu.physics.attitude import quat_conjugate, velocity_frame
from trajectory_fmu.motions import Kinematics, Motion, run_times

REQUIRED_COLUMNS = ("time", "x", "y", "z", "vx", "vy", "vz")
QUATERNION_COLUMNS = ("q0", "q1", "q2", "q3")
#: fewest samples: a not-a-knot cubic spline needs four to be a true cubic
MIN_ROWS = 4
QUATERNION_NORM_TOLERANCE = 1e-3


#: relative distance beyond the data's ends still taken as the end (the epochs' rounding)
END_TOLERANCE = 1e-12


class ReplayFileError(ValueError):
    """A replay file that cannot be used; the message says where, what and what is valid."""


def read_replay_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Columns of a replay file by name, as float arrays, checked (see module docstring)."""
    path = Path(path)
    try:
        with open(path, newline="") as stream:
            reader = csv.reader(stream)
            rows = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    except OSError as error:
        raise ReplayFileError(f"{path}: cannot read the replay file ({error.strerror})") from None
    if not rows:
        raise ReplayFileError(f"{path}: empty; expected a header line "
                              f"{','.join(REQUIRED_COLUMNS)}[,{','.join(QUATERNION_COLUMNS)}]")
    header = [cell.strip() for cell in rows[0][1]]
    valid = REQUIRED_COLUMNS + QUATERNION_COLUMNS
    for name in header:
        if name not in valid:
            raise ReplayFileError(f"{path}, header: unknown column {name!r}; valid columns are "
                                  f"{', '.join(valid)}")
    if len(set(header)) != len(header):
        raise ReplayFileError(f"{path}, header: a column is named twice in {header}")
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ReplayFileError(f"{path}, header: missing column(s) {', '.join(missing)}; "
                              f"required: {', '.join(REQUIRED_COLUMNS)}")
    given_q = [name for name in QUATERNION_COLUMNS if name in header]
    if given_q and len(given_q) != 4:
        raise ReplayFileError(f"{path}, header: attitude needs all of q0, q1, q2, q3, "
                              f"found only {', '.join(given_q)}")
    data = rows[1:]
    if len(data) < MIN_ROWS:
        raise ReplayFileError(f"{path}: {len(data)} data row(s); a cubic spline needs at least "
                              f"{MIN_ROWS}")
    values = np.empty((len(data), len(header)))
    lines = [line for line, _ in data]
    for index, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise ReplayFileError(f"{path}, line {line}: {len(row)} values, the header has "
                                  f"{len(header)}")
        for column, (name, cell) in enumerate(zip(header, row)):
            try:
                value = float(cell)
            except ValueError:
                raise ReplayFileError(f"{path}, line {line}, column {name!r}: {cell.strip()!r} "
                                      f"is not a number") from None
            if not np.isfinite(value):
                raise ReplayFileError(f"{path}, line {line}, column {name!r}: {cell.strip()!r}; "
                                      f"values must be finite numbers")
            values[index, column] = value
    columns = {name: values[:, k] for k, name in enumerate(header)}
    steps = np.diff(columns["time"])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise ReplayFileError(f"{path}, line {lines[k + 1]}, column 'time': {float(columns['time'][k + 1])!r} "
                              f"follows {float(columns['time'][k])!r} (line {lines[k]}); times must be "
                              f"strictly increasing (no repeats)")
    if given_q:
        norm = np.sqrt(sum(columns[name] ** 2 for name in QUATERNION_COLUMNS))
        bad = np.abs(norm - 1) > QUATERNION_NORM_TOLERANCE
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ReplayFileError(f"{path}, line {lines[k]}, columns q0..q3: norm {float(norm[k])!r}; "
                                  f"a unit quaternion is needed (1 ± {QUATERNION_NORM_TOLERANCE})")
    return columns


class Replay(Motion):
    """Truth motion interpolated from a replay file (the same for all N runs)."""

    def __init__(self, path: str | os.PathLike, n_runs: int):
        super().__init__(n_runs)
        self.path = Path(path)
        columns = read_replay_csv(self.path)
        self.times = columns["time"]
        self.t_start, self.t_end = float(self.times[0]), float(self.times[-1])
        self.position = CubicSpline(self.times, np.stack([columns[k] for k in "xyz"], -1))
        self.velocity = CubicSpline(self.times, np.stack([columns[k] for k in ("vx", "vy", "vz")], -1))
        self.attitude = None
        if "q0" in columns:
            q_bi = np.stack([columns[k] for k in QUATERNION_COLUMNS], -1)
            self.attitude = RotationSpline(self.times, Rotation.from_quat(q_bi, scalar_first=True).inv())
        self.knots = self.times

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        flat = t.reshape(-1)
        # the master's step ends carry a rounding error: within END_TOLERANCE of an end is on it
        slack = END_TOLERANCE * max(1.0, abs(self.t_end))
        outside = (flat < self.times[0] - slack) | (flat > self.t_end + slack)
        if np.any(outside):
            raise ValueError(f"{self.path}: time {float(flat[outside][0])!r} is outside the replay data "
                             f"[{float(self.times[0])!r}, {float(self.times[-1])!r}]")
        r_i, v_i = self.position(flat), self.velocity(flat)
        a_i, j_i = self.velocity(flat, 1), self.velocity(flat, 2)
        if self.attitude is None:
            q_bi, omega, domega = velocity_frame(r_i, v_i, a_i, j_i)
        else:
            c_ib = self.attitude(flat)
            q_bi = quat_conjugate(c_ib.as_quat(scalar_first=True))
            omega, domega = self.attitude(flat, 1), self.attitude(flat, 2)
        return Kinematics(*(x.reshape(t.shape + x.shape[1:]) for x in (r_i, v_i, a_i, q_bi, omega, domega)))
