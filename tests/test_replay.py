"""Replay: splines of an analytic Kepler orbit within their error bound; bad files refused."""
import numpy as np
import pytest

from insfmu.physics.attitude import quat_conjugate, quat_from_rotvec, quat_multiply, quat_to_dcm, quat_to_rotvec, rotate
from scipy.spatial.transform import Rotation

from insfmu.physics.earth import A_WGS84, E2_WGS84, MU_EARTH, OMEGA_EARTH, gravity_i
from trajectory_fmu.motions import specific_force_b
from trajectory_fmu.replay import Replay, ReplayFileError
from trajectory_fmu.trajectory import TrajectoryBlock

HEADER = "time,x,y,z,vx,vy,vz"
# The samples carry a few ulps of error from the analytic truth; a spline and its
# derivative pass it on amplified by about 1 and 1/h: ROUNDOFF_GAIN · ε · max|v| (/ h).
ROUNDOFF_GAIN = 50.0
END_INTERVALS = 3       # the Hall-Meyer bound is for the complete spline: test away from the ends


def kepler(t, a=7.2e6, e=0.05, inc=np.deg2rad(79.0), raan=0.3, argp=1.1):
    """Two-body orbit (perigee at t = 0): r, v, a in ECI from the eccentric anomaly."""
    n = np.sqrt(MU_EARTH / a**3)
    mean = n * t
    ecc = mean.copy()
    for _ in range(30):
        ecc = ecc - (ecc - e * np.sin(ecc) - mean) / (1 - e * np.cos(ecc))
    b = np.sqrt(1 - e**2)
    zero = np.zeros_like(ecc)
    r_pf = np.stack([a * (np.cos(ecc) - e), a * b * np.sin(ecc), zero], -1)
    v_pf = (n * a / (1 - e * np.cos(ecc)))[:, None] * np.stack([-np.sin(ecc), b * np.cos(ecc), zero], -1)

    def r3(x):
        return np.array([[np.cos(x), -np.sin(x), 0], [np.sin(x), np.cos(x), 0], [0, 0, 1]])

    def r1(x):
        return np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])

    q = r3(raan) @ r1(inc) @ r3(argp)
    r, v = r_pf @ q.T, v_pf @ q.T
    return r, v, -MU_EARTH * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3


def write_csv(path, t, r, v, q=None):
    columns = [t[:, None], r, v] + ([] if q is None else [q])
    header = HEADER + ("" if q is None else ",q0,q1,q2,q3")
    np.savetxt(path, np.hstack(columns), fmt="%.17g", delimiter=",", header=header, comments="")
    return path


def fourth_derivative_of_velocity(t_end):
    """max |v⁽⁴⁾| = max |d³a/dt³|, estimated by third differences of the analytic a at 5 s."""
    t = np.arange(0.0, t_end, 5.0)
    return np.abs(np.diff(kepler(t)[2], 3, axis=0) / 5.0**3).max()


@pytest.mark.parametrize("h", [0.1, 30.0])
def test_kepler_replay_within_spline_error_bound(tmp_path, h):
    """|v − s_v| ≤ 5/384 h⁴ M4, |a − s_v'| ≤ 1/24 h³ M4 (+ round-off), M4 = max|v⁽⁴⁾|."""
    t = np.arange(0.0, 6000.0 + h / 2, h)
    r, v, _ = kepler(t)
    replay = Replay(write_csv(tmp_path / "orbit.csv", t, r, v), 1)
    probe = np.sort(np.random.default_rng(3).uniform(t[END_INTERVALS], t[-1 - END_INTERVALS], 2000))
    k = replay.evaluate(probe[None])
    r_true, v_true, a_true = kepler(probe)
    m4, eps, speed = fourth_derivative_of_velocity(6000.0), np.finfo(float).eps, np.abs(v).max()
    velocity_bound = 5 / 384 * h**4 * m4 + ROUNDOFF_GAIN * eps * speed
    acceleration_bound = h**3 / 24 * m4 + ROUNDOFF_GAIN * eps * speed / h
    velocity_error = np.abs(k.v_i[0] - v_true).max()
    acceleration_error = np.abs(k.a_i[0] - a_true).max()
    assert velocity_error < velocity_bound
    assert acceleration_error < acceleration_bound
    if h > 1:    # truncation dominates: the bound is attained within a factor 10
        assert velocity_error > 0.1 * velocity_bound and acceleration_error > 0.1 * acceleration_bound
    m4_position = m4 * np.abs(r).max() / speed      # |r⁽⁴⁾| ≈ |v⁽⁴⁾| / n on a near-circular orbit
    assert np.abs(k.r_i[0] - r_true).max() < 5 / 384 * h**4 * m4_position + ROUNDOFF_GAIN * eps * np.abs(r).max()


