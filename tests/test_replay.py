"""Replay: splines of an analytic Kepler orbit within their error bound; bad files refused."""
import numpy as np
import pytest

from insfmu.physics.attitude import quat_conjugate, quat_from_rotvec, quat_multiply, quat_to_rotvec, rotate
from insfmu.physics.earth import MU_EARTH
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
    replay = Replay(write_csv(tmp_path / "attitude.csv", t, r, v, q_bi), 1)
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
     r"header: missing column\(s\) vz; required: time, x, y, z, vx, vy, vz"),
    (["time,x,y,z,vx,vy,vz,speed"] + [g + ",1" for g in GOOD[1:]],
     r"header: unknown column 'speed'; valid columns are time, x, y, z, vx, vy, vz, q0"),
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
    spline's truncation (≈ 1e-11 m, 1e-14 m/s, 4e-13 m/s²) is far below, what is left is the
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
