"""Writes the validation scenarios of issue 6, item 4 (the source's §7 tests, DESIGN §8).

One SSP folder per case and value, ``scenarios/validation/<case>/SystemStructure.ssd``,
each the default scenario (``scenarios/aldebaran``, loaded with ``insfmu.cosim.ssp.load``) with
only the parameters and steps the case names changed, plus ``cases.json`` listing every
case: family, value, the parameter overrides and the INS step. The scenario files are the
data; run this after a change of the default scenario and commit what it writes:

    python scenarios/validation/generate.py

``python -m insfmu.study.validation_report`` runs them and writes the comparison report.

Conventions (the source gives magnitudes, not directions):
- initial velocity error: the value along ECI x (``initial_v_error_i[1]``), so |δv0| = value;
- initial attitude error: the value about each body axis (``initial_attitude_error_b[1..3]``);
- ideal-sensor INS-rate cases: ``preset = ideal`` on ImuSensor and SensorCorrection, free
  navigation with J4 gravity in the algorithm (the truth's model), so that what is left is
  the algorithm's own error (the source's E(f) = a/f^b); every component's step and the
  sensor's ``sample_rate_hz`` change together;
- calibration cases: the scale-factor calibration uncertainty (half-width of the per-run
  draw of the true value) set to 1 % or 10 ppm, gyros and accelerometers separately so
  that the two sensitivities can be compared; the draws are the run seed's (the runner's
  ``--draws`` repeats a case with other seeds);
- the ISA parameters are bound identically on ImuSensor and SensorCorrection (README);
- attitude-function cases (the source's §7.1.2, "sensitivity to attitude functions": 200 Hz,
  ideal sensors, the same trajectory with other turn-rate equations): the ideal-sensor setting
  of ``ideal_rate_200hz`` and the Trajectory's ``attitude_law`` (trajectory_fmu/aldebaran.py):
  none (the reference), or a sine of :data:`LAW_RATE` rad/s and period :data:`LAW_PERIOD` s
  under a Hann window about one body axis — y or z, orthogonal to the thrust (body x, the
  velocity), or x, along it — early (:data:`LAW_EARLY`, stage 1) or, about y, late
  (:data:`LAW_LATE`, the last 60 s of the stage-3 burn, so that the law acts under thrust over
  its whole window as the early one does). Why 0.05 rad/s and 10 s: a few deg/s (2.9°/s), the
  size of the profile's own early turn rate (0.036–0.046 rad/s in the free fall: the source
  chose "similar functions"); 6 whole periods in 60 s bring the body back onto the profile
  (α = 0 after the window) and the largest angle, 2A P/2π = 0.16 rad, keeps it near the
  velocity; 2.5e-4 rad per 5 ms step keeps the algorithm's coning and sculling terms in their
  small-angle regime, so what differs between the cases is ω × f, not a saturation;
- replay case (DESIGN §4: the source's 10 Hz flight data of an i ≈ 79° orbit, replayed with
  cubic splines): :func:`write_orbit` propagates an orbit of its own (i = 79°, e = 0.01,
  perigee altitude 600 km, zonal gravity J2..J4 of :func:`insfmu.physics.earth.gravity_i`, DOP853)
  and writes it as the "recorded" CSV :data:`ORBIT_CSV` (10 Hz, 600 s); the case replays
  it with ideal sensors and free navigation (J4 in the algorithm, the truth's model), the
  Strapdown starting on the replay's state at t = 0 (:func:`nav_fmu.handover.release_state`)
  and stops at 600 s, the end of the data. ``replay_file`` is written relative to the
  case's ``.ssd`` (``../data/orbit_i79.csv``): the SSP loader resolves ``*_file``
  parameters against the scenario file (:mod:`insfmu.cosim.ssp`).
"""
from __future__ import annotations

import dataclasses
import json
import shutil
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
FIRST_FIX = 35.0  # end of the default GNSS outage "0 35": the first fix epoch [s]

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


