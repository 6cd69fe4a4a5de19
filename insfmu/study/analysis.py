"""Navigation errors against the truth, their maxima per mission segment, and the
requirement check of DESIGN §7.

The truth component (default ``Trajectory``) and the navigation component (default
``Strapdown``) both output ``r_i``, ``v_i``, ``q_bi``, ``omega_ib_b``, ``dv_i`` and ``phi_b`` with the
same meaning, so the errors are differences of like outputs (hat: navigation):

* position and velocity, ECI: δr_i = r̂_i − r_i, δv_i = v̂_i − v_i; and in the local
  orbital frame of the truth (radial R = r/|r|, cross-track W = r × v/|r × v|,
  along-track S = W × R): δr_rsw = C_rsw,i δr_i;
* attitude: the rotation from the true to the navigation body frame,
  δq = q̂_bi ⊗ q_bi* (both "to b from i"), as a rotation vector in body axes; its x, y, z
  components are the roll, pitch and yaw errors (small angles);
* attitude rate: δω = ω̂_ib_b − ω_ib_b;
* velocity increment, ECI: δΔv_i = Δv̂_i − Δv_i, the navigation's propagated velocity
  change over its last interval (GNSS resets excluded) minus the true change
  v_i(t) − v_i(t − h) over the truth's last step (issue 6; per interval when both step
  at the INS rate, as in the default scenario);
* attitude increment, body axes: δφ_b = φ̂_b − φ_b, the navigation's attitude update over its
  last interval (the rotation vector φ of q_bi(t_k) = q(−φ) ⊗ q_bi(t_(k−1)), corrections
  excluded) minus the truth's turn over its last step, the same definition
  (:func:`insfmu.physics.attitude.turn_between`): the actual error of one interval's Δθ.

:func:`navigation_errors` computes them from arrays of any leading shape (T rows of one
run, N runs at one instant, ...); :func:`errors` from a run's recorded table
(``result.csv`` columns ``Component.variable``), adding the time.

**Epochs.** Each navigation output is compared with the truth at the epoch it is tagged
with (the navigation's ``t``), not at the row's time: under Jacobi coupling (``--jacobi``,
libcosim) the Strapdown, four blocks down the chain, holds at t the navigation of
τ = t − 4h. :func:`errors` pairs each row's navigation with the row whose time is its
epoch τ, exactly (the master records a Jacobi run's rows also 4 ticks after each
recorded tick for that: :meth:`insfmu.cosim.schedule.Schedule.record_ticks`), and leaves out
the navigation whose epoch has no row.

**Not finite.** No figure is computed from a value that is not finite: :func:`errors`
refuses a table with NaN or ±inf in the columns it reads, and a :class:`Requirement` with
a non-finite value cannot be made (:class:`NonFiniteError` in both cases).

Public: :func:`navigation_errors`, :func:`errors`, :func:`first_non_finite`, :class:`NonFiniteError`, :func:`rsw_frame`, :func:`segments`,
:func:`segment_maxima`, :func:`requirements`, :func:`requirements_of_maxima`, :data:`REQUIREMENTS`, :data:`SENSOR_ROWS`, :data:`OUTPUTS`,
:class:`NavigationErrors`, :class:`Errors`, :class:`Requirement`, :class:`UnpairedEpochs`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from insfmu.physics.attitude import cross, quat_conjugate, quat_multiply, quat_to_rotvec, rotate

DEG = math.pi / 180.0


#: the outputs both components provide, name → components (last axis)
OUTPUTS = {"r_i": 3, "v_i": 3, "q_bi": 4, "omega_ib_b": 3, "dv_i": 3, "phi_b": 3}


@dataclass(frozen=True)
class NavigationErrors:
    """Navigation minus truth, each array (..., 3) with the leading shape of the inputs."""

    position_i: np.ndarray  #: δr_i, ECI [m]
    velocity_i: np.ndarray  #: δv_i, ECI [m/s]
    position_rsw: np.ndarray  #: δr_rsw: radial, along-track, cross-track [m]
    velocity_rsw: np.ndarray  #: δv_rsw [m/s]
    attitude_b: np.ndarray  #: roll, pitch, yaw errors, true body axes [rad]
    rate_b: np.ndarray  #: attitude-rate errors δω_ib_b [rad/s]
    velocity_increment_i: np.ndarray  #: δΔv_i, ECI [m/s]
    velocity_increment_b: np.ndarray  #: δΔv_b = C_bi δΔv_i, the true body (sensor) axes [m/s]
    attitude_increment_b: np.ndarray  #: δφ_b = φ̂_b − φ_b, body (sensor) axes [rad]


@dataclass(frozen=True)
class Errors(NavigationErrors):
    """The errors of a run at ``time`` (T,); each error array (T, 3)."""

    time: np.ndarray


class NonFiniteError(ValueError):
    """A value that is not finite where a figure would be computed from it: none is."""


def first_non_finite(values: np.ndarray) -> int | None:
    """The index along the first axis of the first entry of ``values`` that is not finite
    (NaN, ±inf), or None."""
    bad = ~np.isfinite(values)
    return int(np.argwhere(bad)[0][0]) if bad.any() else None


def _vector(columns: list[str], table: np.ndarray, name: str, size: int = 3) -> np.ndarray:
    missing = [f"{name}[{k}]" for k in range(1, size + 1) if f"{name}[{k}]" not in columns]
    if missing:
        raise KeyError(f"the result has no column {missing[0]} (analysis needs {name}[1..{size}])")
    return np.column_stack([table[:, columns.index(f"{name}[{k}]")] for k in range(1, size + 1)])


def rsw_frame(r_i: np.ndarray, v_i: np.ndarray) -> np.ndarray:
    """C_rsw,i (..., 3, 3) of r_i, v_i (..., 3): rows R = r/|r|, S = W × R, W = (r × v)/|r × v|.

    Needs r × v ≠ 0 (not for a purely radial motion).
    """
    r_i, v_i = np.asarray(r_i, dtype=float), np.asarray(v_i, dtype=float)
    radial = r_i / np.linalg.norm(r_i, axis=-1, keepdims=True)
    normal = cross(r_i, v_i)
    normal = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    return np.stack(np.broadcast_arrays(radial, cross(normal, radial), normal), axis=-2)


def _outputs(values: Mapping[str, np.ndarray], role: str) -> dict[str, np.ndarray]:
    """The arrays of :data:`OUTPUTS` in ``values``, checked for presence and last axis."""
    found = {}
    for name, size in OUTPUTS.items():
        if name not in values:
            raise KeyError(f"the {role} has no {name!r} (navigation_errors needs {', '.join(OUTPUTS)})")
        array = np.asarray(values[name], dtype=float)
        if array.ndim == 0 or array.shape[-1] != size:
            raise ValueError(f"{role} {name!r} has shape {array.shape}; expected (..., {size})")
        found[name] = array
    return found


def navigation_errors(truth: Mapping[str, np.ndarray], nav: Mapping[str, np.ndarray]) -> NavigationErrors:
    """The errors of ``nav`` against ``truth``, both keyed by the output names of
    :data:`OUTPUTS` (``r_i``, ``v_i``, ``dv_i``, ``phi_b`` (..., 3) [m, m/s, rad], ``q_bi`` (..., 4),
    ``omega_ib_b`` (..., 3) [rad/s]) with any leading shape (the two broadcast):

        δr_i = r̂_i − r_i,  δv_i = v̂_i − v_i,  δr_rsw = C_rsw,i(r_i, v_i) δr_i,
        δv_rsw = C_rsw,i δv_i,  δθ_b = rotvec(q̂_bi ⊗ q_bi*),  δω_ib_b = ω̂_ib_b − ω_ib_b,
        δΔv_i = Δv̂_i − Δv_i  (issue 6),  δΔv_b = C_bi δΔv_i (the sensor axes, true attitude),
        δφ_b = φ̂_b − φ_b (the attitude increments, body axes),

    the RSW frame that of the truth (module docstring; C_rsw,i from :func:`rsw_frame`),
    δθ_b the rotation from the true to the navigation body axes (DESIGN §3 "to b from i"
    rule, :mod:`insfmu.physics.attitude`). Vectorised over the leading axes (no loop over rows or
    runs). A missing output is a KeyError naming it, a wrong last axis a ValueError.
    """
    t, n = _outputs(truth, "truth"), _outputs(nav, "navigation")
    rsw = rsw_frame(t["r_i"], t["v_i"])
    d_r, d_v, d_dv = n["r_i"] - t["r_i"], n["v_i"] - t["v_i"], n["dv_i"] - t["dv_i"]
    return NavigationErrors(
        position_i=d_r, velocity_i=d_v,
        position_rsw=np.einsum("...ij,...j->...i", rsw, d_r), velocity_rsw=np.einsum("...ij,...j->...i", rsw, d_v),
        attitude_b=quat_to_rotvec(quat_multiply(n["q_bi"], quat_conjugate(t["q_bi"]))),
        rate_b=n["omega_ib_b"] - t["omega_ib_b"], velocity_increment_i=d_dv,
        velocity_increment_b=rotate(t["q_bi"], d_dv), attitude_increment_b=n["phi_b"] - t["phi_b"])


#: a navigation epoch this far from a row's time [s] is that row's epoch
EPOCH_TOLERANCE = 1e-9


class UnpairedEpochs(ValueError):
    """A result whose navigation epochs have no truth row to be judged against."""


def errors(columns: list[str], table: np.ndarray, truth: str = "Trajectory", nav: str = "Strapdown") -> Errors:
    """The errors of ``nav`` against ``truth`` in a result table (``columns`` name its
    columns, ``Component.variable[k]``): :func:`navigation_errors` of each row's
    navigation against the truth of the row at its epoch ``{nav}.t`` (the same row unless
    the navigation lags; a navigation whose epoch has no row is left out), with those
    epochs as ``time``. A missing column is a KeyError naming it; a navigation none of
    whose epochs after the start has a row, :class:`UnpairedEpochs`."""
    def outputs(component, rows):
        return {name: _vector(columns, table, f"{component}.{name}", size)[rows]
                for name, size in OUTPUTS.items()}

    if "time" not in columns:
        raise KeyError("the result has no column time")
    time = table[:, columns.index("time")]
    _refuse_non_finite(columns, table, ["time", f"{nav}.t", *(f"{c}.{n}" for c in (truth, nav) for n in OUTPUTS)])
    nav_rows = truth_rows = np.arange(len(time))
    if f"{nav}.t" in columns:
        epochs = table[:, columns.index(f"{nav}.t")]
        if np.any(np.abs(epochs - time) > EPOCH_TOLERANCE):
            at = np.clip(np.searchsorted(time, epochs - EPOCH_TOLERANCE), 0, len(time) - 1)
            found = np.abs(time[at] - epochs) <= EPOCH_TOLERANCE
            if len(time) > 1 and not np.any(found & (epochs > time[0] + EPOCH_TOLERANCE)):
                raise UnpairedEpochs(
                    f"no epoch of {nav}.t after the start has a truth row (epochs {epochs[1]:.9g}, "
                    f"{epochs[-1]:.9g} s …, rows at {time[1]:.9g}, {time[-1]:.9g} s …): the navigation "
                    f"samples off the recorded grid (a sensor slower than its truth under Jacobi coupling "
                    f"starts its grid at the truth's lag); record every tick of the truth (outputInterval)")
            nav_rows, truth_rows = nav_rows[found], at[found]
    e = navigation_errors(outputs(truth, truth_rows), outputs(nav, nav_rows))
    return Errors(time=time[truth_rows], **{f.name: getattr(e, f.name) for f in fields(e)})


def _refuse_non_finite(columns: list[str], table: np.ndarray, names: list[str]) -> None:
    """:class:`NonFiniteError` naming the first column of ``names`` (a vector's elements
    too) and the time of its first value that is not finite."""
    time = table[:, columns.index("time")]
    for k, column in enumerate(columns):
        if column == "time" or column in names or column.split("[")[0] in names:
            row = first_non_finite(table[:, k])
            if row is not None:
                at = "" if column == "time" else f" at t = {time[row]:.9g} s"
                raise NonFiniteError(f"{column} = {table[row, k]}{at}: no error, figure or requirement is "
                                     f"computed from a value that is not finite")


def segments(columns: list[str], table: np.ndarray, nav: str = "Strapdown") -> dict[str, tuple[float, float]]:
    """The mission segments of DESIGN §8: release to the first GNSS fix used, to the first
    velocity update, 390–3345 s, and the whole run (a segment the run does not reach is
    left out)."""
    time = table[:, columns.index("time")]
    found = {"whole run": (time[0], time[-1])}
    for name, column in (("release to first fix", f"{nav}.fixes_used"),
                         ("release to first velocity update", f"{nav}.velocity_updates")):
        if column in columns:
            after = np.flatnonzero(table[:, columns.index(column)] > 0)
            if len(after):
                found[name] = (time[0], time[after[0]])
    if time[-1] > 390.0:
        found["390–3345 s"] = (390.0, min(3345.0, time[-1]))
    return found


def segment_maxima(e: Errors, spans: dict[str, tuple[float, float]]) -> dict[str, dict[str, float]]:
    """max |δr|, |δv|, |δΔv| [m, m/s, m/s] (keys position, velocity,
    velocity_increment), max |roll|, |pitch|, |yaw| [rad] over each segment."""
    table = {}
    for name, (start, end) in spans.items():
        inside = (e.time >= start) & (e.time <= end)
        table[name] = {"start": float(start), "end": float(end),
                       "position": float(np.linalg.norm(e.position_i[inside], axis=1).max()),
                       "velocity": float(np.linalg.norm(e.velocity_i[inside], axis=1).max()),
                       "velocity_increment": float(np.linalg.norm(e.velocity_increment_i[inside], axis=1).max()),
                       **{axis: float(np.abs(e.attitude_b[inside, k]).max())
                          for k, axis in enumerate(("roll", "pitch", "yaw"))}}
    return table


@dataclass(frozen=True)
class Requirement:
    name: str
    limit: float
    unit: str
    value: float | None  # None: not measurable from what was run

    def __post_init__(self):
        if self.value is not None and not math.isfinite(self.value):
            raise NonFiniteError(f"requirement {self.name!r}: its value {self.value} is not finite; no verdict "
                                 f"is given on it")

    @property
    def margin(self) -> float | None:
        return None if self.value is None else self.limit - self.value

    @property
    def passed(self) -> bool | None:
        return None if self.value is None else self.value <= self.limit


#: DESIGN §7: (name, limit, unit, how to measure), values in the unit shown
REQUIREMENTS = [
    ("attitude roll", 0.75, "deg"), ("attitude pitch", 0.5, "deg"), ("attitude yaw", 0.5, "deg"),
    ("attitude rate roll", 0.5, "deg/s"), ("attitude rate pitch", 0.3, "deg/s"), ("attitude rate yaw", 0.3, "deg/s"),
    ("speed increment (per interval, sensor axes)", 0.04572, "m/s"),
    ("attitude increment (per interval, sensor axes)", math.pi * 2 ** -15, "rad"),
    ("gyro drift", 0.5, "deg/h"), ("gyro scale factor", 30.0, "ppm"),
    ("accelerometer bias", 1.61, "mg"), ("accelerometer scale factor", 300.0, "ppm"),
]
#: DESIGN §7's rows on the ISA's own coefficients: row → (coefficient of the ISA's parameters,
#: what its unit is divided by to give the row's: µg → mg)
SENSOR_ROWS = {"gyro drift": ("gyro_bias_deg_h", 1.0), "gyro scale factor": ("gyro_scale_factor_ppm", 1.0),
               "accelerometer bias": ("accel_bias_ug", 1000.0),
               "accelerometer scale factor": ("accel_scale_factor_ppm", 1.0)}


def residual(isa: dict, name: str) -> float:
    """What the navigation is left with of a coefficient: its calibration uncertainty if
    the navigation corrects it, else its value plus the uncertainty."""
    uncertainty = abs(isa.get(f"{name}_uncertainty", 0.0))
    return uncertainty if isa.get(f"{name}_corrected", True) else abs(isa.get(name, 0.0)) + uncertainty


def requirements(e: Errors | None, isa: dict | None) -> list[Requirement]:
    """The DESIGN §7 table: attitude, rate, speed-increment and attitude-increment maxima over
    the run (the last three after the start epoch, which has no interval yet; the increments
    per sensor axis, the actual errors of one interval's Δv and Δθ), and the checks of the
    configured ISA (``isa``: its effective parameters; None when the run has none)."""
    if e is None:
        return requirements_of_maxima(None, None, isa)
    after = e.time > e.time[0]
    speed = float(np.abs(e.velocity_increment_b[after]).max()) if after.any() else None
    turn = float(np.abs(e.attitude_increment_b[after]).max()) if after.any() else None
    return requirements_of_maxima(np.abs(e.attitude_b).max(axis=0), np.abs(e.rate_b[after]).max(axis=0), isa,
                                  speed, turn)


def requirements_of_maxima(attitude: np.ndarray | None, rate: np.ndarray | None, isa: dict | None,
                           speed_increment: float | None = None,
                           attitude_increment: float | None = None) -> list[Requirement]:
    """The DESIGN §7 table from max |roll|, |pitch|, |yaw| [rad], max |δω| per axis
    [rad/s], max |δΔv_b| and max |δφ_b| over the sensor axes [m/s, rad] (None: not
    measured) and the ISA's parameters (the rows on its own coefficients)."""
    values: dict[str, float | None] = {}
    for k, axis in enumerate(("roll", "pitch", "yaw")):
        values[f"attitude {axis}"] = None if attitude is None else float(attitude[k] / DEG)
        values[f"attitude rate {axis}"] = None if rate is None else float(rate[k] / DEG)
    values["speed increment (per interval, sensor axes)"] = speed_increment
    values["attitude increment (per interval, sensor axes)"] = attitude_increment
    if isa is not None:
        for name, (coefficient, divisor) in SENSOR_ROWS.items():
            values[name] = residual(isa, coefficient) / divisor
    return [Requirement(name, limit, unit, values.get(name)) for name, limit, unit in REQUIREMENTS]
