"""Replay of recorded position and velocity (and optionally attitude) as a truth motion.

File formats (CSV, a header line naming the columns in any order, then one line per sample,
times in seconds, strictly increasing, at any regular or irregular rate, at least
:data:`MIN_ROWS` rows, every value finite). The frame is the Trajectory parameter
``replay_frame``; the unit of every angle (latitude, longitude, roll, pitch, yaw) is
``replay_angle_unit`` (``rad`` or ``deg``); all else is SI:

============  ====================================================  ===========================
frame         position, velocity                                    optional attitude
============  ====================================================  ===========================
``eci``       ``time, x, y, z, vx, vy, vz`` (ECI, m, m/s)           ``q0, q1, q2, q3``: q_bi
``ecef``      ``time, x, y, z, vx, vy, vz`` (ECEF, m, m/s;          ``q0, q1, q2, q3``: q_be
              v = dr_e/dt, relative to the Earth)
``geodetic``  ``time, latitude, longitude, height`` (WGS84,         ``roll, pitch, yaw``: body
              ellipsoidal height, m), ``v_n, v_e, v_d`` (m/s,       from local NED, turned by
              Earth-relative velocity in local NED)                  yaw, then pitch, then roll
============  ====================================================  ===========================

Quaternions are scalar first, "to b from the file's frame" (v_b = q ⊗ v ⊗ q*, as ``q_bi``
everywhere in the project), of unit norm within :data:`QUATERNION_NORM_TOLERANCE` (then
normalised). Without attitude columns the attitude is the velocity frame (body x along
v_i, z along r_i × v_i, :func:`insfmu.physics.attitude.velocity_frame`).

ECEF and geodetic samples go to ECI through :mod:`insfmu.physics.earth` with the Earth
rotation angle ``earth_rotation_angle0`` + Ω_E t at the sample's time t (the project's one
convention, the same as the stationary motion's): r_i = C_ie r_e, v_i = C_ie (v_e + ω_ie × r_e),
q_bi = q_be ⊗ q_ei, and for geodetic data r_e from :func:`~insfmu.physics.earth.geodetic_to_ecef`,
v_e = C_en v_n, q_be = q_bn ⊗ q_ne.

Interpolation, in ECI:

* velocity v_i(t): :class:`scipy.interpolate.CubicSpline` of the samples' v_i (not-a-knot,
  C²); a_i = dv_i/dt (continuous, so the specific force is) and the jerk d²v_i/dt² from the
  same spline;
* position r_i(t) = r_i(t₀) + ∫ v_i dt from the first sample (the spline's exact
  antiderivative), so that the truth's velocity is the derivative of its position. The
  file's later positions check the data: where one differs from the integral by more than
  :data:`POSITION_CHECK_METRES` + :data:`POSITION_CHECK_SHARE` of the distance travelled
  (the file's speed integrated), position and velocity are not of one motion (another frame,
  columns swapped) and the file is refused;
* attitude: :class:`scipy.spatial.transform.RotationSpline` of C_ib, whose first and
  second derivatives are ω_ib_b and dω_ib_b/dt.

Why not a quintic Hermite spline through both the positions and the velocities: it passes
the positions' rounding δr into the acceleration amplified by up to 5.8 δr/h² (the second
derivative of the Hermite basis 10τ³ − 15τ⁴ + 6τ⁵), and double precision alone rounds an
ECI position to δr ≈ ε |r| ≈ 1e-9 m: 1e-4 m/s² of specific-force noise at 100 Hz (measured with
BPoly.from_derivatives: 2e-4 m/s² on a Kepler orbit at 100 Hz, 2e-6 m/s² at 10 Hz, where the velocity spline's is
3e-10 m/s²), and 3 m/s² for positions rounded to 0.1 mm.

Error of the interpolation: for data of a function f ∈ C⁴ at spacing h, the cubic spline
satisfies |f − s| ≤ 5/384 h⁴ max|f⁽⁴⁾| and |f' − s'| ≤ 1/24 h³ max|f⁽⁴⁾| (Hall & Meyer,
J. Approx. Theory 16, 1976, for the complete spline; the not-a-knot end conditions give
the same order away from the ends). The position's error is the integral of the
velocity's, whose leading term −h⁴ v⁽⁴⁾ τ²(1 − τ)²/24 (zero at the samples) averages
−h⁴ v⁽⁴⁾/720 over a piece: to leading order |r − r̂| ≤ |t − t₀| h⁴ max|v⁽⁴⁾|/720, less where
v⁽⁴⁾ oscillates (the car below: 3.5e-4 m where that gives 1e-2 m over 20 s at 10 Hz).
Figures measured on an analytic motion: README,
"Replay", and ``tests/test_replay.py`` (which asserts them).

Attitude-convention check (``replay_attitude_check``, on by default): a vehicle that
moves along its body x has, on the samples where it moves (speed ≥ :data:`MOVING_SPEED`
in the file's frame), its body x axis within :data:`ATTITUDE_CHECK_ANGLE` of its velocity
in that frame. If that fails on more than :data:`ATTITUDE_CHECK_FRACTION` of the moving
samples, the file is refused (a quaternion of the other convention, q_ib for q_bi, or
Euler angles of another order or frame, give a truth whose specific force and rate are
plausible and wrong, which nothing downstream notices; a warning in an FMU log would pass
unread). Data of a vehicle that does not fly along x (a hovering or side-slipping one)
switch the check off. The inverse of a rotation turns body x to nearly the same place when
the rotation is close to a half-turn or its axis close to body x (C_bi² e_x ≈ e_x): such an
inverted quaternion passes (an orbit's velocity frame at some points of its orbit).

Anything wrong raises :class:`ReplayFileError` naming the file, line, column, value and
what is valid. Evaluation outside [first time, last time] raises too.

Public: :class:`Replay`, :func:`read_replay_csv`, :class:`ReplayFileError`, :data:`FORMATS`.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline, PPoly
from scipy.spatial.transform import Rotation, RotationSpline

from insfmu.physics.attitude import dcm_to_quat, quat_about_axis, quat_conjugate, quat_multiply, rotate, velocity_frame
from insfmu.physics.earth import dcm_ne, earth_rotation_angle, ecef_to_eci, geodetic_to_ecef
from trajectory_fmu.motions import Kinematics, Motion, run_times

#: frame → (position columns, velocity columns, attitude columns)
FORMATS = {
    "eci": (("x", "y", "z"), ("vx", "vy", "vz"), ("q0", "q1", "q2", "q3")),
    "ecef": (("x", "y", "z"), ("vx", "vy", "vz"), ("q0", "q1", "q2", "q3")),
    "geodetic": (("latitude", "longitude", "height"), ("v_n", "v_e", "v_d"), ("roll", "pitch", "yaw")),
}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
#: the columns holding angles (in replay_angle_unit)
ANGLE_COLUMNS = ("latitude", "longitude", "roll", "pitch", "yaw")
#: fewest samples: a not-a-knot cubic spline (the acceleration estimate) needs four
MIN_ROWS = 4
QUATERNION_NORM_TOLERANCE = 1e-3
#: the position check: a file position further than this [m] plus this share of the distance
#: travelled from the integral of the velocities is refused (a velocity noise of 1 cm/s at
#: 100 Hz walks 8 mm in 60 s; a bias of 1 cm/s drifts 0.05 % of the distance of a 20 m/s car)
POSITION_CHECK_METRES, POSITION_CHECK_SHARE = 1.0, 0.01
#: the attitude check: samples slower than this [m/s] have no direction to check
MOVING_SPEED = 1.0
#: body x further than this from the velocity fails the check on a sample: beyond any angle
#: of attack or sideslip of a vehicle flying along x (a launcher's stays below 10°)
ATTITUDE_CHECK_ANGLE = math.radians(60.0)
#: the file is refused when more than this share of the moving samples fail
ATTITUDE_CHECK_FRACTION = 0.5

#: relative distance beyond the data's ends still taken as the end (the epochs' rounding)
END_TOLERANCE = 1e-12


class ReplayFileError(ValueError):
    """A replay file that cannot be used; the message says where, what and what is valid."""


def _check_choice(name: str, value, valid) -> None:
    if value not in valid:
        raise ValueError(f"trajectory parameter {name}={value!r}: valid values are {', '.join(valid)}")


def read_replay_csv(path: str | os.PathLike, frame: str = "eci", angle_unit: str = "rad"
                    ) -> dict[str, np.ndarray]:
    """Columns of a replay file by name as float arrays (angles in radians), checked (see the
    module docstring)."""
    return _read(path, frame, angle_unit)[0]


def _read(path: str | os.PathLike, frame: str, angle_unit: str) -> tuple[dict[str, np.ndarray], list[int]]:
    """:func:`read_replay_csv` and the file's line number of each row."""
    _check_choice("replay_frame", frame, FORMATS)
    _check_choice("replay_angle_unit", angle_unit, ANGLE_UNITS)
    path = Path(path)
    position, velocity, attitude = FORMATS[frame]
    required = ("time",) + position + velocity
    try:
        with open(path, newline="") as stream:
            reader = csv.reader(stream)
            rows = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    except OSError as error:
        raise ReplayFileError(f"{path}: cannot read the replay file ({error.strerror})") from None
    if not rows:
        raise ReplayFileError(f"{path}: empty; expected a header line "
                              f"{','.join(required)}[,{','.join(attitude)}] (replay_frame = {frame})")
    header = [cell.strip() for cell in rows[0][1]]
    valid = required + attitude
    for name in header:
        if name not in valid:
            other = [f for f, columns in FORMATS.items() if name in sum(columns, ())]
            hint = f" (a column of replay_frame = {' or '.join(other)})" if other else ""
            raise ReplayFileError(f"{path}, header: unknown column {name!r}{hint}; valid columns for "
                                  f"replay_frame = {frame} are {', '.join(valid)}")
    if len(set(header)) != len(header):
        raise ReplayFileError(f"{path}, header: a column is named twice in {header}")
    missing = [name for name in required if name not in header]
    if missing:
        raise ReplayFileError(f"{path}, header: missing column(s) {', '.join(missing)}; "
                              f"required for replay_frame = {frame}: {', '.join(required)}")
    given = [name for name in attitude if name in header]
    if given and len(given) != len(attitude):
        raise ReplayFileError(f"{path}, header: attitude needs all of {', '.join(attitude)}, "
                              f"found only {', '.join(given)}")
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
    if "latitude" in columns:
        limit = 90.0 if angle_unit == "deg" else math.pi / 2
        bad = np.abs(columns["latitude"]) > limit
        if np.any(bad):
            k = int(np.argmax(bad))
            hint = "; degrees? set replay_angle_unit = deg" if angle_unit == "rad" else ""
            raise ReplayFileError(f"{path}, line {lines[k]}, column 'latitude': {float(columns['latitude'][k])!r} "
                                  f"{angle_unit}; a latitude lies within ±{limit:g} {angle_unit}{hint}")
    for name in ANGLE_COLUMNS:
        if name in columns:
            columns[name] = columns[name] * ANGLE_UNITS[angle_unit]
    if "q0" in given:
        norm = np.sqrt(sum(columns[name] ** 2 for name in attitude))
        bad = np.abs(norm - 1) > QUATERNION_NORM_TOLERANCE
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ReplayFileError(f"{path}, line {lines[k]}, columns q0..q3: norm {float(norm[k])!r}; "
                                  f"a unit quaternion is needed (1 ± {QUATERNION_NORM_TOLERANCE})")
    return columns, lines


