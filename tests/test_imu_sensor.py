"""ImuSensor block: each error term alone against its analytic signature, quantisation,
range, dead band and threshold, temperature, failures, calibration draws, seeds, presets
and bad parameters."""
import math

import numpy as np
import pytest
from scipy.stats import kstest

from imu_fmu import units
from imu_fmu.calibration import ACCEL_LAYOUT, COEFFICIENTS, GYRO_LAYOUT, calibrated_banks
from imu_fmu.imu_sensor import ImuSensorBlock
from imu_fmu.noise import uniform_max_to_random_walk
from imu_fmu.presets import default_parameters, preset_names, preset_path, read_preset, resolve_parameters
from imu_fmu.temperature import TemperatureProfile

DT = 0.005  # the presets' 200 Hz
G = units.G0


def sensor(n_runs=1, seed=0, **changes):
    """A sensor with every error off but the ones given."""
    return ImuSensorBlock({"preset": "ideal", **changes}, n_runs=n_runs, seed=seed)


def drive(block, theta, nu, omega, n, t0=0.0):
    """Feed the running integrals θ(t), ν(t) and ω(t) (functions returning (N, 3)) at the
    sample epochs; returns every output stacked, (n, N, ...)."""
    block.start(t0, theta(t0), nu(t0), omega(t0))
    rows = []
    for k in range(1, n + 1):
        t = t0 + k * DT
        rows.append({name: v.copy() for name, v in block.step(t, theta(t), nu(t), omega(t)).items()})
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


def constant(block, omega=(0, 0, 0), f=(0, 0, 0), n=4):
    """Constant body rate and specific force."""
    w, a = np.atleast_2d(np.asarray(omega, float)), np.atleast_2d(np.asarray(f, float))
    w = np.broadcast_to(w, (block.n_runs, 3))
    a = np.broadcast_to(a, (block.n_runs, 3))
    return drive(block, lambda t: w * t, lambda t: a * t, lambda t: w, n)


def test_layouts_match_the_model_indices():
    assert GYRO_LAYOUT["bias"] == slice(0, 1) and GYRO_LAYOUT["misalignment"] == slice(5, 7)
    assert GYRO_LAYOUT["g_sensitivity"] == slice(7, 10) and GYRO_LAYOUT["g2_sensitivity"] == slice(10, 16)
    assert GYRO_LAYOUT["anisoinertia"] == slice(16, 17)
    assert ACCEL_LAYOUT["cross_coupling"] == slice(7, 9) and ACCEL_LAYOUT["angular_rate"] == slice(10, 11)


def test_ideal_sensor_outputs_the_truth_increments_exactly():
    block = sensor()
    w = lambda t: np.array([[0.3 * math.cos(t), -0.1, 0.2 * t]])
    th = lambda t: np.array([[0.3 * math.sin(t), -0.1 * t, 0.1 * t * t]])
    nu = lambda t: np.array([[9.8 * t, math.sin(3 * t), -t ** 3]])
    out = drive(block, th, nu, w, 50)
    epochs = DT * np.arange(0, 51)
    assert np.array_equal(out["dtheta"][:, 0], np.diff(np.vstack([th(t) for t in epochs]), axis=0))
    assert np.array_equal(out["dv"][:, 0], np.diff(np.vstack([nu(t) for t in epochs]), axis=0))
    assert np.array_equal(out["t"][:, 0], epochs[1:])
    assert out["valid"].all() and not out["saturated"].any()


# --- each error term alone ----------------------------------------------------------------
def test_bias_is_a_constant_offset():
    out = constant(sensor(gyro_bias_deg_h=2.0, accel_bias_ug=100.0), f=(0, 0, -G))
    assert np.allclose(out["omega_meas"], 2.0 * units.DEG_H, rtol=1e-12, atol=0)
    assert np.allclose(out["f_meas"] - [0, 0, -G], 100e-6 * G, rtol=1e-9, atol=1e-15)


def test_scale_factor_is_proportional():
    w, f = np.array([0.1, -0.2, 0.3]), np.array([1.0, -5.0, 20.0])
    out = constant(sensor(gyro_scale_factor_ppm=100.0, accel_scale_factor_ppm=-250.0), w, f)
    assert np.allclose(out["omega_meas"], (1 + 100e-6) * w, rtol=1e-13)
    assert np.allclose(out["f_meas"], (1 - 250e-6) * f, rtol=1e-13)


