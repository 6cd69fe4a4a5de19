"""ImuSensor: the numba kernel (:class:`imu_fmu.imu_sensor.ImuSensorBlock`) against the numpy
reference (:mod:`imu_fmu.imu_sensor_reference`) on the same inputs, over every preset, bias law,
failure mode, quantiser, input limits, temperature bump, saturation and seeds.

Tolerance: none. The reference adds the terms in the kernel's order, evaluates the output
models with the same functions and takes numpy's exp, so every output agrees bit for bit
(compared by their bytes: even the sign of a zero, and NaN, would show)."""
import math

import numpy as np
import pytest

from imu_fmu.calibration import COEFFICIENTS
from imu_fmu.imu_sensor import OUTPUTS, ImuSensorBlock
from imu_fmu.imu_sensor_reference import ImuSensorReference
from imu_fmu.presets import preset_names

N_RUNS, SAMPLES, DT = 3, 300, 0.005  # the presets' 200 Hz
SEEDS = [11, 12, 13]
#: the bump inside the 1.5 s of a case, read at 20 Hz: the temperature laws see T move
WARM = {"temperature_bump_c": 5.0, "temperature_bump_time_s": 0.75, "temperature_bump_width_s": 0.3,
        "temperature_rate_hz": 20.0}
#: every noise term of both triads
NOISY = {"gyro_random_max_deg_h": 3.0, "gyro_arw_deg_rt_h": 0.5, "gyro_bias_instability_deg_h": 2.0,
         "gyro_rrw_deg_h_rt_h": 30.0, "accel_random_max_ug": 80.0, "accel_vrw_m_s_rt_h": 0.1,
         "accel_bias_instability_ug": 50.0, "accel_rrw_ug_rt_h": 400.0}
#: every output-model coefficient with an uncertainty (drawn true values) and a cubic temperature law
EVERY_TERM = {c.name + suffix: value for c in COEFFICIENTS
              for suffix, value in (("", 2.0), ("_uncertainty", 1.0), ("_t1", 0.5), ("_t2", 0.05), ("_t3", 0.005))}
#: dead band and threshold of the order of the motion's rates and forces, both triads
LIMITS = {"gyro_dead_band_deg_h": 10000.0, "gyro_threshold_deg_h": 25000.0, "accel_dead_band_ug": 50000.0,
          "accel_threshold_ug": 120000.0}


def motion(n_runs=N_RUNS, scale=1.0):
    """θ_b(t), ν_b(t), ω_ib_b(t) (N, 3) of a rate and specific force that vary in time, differ per
    run and cross zero: ω = w0 + w1·sin(Ωt + φ), f = a0 + a1·cos(Ω₂t), θ and ν their integrals."""
    runs = 1.0 + 0.3 * np.arange(n_runs)[:, None]
    w0, w1 = scale * runs * np.array([0.2, -0.1, 0.05]), scale * runs * np.array([0.5, 0.3, -0.4])
    a0, a1 = scale * runs * np.array([1.0, -2.0, 9.8]), scale * runs * np.array([15.0, 4.0, -6.0])
    big, small, phase = 2 * math.pi * 1.3, 2 * math.pi * 0.7, np.array([0.0, 1.0, 2.0])
    omega = lambda t: w0 + w1 * np.sin(big * t + phase)
    theta = lambda t: w0 * t - w1 / big * (np.cos(big * t + phase) - np.cos(phase))
    nu = lambda t: a0 * t + a1 / small * np.sin(small * t)
    return theta, nu, omega


def run_both(parameters, seed=SEEDS, t0=0.0, first=DT, held=(), samples=SAMPLES, scale=1.0):
    """Step the block and the reference through the same epochs (t0, t0 + first, then every DT;
    the samples in ``held`` repeated, a held input): every output of both, stacked."""
    n_runs = len(seed) if isinstance(seed, list) else N_RUNS
    block = ImuSensorBlock(parameters, n_runs=n_runs, seed=seed)
    reference = ImuSensorReference(block, seed)
    theta, nu, omega = motion(n_runs, scale)
    epochs = [t0 + first + k * DT for k in range(samples)]
    for k in sorted(held, reverse=True):
        epochs.insert(k, epochs[k])
    rows = {"block": [], "reference": []}
    for name, model in (("block", block), ("reference", reference)):
        model.start(t0, theta(t0), nu(t0), omega(t0))
        for t in epochs:
            rows[name].append({key: np.copy(v) for key, v in model.step(t, theta(t), nu(t), omega(t)).items()})
    return ({key: np.array([r[key] for r in rows[name]]) for key in OUTPUTS} for name in ("block", "reference"))


def assert_bit_identical(parameters, **options):
    block, reference = run_both(parameters, **options)
    for name in OUTPUTS:
        assert block[name].dtype == reference[name].dtype, name
        assert block[name].tobytes() == reference[name].tobytes(), \
            f"{name}: first difference at sample {np.argwhere(block[name] != reference[name])[:1].tolist()}"
    return block


