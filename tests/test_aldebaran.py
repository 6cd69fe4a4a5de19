"""The Aldebaran profile against DESIGN §4's table, and the truth outputs' consistency."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from insfmu.physics.attitude import quat_conjugate, quat_multiply, quat_to_rotvec, rotate
from insfmu.physics.earth import MU_EARTH, gravity_i
from trajectory_fmu.aldebaran import AldebaranProfile, Polar, eccentric_anomaly, polar_to_eci
from trajectory_fmu.motions import specific_force_b
from trajectory_fmu.trajectory import TrajectoryBlock, default_parameters

R_PROFILE = 6378140.0
# Finite differences with h = 1e-3 s: h²/6 |jerk| plus round-off |r| ε / h.
VELOCITY_IS_DERIVATIVE = 1e-5       # m/s
ACCELERATION_IS_DERIVATIVE = 1e-5   # m/s²
RATE_IS_DERIVATIVE = 1e-6           # rad/s
ANGULAR_ACCELERATION_IS_DERIVATIVE = 1e-5  # rad/s²
UNIT_NORM = 1e-14
SPECIFIC_FORCE_RECOMPUTED = 1e-12   # m/s², relative to |a − g|
# The table's a = 6903147 m and r_a = 7178155 m follow from μ = 3.986e14 (see
# test_table_orbit_numbers_come_from_a_rounded_mu); with DESIGN's μ they are 7 m and 15 m lower.
TABLE_MU_ROUNDING = 20.0            # m
ALPHA_INCREMENT = 1e-9              # rad: ∫ω_z dt against the change of the velocity direction
STEP_INDEPENDENCE = 1e-7            # m/s, rad: integrals stepped at 5 ms and at 1 s
SMOOTH_PIECE = 1e-10                # m/s
# After an ignition with ṙ = ṙ0 + a τ^x + ..., x < 1, the times t0 + τ with τ below the time
# resolution ε = spacing(t0) are not representable; what they miss is ∫ a x τ^(x−1) dτ = a ε^x
# (6e-7 m/s at 5 s, 1e-10 m/s at 145 s).
def time_resolution_floor(coefficient, exponent, t0):
    return abs(coefficient) * np.spacing(t0) ** exponent


@pytest.fixture(scope="module")
def profile():
    return AldebaranProfile(default_parameters(), 1)


def state(profile, t):
    return profile.polar(np.array([float(t)]))


def digits(value, expected, last_digit):
    """``value`` rounds to ``expected`` at the decimal place ``last_digit``."""
    return abs(value - expected) <= 0.5 * last_digit * (1 + 1e-9)


@pytest.mark.parametrize("t, rdot, rdot_digit, r, r_digit", [
    (5.0, 98.028, 1e-3, 6390752.766, 1e-3),
    (55.0, 665.5277, 1e-4, 6404140.0, 1.0),
    (135.0, 2384.808, 1e-3, 6478140.0, 1.0),
    (145.0, 2286.708, 1e-3, 6501497.578, 1e-3),
    (345.0, 0.0, 1e-3, 6628140.0, 1.0),
])
def test_end_states_of_design_table(profile, t, rdot, rdot_digit, r, r_digit):
    p = state(profile, t)
    assert digits(p.dr[0], rdot, rdot_digit), p.dr[0]
    assert digits(p.r[0], r, r_digit), p.r[0]


@pytest.mark.parametrize("t, gamma, digit", [(5.0, 0.58789, 1e-5), (145.0, 0.568665, 1e-6)])
def test_flight_path_angles_of_design_table(profile, t, gamma, digit):
    assert digits(state(profile, t).flight_path_angle[0], gamma, digit)


@pytest.mark.parametrize("t, speed, digit", [(55.0, 1200.0, 1.0), (135.0, 4300.0, 1.0), (345.0, 7907.8, 0.1)])
def test_speeds_of_design_table(profile, t, speed, digit):
    assert digits(state(profile, t).speed[0], speed, digit)


def test_constant_flight_path_angle_in_stages_1_and_2(profile):
    gamma = profile.polar(np.linspace(5.01, 135, 500)[None]).flight_path_angle
    assert np.ptp(gamma) < 1e-12


def test_orbit_after_stage_3(profile):
    o = profile.orbit
    assert digits(o.e[0], 3.98e-2, 1e-4)
    assert abs(o.r_apogee[0] - R_PROFILE - 800e3) < 1e3
    assert digits(o.n[0], 1.1e-3, 1e-4)
    assert abs(o.r_apogee[0] - 7178155) < TABLE_MU_ROUNDING
    assert abs(o.a[0] - 6903147) < TABLE_MU_ROUNDING
    apogee = state(profile, o.t_apogee[0])
    assert abs(apogee.r[0] - o.r_apogee[0]) < 1e-6 and abs(apogee.dr[0]) < 1e-9


def test_table_orbit_numbers_come_from_a_rounded_mu():
    """Source table 9 with μ = 3.986e14: p = 6892191, e = 3.98e-2, r_a = 7178155, a = 6903147."""
    r_p, v_p, mu = 6628140.0, 7907.8, 3.986e14
    p = (r_p * v_p) ** 2 / mu
    e = p / r_p - 1
    r_a = p / (1 - e)
    assert abs(p - 6892191) < 2 and abs(r_a - 7178155) < 2 and abs((r_p + r_a) / 2 - 6903147) < 2


def test_circular_speed_after_circularisation(profile):
    p = profile.polar(np.array([[3355.0, 3390.0]]))
    assert np.all(np.abs(p.speed - 7451.85) < 1.0)
    assert np.all(np.abs(p.speed - np.sqrt(MU_EARTH / p.r)) < 1e-9)
    assert np.all(np.abs(p.dr) < 1e-9)


def test_fit_reproduces_source_coefficients():
    parameters = dict(default_parameters(), shock_stage1_dv=0.0, shock_stage2_dv=0.0)
    fitted = AldebaranProfile(parameters, 1).fitted
    for stage, a_digit, b_digit in [("stage1", 1e-4, 1e-9), ("stage2", 1e-9, 1e-7), ("stage3", 1e-4, 1e-3)]:
        a, b = fitted[stage]
        assert abs(a[0] - parameters[f"{stage}_a"]) <= a_digit, stage
        assert abs(b[0] - parameters[f"{stage}_b"]) <= b_digit, stage


def test_given_coefficients_are_used_without_fit(profile):
    parameters = dict(default_parameters(), stage1_fit=False, shock_stage1_dv=0.0)
    p = AldebaranProfile(parameters, 1).polar(np.array([55.0]))
    t, x, y, a, b = 50.0, 0.5, 5.0, parameters["stage1_a"], parameters["stage1_b"]
    start = state(profile, 5.0)
    assert abs(p.dr[0] - (start.dr[0] + a * t**x + b * t**y)) < 1e-9
    assert abs(p.r[0] - (start.r[0] + start.dr[0] * t + a * t ** (x + 1) / (x + 1)
                         + b * t ** (y + 1) / (y + 1))) < 1e-6


def test_stage3_horizontal_law_is_monotone(profile):
    p = profile.polar(np.linspace(145.0 + 1e-6, 345.0, 20001)[None])
    assert np.all(np.diff(p.r * p.dth) > 0)
    assert np.all(np.diff(p.speed) > 0)
    assert np.all(np.diff(p.flight_path_angle) < 0)
    assert np.all(p.d2r < 0)


def test_shocks_are_velocity_steps_along_velocity(profile):
    parameters = default_parameters()
    for t_s, name in [(55.0, "shock_stage1_dv"), (145.0, "shock_stage2_dv")]:
        before = profile.evaluate(np.array([t_s]))
        after = profile.evaluate(np.array([t_s + 1e-12]))
        step = after.v_i[0] - before.v_i[0]
        direction = before.v_i[0] / np.linalg.norm(before.v_i[0])
        assert np.linalg.norm(step - parameters[name] * direction) < 1e-7
        assert np.linalg.norm(after.r_i[0] - before.r_i[0]) < 1e-7


def test_velocity_and_acceleration_are_derivatives(profile):
    t = np.linspace(0.5, 3389.5, 2000)
    t = t[np.min(np.abs(t[:, None] - profile.knots[None]), axis=1) > 1.0][None]
    h = 1e-3
    k, plus, minus = profile.evaluate(t), profile.evaluate(t + h), profile.evaluate(t - h)
    assert np.abs((plus.r_i - minus.r_i) / (2 * h) - k.v_i).max() < VELOCITY_IS_DERIVATIVE
    assert np.abs((plus.v_i - minus.v_i) / (2 * h) - k.a_i).max() < ACCELERATION_IS_DERIVATIVE
    rate = -quat_to_rotvec(quat_multiply(plus.q_bi, quat_conjugate(minus.q_bi))) / (2 * h)
    assert np.abs(rate - k.omega_ib_b).max() < RATE_IS_DERIVATIVE
    assert np.abs((plus.omega_ib_b - minus.omega_ib_b) / (2 * h) - k.domega_ib_b).max() \
        < ANGULAR_ACCELERATION_IS_DERIVATIVE


def test_orbit_is_free_fall_in_point_mass_gravity(profile):
    k = profile.evaluate(np.linspace(346.0, 3198.0, 500)[None])
    assert np.abs(specific_force_b(k, 0)).max() < 1e-9


@pytest.fixture(scope="module")
def mission():
    """Block outputs every second over the whole mission (0-3390 s)."""
    block = TrajectoryBlock({}, n_runs=1)
    out = block.outputs_at_start()
    rows = [{name: value.copy() for name, value in out.items()}]
    for k in range(3390):
        out = block.step(float(k), 1.0)
        rows.append({name: value.copy() for name, value in out.items()})
    return {name: np.concatenate([row[name] for row in rows]) for name in rows[0]}


def test_quaternion_unit_norm_over_mission(mission):
    assert np.abs(np.linalg.norm(mission["q_bi"], axis=-1) - 1).max() < UNIT_NORM


def test_quaternion_sign_is_continuous(mission):
    assert np.all(np.sum(mission["q_bi"][1:] * mission["q_bi"][:-1], axis=-1) > 0)


def test_specific_force_recomputed_independently(mission):
    c_bi = Rotation.from_quat(mission["q_bi"], scalar_first=True).as_matrix()
    a_minus_g = mission["a_i"] - gravity_i(mission["r_i"], 4)
    f_b = np.einsum("njk,nk->nj", c_bi, a_minus_g)
    scale = np.linalg.norm(a_minus_g, axis=-1).max()
    assert np.abs(mission["f_b"] - f_b).max() < SPECIFIC_FORCE_RECOMPUTED * scale


def test_body_x_along_velocity_then_against_it_after_the_turn(mission):
    v_hat = mission["v_i"] / np.linalg.norm(mission["v_i"], axis=-1, keepdims=True)
    x_body_i = rotate(quat_conjugate(mission["q_bi"]), np.array([1.0, 0.0, 0.0]))
    along = np.sum(x_body_i * v_hat, axis=-1)
    assert np.all(np.abs(along[:3366] - 1) < 1e-12)
    assert abs(along[3390] + 1) < 1e-12


def test_spin_and_turn_rates(mission):
    parameters = default_parameters()
    orbital = np.sqrt(MU_EARTH / np.linalg.norm(mission["r_i"][-1]) ** 3)
    spin = mission["omega_ib_b"][:, 0]
    assert np.all(np.abs(spin[3345:3366] - parameters["spin_rate_peak"]) < 1e-12)
    assert np.all(np.abs(spin[3366:] - parameters["spin_rate_peak"]) < orbital)   # n sin ψ
    transverse = np.linalg.norm(mission["omega_ib_b"][3365:3391, 1:], axis=-1)
    assert abs(transverse.max() - parameters["turn_rate_peak"]) < 2 * orbital
    assert np.all(np.abs(mission["omega_ib_b"][3210:3330] - [0, 0, orbital]) < 1e-12)


def test_rate_integral_equals_velocity_direction_change(mission, profile):
    """Before the spin, body = velocity frame turning about ECI z: ∫ω_z dt = Δα, α = θ + π/2 − γ."""
    t = np.arange(0.0, 3330.0)
    p = profile.polar(t[None])
    alpha = p.th[0] + np.pi / 2 - p.flight_path_angle[0]
    assert np.abs(mission["theta_b"][:3330, 2] - (alpha - alpha[0])).max() < ALPHA_INCREMENT
    assert np.abs(mission["theta_b"][:3330, :2]).max() == 0


@pytest.mark.parametrize("t_start", [4.0, 54.0, 144.0, 3364.0])   # ignitions, shocks, turn
def test_integrals_do_not_depend_on_master_step(t_start):
    fine, coarse = TrajectoryBlock({}, 1), TrajectoryBlock({}, 1)
    fine.outputs_at_start(t_start)
    coarse.outputs_at_start(t_start)
    for k in range(400):
        fine.step(t_start + k * 0.005, 0.005)
    coarse.step(t_start, 2.0)
    for name in ("theta_b", "nu_b"):
        assert np.abs(fine.outputs[name] - coarse.outputs[name]).max() < STEP_INDEPENDENCE


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")   # round-off limit reached
@pytest.mark.parametrize("t0, t1, tolerance", [
    (100.0, 101.0, SMOOTH_PIECE), (3364.5, 3365.5, SMOOTH_PIECE), (3344.5, 3345.5, SMOOTH_PIECE),
    (145.0, 145.01, SMOOTH_PIECE + 4 * time_resolution_floor(-164.644, 0.9, 145.0)),
    (5.0, 5.01, SMOOTH_PIECE + 4 * time_resolution_floor(21.2509, 0.5, 5.0))])
def test_specific_force_integral_against_adaptive_quadrature(profile, t0, t1, tolerance):
    """∫f_b dt over [t0, t1] against scipy.integrate.quad, in u with τ = u^10 after ignitions."""
    block = TrajectoryBlock({}, 1)

    def integrand(u, axis):
        kinematics = profile.evaluate(np.array([t0 + u**10]))
        return specific_force_b(kinematics, 4)[0, axis] * 10 * u**9

    expected = [quad(integrand, 0, (t1 - t0) ** 0.1, args=(axis,), epsabs=1e-13, epsrel=1e-14,
                     limit=200)[0] for axis in range(3)]
    _, d_nu, _, _ = block.integrals.step(t0, t1)
    shocks = sum((rotate(profile.evaluate(s.t).q_bi, s.dv_i) for s in profile.shocks
                  if t0 <= s.t[0] < t1), np.zeros((1, 3)))
    assert np.abs(d_nu - shocks - expected).max() < tolerance


# Step tables (RunningIntegrals.steps, what the block serves): 5 ms steps whose values are
# ~0.15 m/s and ~0.03 rad; quad of a smooth integrand reaches ~1e-16 there.
STEP_TABLE = 1e-13                  # m/s, rad


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")   # round-off limit reached
@pytest.mark.parametrize("t0, k, rule", [
    (130.0, 999, "Lobatto, ending on the stage-2 cut-off"),
    (130.0, 1000, "Gauss-Legendre, starting on the cut-off: f_b jumps there"),
    (145.0, 2, "Gauss-Legendre, 10 ms after the stage-3 ignition"),
    (146.0, 20, "Lobatto, after that window"),
    (1000.0, 7, "Lobatto, on the orbit"),
    (3337.5, 3, "Lobatto, in the spin-up ramp")])
def test_step_table_increments_against_adaptive_quadrature(profile, t0, k, rule):
    """Δν_b, Δθ_b of step k of a table of 5 ms steps from t0 against scipy.integrate.quad.

    A Gauss-Lobatto step takes its start value from the previous step's end: on a knot
    where f_b jumps that is the wrong side (30 m/s² · h/20 = 7.5e-3 m/s), so steps that
    start on a knot must take Gauss-Legendre, whose nodes are inside."""
    h = 0.005
    d_theta, d_nu, _, _ = TrajectoryBlock({}, 1).integrals.steps(t0, h, k + 5)
    start = t0 + h * k

    def integrand(u, axis, name):  # over [start, start + h] as h ∫_0^1 du: the float end start + h
        kinematics = profile.evaluate(np.array([start + h * u]))  # would move it by up to an ulp of t
        return (specific_force_b(kinematics, 4) if name == "f_b" else kinematics.omega_ib_b)[0, axis]

    for increment, name in ((d_nu, "f_b"), (d_theta, "omega_ib_b")):
        expected = [h * quad(integrand, 0.0, 1.0, args=(axis, name), epsabs=1e-16, epsrel=1e-15)[0]
                    for axis in range(3)]
        assert np.abs(increment[0, k] - expected).max() < STEP_TABLE, rule


def test_step_tables_match_gauss_legendre_over_the_first_400_s():
    """Gauss-Lobatto on the regular steps (5 points, degree 7) against 16-point
    Gauss-Legendre on every step (degree 31), step by step, 0-400 s at 200 Hz: ignitions,
    shocks, cut-offs and the orbit's start."""
    lobatto = TrajectoryBlock({}, 1).integrals
    legendre = TrajectoryBlock({"quadrature_lobatto_nodes": 0, "quadrature_nodes": 16}, 1).integrals
    worst = np.zeros(2)
    for t0 in np.arange(0.0, 400.0, 10.0):
        ours, reference = lobatto.steps(t0, 0.005, 2000), legendre.steps(t0, 0.005, 2000)
        steps = np.arange(2000)
        regular = ~((np.abs(t0 + 0.005 * steps[:, None] - lobatto.motion.knots) < 1.0).any(axis=1))
        for j in range(2):
            worst[j] = max(worst[j], np.abs(ours[j][0, regular] - reference[j][0, regular]).max())
    assert worst[0] < 1e-15 and worst[1] < 2e-15     # rad, m/s: rounding