def test_asymmetry_gives_different_slopes_by_sign():
    block_args = dict(gyro_scale_factor_ppm=100.0, gyro_scale_factor_asymmetry_ppm=40.0,
                      accel_scale_factor_ppm=10.0, accel_scale_factor_asymmetry_ppm=5.0)
    for sign in (1, -1):
        out = constant(sensor(**block_args), sign * np.full(3, 0.5), sign * np.full(3, 3.0))
        assert np.allclose(out["omega_meas"] / (sign * 0.5), 1 + 100e-6 + sign * 40e-6, rtol=1e-13)
        assert np.allclose(out["f_meas"] / (sign * 3.0), 1 + 10e-6 + sign * 5e-6, rtol=1e-13)


def test_k2_k3_give_the_polynomial():
    """Sweep of the input: output − input = K2 x² + K3 x³, recovered by a cubic fit."""
    k2, k3 = 20.0, 3.0  # ppm/(°/s), ppm/(°/s)²; µg/g², µg/g³
    rates = np.linspace(-3.0, 3.0, 13)  # rad/s
    forces = np.linspace(-100.0, 100.0, 13)  # m/s²
    block = sensor(n_runs=13, gyro_k2_ppm_per_deg_s=k2, gyro_k3_ppm_per_deg_s2=k3,
                   accel_k2_ug_per_g2=k2, accel_k3_ug_per_g3=k3)
    out = constant(block, rates[:, None] * [1, 0, 0], forces[:, None] * [0, 1, 0], n=2)
    gyro_error = out["omega_meas"][-1, :, 0] - rates
    fit = np.polyfit(rates, gyro_error, 3)
    assert fit[1] == pytest.approx(k2 * 1e-6 / units.DEG_S, rel=1e-7)
    assert fit[0] == pytest.approx(k3 * 1e-6 / units.DEG_S ** 2, rel=1e-7)
    accel_error = out["f_meas"][-1, :, 1] - forces
    fit = np.polyfit(forces, accel_error, 3)
    assert fit[1] == pytest.approx(k2 * units.UG / G ** 2, rel=1e-6)
    assert fit[0] == pytest.approx(k3 * units.UG / G ** 3, rel=1e-6)


def test_g_sensitivity_is_proportional_to_the_applied_acceleration():
    d = 2.0  # °/h/g, every element
    levels = np.array([0.5, 1.0, 4.0])
    for axis in range(3):
        f = np.zeros((3, 3))
        f[:, axis] = levels * G
        out = constant(sensor(n_runs=3, gyro_g_sensitivity_deg_h_per_g=d), f=f)
        assert np.allclose(out["omega_meas"][-1], (d * units.DEG_H * levels)[:, None], rtol=1e-12)
    optical = constant(sensor(gyro_g_sensitivity_deg_h_per_g=d, gyro_optical=True), f=(0, 0, G))
    assert np.all(optical["omega_meas"] == 0)  # optical gyros: no acceleration terms


def test_g2_sensitivity_includes_the_ax_ay_term():
    """f = (a, 0, 0): each gyro reads D2·a²; f = (a, a, 0): fx² + fy² + fx·fy = 3 D2 a²."""
    d2, a = 0.5, 3.0 * G
    single = constant(sensor(gyro_g2_sensitivity_deg_h_per_g2=d2), f=(a, 0, 0))
    assert np.allclose(single["omega_meas"], d2 * units.DEG_H / G ** 2 * a * a, rtol=1e-12)
    both = constant(sensor(gyro_g2_sensitivity_deg_h_per_g2=d2), f=(a, a, 0))
    assert np.allclose(both["omega_meas"], 3 * d2 * units.DEG_H / G ** 2 * a * a, rtol=1e-12)


def test_misalignment_is_the_cross_axis_projection():
    """Rotation about y only: the x and z gyros read M·ω_y, the y gyro nothing; the x
    accelerometer (pendulum axis y) reads δo·f_y, the z one (hinge axis y) −δp·f_y."""
    m, w, f = 100.0, 0.2, 9.0
    out = constant(sensor(gyro_misalignment_urad=m, accel_misalignment_hinge_urad=30.0,
                          accel_misalignment_pendulum_urad=70.0), (0, w, 0), (0, f, 0))
    assert np.allclose(out["omega_meas"][-1, 0], [m * 1e-6 * w, w, m * 1e-6 * w], rtol=1e-12)
    assert np.allclose(out["f_meas"][-1, 0], [30e-6 * f, f, -70e-6 * f], rtol=1e-12)


