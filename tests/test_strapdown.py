"""The Strapdown block on exact increments from the truth: algorithm errors against their
analytic laws (stationary drift, vertical channel, coning, sculling, INS frequency,
J2 vs J4), the output conventions, and configuration errors.

The ideal IMU is the Trajectory block's running integrals θ_b, ν_b differenced over
each INS interval (nav_fmu.study.ideal_increments): an independent truth. Navigation
gravity = truth gravity (order 4) where the test isolates the algorithm; the J2-vs-J4
test compares the two.
"""
import math

import numpy as np
import pytest
from conftest import assert_close_tree
from scipy.integrate import cumulative_trapezoid, solve_ivp
from scipy.spatial.transform import Rotation

from insfmu.fmi.ssv import read_parameter_set
from insfmu.physics.attitude import quat_multiply, quat_to_rotvec
from insfmu.physics.earth import OMEGA_EARTH, gravity_i
from nav_fmu.coning import CONING_ORDERS, ConingSculling, coning_drift_rate, sculling_drift_rate
from nav_fmu.euler import euler_zyx
from nav_fmu.handover import default_values, render
from nav_fmu.strapdown import DEFAULTS_FILE, StrapdownBlock, quat_of_rotation_vector
from nav_fmu.study import fit_power_law, frequency_sweep, navigate, navigate_many

FREE = {"hybridisation": "free"}
SAME_GRAVITY = {"hybridisation": "free", "gravity_order": 4}     # navigation gravity = truth gravity
FAST_STATIONARY = {"motion": "stationary", "quadrature_max_interval": 1.0, "quadrature_nodes": 2}
ANALYTIC_LAW = 0.10          # relative: measured drift vs its analytic law
H_STATIONARY = 0.2           # s: 5 Hz for the 1 h runs (the bound below scales as h²)
DELTA_H0 = 7.0               # m: the source's initial altitude error (DESIGN §6)


# -- defaults and conventions --------------------------------------------------------------
def test_defaults_file_is_generated_from_the_truth_release_state():
    """strapdown.ssv is what nav_fmu.handover generates now: one source of truth. The file
    was written on another machine: its text is what ``render`` makes of its values, and
    its values are the release state computed here to ACROSS_MACHINES (the state comes from
    sines and cosines, whose last bits depend on the CPU)."""
    written = read_parameter_set(DEFAULTS_FILE)
    assert DEFAULTS_FILE.read_text(encoding="utf-8") == render(written)
    assert_close_tree(written, default_values(), where="strapdown.ssv (stale? run `python -m nav_fmu.handover`)")
    block = StrapdownBlock({}, 1)
    out = block.outputs_at_start()
    assert np.array_equal(out["r_i"][0], [written[f"initial_r_i[{k}]"] for k in (1, 2, 3)])
    assert np.array_equal(out["v_i"][0], [written[f"initial_v_i[{k}]"] for k in (1, 2, 3)])
    assert np.linalg.norm(out["r_i"][0]) == pytest.approx(6378140.0 + 12000.0)   # DESIGN §4 release
    assert np.linalg.norm(out["v_i"][0]) == pytest.approx(208.0 * math.cos(math.pi / 4) * math.sqrt(2))


def test_quaternion_of_rotation_vector_matches_scipy_down_to_tiny_angles():
    phi = np.concatenate([Rotation.random(50, random_state=2).as_rotvec(),
                          np.array([[1e-5, -2e-6, 3e-7], [1e-12, 0.0, 0.0], [0.0, 0.0, 0.0]])])
    expected = Rotation.from_rotvec(phi).as_quat(scalar_first=True)
    assert np.abs(quat_of_rotation_vector(phi) - expected).max() < 1e-15


def test_euler_angles_match_scipy_and_handle_pitch_90():
    q_bi = Rotation.random(500, random_state=3).as_quat(scalar_first=True)
    q_ib = q_bi * np.array([1, -1, -1, -1])
    zyx = Rotation.from_quat(q_ib, scalar_first=True).as_euler("ZYX")      # yaw, pitch, roll of C_ib
    assert np.abs(euler_zyx(q_bi) - zyx[:, ::-1]).max() < 1e-12
    for pitch in (math.pi / 2, -math.pi / 2):
        roll, yaw = 0.7, -2.1
        q_ib = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat(scalar_first=True)
        q_bi = (q_ib * np.array([1, -1, -1, -1]))[None]
        angles = euler_zyx(q_bi, roll_hint=np.array([roll]))[0]
        assert angles[1] == pitch
        assert angles[0] == roll                                # held at the hint
        assert angles[2] == pytest.approx(yaw, abs=1e-8)        # the combination is kept
        rebuilt = Rotation.from_euler("ZYX", angles[::-1]).as_quat(scalar_first=True)
        assert abs(abs(np.dot(rebuilt, q_ib)) - 1) < 1e-14


