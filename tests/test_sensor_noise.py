"""Random errors of the ImuSensor: the uniform dynamic error's bounds and variance, and the
Allan deviation (allantools) of long static outputs for each IEEE 952 term, averaged over
runs of one batch (the block's run axis gives independent runs at the cost of one)."""
import math

import allantools
import numpy as np
import pytest

from imu_fmu import units
from imu_fmu.imu_sensor import ImuSensorBlock
from imu_fmu.noise import (
    FLICKER_FLOOR, gauss_markov_allan_variance, random_walk_to_uniform_max, uniform_max_to_random_walk)


def static_rates(n_runs, samples, rate_hz, seed=1, **changes):
    """omega_meas and f_meas of a static ISA (no input), (samples, N, 3) each."""
    block = ImuSensorBlock({"preset": "ideal", "sample_rate_hz": rate_hz, "temperature_rate_hz": rate_hz,
                            **changes}, n_runs=n_runs, seed=seed)
    zero = np.zeros((n_runs, 3))
    block.start(0.0, zero, zero, zero)
    gyro, accel = np.empty((samples, n_runs, 3)), np.empty((samples, n_runs, 3))
    for k in range(samples):
        out = block.step((k + 1) / rate_hz, zero, zero, zero)
        gyro[k], accel[k] = out["omega_meas"], out["f_meas"]
    return gyro, accel


def allan(series, rate_hz, taus):
    """Overlapping Allan deviation of rate series (samples, runs, axes), the variance averaged
    over runs and axes."""
    flat = series.reshape(series.shape[0], -1)
    variances = []
    for column in flat.T:
        t, adev, _, _ = allantools.oadev(column, rate=rate_hz, data_type="freq", taus=taus)
        variances.append(adev ** 2)
    return t, np.sqrt(np.mean(variances, axis=0))


def slope(taus, sigma):
    return np.polyfit(np.log(taus), np.log(sigma), 1)[0]


def test_uniform_error_stays_inside_max_with_variance_max2_over_3():
    m_g, m_a = 2.616, 50.0  # °/h, µg
    gyro, accel = static_rates(20, 3000, 200.0, gyro_random_max_deg_h=m_g, accel_random_max_ug=m_a)
    for data, m in ((gyro, m_g * units.DEG_H), (accel, m_a * units.UG)):
        assert np.abs(data).max() <= m
        assert np.abs(data).max() > 0.999 * m
        assert data.mean() == pytest.approx(0.0, abs=0.01 * m)
        assert data.var() == pytest.approx(m * m / 3, rel=0.02)  # 180 000 draws: 0.2 % standard error


def test_angle_random_walk_allan_slope_minus_half_and_sigma_1s_equals_n():
    n = 0.5  # °/√h
    gyro, _ = static_rates(10, 10000, 100.0, gyro_arw_deg_rt_h=n)
    taus = np.array([0.05, 0.1, 0.3, 1.0, 3.0, 10.0])
    t, sigma = allan(gyro, 100.0, taus)
    n_si = n * units.DEG_RT_H
    assert sigma[t == 1.0][0] == pytest.approx(n_si, rel=0.05)
    assert slope(t, sigma) == pytest.approx(-0.5, abs=0.03)


def test_velocity_random_walk_sigma_1s():
    vrw = 0.06  # m/s/√h
    _, accel = static_rates(10, 5000, 100.0, accel_vrw_m_s_rt_h=vrw)
    t, sigma = allan(accel, 100.0, np.array([0.1, 1.0, 5.0]))
    assert sigma[1] == pytest.approx(vrw / 60, rel=0.05)
    assert slope(t, sigma) == pytest.approx(-0.5, abs=0.05)


def test_uniform_error_and_its_converted_random_walk_have_the_same_allan_deviation():
    """IEEE 952 C.1.1: ±m uniform per sample at τ0 ≡ N = m√(τ0/3)."""
    m = 2.616 * units.DEG_H
    assert random_walk_to_uniform_max(uniform_max_to_random_walk(m, 0.005), 0.005) == pytest.approx(m)
    gyro, _ = static_rates(10, 10000, 200.0, gyro_random_max_deg_h=2.616)
    t, sigma = allan(gyro, 200.0, np.array([1.0, 5.0]))
    assert sigma == pytest.approx(uniform_max_to_random_walk(m, 0.005) / np.sqrt(t), rel=0.06)