def test_attitude_from_velocity_when_none_given(tmp_path):
    t = np.arange(0.0, 200.0, 0.1)
    r, v, _ = kepler(t)
    replay = Replay(write_csv(tmp_path / "orbit.csv", t, r, v), 1)
    k = replay.evaluate(np.array([[50.05, 120.33]]))
    v_hat = k.v_i / np.linalg.norm(k.v_i, axis=-1, keepdims=True)
    assert np.abs(rotate(k.q_bi, v_hat) - [1, 0, 0]).max() < 1e-12
    h_hat = np.cross(k.r_i, k.v_i)
    h_hat /= np.linalg.norm(h_hat, axis=-1, keepdims=True)
    assert np.abs(rotate(k.q_bi, h_hat) - [0, 0, 1]).max() < 1e-12
    n = np.sqrt(MU_EARTH / 7.2e6**3)
    assert np.abs(k.omega_ib_b[..., 2] / n - 1).max() < 0.2     # e = 0.05: ν̇ = n (1 ± 2e)


def test_given_attitude_is_interpolated_with_its_rates(tmp_path):
    """A constant body rate ω: q_bi(t) = q{−ω t}; the rotation spline returns ω and dω = 0."""
    omega = np.array([0.05, -0.02, 0.1])
    t = np.arange(0.0, 20.0, 0.1)
    r, v, _ = kepler(t)
    q_bi = quat_from_rotvec(-t[:, None] * omega)
    replay = Replay(write_csv(tmp_path / "attitude.csv", t, r, v, q_bi), 1, attitude_check=False)
    probe = np.array([[3.33, 10.07, 15.5]])
    k = replay.evaluate(probe)
    expected = quat_from_rotvec(-probe[0, :, None] * omega)
    assert np.abs(quat_to_rotvec(quat_multiply(k.q_bi[0], quat_conjugate(expected)))).max() < 1e-10
    assert np.abs(k.omega_ib_b[0] - omega).max() < 1e-10
    assert np.abs(k.domega_ib_b[0]).max() < 1e-9


def test_block_runs_a_replay_and_refuses_times_outside_it(tmp_path):
    t = np.arange(0.0, 10.0, 0.1)
    r, v, _ = kepler(t)
    path = write_csv(tmp_path / "orbit.csv", t, r, v)
    block = TrajectoryBlock({"motion": "replay", "replay_file": str(path)}, n_runs=2)
    block.outputs_at_start()
    for k in range(9):
        out = block.step(float(k), 1.0)
    assert np.allclose(out["r_i"], kepler(np.array([9.0]))[0], atol=1e-6)
    with pytest.raises(ValueError, match=r"orbit.csv: time 9.9\d* is outside the replay data \[0.0, 9.9"):
        block.step(9.0, 1.0)


GOOD = [HEADER, "0,7e6,0,0,0,7500,0", "1,7e6,7500,0,0,7500,0", "2,7e6,15000,0,0,7500,0",
        "3,7e6,22500,0,0,7500,0"]