#: the attitude-function family's sine law: amplitude [rad/s], period [s], windows [s]
LAW_RATE, LAW_PERIOD = 0.05, 10.0
LAW_EARLY, LAW_LATE = (0.0, 60.0), (285.0, 345.0)
LAW_AXES = {1: "x (along the thrust)", 2: "y (orthogonal to the thrust)", 3: "z (orthogonal to the thrust)"}


def _isa(**values) -> dict:
    return {name: dict(values) for name in ISA}


def _case(family: str, value, overrides: dict, claim: str, rate_hz: int | None = None, **extra) -> dict:
    return {"family": family, "value": value, "overrides": overrides, "claim": claim,
            "rate_hz": rate_hz, **extra}


def replay_case() -> dict:
    """The replay of :data:`ORBIT_CSV`: ideal sensors, free navigation with J4, the
    Strapdown's initial state the replay's at t = 0, stop at the end of the data."""
    from nav_fmu.handover import release_state
    trajectory = {"motion": "replay", "replay_file": ORBIT_REPLAY_FILE}
    start = release_state({**trajectory, "replay_file": str(ORBIT_CSV)}, 0.0)
    return _case("replay", "orbit_i79",
                 {"Trajectory": trajectory, **_isa(preset="ideal"),
                  "Strapdown": {"hybridisation": "free", "gravity_order": 4, **start}},
                 f"replay of a recorded orbit (i = 79°, e = 0.01, perigee 600 km; {ORBIT_CSV.relative_to(ROOT).as_posix()}, "
                 f"{ORBIT_RATE_HZ} Hz, cubic splines): ideal sensors, free navigation, J4 in the algorithm, "
                 f"0–{ORBIT_DURATION:g} s", stop_time=ORBIT_DURATION, spline_error_bounds=spline_error_bounds())


def cases() -> dict[str, dict]:
    """{case name: description}; the order is the report's."""
    found: dict[str, dict] = {}
    for f in (50, 100, 200, 400):
        found[f"ideal_rate_{f}hz"] = _case(
            "ideal_rate", f, {**_isa(preset="ideal", sample_rate_hz=float(f)),
                              "Strapdown": {"hybridisation": "free", "gravity_order": 4}},
            f"ideal sensors, free navigation, J4 in the algorithm, every step 1/{f} s", rate_hz=f)
    for dv in (0.0, 0.5, 1.0, 1.5, 2.0):
        found[f"velocity_error_{dv:g}"] = _case(
            "initial_velocity_error", dv, {"Strapdown": {"initial_v_error_i[1]": dv}},
            f"initial velocity error {dv:g} m/s along ECI x")
    for da in (0.0, 0.005, 0.01, 0.05, 0.1):
        found[f"attitude_error_{da:g}"] = _case(
            "initial_attitude_error", da,
            {"Strapdown": {f"initial_attitude_error_b[{k}]": da for k in (1, 2, 3)}},
            f"initial attitude error {da:g} rad about each body axis")
    for sensor, label in (("gyro", "gyro"), ("accel", "accelerometer")):
        for name, ppm in (("1pct", 10000.0), ("10ppm", 10.0)):
            found[f"calibration_{sensor}_sf_{name}"] = _case(
                "calibration", {"sensor": sensor, "ppm": ppm},
                _isa(**{f"{sensor}_scale_factor_ppm_uncertainty": ppm}),
                f"{label} scale-factor calibration uncertainty {ppm:g} ppm")
    for dt in (0.0, 1.0, 5.0, 10.0):
        found[f"temperature_error_{dt:g}c"] = _case(
            "temperature_error", dt, _isa(temperature_max_error_c=dt),
            f"maximum temperature measurement error {dt:g} degC")
    for label, value in (("off", 0.0), ("quasar", 2.616), ("x10", 26.16)):
        found[f"random_walk_{label}"] = _case(
            "random_walk", value, _isa(gyro_random_max_deg_h=value),
            f"gyro dynamic random error (the source's random walk) {value:g} deg/h")
    for name, hyb, vu, tv in (("position_vu_none", "position", False, 137.0),
                              ("modified_vu_none", "modified", False, 137.0),
                              ("position_vu_always", "position", True, FIRST_FIX),
                              ("position_vu_137", "position", True, 137.0)):
        found[f"hybridisation_{name}"] = _case(
            "hybridisation", {"hybridisation": hyb, "velocity_update": vu, "t_velocity_update": tv},
            {"Strapdown": {"hybridisation": hyb, "velocity_update": vu, "t_velocity_update": tv}},
            f"{hyb} update, velocity update " + ("none" if not vu else f"from t = {tv:g} s"))
    found["gravity_j2_200hz"] = _case(
        "gravity_model", 2, {**_isa(preset="ideal", sample_rate_hz=200.0),
                             "Strapdown": {"hybridisation": "free", "gravity_order": 2}},
        "ideal sensors, free navigation, J2 in the algorithm (compare with ideal_rate_200hz, J4)", rate_hz=200)
    for interval in (1.0, 2.0, 3.0):
        found[f"gnss_interval_{interval:g}s"] = _case(
            "gnss_interval", interval, {"Gnss": {"fix_interval": interval}},
            f"GNSS fix every {interval:g} s ({1 / interval:.2g} Hz)")
    ideal_200 = {**_isa(preset="ideal", sample_rate_hz=200.0),
                 "Strapdown": {"hybridisation": "free", "gravity_order": 4}}
    setting = "ideal sensors, free navigation, J4 in the algorithm, 200 Hz"
    found["attitude_function_none"] = _case(
        "attitude_function", {"law": "none"}, {"Trajectory": {"attitude_law": "none"}, **ideal_200},
        f"{setting}; the profile's attitude alone (reference; as ideal_rate_200hz)", rate_hz=200)
    for label, axis, (start, end) in (("y_early", 2, LAW_EARLY), ("z_early", 3, LAW_EARLY),
                                      ("x_early", 1, LAW_EARLY), ("y_late", 2, LAW_LATE)):
        law = {"attitude_law": "sine", "attitude_law_axis": axis, "attitude_law_rate": LAW_RATE,
               "attitude_law_period": LAW_PERIOD, "attitude_law_start": start, "attitude_law_end": end}
        found[f"attitude_function_{label}"] = _case(
            "attitude_function", {"law": "sine", "axis": axis, "start": start, "end": end},
            {"Trajectory": law, **ideal_200},
            f"{setting}; plus a body rate {LAW_RATE:g} rad/s sin(2π t/{LAW_PERIOD:g} s) under a Hann window "
            f"about body {LAW_AXES[axis]} over {start:g}–{end:g} s", rate_hz=200)
    found["replay_orbit_i79"] = replay_case()
    return found