def test_anisoinertia_cross_coupling_and_rate_terms():
    i, k, r = 0.1, 50.0, 2e-4  # °/h/(°/s)², µg/g², m/(rad/s)²
    w, f = np.array([0.0, 0.4, -0.6]), np.array([5.0, 7.0, 0.0])
    out = constant(sensor(gyro_anisoinertia_deg_h_per_deg_s2=i, accel_cross_coupling_ug_per_g2=k,
                          accel_angular_rate_sensitivity=r), w, f)
    coefficient = i * units.DEG_H / units.DEG_S ** 2
    assert out["omega_meas"][-1, 0, 0] == pytest.approx(coefficient * w[1] * w[2], rel=1e-12)
    kk = k * units.UG / G ** 2
    # x: input x, pendulum y, hinge z; y: input y, pendulum z, hinge x
    assert out["f_meas"][-1, 0, 0] - f[0] == pytest.approx(kk * f[0] * f[1] + r * w[0] * w[1], rel=1e-12)
    assert out["f_meas"][-1, 0, 1] - f[1] == pytest.approx(kk * f[1] * (f[2] + f[0]) + r * w[1] * w[2], rel=1e-12)


def test_angular_acceleration_term_is_exact_over_the_sample():
    """ω_z = α t (hinge axis of the x accelerometer): Δv_x error = P·Δω_z = P α Δt."""
    p, alpha = 0.01, 2.0
    block = sensor(accel_angular_acceleration_sensitivity=p)
    out = drive(block, lambda t: np.array([[0, 0, alpha * t * t / 2]]), lambda t: np.zeros((1, 3)),
                lambda t: np.array([[0, 0, alpha * t]]), 10)
    assert np.allclose(out["dv"][:, 0, 0], p * alpha * DT, rtol=1e-12)
    assert np.all(out["dv"][:, 0, 1:] == 0)


def test_temperature_polynomial_at_the_profile():
    """Bias with a cubic temperature law, ISA heated by the bump: the output follows
    b0 + t1 ΔT + t2 ΔT² + t3 ΔT³ at the true temperature of each sample."""
    law = dict(gyro_bias_deg_h=1.0, gyro_bias_deg_h_t1=0.2, gyro_bias_deg_h_t2=-0.03, gyro_bias_deg_h_t3=0.004,
               temperature_setpoint_c=20.0, temperature_bump_c=8.0, temperature_bump_time_s=0.5,
               temperature_bump_width_s=0.2)
    out = constant(sensor(**law), n=200)
    dT = out["temperature_true"][:, 0] - 24.0
    assert dT.min() < -3.5 and dT.max() == pytest.approx(4.0, abs=0.01)  # 20 °C, then 28 °C at the peak
    expected = (1.0 + 0.2 * dT - 0.03 * dT ** 2 + 0.004 * dT ** 3) * units.DEG_H
    assert np.allclose(out["omega_meas"][:, 0, 0], expected, rtol=1e-12, atol=0)
    t = DT * np.arange(1, 201)
    assert np.allclose(out["temperature_true"][:, 0], 20 + 8 * np.exp(-0.5 * ((t - 0.5) / 0.2) ** 2))


def test_temperature_bump_factor_is_numpys_exp_also_where_it_is_skipped():
    """The bump's factor is written as 0 without an exp far from the bump: it must equal
    numpy's exp(−½x²) there too, bit for bit, on both sides of the skip's bound and of
    the underflow; one time at a time (a step) and all at once (the compiled ticks')."""
    profile = TemperatureProfile(24.0, 5.0, 45.0, 15.0, 1)
    half_width = 15.0 * np.sqrt(np.array([1480.0, 1490.0, 1490.2664, 1490.27, 1500.0, 1510.0, 4000.0]))
    times = np.concatenate([45.0 + half_width, 45.0 - half_width, np.linspace(-2000.0, 3400.0, 54001)])
    out = np.zeros(1)
    got = []
    for t in times.tolist():
        profile.bump_factor(t, out)
        got.append(out[0])
    expected = np.exp(-0.5 * ((times - 45.0) / 15.0) ** 2)
    assert np.array_equal(np.array(got), expected)
    assert np.count_nonzero(expected) > 0 and np.count_nonzero(expected == 0) > 0
    # the compiled ticks' factors of the epochs foreseen, all at once: the same bits
    assert np.array_equal(profile.bump_factors(times).view(np.int64), np.array(got).view(np.int64))


def test_temperature_is_measured_at_its_rate_with_a_bounded_error():
    block = sensor(temperature_rate_hz=20.0, temperature_max_error_c=1.5, temperature_bump_c=0.0)
    out = constant(block, n=100)
    measured = out["temperature_measured"][:, 0]
    assert np.all(np.abs(measured - 24.0) <= 1.5)
    changes = np.flatnonzero(np.diff(measured)) + 1  # sample index (0-based row) of each new reading
    assert np.array_equal(changes + 1, np.arange(10, 101, 10))  # every 10th sample