@pytest.mark.parametrize("preset", preset_names())
def test_every_preset_agrees_bit_for_bit(preset):
    out = assert_bit_identical({"preset": preset, **WARM})
    assert out["valid"].all()


@pytest.mark.parametrize("law", ["constant", "linear", "asymptotic"])
def test_every_in_run_bias_law_agrees(law):
    """Without a quantiser: its rounding would hide an error below one LSB."""
    assert_bit_identical({"preset": "ideal", **WARM, "gyro_bias_in_run_law": law, "gyro_bias_in_run_deg_h": 50.0,
                          "gyro_bias_in_run_time_s": 0.7, "accel_bias_in_run_law": law,
                          "accel_bias_in_run_ug": 500.0, "accel_bias_in_run_time_s": 0.4})


@pytest.mark.parametrize("mode", ["stuck", "bias_step", "noise_burst", "dropout"])
@pytest.mark.parametrize("sensor,axis,duration", [("gyro", 2, 0.5), ("accel", 0, 0.0)])
def test_every_failure_mode_agrees(mode, sensor, axis, duration):
    magnitude = 0.05 if sensor == "gyro" else 2.0
    failure = {"failure_mode": mode, "failure_sensor": sensor, "failure_axis": axis, "failure_time_s": 0.4,
               "failure_duration_s": duration, "failure_magnitude": magnitude}
    out = assert_bit_identical({"preset": "tactical_mems", **failure})
    healthy = assert_bit_identical({"preset": "tactical_mems"})
    name = "dtheta" if sensor == "gyro" else "dv"
    assert not np.array_equal(out[name], healthy[name])  # the failure acts within the case
    assert out["valid"].all() != (mode == "dropout")


def test_an_axis_stuck_from_the_first_sample_agrees():
    """No healthy increment to hold yet: the block passes the output unchanged."""
    assert_bit_identical({"preset": "tactical_mems", "failure_mode": "stuck", "failure_axis": 0, "failure_time_s": 0.0})


@pytest.mark.parametrize("mode", ["stuck", "bias_step"])
def test_failures_after_a_start_time_that_is_not_zero_agree(mode):
    """The block times a bias step from the start time and a stuck axis from the epoch."""
    assert_bit_identical({"preset": "quasar3000", "failure_mode": mode, "failure_axis": 1, "failure_time_s": 0.6,
                          "failure_magnitude": 0.05}, t0=0.3)


@pytest.mark.parametrize("drawn", [False, True])
@pytest.mark.parametrize("lsb", ["on", "off", "some axes"])
def test_the_quantiser_on_off_and_on_some_axes_agrees(lsb, drawn):
    gyro_lsb = {"on": 1e-4, "off": 0.0, "some axes": np.array([1e-4, 0.0, 3e-4])}[lsb]
    accel_lsb = {"on": 0.04572, "off": 0.0, "some axes": np.array([0.0, 0.01, 0.04572])}[lsb]
    assert_bit_identical({"preset": "quasar3000", "gyro_lsb_rad": gyro_lsb, "accel_lsb_m_s": accel_lsb,
                          "quantiser_residue_drawn": drawn, **NOISY})


def test_input_limits_agree():
    out = assert_bit_identical({"preset": "quasar3000", **LIMITS})
    assert np.any(out["dtheta"] == 0.0) and np.any(out["dv"] == 0.0)  # the limits bite


def test_every_output_model_term_at_a_moving_temperature_agrees():
    assert_bit_identical({"preset": "ideal", **EVERY_TERM, **WARM})


def test_an_optical_gyro_agrees():
    assert_bit_identical({"preset": "ideal", **EVERY_TERM, **WARM, "gyro_optical": True})


def test_a_bump_at_a_different_time_in_each_run_agrees():
    assert_bit_identical({"preset": "navigation_grade", **WARM, "temperature_bump_time_s": np.array([0.3, 0.75, 1.2])})


def test_every_noise_term_agrees_with_one_seed_for_all_runs():
    assert_bit_identical({"preset": "ideal", **NOISY}, seed=5)


@pytest.mark.parametrize("term", sorted(NOISY))
def test_each_noise_term_alone_at_rest_agrees(term):
    """At rest the output is the term itself: a change of its last bits would show."""
    out = assert_bit_identical({"preset": "ideal", term: NOISY[term]}, scale=0.0)
    assert np.any(out["dtheta" if term.startswith("gyro") else "dv"])


def test_saturation_agrees():
    out = assert_bit_identical({"preset": "quasar3000", **NOISY, "gyro_range_deg_s": 30.0, "accel_range_g": 3.0},
                               scale=1.5)
    assert out["saturated"].any() and not out["saturated"].all()


def test_a_short_first_sample_and_a_held_input_agree():
    out = assert_bit_identical({"preset": "tactical_mems", **NOISY, **WARM}, t0=0.0123, first=0.4 * DT,
                               held=(0, 57))
    assert out["valid"].shape == (SAMPLES + 2, N_RUNS) and out["valid"].all(axis=1).sum() == SAMPLES

