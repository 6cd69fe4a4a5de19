"""Test motions against their analytic truth, through the Trajectory block."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import j1

from insfmu.physics.attitude import quat_conjugate, quat_multiply, quat_to_rotvec, rotate
from insfmu.physics.earth import A_WGS84, E2_WGS84, MU_EARTH, OMEGA_EARTH, gravity_i
from trajectory_fmu.increments import gauss_lobatto
from trajectory_fmu.trajectory import TrajectoryBlock

NORMAL_GRAVITY = 1e-4        # m/s²: J2..J4 field vs WGS84 normal gravity (see test_earth)
ANALYTIC = 1e-12             # same quantity, two closed forms
ANGLE_INCREMENT = 1e-12      # rad: ∫ω dt by the block's quadrature vs the closed form
VELOCITY_INCREMENT = 1e-11   # m/s: ∫f dt by the block vs scipy.integrate.quad
FREE_FALL = 1e-9             # m/s²: orbit in point-mass gravity


def run(parameters, t_end, h, n_runs=1):
    """Outputs at 0, h, 2h, ..., t_end as arrays (steps, N, components)."""
    block = TrajectoryBlock(parameters, n_runs)
    out = block.outputs_at_start()
    rows = [{k: v.copy() for k, v in out.items()}]
    for k in range(int(round(t_end / h))):
        out = block.step(k * h, h)
        rows.append({k: v.copy() for k, v in out.items()})
    return {k: np.stack([row[k] for row in rows]) for k in rows[0]}


def same_attitude(q, p):
    """Largest rotation angle between q and p (sign-blind)."""
    return np.abs(quat_to_rotvec(quat_multiply(q, quat_conjugate(p)))).max()


@pytest.mark.parametrize("latitude, yaw", [(0.76, 0.0), (-0.3, 1.2), (1.5, 2.5)])
def test_stationary_accelerometer_reads_g_upward(latitude, yaw):
    out = run({"motion": "stationary", "site_latitude": latitude, "site_height": 0.0,
               "site_yaw": yaw}, 600.0, 60.0)
    f_b = out["f_b"][:, 0]
    up_b = np.array([0.0, 0.0, -1.0])               # body z is down when level
    normal = 9.7803253359 * (1 + 0.00193185265241 * np.sin(latitude) ** 2) / np.sqrt(
        1 - E2_WGS84 * np.sin(latitude) ** 2)
    assert np.all(np.abs(f_b @ up_b - normal) < NORMAL_GRAVITY)
    assert np.abs(f_b[:, :2]).max() < NORMAL_GRAVITY


def test_stationary_gyros_read_earth_rate():
    """Level, heading north: ω_ib_b = Ω (cos φ, 0, −sin φ) in NED axes."""
    lat = 0.76
    out = run({"motion": "stationary", "site_latitude": lat}, 100.0, 10.0)
    expected = OMEGA_EARTH * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    assert np.abs(out["omega_ib_b"][:, 0] - expected).max() < ANALYTIC
    assert np.abs(out["theta_b"][-1, 0] - 100.0 * expected).max() < ANGLE_INCREMENT
    speed = np.linalg.norm(out["v_i"][:, 0], axis=-1)
    rho = np.linalg.norm(out["r_i"][0, 0, :2])
    assert np.abs(speed - OMEGA_EARTH * rho).max() < 1e-9


def test_constant_rotation_matches_closed_form():
    omega = np.array([0.2, -0.1, 0.4])
    out = run({"motion": "rotation", "rotation_rate_x": omega[0], "rotation_rate_y": omega[1],
               "rotation_rate_z": omega[2]}, 10.0, 0.5)
    t = np.arange(21) * 0.5
    angle = np.linalg.norm(omega) * t
    axis = omega / np.linalg.norm(omega)
    q_bi = np.concatenate([np.cos(angle / 2)[:, None], -np.sin(angle / 2)[:, None] * axis], -1)
    assert same_attitude(out["q_bi"][:, 0], q_bi) < ANALYTIC
    assert np.abs(out["theta_b"][:, 0] - t[:, None] * omega).max() < ANGLE_INCREMENT
    # the turn over each step: about a fixed axis, ω h (zero at the start)
    assert np.all(out["phi_b"][0, 0] == 0.0)
    assert np.abs(out["phi_b"][1:, 0] - 0.5 * omega).max() < ANALYTIC


def coning_truth(t, beta, rate):
    """C_ib = exp(β [u×]), u = (0, cos Ω t, sin Ω t) (Savage 2000 §7.1.1.1), and its rates."""
    q_ib = np.stack([np.cos(beta / 2) + 0 * t, 0 * t, np.sin(beta / 2) * np.cos(rate * t),
                     np.sin(beta / 2) * np.sin(rate * t)], -1)
    omega = rate * np.stack([np.cos(beta) - 1 + 0 * t, -np.sin(beta) * np.sin(rate * t),
                             np.sin(beta) * np.cos(rate * t)], -1)
    theta = np.stack([rate * (np.cos(beta) - 1) * t, np.sin(beta) * (np.cos(rate * t) - 1),
                      np.sin(beta) * np.sin(rate * t)], -1)
    return quat_conjugate(q_ib), omega, theta


@pytest.mark.parametrize("h", [0.005, 0.25])
def test_coning_attitude_rates_and_angle_increments(h):
    beta, rate = 0.05, 2 * np.pi * 3
    out = run({"motion": "coning", "coning_half_angle": beta, "coning_angular_frequency": rate}, 2.0, h)
    t = np.arange(len(out["q_bi"])) * h
    q_bi, omega, theta = coning_truth(t, beta, rate)
    assert same_attitude(out["q_bi"][:, 0], q_bi) < ANALYTIC
    assert np.abs(out["omega_ib_b"][:, 0] - omega).max() < ANALYTIC * rate
    assert np.abs(out["theta_b"][:, 0] - theta).max() < ANGLE_INCREMENT
    # the turn over each step, φ of q_bi(t) = q(−φ) ⊗ q_bi(t − h), from the closed-form attitudes:
    # under coning it is not the step's ∫ω dt (their difference, the coning term, is what the
    # strapdown's rotation-vector algorithm computes)
    phi = -quat_to_rotvec(quat_multiply(q_bi[1:], quat_conjugate(q_bi[:-1])))
    assert np.abs(out["phi_b"][1:, 0] - phi).max() < ANALYTIC
    assert np.abs(phi - np.diff(theta, axis=0)).max() > 1e3 * ANALYTIC


def test_coning_angular_acceleration_is_derivative_of_rate():
    beta, rate, dt = 0.05, 2 * np.pi * 3, 1e-5
    block = TrajectoryBlock({"motion": "coning", "coning_half_angle": beta,
                             "coning_angular_frequency": rate})
    t = np.array([[0.1, 0.37, 0.8]])
    k = block.motion.evaluate(t)
    derivative = (block.motion.evaluate(t + dt).omega_ib_b - block.motion.evaluate(t - dt).omega_ib_b) / (2 * dt)
    assert np.abs(derivative - k.domega_ib_b).max() < 1e-6


SCULLING = {"motion": "sculling", "sculling_angle_amplitude": 0.02,
            "sculling_displacement_amplitude": 0.01, "sculling_angular_frequency": 2 * np.pi * 4}


def sculling_specific_force(t, r0_i, gravity=True):
    """C_bi (a_i − g(r_i)): C_bi the turn by θ = θ0 sin Ω t about x, r_i = r0 + d0 sin Ω t y."""
    theta0, d0, rate = (SCULLING[k] for k in ("sculling_angle_amplitude", "sculling_displacement_amplitude",
                                              "sculling_angular_frequency"))
    th = theta0 * np.sin(rate * t)
    y = np.array([0.0, 1.0, 0.0])
    g_i = gravity_i(r0_i + d0 * np.sin(rate * t) * y, 4) if gravity else 0.0
    a_i = -d0 * rate**2 * np.sin(rate * t) * y - g_i
    c_bi = np.array([[1, 0, 0], [0, np.cos(th), np.sin(th)], [0, -np.sin(th), np.cos(th)]])
    return c_bi @ a_i


def test_sculling_velocity_increment_against_adaptive_quadrature():
    out = run(SCULLING, 1.0, 0.01)
    r0_i = TrajectoryBlock(SCULLING).motion.r0_i[0]
    expected = [quad(lambda t: sculling_specific_force(t, r0_i)[axis], 0.0, 1.0, epsabs=1e-13, limit=200)[0]
                for axis in range(3)]
    assert np.abs(out["nu_b"][-1, 0] - expected).max() < VELOCITY_INCREMENT


def test_sculling_rectification_is_bessel():
    """Over whole periods ∫ −sin θ · a_y dt = d0 Ω² J1(θ0) T along body z, zero along y."""
    out = run(SCULLING, 1.0, 0.05)                  # 4 periods
    r0_i = TrajectoryBlock(SCULLING).motion.r0_i[0]
    gravity_part = [quad(lambda t: (sculling_specific_force(t, r0_i) - sculling_specific_force(t, r0_i, False))[axis],
                         0.0, 1.0, epsabs=1e-13, limit=200)[0] for axis in range(3)]
    rectified = out["nu_b"][-1, 0] - gravity_part
    d0, rate = SCULLING["sculling_displacement_amplitude"], SCULLING["sculling_angular_frequency"]
    assert abs(rectified[2] - d0 * rate**2 * j1(SCULLING["sculling_angle_amplitude"])) < VELOCITY_INCREMENT
    assert abs(rectified[1]) < VELOCITY_INCREMENT


def test_circular_orbit_is_free_fall_at_mean_motion():
    altitude = 500e3
    out = run({"motion": "circular_orbit", "orbit_altitude": altitude, "gravity_order": 0,
               "orbit_inclination": 1.2, "orbit_raan": 0.4}, 600.0, 20.0)
    n = np.sqrt(MU_EARTH / (A_WGS84 + altitude) ** 3)
    assert np.abs(out["f_b"]).max() < FREE_FALL
    assert np.abs(out["nu_b"]).max() < FREE_FALL * 600
    assert np.abs(out["omega_ib_b"][:, 0] - [0, 0, n]).max() < ANALYTIC
    assert np.abs(np.linalg.norm(out["r_i"][:, 0], axis=-1) - (A_WGS84 + altitude)).max() < 1e-6
    x_body_i = rotate(quat_conjugate(out["q_bi"][:, 0]), np.array([1.0, 0.0, 0.0]))
    v_hat = out["v_i"][:, 0] / np.linalg.norm(out["v_i"][:, 0], axis=-1, keepdims=True)
    assert np.abs(x_body_i - v_hat).max() < 1e-12


def test_runs_share_the_code_with_per_run_parameters():
    beta = np.array([0.01, 0.05, 0.1])
    out = run({"motion": "coning", "coning_half_angle": beta}, 1.0, 0.1, n_runs=3)
    for k, b in enumerate(beta):
        single = run({"motion": "coning", "coning_half_angle": b}, 1.0, 0.1)
        for name in ("q_bi", "omega_ib_b", "theta_b", "nu_b"):
            assert np.abs(out[name][:, k] - single[name][:, 0]).max() < 1e-13


def test_unknown_motion_and_parameter_are_refused():
    with pytest.raises(ValueError, match="valid motions are aldebaran, stationary"):
        TrajectoryBlock({"motion": "loop"})
    with pytest.raises(ValueError, match="unknown trajectory parameter.*coning_rate"):
        TrajectoryBlock({"motion": "coning", "coning_rate": 1.0})
    with pytest.raises(ValueError, match="gravity_order=1"):
        TrajectoryBlock({"gravity_order": 1})


def test_steps_must_follow_each_other():
    block = TrajectoryBlock({"motion": "rotation"})
    block.outputs_at_start()
    block.step(0.0, 0.1)
    with pytest.raises(ValueError, match="steps must follow each other"):
        block.step(0.5, 0.1)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 8])
def test_gauss_lobatto_rule_is_exact_to_degree_2n_minus_3(n):
    """∫_0^1 x^k dx = 1/(k+1) for k ≤ 2n − 3 and not for 2n − 2; n = 5 against the closed
    form on [−1, 1] (A&S 25.4.32): nodes 0, ±√(3/7), ±1, weights 32/45, 49/90, 1/10."""
    nodes, weights = gauss_lobatto(n)
    for k in range(2 * n - 1):
        error = abs(weights @ nodes**k - 1 / (k + 1))
        assert (error < 1e-15) if k <= 2 * n - 3 else (error > 1e-10), k
    if n == 5:
        assert np.allclose(2 * nodes - 1, [-1, -np.sqrt(3 / 7), 0, np.sqrt(3 / 7), 1], atol=1e-15)
        assert np.allclose(2 * weights, [1 / 10, 49 / 90, 32 / 45, 49 / 90, 1 / 10], atol=1e-15)