@pytest.mark.parametrize("law", ["constant", "linear", "asymptotic"])
def test_in_run_bias_laws(law):
    """Σ Δθ over [0, t] = ∫ b: A·t, A t²/(2T), A(t − T(1 − e^(−t/T)))."""
    block = sensor(gyro_bias_in_run_law=law, gyro_bias_in_run_deg_h=10.0, gyro_bias_in_run_time_s=0.5, seed=5)
    out = constant(block, n=400)
    a = block.gyro.in_run.amplitude[0]
    assert np.all(np.abs(a) <= 10 * units.DEG_H) and len(set(a)) == 3  # drawn per axis in ±A
    t, T = 2.0, 0.5
    integral = {"constant": a * t, "linear": a * t * t / (2 * T),
                "asymptotic": a * (t - T * (1 - math.exp(-t / T)))}[law]
    assert np.allclose(out["dtheta"][:, 0].sum(axis=0), integral, rtol=1e-10)


# --- quantisation, range, dead band, threshold ---------------------------------------------
def test_quantisation_keeps_every_window_sum_within_one_lsb():
    lsb_v, lsb_a = 0.04572, math.pi * 2 ** -15
    block = sensor(accel_lsb_m_s=lsb_v, gyro_lsb_rad=lsb_a)
    nu = lambda t: np.array([[9.81 * t + 0.7 * math.sin(13 * t), 25 * t * t, -3.3 * t]])
    th = lambda t: np.array([[0.2 * t, math.sin(5 * t), 1e-4 * t]])
    out = drive(block, th, nu, lambda t: np.zeros((1, 3)), 2000)
    epochs = DT * np.arange(0, 2001)
    for name, f, lsb in (("dv", nu, lsb_v), ("dtheta", th, lsb_a)):
        counts = out[name][:, 0] / lsb
        assert np.allclose(counts, np.round(counts), atol=1e-6)  # whole LSBs
        error = np.vstack([np.zeros(3), np.cumsum(out[name][:, 0], axis=0)]) - np.vstack([f(t) for t in epochs])
        # a window j..k errs by E_k − E_(j−1): the spread of E bounds every window
        assert np.all(error.max(axis=0) - error.min(axis=0) <= lsb * (1 + 1e-9))
        assert np.all(np.abs(error) <= lsb / 2 * (1 + 1e-9))


def test_saturation_clamps_and_flags():
    block = sensor(n_runs=3, gyro_range_deg_s=50.0, accel_range_g=10.0)
    w = np.array([[math.radians(60), 0, 0], [math.radians(-70), 0, 0], [math.radians(40), 0, 0]])
    f = np.array([[0, 0, 5 * G], [0, 0, 5 * G], [0, -12 * G, 0]])
    out = constant(block, w, f)
    limit = math.radians(50)
    assert out["omega_meas"][-1, :, 0] == pytest.approx([limit, -limit, math.radians(40)], rel=1e-12)
    assert out["f_meas"][-1, 2, 1] == pytest.approx(-10 * G, rel=1e-12)
    assert out["saturated"][-1].tolist() == [True, True, True]
    calm = constant(sensor(gyro_range_deg_s=50.0, accel_range_g=10.0), (math.radians(49), 0, 0), (0, 0, 9 * G))
    assert not calm["saturated"].any()


def test_dead_band_and_threshold():
    small, large = 5 * units.DEG_H, 30 * units.DEG_H
    out = constant(sensor(n_runs=2, gyro_dead_band_deg_h=10.0), np.array([[small, 0, 0], [large, 0, 0]]))
    assert out["omega_meas"][-1, :, 0] == pytest.approx([0.0, large - 10 * units.DEG_H], rel=1e-12)
    out = constant(sensor(n_runs=2, gyro_threshold_deg_h=10.0), np.array([[small, 0, 0], [large, 0, 0]]))
    assert out["omega_meas"][-1, :, 0] == pytest.approx([0.0, large], rel=1e-12)
    out = constant(sensor(n_runs=2, accel_dead_band_ug=100.0, accel_threshold_ug=300.0),
                   f=np.array([[0, 0, 250e-6 * G], [0, 0, 500e-6 * G]]))
    assert out["f_meas"][-1, :, 2] == pytest.approx([0.0, 400e-6 * G], rel=1e-9)


# --- failures -------------------------------------------------------------------------------
def _failed(mode, **extra):
    block = sensor(failure_mode=mode, failure_sensor="gyro", failure_axis=2, failure_time_s=0.02,
                   failure_magnitude=0.01, seed=3, **extra)
    w = lambda t: np.array([[0.1, 0.2 + t, 0.3]])
    return drive(block, lambda t: np.array([[0.1 * t, 0.2 * t + t * t / 2, 0.3 * t]]),
                 lambda t: np.zeros((1, 3)), w, 10)