@pytest.mark.parametrize("nodes", [1, -2])
def test_bad_lobatto_nodes_are_refused(nodes):
    with pytest.raises(ValueError, match=f"quadrature_lobatto_nodes must be 0 .* or at least 2, got {nodes}"):
        TrajectoryBlock({"quadrature_lobatto_nodes": nodes}, 1)


def test_runs_are_independent():
    shocks = np.array([0.0, 0.5, 2.0])
    batch = AldebaranProfile(dict(default_parameters(), shock_stage1_dv=shocks), 3)
    t = np.linspace(50, 400, 7)
    k = batch.evaluate(np.broadcast_to(t, (3, 7)))
    for run, shock in enumerate(shocks):
        single = AldebaranProfile(dict(default_parameters(), shock_stage1_dv=shock), 1).evaluate(t[None])
        for got, expected in zip(k, single):
            assert np.abs(got[run] - expected[0]).max() <= 1e-9 * max(1.0, np.abs(expected).max())


def test_turn_rate_outside_feasible_range_is_refused():
    with pytest.raises(ValueError, match=r"turn_rate_peak must lie in .* = \[0.125664, 0.251327\]"):
        AldebaranProfile(dict(default_parameters(), turn_rate_peak=0.3), 1)


def test_phase_times_out_of_order_are_refused():
    with pytest.raises(ValueError, match="t_stage2_end < t_stage3_start"):
        AldebaranProfile(dict(default_parameters(), t_stage3_start=130.0), 1)


