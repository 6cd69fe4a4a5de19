"""Writes the replay scenario of the validation set (the source's §7.2 trajectory validation
on recorded flight data; the rest of the §7 set is ``scenarios/campaigns/validation.toml``):
the "recorded" orbit ``data/orbit_i79.csv`` and ``replay_orbit_i79/SystemStructure.ssd``, the
default scenario (``scenarios/aldebaran``) with the Trajectory replaying it. The files are the
data; run this after a change of the default scenario and commit what it writes:

    python scenarios/validation/generate.py

(DESIGN §4: the source's 10 Hz flight data of an i ≈ 79° orbit, replayed with cubic
splines.) :func:`write_orbit` propagates an orbit of its own (i = 79°, e = 0.01, perigee
altitude 600 km, zonal gravity J2..J4 of :func:`insfmu.physics.earth.gravity_i`, DOP853) and writes
it as the "recorded" CSV :data:`ORBIT_CSV` (10 Hz, 600 s); the scenario replays it with ideal
sensors and free navigation (J4 in the algorithm, the truth's model), the Strapdown starting
on the replay's state at t = 0 (:func:`nav_fmu.handover.release_state`), and stops at 600 s,
the end of the data. ``replay_file`` is written relative to the scenario's ``.ssd``
(``../data/orbit_i79.csv``): the SSP loader resolves ``*_file`` parameters against the
scenario file (:mod:`insfmu.cosim.ssp`).
"""
from __future__ import annotations

import dataclasses
from fractions import Fraction
from pathlib import Path

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.scenario import Scenario
from insfmu.physics.earth import A_WGS84, MU_EARTH, gravity_i

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DEFAULT = HERE.parent / "aldebaran"
ISA = ("ImuSensor", "SensorCorrection")

# -- the "recorded" orbit of the replay case ---------------------------------------------
ORBIT_CSV = HERE / "data" / "orbit_i79.csv"
#: replay_file as the case binds it: relative to the case's .ssd (scenarios/validation/<case>/)
ORBIT_REPLAY_FILE = "../data/orbit_i79.csv"
#: osculating elements at t = 0: i = 79°, e = 0.01, perigee altitude 600 km; the node, the
#: argument of perigee and the start 10° after perigee put the argument of latitude at 70°,
#: so that the 600 s (≈ 37° of arc) cross the highest latitude (79°, where J3 and J4 act most)
ORBIT_ELEMENTS = {"inclination_deg": 79.0, "eccentricity": 0.01, "perigee_altitude_m": 600e3,
                  "raan_deg": 30.0, "argument_of_perigee_deg": 60.0, "true_anomaly_deg": 10.0}
ORBIT_RATE_HZ, ORBIT_DURATION = 10, 600.0
ORBIT_GRAVITY_ORDER = 4
#: solve_ivp DOP853 tolerances: rtol, atol 1e-6 m on position and 1e-9 m/s on velocity
#: (1e-6 m times the orbit rate ≈ 1e-3 /s)
ORBIT_RTOL, ORBIT_ATOL = 1e-12, (1e-6,) * 3 + (1e-9,) * 3
#: largest step [s]: at these tolerances DOP853 takes ≈ 55 s steps, and the 7th-order dense
#: output that samples them between steps is only good to ≈ 1e-5 m, its position and velocity
#: inconsistent (r ≠ r0 + ∫v) by as much, the size of the INS error; at ≤ 10 s it agrees with
#: a propagation at rtol 3e-14 within ≈ 3e-7 m and is consistent within ≈ 1e-7 m, for 950
#: gravity evaluations
ORBIT_MAX_STEP = 10.0
#: decimals written: 1e-7 m and 1e-10 m/s (see orbit_csv_text)
POSITION_DECIMALS, VELOCITY_DECIMALS = 7, 10