def test_failure_stuck_bias_step_noise_burst_dropout():
    healthy = _failed("none")
    before = slice(0, 4)  # samples ending at 0.005 … 0.02 (onset at 0.02: still healthy)
    for mode in ("stuck", "bias_step", "noise_burst", "dropout"):
        out = _failed(mode, failure_duration_s=0.02 if mode == "noise_burst" else 0.0)
        assert np.array_equal(out["dtheta"][before], healthy["dtheta"][before]), mode
        assert np.array_equal(out["dtheta"][:, :, [0, 2]], healthy["dtheta"][:, :, [0, 2]]), mode  # other axes
        y, y0 = out["dtheta"][:, 0, 1], healthy["dtheta"][:, 0, 1]
        if mode == "stuck":
            assert np.all(y[4:] == y0[3])
        elif mode == "bias_step":
            assert np.allclose(y[4:] - y0[4:], 0.01 * DT, rtol=1e-9)
        elif mode == "noise_burst":
            assert np.all(y[4:8] != y0[4:8]) and np.array_equal(y[8:], y0[8:])  # 0.02 s burst
        else:
            assert np.all(y[4:] == 0) and not out["valid"][4:].any() and out["valid"][:4].all()


# --- calibration draws and seeds -------------------------------------------------------------
def test_true_coefficients_are_drawn_uniformly_inside_the_uncertainty():
    block = ImuSensorBlock({}, n_runs=4000, seed=11)  # quasar3000
    bias = block.true_gyro.get("bias")[..., 0] / units.DEG_H
    assert np.all(np.abs(bias - 0.0112) <= 0.045)
    assert bias.mean() == pytest.approx(0.0112, abs=0.045 * 0.02)
    assert bias.var() == pytest.approx(0.045 ** 2 / 3, rel=0.04)
    sf = block.true_gyro.get("scale_factor")[..., 0] / 1e-6
    assert np.all(np.abs(sf) <= 13.187) and sf.std() > 13.187 / 2
    assert np.all(block.calibrated_gyro.get("bias") == 0.0112 * units.DEG_H)  # what the navigation side knows
    assert len(np.unique(bias[0])) == 3  # per axis


def test_the_navigation_side_gets_the_calibrated_values_and_flags_from_the_same_parameters():
    """SensorCorrection calls calibrated_banks on the same (resolved) parameters: the
    calibrated values, temperature laws and flags, never the true values."""
    p = resolve_parameters({"preset": "quasar3000", "accel_bias_ug_corrected": False})
    gyro, accel, uncertainty = calibrated_banks(p)
    assert gyro.get("bias")[0, 0, 0] == 0.0112 * units.DEG_H
    assert gyro.get("bias", 10.0)[0, 0, 0] == pytest.approx((0.0112 + 0.0032 * 10) * units.DEG_H)
    assert uncertainty["accel"][0, 0, ACCEL_LAYOUT["bias"]][0] == pytest.approx(173 * units.UG)
    assert accel.corrected["bias"] is False and gyro.corrected["scale_factor"] is True
    removed = accel.corrected_only()
    assert np.all(removed.get("bias") == 0) and np.all(accel.get("bias") == 350 * units.UG)
    assert gyro.active_terms() == {"bias", "scale_factor"}


def test_same_seed_is_bit_identical_and_different_seeds_differ():
    def outputs(seed):
        block = ImuSensorBlock({"gyro_arw_deg_rt_h": 0.1, "accel_vrw_m_s_rt_h": 0.05}, seed=seed)
        return block, constant(block, (0.1, 0, 0), (0, 0, -G), n=50)
    (a, oa), (b, ob), (c, oc) = outputs(7), outputs(7), outputs(8)
    for name in oa:
        assert np.array_equal(oa[name], ob[name]), name
    assert np.array_equal(a.true_gyro.value, b.true_gyro.value)
    assert not np.any(a.true_gyro.value[..., 0] == c.true_gyro.value[..., 0])
    assert not np.any(a.true_accel.value[..., 0] == c.true_accel.value[..., 0])
    assert not np.array_equal(oa["dtheta"], oc["dtheta"])


def test_run_of_a_batch_equals_the_single_run_with_its_seed():
    seeds = [3, 14, 15]
    batch = ImuSensorBlock({"gyro_bias_instability_deg_h": 0.5}, n_runs=3, seed=seeds)
    out = constant(batch, (0.1, 0.2, 0.3), (0, 0, -G), n=20)
    for i, s in enumerate(seeds):
        single = ImuSensorBlock({"gyro_bias_instability_deg_h": 0.5}, n_runs=1, seed=s)
        one = constant(single, (0.1, 0.2, 0.3), (0, 0, -G), n=20)
        assert np.array_equal(out["dtheta"][:, i], one["dtheta"][:, 0])
        assert np.array_equal(out["dv"][:, i], one["dv"][:, 0])