def test_integrals_across_an_ignition_reached_by_inexact_epochs():
    """2.5 ms steps reach the stage-1 ignition (5 s) one ulp late: the step must still get
    the graded quadrature of the τ^(-1/2) thrust law (it lost 0.098 m/s when the knot was
    matched exactly)."""
    from trajectory_fmu.trajectory import TrajectoryBlock

    def nu_b(h, stop=5.1):
        block = TrajectoryBlock({}, 1)
        block.outputs_at_start(0.0)
        for k in range(int(round(stop / h))):
            block.step(k * h, h)
        return block.outputs["nu_b"][0].copy()

    assert np.abs(nu_b(0.0025) - nu_b(0.1)).max() < 1e-6


# -- the optional attitude law (source §7.1.2, sensitivity to attitude functions) ---------
# Independent of trajectory_fmu.aldebaran.attitude_law_rate: the laws written again here,
# α by scipy.integrate.quad of the rate, the turn by scipy's Rotation.
LAW = {"attitude_law_rate": 0.05, "attitude_law_period": 10.0, "attitude_law_start": 0.0,
       "attitude_law_end": 60.0}
# α: quad to 1e-14 of a rate ≤ 0.05 rad/s; the closed form's round-off is a few ulp of α ≤ 2.5 rad
LAW_ANGLE = 1e-12                   # rad
# C_bi composed in double precision (a few ulp), compared element by element
LAW_ATTITUDE = 1e-13
LAW_RATE = 1e-14                    # rad/s: ω of ≤ 0.3 rad/s rotated, a few ulp
# θ_b: 8-point Gauss-Legendre on 10 ms pieces of a smooth integrand (exact to degree 15;
# the law's ends are knots) against quad at epsabs 1e-14; round-off of ~800 terms ≤ 1e-3 rad
# is ~1e-16. Across an ignition the profile's own ω_z ~ τ^(−1/2) (ω_z = a·y/|v|) is
# integrated with the graded nodes, as f_b is (time_resolution_floor below).
LAW_THETA = 1e-12                   # rad