@pytest.mark.parametrize("lines, message", [
    (GOOD[:1] + [GOOD[1], GOOD[3], GOOD[2], GOOD[4]],
     r"line 4, column 'time': 1.0 follows 2.0 \(line 3\); times must be strictly increasing"),
    (GOOD[:3] + ["1,7e6,7500,0,0,7500,0"] + GOOD[3:],
     r"line 4, column 'time': 1.0 follows 1.0 .*strictly increasing \(no repeats\)"),
    (GOOD[:2] + ["1,7e6,nan,0,0,7500,0"] + GOOD[3:], r"line 3, column 'y': 'nan'; values must be finite"),
    (GOOD[:2] + ["1,7e6,abc,0,0,7500,0"] + GOOD[3:], r"line 3, column 'y': 'abc' is not a number"),
    (["time,x,y,z,vx,vy"] + [g.rsplit(",", 1)[0] for g in GOOD[1:]],
     r"header: missing column\(s\) vz; required for replay_frame = eci: time, x, y, z, vx, vy, vz"),
    (["time,x,y,z,vx,vy,vz,speed"] + [g + ",1" for g in GOOD[1:]],
     r"header: unknown column 'speed'; valid columns for replay_frame = eci are time, x, y, z, vx, vy, vz, q0"),
    (GOOD[:4], r"3 data row\(s\); a cubic spline needs at least 4"),
    (GOOD[:2] + ["1,7e6,7500,0,0,7500"] + GOOD[3:], r"line 3: 6 values, the header has 7"),
    ([HEADER + ",q0,q1"] + [g + ",1,0" for g in GOOD[1:]], r"attitude needs all of q0, q1, q2, q3"),
    ([HEADER + ",q0,q1,q2,q3"] + [g + ",1,0,0,0.1" for g in GOOD[1:]],
     r"line 2, columns q0..q3: norm 1.00498.*unit quaternion"),
    ([], r"empty; expected a header line time,x,y,z,vx,vy,vz"),
])
def test_bad_files_are_refused_with_a_clear_message(tmp_path, lines, message):
    path = tmp_path / "flight.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReplayFileError, match=message) as error:
        Replay(path, 1)
    assert str(path) in str(error.value)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ReplayFileError, match="cannot read the replay file"):
        Replay(tmp_path / "absent.csv", 1)


def test_replay_motion_needs_a_file():
    with pytest.raises(ValueError, match="needs the parameter replay_file"):
        TrajectoryBlock({"motion": "replay"})


def test_recorded_orbit_of_the_validation_set_between_its_samples():
    """scenarios/validation/data/orbit_i79.csv (10 Hz, rounded to 1e-7 m and 1e-10 m/s)
    replayed halfway between samples against a fresh propagation (tighter tolerances): the
    interpolation's truncation (≈ 1e-12 m, 1e-14 m/s, 4e-13 m/s²) is far below, what is left is the
    rounding and the two propagations' difference; the acceleration a = dv/dt is the zonal
    gravity at the position within ~1e-9 m/s² (the specific force the ISA sees in orbit)."""
    import importlib.util
    from pathlib import Path

    from insfmu.physics.earth import gravity_i
    folder = Path(__file__).resolve().parent.parent / "scenarios" / "validation"
    spec = importlib.util.spec_from_file_location("validation_generate", folder / "generate.py")
    generator = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generator)
    replay = Replay(generator.ORBIT_CSV, 1)
    probe = np.arange(END_INTERVALS, 6000 - END_INTERVALS) / 10 + 0.05
    k = replay.evaluate(probe[None])
    truth = generator.propagate_orbit(np.concatenate([[0.0], probe]), rtol=3e-14,
                                      atol=(1e-9,) * 3 + (1e-12,) * 3, max_step=np.inf)[1:]
    assert np.abs(k.r_i[0] - truth[:, :3]).max() < 1e-6
    assert np.abs(k.v_i[0] - truth[:, 3:]).max() < 1e-9
    assert np.abs(k.a_i[0] - gravity_i(truth[:, :3], 4)).max() < 1e-8
    bounds = generator.spline_error_bounds()
    assert bounds["position_m"] < 1e-9 and bounds["velocity_m_s"] < 1e-12 and bounds["acceleration_m_s2"] < 1e-11


# -- formats: one analytic motion written as geodetic, ECEF and ECI data ------------------
# A car driving east along the parallel 60° N at 30 m/s at a constant longitude rate, its
# height bobbing 5 cm at 1.5 Hz and its roll swaying 0.1 rad at 0.5 Hz, pitch 0, yaw 90°
# (east): a circle at constant speed on the ellipsoid with a known attitude, in closed form.
LAT0, LON0, HEIGHT0, SPEED0 = np.radians(60.0), np.radians(10.0), 100.0, 30.0
BOB, BOB_RATE = 0.05, 2 * np.pi * 1.5
SWAY, SWAY_RATE = 0.1, 2 * np.pi * 0.5
ANGLE0 = 0.3        # Earth rotation angle at t = 0 [rad]