def test_a_noise_term_leaves_the_calibration_draws_unchanged():
    quiet = ImuSensorBlock({}, seed=4)
    noisy = ImuSensorBlock({"gyro_arw_deg_rt_h": 1.0, "accel_bias_instability_ug": 10.0}, seed=4)
    assert np.array_equal(quiet.true_gyro.value, noisy.true_gyro.value)
    assert np.array_equal(quiet.true_accel.value, noisy.true_accel.value)


# --- sampling ---------------------------------------------------------------------------------
def test_sample_interval_comes_from_the_epochs():
    block = sensor()
    block.start(0.0, np.zeros(3), np.zeros(3), np.zeros(3))
    out = block.step(0.0, np.zeros(3), np.zeros(3), np.zeros(3))  # source has not moved (Jacobi start)
    assert not out["valid"][0] and np.all(out["dtheta"] == 0)
    out = block.step(0.005, np.ones(3), np.ones(3), np.zeros(3))
    assert out["valid"][0] and np.all(out["dtheta"] == 1)
    with pytest.raises(ValueError, match=r"sample interval 0\.0099.* differs from the sample period .*0\.005 s"):
        block.step(0.015, np.ones(3), np.ones(3), np.zeros(3))
    held = sensor()   # a held epoch is no new sample, however long it is held
    held.start(0.0, np.zeros(3), np.zeros(3), np.zeros(3))
    for _ in range(50):
        out = held.step(0.0, np.ones(3), np.ones(3), np.zeros(3))
        assert not out["valid"][0] and np.all(out["dtheta"] == 0)


def test_the_first_sample_may_be_short_later_ones_may_not():
    """A 1 ms truth read by a 5 ms sensor under Jacobi coupling arrives at 4, 9, 14 ms: the
    first sample covers the 4 ms it has (an ideal sensor returns the input's increments,
    and its rate is the increment over 4 ms), later ones must be the period."""
    block = sensor()
    block.start(0.0, np.zeros(3), np.zeros(3), np.zeros(3))
    out = block.step(0.004, np.full(3, 2e-3), np.ones(3), np.zeros(3))
    assert out["valid"][0] and np.all(out["dtheta"] == 2e-3) and np.allclose(out["omega_meas"], 0.5, rtol=1e-12)
    out = block.step(0.009, np.full(3, 4e-3), np.ones(3), np.zeros(3))
    assert out["valid"][0] and np.allclose(out["dtheta"], 2e-3, rtol=1e-12) and out["t"][0] == 0.009
    with pytest.raises(ValueError, match=r"sample interval 0\.003.* differs from the sample period .*0\.005 s"):
        block.step(0.012, np.full(3, 5e-3), np.ones(3), np.zeros(3))


# --- presets and parameters ---------------------------------------------------------------------
def test_presets_are_complete_name_their_source_and_are_never_shared():
    names = set(default_parameters())
    assert set(preset_names()) >= {"quasar3000", "ariane5_class", "tactical_mems", "navigation_grade", "ideal"}
    for preset in preset_names():
        assert set(read_preset(preset)) == names, preset
        assert "Source" in preset_path(preset).read_text(), preset
    one = read_preset("quasar3000")
    one["gyro_bias_deg_h"] = 99.0
    assert read_preset("quasar3000")["gyro_bias_deg_h"] == 0.0112
    assert len(names) == 6 * len(COEFFICIENTS) + 40


def test_quasar3000_is_the_design_table():
    """DESIGN §5: gyro 0.0112 °/h, 0.0032 °/h/°C, 4.5e-2 °/h, 13.187 ppm, 3.164 ppm/°C,
    2.616 °/h; accelerometer 350 µg, 173 µg, 291 ppm; 200 Hz, 0.5 Hz, 1.5 °C, 24 °C."""
    q = default_parameters()
    assert (q["gyro_bias_deg_h"], q["gyro_bias_deg_h_t1"], q["gyro_bias_deg_h_uncertainty"]) == (0.0112, 0.0032, 0.045)
    assert (q["gyro_scale_factor_ppm_uncertainty"], q["gyro_scale_factor_ppm_t1"]) == (13.187, 3.164)
    assert q["gyro_random_max_deg_h"] == 2.616
    assert (q["accel_bias_ug"], q["accel_bias_ug_uncertainty"], q["accel_scale_factor_ppm_uncertainty"]) == (350.0, 173.0, 291.0)
    assert (q["sample_rate_hz"], q["temperature_rate_hz"], q["temperature_max_error_c"],
            q["temperature_reference_c"]) == (200.0, 0.5, 1.5, 24.0)
    assert (q["gyro_lsb_rad"], q["accel_lsb_m_s"]) == (math.pi * 2 ** -15, 0.04572)