def law_rate(law, t, rate=0.05, period=10.0, start=0.0, end=60.0):
    """ω_e of the law at the scalar t, from its definition (see aldebaran.py's docstring)."""
    tau, duration = t - start, end - start
    if not 0 < tau < duration:
        return 0.0
    if law == "sine":
        return rate * np.sin(2 * np.pi * tau / period) * np.sin(np.pi * tau / duration) ** 2
    smooth = lambda u: u - np.sin(2 * np.pi * u) / (2 * np.pi)   # noqa: E731
    return rate * min(smooth(min(tau / period, 1.0)), smooth(min((duration - tau) / period, 1.0)))


def law_angle(law, t, **kwargs):
    start, end = kwargs.get("start", 0.0), kwargs.get("end", 60.0)
    period = kwargs.get("period", 10.0)
    corners = [c for c in (start + period, end - period) if start < c < min(t, end)]
    return quad(lambda s: law_rate(law, s, **kwargs), start, min(max(t, start), end), points=corners or None,
                epsabs=1e-14, epsrel=1e-13, limit=400)[0]


def expected_pitch(t0, t1):
    """∫ of the profile's pitch rate (0 before the turn) plus the law's: the law's alone."""
    return law_angle("sine", t1) - law_angle("sine", t0)


def law_parameters(law, axis, **extra):
    return dict(default_parameters(), attitude_law=law, attitude_law_axis=axis, **LAW, **extra)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")   # α → 0 after whole periods