def test_initial_attitude_error_turns_the_body_frame_by_the_given_vector():
    error_b = np.array([0.01, -0.02, 0.005])
    block = StrapdownBlock({**{f"initial_attitude_error_b[{k}]": e for k, e in zip((1, 2, 3), error_b)}}, 1)
    q_true = np.array([[block.parameters[f"initial_q_bi[{k}]"] for k in (1, 2, 3, 4)]])
    q_nav = block.outputs_at_start()["q_bi"]
    q_bb = quat_multiply(q_nav, q_true * np.array([1, -1, -1, -1]))    # q_b'b = q(−ε_b)
    assert np.abs(quat_to_rotvec(q_bb)[0] + error_b).max() < 1e-15


def test_a_step_whose_epoch_has_not_advanced_propagates_nothing():
    """Under a Jacobi master the first step sees the increments of the start epoch."""
    block = StrapdownBlock(FREE, 1)
    before = {k: v.copy() for k, v in block.outputs_at_start().items()}
    out = block.step(np.ones((1, 3)), np.ones((1, 3)), 0.0)
    for name in ("r_i", "v_i", "q_bi", "t"):
        assert np.array_equal(out[name], before[name]), name


def test_runs_are_independent_and_equal_one_run_blocks():
    increments = [(np.array([[1e-3, -2e-3, 5e-4]]) * k, np.array([[0.1, 0.05, -0.02]]) * k) for k in range(1, 20)]
    errors = np.array([0.0, 3.0])
    batch = StrapdownBlock({**FREE, "initial_r_error_i[1]": errors}, 2)
    singles = [StrapdownBlock({**FREE, "initial_r_error_i[1]": float(e)}, 1) for e in errors]
    for k, (d_theta, d_nu) in enumerate(increments, start=1):
        out = batch.step(np.repeat(d_theta, 2, 0), np.repeat(d_nu, 2, 0), 0.01 * k)
        for run, single in enumerate(singles):
            one = single.step(d_theta, d_nu, 0.01 * k)
            assert np.array_equal(out["r_i"][run], one["r_i"][0])
            assert np.array_equal(out["q_bi"][run], one["q_bi"][0])


# -- stationary, 1 h, and the vertical channel ----------------------------------------------
@pytest.fixture(scope="module")
def stationary():
    """1 h at rest on the rotating Earth, free-inertial: run 0 exact start, run 1 with
    DELTA_H0 of altitude error."""
    truth0 = navigate(FAST_STATIONARY, FREE, 0.0, 0.0, H_STATIONARY).truth
    r0 = truth0["r_i"][0, 0]
    up0 = r0 / np.linalg.norm(r0)
    errors = {f"initial_r_error_i[{k}]": np.array([0.0, DELTA_H0 * up0[k - 1]]) for k in (1, 2, 3)}
    return navigate(FAST_STATIONARY, {**SAME_GRAVITY, **errors}, 0.0, 3600.0, H_STATIONARY,
                    record_every=150, n_runs=2, keys=("r_i", "v_i", "q_bi"))


def _vertical_rate(r_i):
    r = np.linalg.norm(r_i)
    return math.sqrt(2 * np.linalg.norm(gravity_i(r_i, 4)) / r)   # √(2g/r)