def test_rate_random_walk_allan_slope_plus_half_and_sigma_3s_equals_k():
    k = 2.0  # °/h/√h
    gyro, _ = static_rates(20, 20000, 10.0, gyro_rrw_deg_h_rt_h=k)
    taus = np.array([3.0, 10.0, 30.0, 100.0])
    t, sigma = allan(gyro, 10.0, taus)
    k_si = k * units.DEG_H_RT_H
    assert sigma[0] == pytest.approx(k_si, rel=0.08)
    assert slope(t, sigma) == pytest.approx(0.5, abs=0.07)


def test_bias_instability_floor_is_0664_b():
    b = 1.0  # °/h
    gyro, _ = static_rates(20, 20000, 10.0, gyro_bias_instability_deg_h=b,
                           bias_instability_tau_min_s=0.1, bias_instability_tau_max_s=100.0)
    taus = np.array([1.0, 2.0, 5.0, 10.0, 20.0])
    t, sigma = allan(gyro, 10.0, taus)
    floor = FLICKER_FLOOR * b * units.DEG_H
    assert FLICKER_FLOOR == pytest.approx(0.664, abs=5e-4)
    assert sigma / floor == pytest.approx(np.ones(len(t)), abs=0.1)  # the floor, within 10 %
    assert abs(slope(t, sigma)) < 0.06  # flat


def test_bias_instability_model_is_flat_in_theory():
    """The Gauss-Markov sum's analytic Allan deviation is within 5 % of 0.664 B over
    [10 τ_min, τ_max/5] (the tolerance the floor test relies on)."""
    times = np.geomspace(0.1, 100.0, 7)
    variance = math.log(10 ** 0.5) / math.pi  # B = 1, two per decade
    tau = np.geomspace(1.0, 20.0, 30)
    sigma = np.sqrt(sum(gauss_markov_allan_variance(variance, T, tau) for T in times))
    assert np.all(np.abs(sigma / FLICKER_FLOOR - 0.975) < 0.03)


def test_bias_instability_steps_exactly_over_irregular_sample_intervals():
    """x_(k+1) = φ·x_k + σ√(1 − φ²)·z with φ = e^(−Δt/T) of each sample's own interval Δt
    (within the interval tolerance of the period), bias Σ_j x_j at the sample's start: more
    distinct intervals than the block keeps decay factors for (DECAY_ROWS), to the bit."""
    from imu_fmu.imu_sensor import DECAY_ROWS, STREAMS
    from insfmu.numerics.random_streams import RandomStreams

    block = ImuSensorBlock({"preset": "ideal", "gyro_bias_instability_deg_h": 1.0}, seed=12)
    epochs = np.cumsum([0.0] + [0.005 * (1 + 5e-7 * ((k % 90) - 45) / 45) for k in range(3 * DECAY_ROWS)])
    assert len(set(np.diff(epochs).tolist())) > DECAY_ROWS
    zero = np.zeros(3)
    block.start(epochs[0], zero, zero, zero)
    reference = RandomStreams(12, 1, STREAMS)
    reference.uniform("in_run", (3,)), reference.uniform("in_run", (3,))
    times, sigma = block.gyro.bias_times, block.gyro.bias_sigma[0]
    x = sigma * reference.normal("gyro_bias_instability", (3, len(times)))[0]
    for last, t in zip(epochs[:-1], epochs[1:]):
        dt = t - last
        out = block.step(t, zero, zero, zero)
        assert np.array_equal(out["dtheta"][0], 0.0 + np.sum(x, axis=1) * dt)
        phi = np.exp(-dt / times)
        z = reference.normal("gyro_bias_instability", (3 * len(times),))[0].reshape(3, len(times))
        x = phi * x + (sigma * np.sqrt(1.0 - phi ** 2)) * z