def _check_attitude(path: Path, lines: list[int], q_bf: np.ndarray, v_f: np.ndarray, frame: str) -> None:
    """Refuse when body x (C_fb e_x) is further than ATTITUDE_CHECK_ANGLE from the velocity
    v_f on more than ATTITUDE_CHECK_FRACTION of the moving samples (all in the file's frame f)."""
    speed = np.linalg.norm(v_f, axis=-1)
    moving = speed >= MOVING_SPEED
    if not np.any(moving):
        return
    x_f = rotate(quat_conjugate(q_bf[moving]), np.array([1.0, 0.0, 0.0]))
    cosine = np.einsum("ij,ij->i", x_f, v_f[moving]) / speed[moving]
    angle = np.arccos(np.clip(cosine, -1.0, 1.0))
    failed = angle > ATTITUDE_CHECK_ANGLE
    if failed.mean() > ATTITUDE_CHECK_FRACTION:
        k = int(np.argmax(failed))
        line = np.asarray(lines)[moving][k]
        attitude = "roll, pitch, yaw" if frame == "geodetic" else "q0..q3"
        raise ReplayFileError(
            f"{path}, line {line}, columns {attitude}: body x is {math.degrees(angle[k]):.1f}° from the velocity, "
            f"and more than {ATTITUDE_CHECK_ANGLE * 180 / math.pi:.0f}° on {failed.sum()} of the {moving.sum()} "
            f"samples moving at ≥ {MOVING_SPEED:g} m/s: is the attitude of the other convention (q_ib for q_bi, "
            f"another Euler order)? The replay wants the attitude to b from the file's frame for a vehicle "
            f"moving along body x; set replay_attitude_check = false for one that does not")