def test_stationary_one_hour_drift_within_the_derived_bounds(stationary):
    """Exact increments, navigation gravity = truth: what remains is the algorithm.

    For a constant rate ω = Ω_E ẑ and constant f the per-interval errors are the
    neglected third-order rotation term (h³/6) ω×(ω×f) of the velocity update and the
    trapezoid's (h³/12) g̈ with g̈ = −Ω² g⊥: together an acceleration bias
    b = −(h²/4) Ω² g⊥ (f ≈ −g), vertical component b_v = (h²/4) Ω² g cos²φ, horizontal
    b_h = (h²/4) Ω² g cos φ sin φ. The vertical channel turns b_v into
    b_v/ω_v² (cosh ω_v t − 1) (ω_v = √(2g/r)); horizontally the Schuler loop bounds it
    to 2 b_h/ω_s², plus the tilt of the vertical error that follows the Earth's rotation
    with a lag of about 1/ω_v: (Ω/ω_v) of it. At 5 Hz: 2.4 cm vertical; at 200 Hz the
    same law gives 15 µm."""
    track = stationary
    r = track.truth["r_i"][:, 0]
    up = r / np.linalg.norm(r, axis=-1, keepdims=True)
    error = track.position_error()[:, 0]
    vertical = np.sum(error * up, axis=-1)
    horizontal = np.linalg.norm(error - vertical[:, None] * up, axis=-1)
    g = np.linalg.norm(gravity_i(r[0], 4))
    latitude = math.asin(up[0, 2])
    w_v, w_s = _vertical_rate(r[0]), math.sqrt(g / np.linalg.norm(r[0]))
    b_v = H_STATIONARY**2 / 4 * OMEGA_EARTH**2 * g * math.cos(latitude) ** 2
    b_h = H_STATIONARY**2 / 4 * OMEGA_EARTH**2 * g * math.cos(latitude) * math.sin(latitude)
    predicted = b_v / w_v**2 * (np.cosh(w_v * track.t) - 1)
    late = track.t >= 600
    assert np.abs(vertical[late] / predicted[late] - 1).max() < ANALYTIC_LAW
    bound = 2 * b_h / w_s**2 + 2 * OMEGA_EARTH / w_v * np.abs(predicted)
    assert np.all(horizontal <= bound + 1e-9)
    assert abs(vertical[-1]) < 0.03            # m after 1 h at 5 Hz
    assert np.linalg.norm(track.attitude_error()[:, 0], axis=-1).max() < 1e-12   # constant rate: exact


def test_vertical_channel_grows_as_cosh_over_30_minutes(stationary):
    """δh(t) = δh0 cosh(√(2g/r) t) (DESIGN §6; the source: 7 m → 64.1 m in 30 min on its
    trajectory; at this site the law gives 82 m)."""
    track = stationary
    r = track.truth["r_i"][:, 0]
    up = r / np.linalg.norm(r, axis=-1, keepdims=True)
    rise = np.sum((track.nav["r_i"][:, 1] - track.nav["r_i"][:, 0]) * up, axis=-1)   # run 1 − run 0
    half_hour = track.t <= 1800
    law = DELTA_H0 * np.cosh(_vertical_rate(r[0]) * track.t[half_hour])
    assert np.abs(rise[half_hour] / law - 1).max() < ANALYTIC_LAW
    assert rise[half_hour][-1] == pytest.approx(82.3, rel=0.02)


# -- coning and sculling ----------------------------------------------------------------------
CONING = {"motion": "coning", "coning_half_angle": 0.005, "coning_angular_frequency": 100.0}
H_CONING = 0.01        # x = Ω T = 1: every order's residual well above the O(β⁴) terms


def test_coning_drift_per_order_matches_the_analytic_formulas():
    """Attitude drift about the cone axis (ECI x) per coning order vs
    nav_fmu.coning.coning_drift_rate (Savage 2000 §7.1.1.1; Ignagni 1996)."""
    tracks = navigate_many(CONING, {order: ({**SAME_GRAVITY, "coning": order}, None) for order in CONING_ORDERS},
                           0.0, 10.0, H_CONING, record_every=10, keys=("q_bi",))
    drifts = {}
    for order, track in tracks.items():
        drifts[order] = np.polyfit(track.t, track.attitude_error()[:, 0, 0], 1)[0]
        law = coning_drift_rate(order, CONING["coning_half_angle"], CONING["coning_angular_frequency"], H_CONING)
        assert drifts[order] == pytest.approx(law, rel=ANALYTIC_LAW), order
    assert abs(drifts["none"]) > 5 * abs(drifts["2-sample"]) > 25 * abs(drifts["3-sample"])