@pytest.mark.parametrize("law, axis", [("sine", 2), ("sine", 3), ("sine", 1), ("ramp", 2)])
def test_attitude_law_turns_the_profile_body_about_its_axis(profile, law, axis):
    """q_bi = q_axis(α) ⊗ q_profile with α = ∫ω_e, ω_ib_b = C_axis ω_profile + ω_e e_axis."""
    moved = AldebaranProfile(law_parameters(law, axis), 1)
    times = np.array([0.0, 3.7, 5.0, 12.25, 30.0, 47.5, 59.9, 60.0, 75.0, 400.0])
    k, k0 = moved.evaluate(times[None]), profile.evaluate(times[None])
    e = np.eye(3)[axis - 1]
    for j, t in enumerate(times):
        alpha = law_angle(law, t)
        c_axis = Rotation.from_rotvec(-alpha * e).as_matrix()   # passive turn by α about the axis
        c_expected = c_axis @ Rotation.from_quat(k0.q_bi[0, j], scalar_first=True).as_matrix()
        c_found = Rotation.from_quat(k.q_bi[0, j], scalar_first=True).as_matrix()
        assert np.abs(c_found - c_expected).max() < LAW_ATTITUDE, (t, alpha)
        omega = c_axis @ k0.omega_ib_b[0, j] + law_rate(law, t) * e
        assert np.abs(k.omega_ib_b[0, j] - omega).max() < LAW_RATE, t
    assert np.array_equal(k.r_i, k0.r_i) and np.array_equal(k.a_i, k0.a_i)
    # a whole number of sine periods brings the body back onto the profile; a ramp turns it for good
    after = law_angle(law, 400.0)
    assert abs(after - (0.0 if law == "sine" else 0.05 * 50.0)) < LAW_ANGLE