def test_ariane5_class_carries_the_converted_random_walk_and_its_range():
    a = read_preset("ariane5_class")
    arw = uniform_max_to_random_walk(2.616 * units.DEG_H, 1 / 200) / units.DEG_RT_H
    assert a["gyro_arw_deg_rt_h"] == pytest.approx(arw, rel=1e-5) and a["gyro_random_max_deg_h"] == 0.0
    assert math.radians(a["gyro_range_deg_s"]) * 3.6 == pytest.approx(math.pi)  # the spin is 3.6 x the range


def test_preset_resolution():
    tactical = read_preset("tactical_mems")
    assert resolve_parameters({"preset": "tactical_mems"}) == tactical
    changed = resolve_parameters({"preset": "tactical_mems", "gyro_arw_deg_rt_h": 0.3})
    assert changed["gyro_arw_deg_rt_h"] == 0.3 and changed["accel_range_g"] == 10.0


@pytest.mark.parametrize("changes, message", [
    ({"gyro_arw_deg_rt_h": -0.1}, r"gyro_arw_deg_rt_h=-0\.1 is negative; it must be >= 0"),
    ({"accel_random_max_ug": -1.0}, r"accel_random_max_ug=-1\.0 is negative"),
    ({"gyro_range_deg_s": 0.0}, r"gyro_range_deg_s=0\.0 must be > 0"),
    ({"accel_range_g": -5.0}, r"accel_range_g=-5\.0 must be > 0"),
    ({"temperature_rate_hz": 0.3}, r"temperature_rate_hz=0\.3: its period must be a whole number of sample "
                                   r"intervals of sample_rate_hz=200\.0 \(sample_rate_hz / temperature_rate_hz = 666\.667"),
    ({"preset": "quasar9000"}, r"preset='quasar9000': unknown preset; valid presets are ariane5_class, ideal"),
    ({"gyro_bias_in_run_law": "quadratic"}, r"gyro_bias_in_run_law='quadratic': valid laws are constant, linear, asymptotic"),
    ({"gyro_bias_deg_h_uncertainty": -0.01}, r"gyro_bias_deg_h_uncertainty=-0\.01 is negative"),
    ({"bias_instability_tau_max_s": 0.5}, r"bias_instability_tau_max_s=0\.5 must be >= bias_instability_tau_min_s=1\.0"),
    ({"failure_mode": "explode"}, r"failure_mode='explode': valid modes are none, stuck"),
    ({"failure_axis": 4}, r"failure_axis=4: valid values are 1, 2, 3"),
    ({"gyro_wobble": 1.0}, r"unknown sensor parameter\(s\) gyro_wobble"),
])
def test_bad_parameters_are_refused_with_a_clear_message(changes, message):
    with pytest.raises(ValueError, match=message):
        ImuSensorBlock(changes)


def test_a_parameter_set_to_the_default_value_is_kept_over_the_preset():
    """The FMU passes on the parameters its importer set, whatever their value: a value
    equal to the quasar3000 start value must not fall back to the named preset's."""
    from imu_fmu.imu_sensor_slave import ImuSensor

    quasar, mems = read_preset("quasar3000"), read_preset("tactical_mems")
    assert quasar["gyro_bias_deg_h"] != mems["gyro_bias_deg_h"]

    def effective(assign_bias: bool) -> dict:
        slave = ImuSensor(instance_name="imu", resources=None)
        vr = {v.name: v.value_reference for v in slave.vars.values()}
        slave.set_string([vr["preset"]], ["tactical_mems"])
        if assign_bias:
            slave.set_real([vr["gyro_bias_deg_h"]], [quasar["gyro_bias_deg_h"]])
        slave.setup_experiment(0.0, None, None)
        slave.exit_initialization_mode()
        assert slave.failure is None, slave.failure
        return slave.adapter.block.parameters

    assert effective(assign_bias=True)["gyro_bias_deg_h"] == quasar["gyro_bias_deg_h"]
    assert effective(assign_bias=False)["gyro_bias_deg_h"] == mems["gyro_bias_deg_h"]