def car_c_ei(theta):
    """C_ei = R_z(θ) as a passive turn: ECI components to ECEF components."""
    c, s, zero, one = np.cos(theta), np.sin(theta), np.zeros_like(theta), np.ones_like(theta)
    return np.stack([np.stack([c, s, zero], -1), np.stack([-s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)


def car(t):
    """ECEF r_e, v_e, a_e, geodetic (lat, lon, h), NED v_n, roll and ω_ib_b of the car at t, and C_bi."""
    n = A_WGS84 / np.sqrt(1 - E2_WGS84 * np.sin(LAT0) ** 2)
    lon_rate = SPEED0 / ((n + HEIGHT0) * np.cos(LAT0))
    lon = LON0 + lon_rate * t
    h = HEIGHT0 + BOB * np.sin(BOB_RATE * t)
    dh, ddh = BOB * BOB_RATE * np.cos(BOB_RATE * t), -BOB * BOB_RATE**2 * np.sin(BOB_RATE * t)
    rho, drho, ddrho = (n + h) * np.cos(LAT0), dh * np.cos(LAT0), ddh * np.cos(LAT0)
    c, s = np.cos(lon), np.sin(lon)
    r_e = np.stack([rho * c, rho * s, (n * (1 - E2_WGS84) + h) * np.sin(LAT0)], -1)
    v_e = np.stack([drho * c - rho * lon_rate * s, drho * s + rho * lon_rate * c, dh * np.sin(LAT0)], -1)
    a_e = np.stack([ddrho * c - 2 * drho * lon_rate * s - rho * lon_rate**2 * c,
                    ddrho * s + 2 * drho * lon_rate * c - rho * lon_rate**2 * s, ddh * np.sin(LAT0)], -1)
    v_n = np.stack([np.zeros_like(t), rho * lon_rate, -dh], -1)
    roll, droll = SWAY * np.sin(SWAY_RATE * t), SWAY * SWAY_RATE * np.cos(SWAY_RATE * t)
    # C_bn = R_x(roll) R_z(90°) (passive turns), C_ne (Groves eq. 2.150), C_ei = R_z(θ)
    one, zero = np.ones_like(t), np.zeros_like(t)
    cr, sr = np.cos(roll), np.sin(roll)
    c_bn = np.stack([np.stack([zero, one, zero], -1), np.stack([-cr, zero, sr], -1),
                     np.stack([sr, zero, cr], -1)], -2)
    sl, cl = np.sin(LAT0), np.cos(LAT0)
    c_ne = np.stack([np.stack([-sl * c, -sl * s, cl * one], -1), np.stack([-s, c, zero], -1),
                     np.stack([-cl * c, -cl * s, -sl * one], -1)], -2)
    theta = ANGLE0 + OMEGA_EARTH * t
    c_bi = c_bn @ c_ne @ car_c_ei(theta)
    # ω_ib_b = ω_nb_b + C_bn ω_in_n, ω_in_n = (Ω_E + dλ/dt)(cos φ, 0, −sin φ) at constant latitude
    omega_in_n = (OMEGA_EARTH + lon_rate) * np.array([cl, 0.0, -sl])
    omega_ib_b = np.stack([droll, zero, zero], -1) + c_bn @ omega_in_n
    return dict(r_e=r_e, v_e=v_e, a_e=a_e, lat=LAT0 * one, lon=lon, h=h, v_n=v_n, roll=roll,
                omega_ib_b=omega_ib_b, c_bi=c_bi, theta=theta)


def car_eci(t):
    """The car in ECI: r_i = C_ie r_e, v_i = C_ie (v_e + ω × r_e), a_i = C_ie (a_e + 2 ω × v_e + ω × (ω × r_e))."""
    k = car(t)
    c_ie = np.swapaxes(car_c_ei(k["theta"]), -1, -2)
    w = np.array([0.0, 0.0, OMEGA_EARTH])
    r_e, v_e, a_e = k["r_e"], k["v_e"], k["a_e"]
    r_i = np.einsum("njk,nk->nj", c_ie, r_e)
    v_i = np.einsum("njk,nk->nj", c_ie, v_e + np.cross(w, r_e))
    a_i = np.einsum("njk,nk->nj", c_ie, a_e + 2 * np.cross(w, v_e) + np.cross(w, np.cross(w, r_e)))
    return r_i, v_i, a_i, k


def write_car(path, t, frame):
    """The car's samples at ``t`` as a replay file of ``frame`` (geodetic angles in degrees)."""
    r_i, v_i, _, k = car_eci(t)
    if frame == "geodetic":
        header = "time,latitude,longitude,height,v_n,v_e,v_d,roll,pitch,yaw"
        columns = [t, np.degrees(k["lat"]), np.degrees(k["lon"]), k["h"], *k["v_n"].T, np.degrees(k["roll"]),
                   0 * t, 90 + 0 * t]
    else:
        c_bf = k["c_bi"] if frame == "eci" else k["c_bi"] @ np.swapaxes(car_c_ei(k["theta"]), -1, -2)
        q = Rotation.from_matrix(c_bf).as_quat(scalar_first=True)     # q_bf: C_bf as a passive turn
        r, v = (r_i, v_i) if frame == "eci" else (k["r_e"], k["v_e"])
        header = "time,x,y,z,vx,vy,vz,q0,q1,q2,q3"
        columns = [t, *r.T, *v.T, *q.T]
    np.savetxt(path, np.stack(columns, -1), fmt="%.17g", delimiter=",", header=header, comments="")
    return path


def car_block(path, frame):
    return TrajectoryBlock({"motion": "replay", "replay_file": str(path), "replay_frame": frame,
                            "replay_angle_unit": "deg" if frame == "geodetic" else "rad",
                            "earth_rotation_angle0": ANGLE0})


def run_block(block, t_end, h):
    """Outputs at the step ends h, 2h, … t_end, by name, (steps, …)."""
    block.outputs_at_start(0.0)
    rows = []
    for k in range(round(t_end / h)):
        rows.append({name: value[0].copy() for name, value in block.step(k * h, h).items()})
    return {name: np.array([row[name] for row in rows]) for name in rows[0]}, h * np.arange(1, len(rows) + 1)


#: the stated interpolation error on the car (README, "Replay"): (data rate [Hz], where) →
#: largest error of position [m], velocity [m/s], specific force [m/s²], attitude [rad] and
#: body rate [rad/s]; "inside": beyond the first and last three samples, "ends": within them
#: (the not-a-knot end conditions). Measured on 20,000 random times in 20 s of data:
#: 100 Hz inside 1.1e-8, 9.7e-8, 3.2e-5, 1.7e-9, 6.0e-7; ends 1.1e-8, 9.1e-7, 6.1e-4, 8.8e-8, 4.8e-5;
#: 10 Hz inside 3.5e-4, 1.0e-3, 3.5e-2, 3.0e-6, 8.9e-5; ends 5.6e-4, 5.0e-3, 0.39, 8.8e-5, 5.1e-3.
#: The 5 cm bob at 1.5 Hz (v⁽⁴⁾ = 3.7e3 m/s⁵) dominates; inside, the errors scale as the splines'
#: bounds 5/384 h⁴ max|v⁽⁴⁾| (4.8e-3 m/s at 10 Hz) and h³/24 max|v⁽⁴⁾| (0.15 m/s² at 10 Hz).
CAR_ERROR = {(100, "inside"): (2e-8, 2e-7, 5e-5, 3e-9, 1e-6), (100, "ends"): (2e-8, 2e-6, 1e-3, 2e-7, 1e-4),
             (10, "inside"): (5e-4, 2e-3, 5e-2, 5e-6, 2e-4), (10, "ends"): (1e-3, 1e-2, 0.5, 2e-4, 1e-2)}
CAR_SECONDS = 20.0


def car_errors(motion, probe):
    """Errors of the replay ``motion`` against the car at the times ``probe``: position, velocity,
    specific force (what ideal accelerometers measure), attitude angle and body rate (what ideal
    gyros measure), each the largest component."""
    kinematics = motion.evaluate(probe[None])
    kinematics = type(kinematics)(*(x[0] for x in kinematics))
    r_i, v_i, a_i, k = car_eci(probe)
    f_b = np.einsum("njk,nk->nj", k["c_bi"], a_i - gravity_i(r_i, 4))
    attitude = Rotation.from_matrix(quat_to_dcm(kinematics.q_bi) @ np.swapaxes(k["c_bi"], -1, -2)).magnitude()
    return (np.abs(kinematics.r_i - r_i).max(), np.abs(kinematics.v_i - v_i).max(),
            np.abs(specific_force_b(kinematics, 4) - f_b).max(), attitude.max(),
            np.abs(kinematics.omega_ib_b - k["omega_ib_b"]).max())


@pytest.mark.parametrize("rate, where", CAR_ERROR)
def test_geodetic_car_replays_within_the_stated_interpolation_error(tmp_path, rate, where):
    """Geodetic data in degrees with NED velocity and Euler angles: the replay's truth against
    the car in closed form, within the stated figures and not far below them."""
    t = np.arange(0, round(CAR_SECONDS * rate) + 1) / rate
    motion = car_block(write_car(tmp_path / "car.csv", t, "geodetic"), "geodetic").motion
    edge = 3 / rate
    probe = np.sort(np.random.default_rng(1).uniform(0, CAR_SECONDS, 20000))
    inside = (probe > edge) & (probe < CAR_SECONDS - edge)
    errors = car_errors(motion, probe[inside] if where == "inside" else probe[~inside])
    assert all(error < bound for error, bound in zip(errors, CAR_ERROR[rate, where])), errors
    assert all(error > bound / 20 for error, bound in zip(errors, CAR_ERROR[rate, where])), errors


def test_the_car_in_ecef_and_eci_gives_the_geodetic_truth_to_rounding(tmp_path):
    """One motion written in three frames: the Trajectory's outputs agree to the rounding of
    the conversions (a few ulps of |r| ≈ 6.4e6 m in position, passed to the derivatives by
    the splines at 1/h)."""
    t = np.arange(0, 501) / 100
    runs = {frame: run_block(car_block(write_car(tmp_path / f"{frame}.csv", t, frame), frame), 4.9, 0.007)
            for frame in ("geodetic", "ecef", "eci")}
    outputs = {frame: run[0] for frame, run in runs.items()}
    times = runs["eci"][1]
    r_i, v_i, _, k = car_eci(times)       # the block's outputs are the truth within the stated error
    bound = CAR_ERROR[100, "ends"]
    assert np.abs(outputs["geodetic"]["r_i"] - r_i).max() < bound[0]
    assert np.abs(outputs["geodetic"]["v_i"] - v_i).max() < bound[1]
    assert np.abs(outputs["geodetic"]["omega_ib_b"] - k["omega_ib_b"]).max() < bound[4]
    # ε |r| ≈ 1.4e-9 m, ε |v_i| ≈ 1e-13 m/s, through the velocity spline at 1/h and 1/h² (h = 0.01 s)
    scale = {"r_i": 1e-8, "v_i": 1e-12, "a_i": 1e-10, "f_b": 1e-10, "q_bi": 1e-14, "omega_ib_b": 1e-12,
             "domega_ib_b": 1e-9, "theta_b": 1e-13, "nu_b": 1e-12, "dv_i": 1e-12}
    for frame in ("ecef", "eci"):
        for name, bound in scale.items():
            assert np.abs(outputs[frame][name] - outputs["geodetic"][name]).max() <= bound, (frame, name)


def test_an_inverted_quaternion_is_refused_with_its_line(tmp_path):
    """ECI data of an orbit whose attitude is the velocity frame, written as q_ib instead of
    q_bi: body x leaves the velocity (by 113°-117° here), refused; switched off, accepted.
    (At t = 0 of this orbit the inverse would pass: 5°-15°, see the module docstring.)"""
    t = np.arange(1500.0, 1600.0, 1.0)
    r, v, _ = kepler(t)
    q_bi = Replay(write_csv(tmp_path / "orbit.csv", t, r, v), 1).evaluate(t[None]).q_bi[0]
    Replay(write_csv(tmp_path / "right.csv", t, r, v, q_bi), 1)
    path = write_csv(tmp_path / "inverted.csv", t, r, v, quat_conjugate(q_bi))
    with pytest.raises(ReplayFileError, match=r"inverted.csv, line 2, columns q0..q3: body x is \d+\.\d° from the "
                                              r"velocity, and more than 60° on 100 of the 100 samples.*other convention"
                                              r".*replay_attitude_check = false"):
        Replay(path, 1)
    Replay(path, 1, attitude_check=False)


def write_lines(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def test_euler_angles_of_another_frame_are_refused_and_standing_still_passes(tmp_path):
    """The car's yaw written as 0 (north) while it drives east, as ENU-based data would have
    it: refused at the first moving line; the same file at rest has nothing to check."""
    t = np.arange(0, 101) / 10
    write_car(tmp_path / "car.csv", t, "geodetic")
    header, *rows = (tmp_path / "car.csv").read_text().splitlines()
    north = [",".join(row.split(",")[:-1] + ["0"]) for row in rows]
    with pytest.raises(ReplayFileError, match=r"north.csv, line 2, columns roll, pitch, yaw: body x is 90.\d° "
                                              r"from the velocity.*101 of the 101"):
        Replay(write_lines(tmp_path / "north.csv", [header] + north), 1, frame="geodetic", angle_unit="deg")
    still = [",".join(row.split(",")[:2] + [repr(float(np.degrees(LON0))), "100", "0", "0", "0"] + row.split(",")[7:-1]
                      + ["0"]) for row in rows]
    Replay(write_lines(tmp_path / "still.csv", [header] + still), 1, frame="geodetic", angle_unit="deg")


def test_positions_that_are_not_the_integral_of_the_velocities_are_refused(tmp_path):
    """NED velocity written as east, north, down (columns swapped): the car's positions part
    from the integral of its velocities by 30 m/s × √2 t, 4.24 m after the first 0.1 s, beyond
    1 m + 1 % of the 3 m travelled."""
    t = np.arange(0, 101) / 10
    write_car(tmp_path / "car.csv", t, "geodetic")
    header, *rows = (tmp_path / "car.csv").read_text().splitlines()
    swapped = header.replace("v_n,v_e", "v_e,v_n")
    with pytest.raises(ReplayFileError, match=r"swapped.csv, line 3, columns latitude, longitude, height: the "
                                              r"position is 4.2426\d m from the integral of the velocities v_n, v_e, "
                                              r"v_d from line 2 \(more than 1 m \+ 1% of the 3.000\d* m travelled\).*not of one motion"):
        Replay(write_lines(tmp_path / "swapped.csv", [swapped] + rows), 1, frame="geodetic", angle_unit="deg")


@pytest.mark.parametrize("frame, unit, lines, message", [
    ("geodetic", "rad", ["time,latitude,longitude,height,v_n,v_e,v_d"] + [f"{k},45.5,7.1,300,0,0,0" for k in range(4)],
     r"line 2, column 'latitude': 45.5 rad; a latitude lies within ±1.5708 rad; degrees\? set replay_angle_unit = deg"),
    ("geodetic", "deg", ["time,latitude,longitude,height,v_n,v_e,v_d"] + [f"{k},95,7.1,300,0,0,0" for k in range(4)],
     r"line 2, column 'latitude': 95.0 deg; a latitude lies within ±90 deg"),
    ("ecef", "rad", ["time,latitude,longitude,height,v_n,v_e,v_d"] + [f"{k},0.5,0.1,300,0,0,0" for k in range(4)],
     r"unknown column 'latitude' \(a column of replay_frame = geodetic\); valid columns for replay_frame = ecef"),
    ("geodetic", "deg", ["time,latitude,longitude,height,v_n,v_e,v_d,roll,pitch"]
     + [f"{k},45,7,300,0,0,0,0,0" for k in range(4)], r"attitude needs all of roll, pitch, yaw"),
])
def test_format_errors_name_the_frame_and_the_fix(tmp_path, frame, unit, lines, message):
    path = write_lines(tmp_path / "data.csv", lines)
    with pytest.raises(ReplayFileError, match=message):
        Replay(path, 1, frame=frame, angle_unit=unit)


def test_the_block_refuses_unknown_frames_and_units():
    with pytest.raises(ValueError, match=r"replay_frame='ned': valid values are eci, ecef, geodetic"):
        TrajectoryBlock({"motion": "replay", "replay_file": "x.csv", "replay_frame": "ned"})
    with pytest.raises(ValueError, match=r"replay_angle_unit='degrees': valid values are rad, deg"):
        TrajectoryBlock({"motion": "replay", "replay_file": "x.csv", "replay_angle_unit": "degrees"})


def test_irregular_rate_within_the_stated_error_of_its_longest_step(tmp_path):
    """Samples 0.08 to 0.12 s apart (10 Hz on average, drawn): inside, the errors stay below the
    10 Hz figures scaled to the longest step by (0.12/0.1)⁴ (velocity ∝ h⁴, the rest no faster)."""
    steps = np.random.default_rng(7).uniform(0.08, 0.12, round(CAR_SECONDS / 0.1))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t = t[t <= CAR_SECONDS]
    motion = car_block(write_car(tmp_path / "car.csv", t, "geodetic"), "geodetic").motion
    probe = np.sort(np.random.default_rng(1).uniform(t[3], t[-4], 20000))
    errors = car_errors(motion, probe)
    assert all(error < bound * 1.2**4 for error, bound in zip(errors, CAR_ERROR[10, "inside"])), errors