def test_attitude_law_rates_are_derivatives():
    moved = AldebaranProfile(law_parameters("sine", 2), 1)
    t = np.linspace(0.5, 59.5, 200)
    t = t[np.min(np.abs(t[:, None] - moved.knots[None]), axis=1) > 1.0][None]
    h = 1e-3
    k, plus, minus = moved.evaluate(t), moved.evaluate(t + h), moved.evaluate(t - h)
    rate = -quat_to_rotvec(quat_multiply(plus.q_bi, quat_conjugate(minus.q_bi))) / (2 * h)
    assert np.abs(rate - k.omega_ib_b).max() < RATE_IS_DERIVATIVE
    assert np.abs((plus.omega_ib_b - minus.omega_ib_b) / (2 * h) - k.domega_ib_b).max() \
        < ANGULAR_ACCELERATION_IS_DERIVATIVE


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")   # round-off limit reached
@pytest.mark.parametrize("t0, t1, graded", [(20.0, 21.0, False), (59.5, 60.5, False), (5.0, 5.01, True)])
def test_attitude_law_running_integrals_against_adaptive_quadrature(t0, t1, graded):
    """θ_b = ∫ω_ib_b dt and ν_b = ∫f_b dt over [t0, t1] with the pitch law on, against quad
    (in u with τ = u^10 after the stage-1 ignition, as above): the law starting at 0 keeps
    the graded nodes of the ignition at 5 s, and f_b turns with the body."""
    parameters = law_parameters("sine", 2)
    moved = AldebaranProfile(parameters, 1)
    block = TrajectoryBlock({k: parameters[k] for k in ("attitude_law", "attitude_law_axis", *LAW)}, 1)
    m = 10 if graded else 1

    def integrand(u, axis, name):
        kinematics = moved.evaluate(np.array([t0 + u**m]))
        value = kinematics.omega_ib_b if name == "theta" else specific_force_b(kinematics, 4)
        return value[0, axis] * m * u ** (m - 1)

    floor = 4 * time_resolution_floor(21.2509, 0.5, 5.0) if graded else 0.0
    d_theta, d_nu, _, _ = block.integrals.step(t0, t1)
    # ω_z = a·y/|v| carries the thrust's τ^(−1/2) divided by |v| (≈ 150 m/s at 5 s): floor/100
    for name, found, tolerance in (("theta", d_theta, LAW_THETA + floor / 100),
                                   ("nu", d_nu, SMOOTH_PIECE + floor)):
        expected = [quad(integrand, 0, (t1 - t0) ** (1 / m), args=(axis, name), epsabs=1e-14, epsrel=1e-14,
                         limit=200)[0] for axis in range(3)]
        assert np.abs(found[0] - expected).max() < tolerance, name
    if t0 == 20.0:   # mid-law: the pitch rate is there (0.05 rad/s times the window, ≈ 0.04 rad)
        assert np.abs(d_theta[0, 1] - expected_pitch(t0, t1)) < LAW_ANGLE and abs(d_theta[0, 1]) > 1e-2