def test_the_attitude_increment_error_per_interval_is_the_coning_drift():
    """The Strapdown's phi_b (its attitude update's rotation vector) against the truth's turn over
    each interval, φ of q_bi(t_k) = q(−φ) ⊗ q_bi(t_(k−1)) from the Trajectory's attitudes by
    scipy's rotations: under pure coning the error about the cone axis, averaged over the
    intervals from the third on (the algorithms' lagged increments then full), is the order's
    analytic drift per interval, coning_drift_rate × h; across the axis it averages to zero."""
    tracks = navigate_many(CONING, {order: ({**SAME_GRAVITY, "coning": order}, None) for order in CONING_ORDERS},
                           0.0, 10.0, H_CONING, keys=("phi_b",))
    for order, track in tracks.items():
        q = track.truth["q_bi"][:, 0]
        turn = -(Rotation.from_quat(q[1:], scalar_first=True)
                 * Rotation.from_quat(q[:-1], scalar_first=True).inv()).as_rotvec()
        error = (track.nav["phi_b"][1:, 0] - turn)[2:].mean(axis=0)
        law = coning_drift_rate(order, CONING["coning_half_angle"], CONING["coning_angular_frequency"], H_CONING)
        assert error[0] == pytest.approx(law * H_CONING, rel=ANALYTIC_LAW), order
        assert np.abs(error[1:]).max() < 1e-3 * abs(law * H_CONING), order


def test_sculling_drift_per_order_matches_the_analytic_formulas():
    """Velocity drift along the rectification axis (z) vs nav_fmu.coning.sculling_drift_rate
    (the coning coefficients serve the sculling term: Ignagni 1998)."""
    angle, displacement, frequency, h = 5e-4, 0.1, 60.0, 0.01
    motion = {"motion": "sculling", "sculling_angle_amplitude": angle,
              "sculling_displacement_amplitude": displacement, "sculling_angular_frequency": frequency}
    tracks = navigate_many(motion, {order: ({**SAME_GRAVITY, "coning": order}, None) for order in CONING_ORDERS},
                           0.0, 5.0, h, record_every=10, keys=("v_i", "q_bi"))
    for order, track in tracks.items():
        drift = np.polyfit(track.t, track.velocity_error()[:, 0, 2], 1)[0]
        law = sculling_drift_rate(order, angle, displacement * frequency**2, frequency, h)
        assert drift == pytest.approx(law, rel=ANALYTIC_LAW), order


def test_savage_third_order_term_for_a_rate_changing_across_its_direction():
    """ω = a + b t, a ∦ b: the exact rotation over one interval (quaternion ODE, scipy
    solve_ivp) vs the rotation vectors of the orders; savage's extra term cuts the
    2-sample error tenfold."""
    a, b, T = np.array([3.0, -1.0, 2.0]), np.array([-20.0, 35.0, 10.0]), 0.02

    def rhs(t, q):        # q_ib: dq/dt = ½ q ⊗ (0, ω)
        return 0.5 * quat_multiply(q, np.concatenate([[0.0], a + b * t]))

    q = solve_ivp(rhs, (0, T), [1.0, 0, 0, 0], rtol=1e-13, atol=1e-15).y[:, -1]
    exact = quat_to_rotvec(q / np.linalg.norm(q))
    errors = {}
    for order in CONING_ORDERS:
        algorithm = ConingSculling(order, 1)
        for k in (-2, -1, 0):           # intervals [kT, (k+1)T]: ∫ω = aT + b T² (2k+1)/2
            phi, _ = algorithm.compensate((a * T + b * T**2 * (2 * k + 1) / 2)[None], np.zeros((1, 3)))
        errors[order] = np.linalg.norm(phi[0] - exact)
    assert errors["savage"] < errors["2-sample"] / 8
    assert errors["2-sample"] < errors["none"] / 100


# -- Aldebaran: INS frequency and gravity model -------------------------------------------------
def test_ideal_sensor_error_falls_with_ins_frequency_as_a_power_law():
    """Ideal sensors, free-inertial, navigation gravity = truth, window 0-20 s (release,
    free fall, stage-1 ignition: the whole mission at 400 Hz is minutes at block level;
    `python -m nav_fmu.study` gives the whole-mission figures). Final error E = a/f^b:
    the position trapezoid's error at the ignition, where the thrust law gives
    r̈ ~ τ^(−1/2), is (1/3) a τ^(1/2)-integrated over the first interval: ∝ h^(3/2), so
    b = 1.5."""
    sweep = frequency_sweep([50, 100, 200, 400], 0.0, 20.0)
    f = np.array(sorted(sweep))
    for column in (0, 1):                                   # position, velocity
        errors = np.array([sweep[x][column] for x in f])
        assert np.all(np.diff(errors) < 0)
        a, b, r2 = fit_power_law(f, errors)
        assert b > 0 and r2 > 0.99
        assert b == pytest.approx(1.5, abs=0.1)
    assert sweep[200][0] < 0.01                             # m at 200 Hz, after 20 s