def orbit_state0(elements: dict = ORBIT_ELEMENTS) -> np.ndarray:
    """ECI position and velocity [m, m/s] of the osculating two-body orbit of ``elements``."""
    e = elements["eccentricity"]
    a = (A_WGS84 + elements["perigee_altitude_m"]) / (1 - e)
    nu = np.deg2rad(elements["true_anomaly_deg"])
    p = a * (1 - e**2)
    radius = p / (1 + e * np.cos(nu))
    r_pf = radius * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = np.sqrt(MU_EARTH / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])

    def r3(x):
        return np.array([[np.cos(x), -np.sin(x), 0.0], [np.sin(x), np.cos(x), 0.0], [0.0, 0.0, 1.0]])

    def r1(x):
        return np.array([[1.0, 0.0, 0.0], [0.0, np.cos(x), -np.sin(x)], [0.0, np.sin(x), np.cos(x)]])

    q = (r3(np.deg2rad(elements["raan_deg"])) @ r1(np.deg2rad(elements["inclination_deg"]))
         @ r3(np.deg2rad(elements["argument_of_perigee_deg"])))
    return np.concatenate([q @ r_pf, q @ v_pf])


def propagate_orbit(times: np.ndarray, rtol: float = ORBIT_RTOL, atol=ORBIT_ATOL,
                    order: int = ORBIT_GRAVITY_ORDER, method: str = "DOP853",
                    max_step: float = ORBIT_MAX_STEP) -> np.ndarray:
    """(len(times), 6): r, v of the orbit under the zonal gravity J2..J_order, integrated by
    :func:`scipy.integrate.solve_ivp` from :func:`orbit_state0` at t = times[0] (the truth
    of the replay case, independent of the Trajectory's splines)."""
    from scipy.integrate import solve_ivp

    def rate(_, y):
        return np.concatenate([y[3:], gravity_i(y[:3], order)])

    solution = solve_ivp(rate, (float(times[0]), float(times[-1])), orbit_state0(), method=method,
                         t_eval=times, rtol=rtol, atol=np.asarray(atol, float), max_step=max_step)
    if not solution.success:
        raise RuntimeError(f"orbit propagation failed: {solution.message}")
    return solution.y.T


def orbit_times() -> np.ndarray:
    """The sample times: 0, 0.1, …, 600 s, each k/10 exactly as written (no accumulation)."""
    return np.arange(round(ORBIT_DURATION * ORBIT_RATE_HZ) + 1) / ORBIT_RATE_HZ


def orbit_csv_text() -> str:
    """The recorded orbit as CSV text ``time,x,y,z,vx,vy,vz`` (ECI, SI), rounded to 1e-7 m
    and 1e-10 m/s.

    Why not %.17g: a fifth smaller (≈ 620 kB instead of ≈ 790 kB) and the rounding is harmless.
    Through the splines of trajectory_fmu/replay.py it costs at most 0.05 µm per position
    component, 0.05 nm/s per velocity component and ≈ 1e-9 m/s² in the acceleration a = dv/dt
    (rounding of the velocity over h = 0.1 s); the INS integrates that acceleration back to the
    velocity spline (an error that does not grow), and the Trajectory's position is the
    integral of that spline, within 6.8e-8 m of the file's positions (their rounding and
    the propagation's inconsistency, below). The splines' own truncation error
    (:func:`spline_error_bounds`) is smaller still. The navigation error of the case, ideal
    sensors and free navigation, grows to ≈ 1.1e-5 m and 1.2e-8 m/s over the 600 s (the
    algorithm's, ∝ h²); its maxima on this file and on the same orbit at %.17g differ by
    < 0.5 % (measured). The propagation agrees with one at rtol 3e-14 within ≈ 3e-7 m and
    1e-10 m/s (:data:`ORBIT_MAX_STEP`).
    Determinism: the same numpy, scipy and libm write the same bytes; another platform may
    move a last digit of the propagation and, rarely, a rounded value.
    """
    times = orbit_times()
    states = propagate_orbit(times)
    lines = ["time,x,y,z,vx,vy,vz"]
    for t, row in zip(times, states):
        lines.append(f"{t:.1f}," + ",".join(f"{x:.{POSITION_DECIMALS}f}" for x in row[:3]) + ","
                     + ",".join(f"{x:.{VELOCITY_DECIMALS}f}" for x in row[3:]))
    return "\n".join(lines) + "\n"