def test_attitude_law_none_is_bit_identical_to_the_default():
    other = {"attitude_law": "none", "attitude_law_axis": 1, "attitude_law_rate": 0.3,
             "attitude_law_period": 3.0, "attitude_law_start": 1.0, "attitude_law_end": 400.0}
    base, off = AldebaranProfile(default_parameters(), 1), AldebaranProfile(dict(default_parameters(), **other), 1)
    assert np.array_equal(base.knots, off.knots)
    assert np.array_equal(base.singular_knots, off.singular_knots)
    t = np.linspace(0.0, 3390.0, 5001)[None]
    for got, expected in zip(off.evaluate(t), base.evaluate(t)):
        assert np.array_equal(got, expected)
    blocks = TrajectoryBlock({}, 1), TrajectoryBlock(other, 1)
    for block in blocks:
        block.outputs_at_start(0.0)
        for k in range(300):
            block.step(k * 0.05, 0.05)
    for name in blocks[0].outputs:
        assert np.array_equal(blocks[0].outputs[name], blocks[1].outputs[name]), name


def test_kernels_sin_and_cos_are_numpys():
    """The kernels' sin and cos (the C library's) give numpy's bits (insfmu.numerics.jit,
    "sin and cos"): the Kepler iteration's sin E, cos E and polar_to_eci's r cos θ, r sin θ."""
    rng = np.random.default_rng(5)
    mean = np.concatenate([rng.uniform(-4.0, 10.0, 50_000), rng.uniform(-1e4, 1e4, 10_000)])
    e = np.full(mean.shape, 0.04)
    ecc, sin_ecc, cos_ecc = (np.empty(mean.shape) for _ in range(3))
    eccentric_anomaly(mean, e, ecc, sin_ecc, cos_ecc)
    assert np.array_equal(sin_ecc.view(np.uint64), np.sin(ecc).view(np.uint64))
    assert np.array_equal(cos_ecc.view(np.uint64), np.cos(ecc).view(np.uint64))
    r, th = rng.uniform(6e6, 8e6, mean.size), mean
    zero = np.zeros_like(r)
    r_i, *_ = polar_to_eci(Polar(r, zero, zero, zero, th, zero, zero, zero))
    assert np.array_equal(r_i[:, 0], r * np.cos(th)) and np.array_equal(r_i[:, 1], r * np.sin(th))


@pytest.mark.parametrize("change, message", [
    ({"attitude_law": "wobble"}, "attitude_law='wobble': valid laws are none, sine, ramp"),
    ({"attitude_law_axis": 4}, "attitude_law_axis=4: give 1, 2 or 3"),
    ({"attitude_law_end": 0.0}, "attitude_law_end must be after attitude_law_start"),
    ({"attitude_law_period": 0.0}, "attitude_law_period must be positive"),
    ({"attitude_law": "ramp", "attitude_law_period": 31.0}, "ramp length"),
])
def test_attitude_law_bad_parameters_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        AldebaranProfile({**law_parameters("sine", 2), **change}, 1)