def test_j2_versus_j4_velocity_difference_at_145_s_is_of_the_order_of_mm_per_s():
    """The source found 1.5 mm/s at 145 s (its 5.3). Ours is the integral of
    g_J2 − g_J2..4 along the trajectory (in the equatorial plane: J3 out of the plane,
    J4 radial), checked against that quadrature."""
    h = 0.02
    tracks = navigate_many({}, {"J2": ({**FREE, "gravity_order": 2}, None), "J4": ({**FREE, "gravity_order": 4}, None)},
                           0.0, 145.0, h, record_every=50, keys=("r_i", "v_i"))
    difference = tracks["J2"].nav["v_i"][:, 0] - tracks["J4"].nav["v_i"][:, 0]
    r = tracks["J2"].truth["r_i"][:, 0]
    expected = cumulative_trapezoid(gravity_i(r, 2) - gravity_i(r, 4), tracks["J2"].t, axis=0, initial=0)
    assert np.linalg.norm(difference[-1] - expected[-1]) < 0.05 * np.linalg.norm(expected[-1])
    assert 1e-3 < np.linalg.norm(difference[-1]) < 2e-2


# -- configuration errors -------------------------------------------------------------------------
@pytest.mark.parametrize("parameters, message", [
    ({"coning": "4-sample"}, r"coning='4-sample': valid orders are 'none', '2-sample', '3-sample', 'savage'"),
    ({"gravity_order": 5}, r"gravity_order=5: valid orders are \(0, 2, 3, 4\)"),
    ({"hybridisation": "kalman"}, r"hybridisation='kalman': valid modes are 'free', 'position', 'modified'"),
    ({"t_velocity_update": float("nan")}, r"t_velocity_update=nan s: give a finite time"),
    ({"velocity_update_fixes": 0}, r"velocity_update_fixes=0"),
    ({"loop_tolerance": 0.0}, r"loop_tolerance=0.0 m: give a positive value"),
    ({"history_duration": -1.0}, r"history_duration=-1.0 s"),
    ({"rate_window": 0}, r"rate_window=0: give at least 1 interval"),
    ({"initial_q_bi[1]": 0.0, "initial_q_bi[4]": 0.0}, r"initial_q_bi\[1..4\] are all zero"),
    ({"gyro_bias": 1.0}, r"unknown strapdown parameter\(s\) gyro_bias"),
])
def test_bad_configuration_is_a_clear_error(parameters, message):
    with pytest.raises(ValueError, match=message):
        StrapdownBlock(parameters, 1, 0.0, 400.0)


def test_velocity_update_time_is_not_checked_in_free_mode():
    StrapdownBlock({"hybridisation": "free", "t_velocity_update": 1e6}, 1, 0.0, 10.0)


@pytest.mark.parametrize("window", [1, 10])
def test_rate_output_of_quantised_increments_is_within_one_lsb_over_the_window(window):
    """A constant body rate sensed through a quantiser with carry (each increment the
    change of LSB·round(θ(t)/LSB)): one interval's Δθ/Δt is off by up to one LSB/Δt, the
    mean over M intervals by at most LSB/(M Δt), since the summed increments telescope to
    one rounding error (DESIGN §7: LSB π·2⁻¹⁵ rad at 200 Hz)."""
    lsb, dt, omega = math.pi * 2 ** -15, 0.005, np.array([0.0123, -0.0071, 0.0049])  # rad/s
    block = StrapdownBlock({"hybridisation": "free", "rate_window": window})
    theta = lambda k: lsb * np.round(omega * k * dt / lsb)    # the quantised angle, ideal carry
    worst = np.zeros(3)
    for k in range(1, 400):
        out = block.step((theta(k) - theta(k - 1))[None], np.zeros((1, 3)), k * dt)
        if k >= window:
            worst = np.maximum(worst, np.abs(out["omega_ib_b"][0] - omega))
    bound = lsb / (window * dt)
    assert np.all(worst <= bound * (1 + 1e-9))
    assert worst.max() > 0.3 * bound             # the bound is the size of the error, not loose