# --- the kernel's draws in hand, its checks, the ports' path --------------------------------------
@pytest.mark.parametrize("seed", [6, [6, 7]])
def test_uniform_error_reads_each_draw_of_its_stream_once_across_refills(seed):
    """e = 2m·u − m with u the stream's draws in order, over more samples than the block takes
    in hand at a time (IN_HAND), for one seed and one seed per run."""
    from imu_fmu.imu_sensor import IN_HAND, STREAMS
    from insfmu.numerics.random_streams import RandomStreams

    n_runs, samples, m = np.size(seed), 3 * IN_HAND + 7, 2.616 * units.DEG_H
    block = sensor(n_runs=n_runs, seed=seed, gyro_random_max_deg_h=2.616)
    out = constant(block, n=samples)
    reference = RandomStreams(seed, n_runs, STREAMS)
    reference.uniform("in_run", (3,)), reference.uniform("in_run", (3,))  # the triads' in-run amplitudes
    for k in range(samples):
        u, dt = reference.unit("gyro_uniform", (3,)), (k + 1) * DT - k * DT  # the epochs' interval
        assert np.array_equal(out["dtheta"][k], 0.0 + ((2.0 * m) * u - m) * dt), k


def test_step_before_start_is_refused():
    with pytest.raises(ValueError, match=r"call start\(\) before step\(\)"):
        sensor().step(0.005, np.zeros(3), np.zeros(3), np.zeros(3))


def test_the_ports_step_is_the_block_step():
    """ImuSensorPorts hands its input arrays to ImuSensorBlock.sample: the same outputs as
    ImuSensorBlock.step given lists, stale epochs and refills included, and the same errors."""
    from imu_fmu.ports import ImuSensorPorts
    from insfmu.fmi.ports import PortArrays

    changes = {"gyro_arw_deg_rt_h": 0.3, "accel_bias_instability_ug": 30.0, "gyro_random_max_deg_h": 2.0}
    defaults = {name: value for name, (value, *_) in ImuSensorPorts.parameters().items()}
    adapter = ImuSensorPorts({**defaults, **changes, "seed": 8}, set(changes), 1, 0.0, None)
    block = ImuSensorBlock(changes, seed=8)
    inputs = PortArrays(ImuSensorPorts.inputs, 1)
    epochs = [k * DT for k in range(400)]
    epochs[50:50] = [epochs[49]] * 3  # the source does not move for three steps
    for k, t in enumerate(epochs):
        theta, nu, omega = [0.1 * t, -0.2 * t, 0.3 * t * t], [9.8 * t, 0.0, -t], [0.1, -0.2, 0.6 * t]
        inputs.views["theta_b"][0], inputs.views["nu_b"][0], inputs.views["omega_ib_b"][0] = theta, nu, omega
        inputs.views["t_in"][0] = t
        if k == 0:
            got, expected = adapter.start(inputs.views), block.start(t, theta, nu, omega)
        else:
            got, expected = adapter.step(t - DT, DT, inputs.views), block.step(t, theta, nu, omega)
        for name in expected:
            assert np.array_equal(got[name], expected[name]), (k, name)
    inputs.views["t_in"][0] = epochs[-1] + 2 * DT
    with pytest.raises(ValueError, match=r"sample interval 0\.0099.* differs from the sample period"):
        adapter.step(epochs[-1], DT, inputs.views)


def test_a_drawn_quantiser_residue_is_uniform_in_half_an_lsb_and_the_seeds():
    """quantiser_residue_drawn: r_0 of each axis and run uniform in ±q/2 (Kolmogorov-Smirnov against
    U(−q/2, q/2) over 2000 runs), the same for a run's seed in any batch; false: zero."""
    q_g, q_a = 1e-4, 0.04572
    parameters = {"preset": "quasar3000", "gyro_lsb_rad": q_g, "accel_lsb_m_s": q_a, "quantiser_residue_drawn": True}
    block = ImuSensorBlock(parameters, n_runs=2000, seed=list(range(2000)))
    for residual, q in ((block.gyro.initial_residual, q_g), (block.accel.initial_residual, q_a)):
        assert np.abs(residual).max() <= q / 2
        assert kstest(residual.ravel(), "uniform", args=(-q / 2, q)).pvalue > 1e-3
    alone = ImuSensorBlock(parameters, n_runs=1, seed=[7])
    np.testing.assert_array_equal(alone.gyro.initial_residual[0], block.gyro.initial_residual[7])
    zero = ImuSensorBlock({**parameters, "quantiser_residue_drawn": False}, n_runs=3, seed=[0, 1, 2])
    assert not zero.gyro.initial_residual.any() and not zero.accel.initial_residual.any()
    with pytest.raises(ValueError, match="quantiser_residue_drawn='yes'"):
        ImuSensorBlock({**parameters, "quantiser_residue_drawn": "yes"})