def _integral_at_knots(antiderivative: PPoly, start: np.ndarray) -> np.ndarray:
    """start + ∫ from the first knot to each knot of the piecewise polynomial whose
    antiderivative (zero at each piece's start) is ``antiderivative``, summed with Kahan's
    compensation: a plain sum's rounding, ε |r| a piece, walks √N ε |r| (2.5e-7 m over
    60,000 pieces of an orbit)."""
    h = np.diff(antiderivative.x)
    powers = np.arange(antiderivative.c.shape[0] - 1, 0, -1)[:, None]      # c[j] multiplies h^(order − j)
    pieces = np.einsum("jk...,jk->k...", antiderivative.c[:-1], h[None, :] ** powers)
    total, compensation = np.array(start, dtype=float), np.zeros_like(start, dtype=float)
    knots = np.empty((len(h) + 1,) + total.shape)
    knots[0] = total
    for k, piece in enumerate(pieces):
        y = piece - compensation
        new = total + y
        compensation = (new - total) - y
        total = new
        knots[k + 1] = total
    return knots


def _check_position(path: Path, lines: list[int], t: np.ndarray, difference: np.ndarray, speed: np.ndarray,
                    frame: str) -> None:
    """Refuse a file position further from the integral of the velocities (``difference``)
    than POSITION_CHECK_METRES + POSITION_CHECK_SHARE of the distance travelled (∫ speed dt)."""
    distance = np.concatenate([[0.0], np.cumsum(np.diff(t) * (speed[1:] + speed[:-1]) / 2)])
    tolerance = POSITION_CHECK_METRES + POSITION_CHECK_SHARE * distance
    miss = np.linalg.norm(difference, axis=-1)
    bad = miss > tolerance
    if np.any(bad):
        k = int(np.argmax(bad))
        position, velocity, _ = FORMATS[frame]
        raise ReplayFileError(
            f"{path}, line {lines[k]}, columns {', '.join(position)}: the position is {miss[k]:.6g} m from the "
            f"integral of the velocities {', '.join(velocity)} from line {lines[0]} "
            f"(more than {POSITION_CHECK_METRES:g} m "
            f"+ {POSITION_CHECK_SHARE:.0%} of the {distance[k]:.6g} m travelled): position and velocity are not of one "
            f"motion; are both in the frame replay_frame = {frame} names, in its column order and units?")