# -- the Ports' step: the kernel's checks ------------------------------------------------------
def _ports_and_inputs(n_runs=1, parameters=FREE):
    from insfmu.fmi.ports import PortArrays
    from nav_fmu.ports import StrapdownPorts
    return StrapdownPorts(parameters, set(parameters), n_runs, 0.0, 10.0), PortArrays(StrapdownPorts.inputs, n_runs)


def test_late_increments_are_processed_at_their_epoch_a_held_one_is_no_interval_a_gap_an_error():
    """Jacobi coupling or libcosim hand the increments over one or more steps late: the
    Strapdown integrates them at their own epoch t_imu, whatever the step it is in."""
    late, inputs = _ports_and_inputs()
    on_time, same = _ports_and_inputs()
    for views in (inputs.views, same.views):
        views["dtheta_b"][...], views["dv_b"][...], views["t_imu"][...] = 1e-3, 0.1, 0.005
    on_time.step(0.0, 0.005, same.views)
    late.step(0.02, 0.005, inputs.views)   # four steps late
    assert np.array_equal(late.out.flat[float], on_time.out.flat[float])
    assert late.out.views["t"][0] == 0.005
    held = late.out.flat[float].copy()
    late.step(0.025, 0.005, inputs.views)  # held: same epoch, no new interval
    assert np.array_equal(late.out.flat[float], held) and late.out.views["loop_iterations"][0] == 0
    before = late.out.flat[float].copy(), late.out.flat[int].copy()
    inputs.views["t_imu"][...] = 0.015     # one sample of 5 ms missed
    with pytest.raises(ValueError, match=r"t_imu went from 0.005 to 0.015 s.*one period of 0.005 s: samples were "
                                         r"missed; step the Strapdown at least every 0.005 s"):
        late.step(0.03, 0.005, inputs.views)
    assert np.array_equal(late.out.flat[float], before[0]) and np.array_equal(late.out.flat[int], before[1])
    inputs.views["t_imu"][...] = 0.0
    with pytest.raises(ValueError, match=r"t_imu=0.0 s is before the state's epoch 0.005 s"):
        late.step(0.03, 0.005, inputs.views)
    inputs.views["t_imu"][...] = 0.01
    late.step(0.03, 0.005, inputs.views)
    assert late.out.views["t"][0] == 0.01


def test_a_short_first_interval_is_the_sensor_first_sample_a_whole_fraction_is_a_gap():
    """Increments at 4, 9, 14 ms (a 5 ms sensor whose source lags 1 ms) are integrated: the
    period is the second interval, and on zero increments the velocity changes by gravity
    over each interval (g·Δt, within the variation of g over 14 ms); at 4 then 8 ms the
    second interval is a whole multiple of the first, as one missed sample would give: a gap."""
    block, inputs = _ports_and_inputs()
    r0 = block.out.views["r_i"][0].copy()
    g = np.linalg.norm(block.block.gravity(r0[None])[0])
    for epoch, dt in ((0.004, 0.004), (0.009, 0.005), (0.014, 0.005)):
        inputs.views["t_imu"][...] = epoch
        block.step(epoch - 0.005, 0.005, inputs.views)
        assert block.out.views["t"][0] == epoch
        assert np.linalg.norm(block.out.views["dv_i"][0]) == pytest.approx(g * dt, rel=1e-6)
    gap, inputs = _ports_and_inputs()
    inputs.views["t_imu"][...] = 0.004
    gap.step(0.0, 0.004, inputs.views)
    inputs.views["t_imu"][...] = 0.012
    with pytest.raises(ValueError, match=r"one period of 0.004 s: samples were missed"):
        gap.step(0.004, 0.008, inputs.views)


def test_ports_inputs_of_other_shapes_are_converted_and_a_wrong_run_count_is_an_error():
    """The kernel reads the inputs only when their shapes are the runs' (no read out of bounds)."""
    ports, inputs = _ports_and_inputs()
    reference = StrapdownBlock(FREE, 1, 0.0, 10.0)
    d_theta, d_nu = np.array([[1e-3], [-2e-3], [5e-4]]), np.array([[0.1], [0.05], [-0.02]])   # (3, 1)
    lists = {**inputs.views, "dtheta_b": d_theta, "dv_b": d_nu, "t_imu": np.array([0.005])}
    out = ports.step(0.0, 0.005, lists)
    expected = reference.step(d_theta.reshape(1, 3), d_nu.reshape(1, 3), 0.005)
    for name in ("r_i", "v_i", "q_bi", "omega_ib_b"):
        assert np.array_equal(out[name], expected[name]), name
    two, two_inputs = _ports_and_inputs(n_runs=2)
    with pytest.raises(ValueError, match=r"cannot reshape array of size 3 into shape \(2,3\)"):
        two.step(0.0, 0.005, {**two_inputs.views, "dtheta_b": np.zeros((1, 3)), "t_imu": np.full(2, 0.005)})