def scenario(name: str, case: dict, default: Scenario) -> Scenario:
    """``default`` with the case's parameters merged in, for a rate case every step but the
    Gnss's (its own 0.1 s) and the base step 1/f, and the case's own stop time if it has one."""
    overrides = {component: {p: str((HERE / name / v).resolve()) if ssp.is_file_parameter(p, v) else v
                             for p, v in values.items()}
                 for component, values in case["overrides"].items()}  # files: relative to the case's .ssd
    result = default.with_parameters(overrides)
    result = dataclasses.replace(result, name=f"validation_{name}", origin=None)
    if case.get("stop_time") is not None:
        result = dataclasses.replace(result, stop_time=Fraction(str(case["stop_time"])))
    if case["rate_hz"] is not None:
        step = Fraction(1, case["rate_hz"])
        result = dataclasses.replace(result, base_step=step, components=tuple(
            c if c.name == "Gnss" else dataclasses.replace(c, step=step) for c in result.components))
    return result


def main() -> None:
    written = write_orbit()
    print(f"wrote {written.relative_to(ROOT)} ({written.stat().st_size} bytes)")
    default = ssp.load(DEFAULT)
    table = cases()
    for old in HERE.iterdir():  # cases that no longer exist
        if old.is_dir() and (old / "SystemStructure.ssd").exists() and old.name not in table:
            shutil.rmtree(old)
    for name, case in table.items():
        written = ssp.save(scenario(name, case, default), HERE / name)
        print(f"wrote {written.relative_to(HERE.parent.parent)}")
    (HERE / "cases.json").write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {len(table)} cases to {HERE / 'cases.json'}")


if __name__ == "__main__":
    main()