def spline_error_bounds(times: np.ndarray | None = None, states: np.ndarray | None = None) -> dict:
    """The interpolation's truncation error on this orbit at the sampling h (trajectory_fmu/
    replay.py): |v − s_v| ≤ 5/384 h⁴ max|v⁽⁴⁾| and |a − s_v'| ≤ 1/24 h³ max|v⁽⁴⁾| for the
    velocity's cubic spline, and for the position, its integral, to leading order
    T h⁴ max|v⁽⁴⁾|/720 over the T seconds of data; v⁽⁴⁾ = d³a/dt³ from third differences of
    the gravity at 5 s spacing; plus the rounding of the CSV (half its last digit)."""
    if times is None:  # the CSV's samples
        from trajectory_fmu.replay import read_replay_csv
        columns = read_replay_csv(ORBIT_CSV)
        times = columns["time"]
        states = np.stack([columns[k] for k in ("x", "y", "z", "vx", "vy", "vz")], -1)
    h = float(times[1] - times[0])
    every = int(round(5.0 / h))
    a = gravity_i(states[::every, :3], ORBIT_GRAVITY_ORDER)
    dt = 5.0
    m4_v = float(np.abs(np.diff(a, 3, axis=0) / dt**3).max())
    duration = float(times[-1] - times[0])
    return {"h_s": h, "position_m": duration * h**4 * m4_v / 720, "velocity_m_s": 5 / 384 * h**4 * m4_v,
            "acceleration_m_s2": h**3 / 24 * m4_v,
            "rounding_position_m": 0.5 * 10.0**-POSITION_DECIMALS,
            "rounding_velocity_m_s": 0.5 * 10.0**-VELOCITY_DECIMALS}


def write_orbit(path: Path = ORBIT_CSV) -> Path:
    """Write :func:`orbit_csv_text` to ``path`` (atomically); returns it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(orbit_csv_text().encode("ascii"))
    tmp.replace(path)
    return path


def _isa(**values) -> dict:
    return {name: dict(values) for name in ISA}


def replay_case() -> dict:
    """The replay of :data:`ORBIT_CSV`: ideal sensors, free navigation with J4, the
    Strapdown's initial state the replay's at t = 0, stop at the end of the data; its overrides
    ({component: {parameter: value}}) and stop time."""
    from nav_fmu.handover import release_state
    trajectory = {"motion": "replay", "replay_file": ORBIT_REPLAY_FILE}
    start = release_state({**trajectory, "replay_file": str(ORBIT_CSV)}, 0.0)
    return {"overrides": {"Trajectory": trajectory, **_isa(preset="ideal"),
                          "Strapdown": {"hybridisation": "free", "gravity_order": 4, **start}},
            "stop_time": ORBIT_DURATION}


REPLAY = "replay_orbit_i79"


def scenario(case: dict, default: Scenario) -> Scenario:
    """``default`` with the replay case's parameters merged in and its own stop time."""
    overrides = {component: {p: str((HERE / REPLAY / v).resolve()) if ssp.is_file_parameter(p, v) else v
                             for p, v in values.items()}
                 for component, values in case["overrides"].items()}  # files: relative to the case's .ssd
    result = default.with_parameters(overrides)
    result = dataclasses.replace(result, name=f"validation_{REPLAY}", origin=None)
    return dataclasses.replace(result, stop_time=Fraction(str(case["stop_time"])))


def main() -> None:
    written = write_orbit()
    print(f"wrote {written.relative_to(ROOT)} ({written.stat().st_size} bytes)")
    written = ssp.save(scenario(replay_case(), ssp.load(DEFAULT)), HERE / REPLAY)
    print(f"wrote {written.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