def test_a_fix_ahead_of_the_ins_is_applied_at_the_step_that_reaches_its_epoch():
    """Under a Jacobi master a fix can arrive before the INS reaches its epoch: it waits."""
    ports, inputs = _ports_and_inputs(parameters={"velocity_update": False})
    views = inputs.views
    fix_r = None
    for k in range(1, 12):
        views["t_imu"][...] = 0.005 * k
        if k == 3:                                  # fix of epoch 0.04 s while the INS is at 0.015 s
            fix_r = ports.out.views["r_i"][0] + np.array([5.0, -3.0, 2.0])
            views["fix_r_i"][...], views["fix_t"][...] = fix_r, 0.04
            views["fix_count"][...], views["fix_valid"][...] = 1, True
        out = ports.step(0.005 * (k - 1), 0.005, views)
        assert out["fixes_used"][0] == (1 if k >= 8 else 0), k
        if k == 8:
            assert np.abs(out["r_i"][0] - fix_r).max() < 0.01   # reset to the fix at its epoch


def test_the_rate_carried_to_the_window_end_follows_a_spin_with_an_inertial_turn():
    """Spin Ω = π rad/s about x and a turn rate w = 0.2 rad/s fixed in inertial space, which
    the body axes see turning at −Ω: ω_b(t) = (Ω, w cos(φ − Ωt), w sin(φ − Ωt)), its exact
    increments. The window mean (T = 50 ms) is the midpoint's rate times sinc(ΩT/2), off by
    about wΩT/2 = 0.016 rad/s at the window's end; carried to the end it is the true rate
    to 1e-9 rad/s."""
    spin, turn, phase, h, window = np.pi, 0.2, 0.3, 0.005, 10

    def angle(t):   # ∫ω_b dt from 0
        return np.array([spin * t, -turn / spin * (np.sin(phase - spin * t) - np.sin(phase)),
                         turn / spin * (np.cos(phase - spin * t) - np.cos(phase))])

    mean = StrapdownBlock({**FREE, "rate_window": window})
    carried = StrapdownBlock({**FREE, "rate_window": window, "rate_extrapolation": True})
    for k in range(1, 100):
        d_theta = (angle(k * h) - angle((k - 1) * h))[None]
        lagging, ended = (b.step(d_theta, np.zeros((1, 3)), k * h)["omega_ib_b"][0] for b in (mean, carried))
    t = 99 * h
    truth = np.array([spin, turn * np.cos(phase - spin * t), turn * np.sin(phase - spin * t)])
    assert np.linalg.norm(lagging - truth) == pytest.approx(turn * spin * window * h / 2, rel=0.05)
    assert np.max(np.abs(ended - truth)) < 1e-9


def test_the_rate_carried_to_the_window_end_follows_a_constant_spin_acceleration():
    """ω_x = α t (α = 40 °/s², the final spin-up): the mean lags by αT/2 (0.017 rad/s at
    T = 50 ms); carried linearly by half a window from the window before, it is α t_k to
    rounding once two whole windows are in."""
    alpha, h, window = np.radians(40.0), 0.005, 10
    mean = StrapdownBlock({**FREE, "rate_window": window})
    carried = StrapdownBlock({**FREE, "rate_window": window, "rate_extrapolation": True})
    for k in range(1, 60):
        d_theta = np.array([[0.5 * alpha * ((k * h) ** 2 - ((k - 1) * h) ** 2), 0.0, 0.0]])
        lagging, ended = (b.step(d_theta, np.zeros((1, 3)), k * h)["omega_ib_b"][0, 0] for b in (mean, carried))
    assert alpha * 59 * h - lagging == pytest.approx(alpha * window * h / 2, rel=1e-9)
    assert ended == pytest.approx(alpha * 59 * h, rel=1e-12)