class Replay(Motion):
    """Truth motion interpolated from a replay file (the same for all N runs).

    ``frame`` and ``angle_unit``: the file's format (module docstring); ``angle0``: the Earth
    rotation angle at t = 0 [rad] for ECEF and geodetic data; ``attitude_check``: the
    attitude-convention check.
    """

    def __init__(self, path: str | os.PathLike, n_runs: int, frame: str = "eci", angle_unit: str = "rad",
                 angle0: float = 0.0, attitude_check: bool = True):
        super().__init__(n_runs)
        self.path = Path(path)
        columns, lines = _read(self.path, frame, angle_unit)
        position, velocity, attitude = FORMATS[frame]
        self.times = t = columns["time"]
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        r_f, v_f = (np.stack([columns[k] for k in names], -1) for names in (position, velocity))
        q_bf = None
        if attitude[0] in columns:
            if frame == "geodetic":
                q_bf = quat_multiply(quat_about_axis(0, columns["roll"]),
                                     quat_multiply(quat_about_axis(1, columns["pitch"]),
                                                   quat_about_axis(2, columns["yaw"])))
            else:
                q_bf = np.stack([columns[k] for k in attitude], -1)
                q_bf = q_bf / np.linalg.norm(q_bf, axis=-1, keepdims=True)
        if frame == "eci":
            r_i, v_i, q_bi = r_f, v_f, q_bf
        else:
            if frame == "geodetic":
                c_ne = dcm_ne(columns["latitude"], columns["longitude"])
                r_e = geodetic_to_ecef(columns["latitude"], columns["longitude"], columns["height"])
                v_e = np.einsum("nkj,nk->nj", c_ne, v_f)         # v_e = C_en v_n, C_en = C_neᵀ
                q_be = None if q_bf is None else quat_multiply(q_bf, dcm_to_quat(c_ne))
            else:
                r_e, v_e, q_be = r_f, v_f, q_bf
            angle = earth_rotation_angle(t, angle0)
            r_i, v_i = ecef_to_eci(r_e, angle, v_e)
            q_bi = None if q_be is None else quat_multiply(q_be, quat_about_axis(2, angle))
        self.velocity = CubicSpline(t, v_i)
        self.position = self.velocity.antiderivative()
        self.position.c[-1] = _integral_at_knots(self.position, r_i[0])[:-1]
        with np.errstate(over="ignore", invalid="ignore"):  # a value near the float range overflows a norm to inf
            _check_position(self.path, lines, t, r_i - self.position(t), np.linalg.norm(v_f, axis=-1), frame)
            if q_bf is not None and attitude_check:
                _check_attitude(self.path, lines, q_bf, v_f, frame)
        self.attitude = None if q_bi is None else RotationSpline(t, Rotation.from_quat(q_bi, scalar_first=True).inv())
        self.knots = t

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
