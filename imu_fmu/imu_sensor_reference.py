"""Reference model of the ImuSensor sample: plain numpy over N runs, one function per step.

Open this module first: it is the output model of :mod:`imu_fmu.imu_sensor` written as the
physics reads, and the block's numba kernel (``imu_sensor._step``, packed arrays and offset
constants) implements it; ``tests/test_imu_sensor_reference.py`` checks that the two give the
same numbers, bit for bit, over every preset, bias law, failure mode and limit. The reference
is slow (numpy calls per term) and is not used by the FMUs.

A sample [t_prev, t] of the inputs θ_b = ∫ω_ib_b dt, ν_b = ∫f_b dt and ω_ib_b gives the
increments Δθ, Δν, Δω and the sample means ω̄ = Δθ/Δt, f̄ = Δν/Δt, ᾱ = Δω/Δt. Per triad
(gyro, accelerometer) and axis k, with T the true temperature at t:

1. :func:`input_limits`: dead band, then threshold, on each sensor's own input
   (:mod:`imu_fmu.limits`, source §4.3.6);
2. :func:`deterministic_errors`: the rate error e of the gyro model (IEEE Std 952/517, source
   Eq. 47, :mod:`imu_fmu.gyro_model`) and of the accelerometer model (IEEE Std 1293, source
   Eq. 49, :mod:`imu_fmu.accelerometer_model`) with the run's true coefficients at T
   (:mod:`imu_fmu.calibration`, :mod:`imu_fmu.temperature`); :func:`in_run_increment`, the exact
   integral of the in-run bias law over the sample (source §4.5);
3. random errors (:mod:`imu_fmu.noise`): :func:`uniform_error`, :func:`bias_instability`,
   :func:`rate_random_walk` on the rate, :func:`white_noise` on the increment;
4. :func:`failure_rate`: a failure's bias step or noise burst (:mod:`imu_fmu.failures`);
5. :func:`saturate`: the measurement range (:mod:`imu_fmu.limits`);
6. :func:`quantise`: whole LSBs with the residual carried (:mod:`imu_fmu.quantisation`);
7. :func:`failure_output`: a failure's stuck axis or dropout (:mod:`imu_fmu.failures`);

so that Δθ_out = Δθ_in + (e + e_uniform + e_instability + e_rrw)·Δt + ∫b_in-run + N·√Δt·z
+ e_failure·Δt, then clamped, quantised, stuck or dropped. The thermometer (:func:`true_temperature`,
:func:`temperature_reading`) reads T every ``sample_rate_hz / temperature_rate_hz`` samples.

The terms are added one at a time in the order above: floating-point addition is not
associative, and this is the kernel's order. The draws are the block's:
:class:`ImuSensorReference` draws from its own :class:`insfmu.numerics.random_streams.RandomStreams`,
seeded as the block, per sample what the kernel reads per sample (a stream of a term that is
on in some run is drawn every sample, whether or not a failure is active). The draws made when
the block is built (true coefficients, in-run amplitudes) are read from the block; the
bias-instability processes' stationary start is drawn again, which keeps that stream in step.

Where today's behaviour departs from the block's docstrings, the reference follows the
behaviour (and says so): failure bias step and noise burst are timed from the start time,
stuck and dropout from the epoch (:func:`is_failed`); a dropout zeroes the failed axes only.

Public: :class:`ImuSensorReference` and the step functions above.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from imu_fmu.accelerometer_model import accel_error
from imu_fmu.calibration import real_parameter
from imu_fmu.failures import FailureInjection
from imu_fmu.gyro_model import gyro_rate_error
from imu_fmu.imu_sensor import STREAMS
from imu_fmu.noise import bias_instability_processes
from imu_fmu.temperature import TemperatureProfile
from insfmu.numerics.random_streams import RandomStreams

SENSORS = ("gyro", "accel")


# --- temperature (imu_fmu.temperature) --------------------------------------------------------
def true_temperature(profile: TemperatureProfile, t: float) -> np.ndarray:
    """T(t) = T_set + ΔT_bump·exp(−½((t − t_bump)/w)²) [°C], (N,) (source §6.1.2)."""
    x = (t - profile.bump_time) / profile.bump_width
    return profile.setpoint + profile.bump * np.exp(-0.5 * x * x)


def temperature_reading(temperature: np.ndarray, max_error: np.ndarray, u: np.ndarray) -> np.ndarray:
    """A thermometer reading T + e_max·(2u − 1), u uniform in [0, 1) (source §6.1.2)."""
    return temperature + max_error * (2.0 * u - 1.0)


# --- step 1: input mechanism (imu_fmu.limits) -------------------------------------------------
def input_limits(x: np.ndarray, dead_band: np.ndarray, threshold: np.ndarray) -> np.ndarray:
    """The input a sensor passes on, source §4.3.6: dead band d, x_d = sgn(x)·max(|x| − d, 0);
    then threshold h, x_d where |x_d| ≥ h, else 0."""
    passed = np.sign(x) * np.maximum(np.abs(x) - dead_band, 0.0)
    return np.where(np.abs(passed) < threshold, 0.0, passed)


# --- step 2: deterministic errors -------------------------------------------------------------
def deterministic_errors(gyro_coefficients: np.ndarray, accel_coefficients: np.ndarray, omega_own: np.ndarray,
                         f_own: np.ndarray, omega_ib_b: np.ndarray, f_b: np.ndarray, alpha_ib_b: np.ndarray,
                         optical: bool, gyro_terms: frozenset, accel_terms: frozenset) -> tuple[np.ndarray, np.ndarray]:
    """The rate errors (e_gyro, e_accel), (N, 3) each, of the output models at the sample means.

    Gyro: IEEE Std 952/517 with the source's Eq. 47 (:mod:`imu_fmu.gyro_model`),
    e_k = B + (S + A·sgn ω_k)·ω_k + K2·ω_k² + K3·ω_k³ + M·ω_j,l + D·f + D₂·f⊗f + I·ω_j·ω_l;
    accelerometer: IEEE Std 1293, source Eq. 49 (:mod:`imu_fmu.accelerometer_model`),
    e_k = K0 + (K1 + A·sgn a_i)·a_i + K2·a_i² + K3·a_i³ + δo·a_p − δp·a_o + Kip·a_i·a_p
    + Kio·a_i·a_o + P·α_o + R·ω_i·ω_p. The own-axis inputs ``omega_own``, ``f_own`` are those
    after the input limits; the coefficients are the true ones at the true temperature.
    """
    e_gyro = gyro_rate_error(gyro_coefficients, omega_ib_b, f_b, optical, omega_own, gyro_terms)
    e_accel = accel_error(accel_coefficients, f_b, omega_ib_b, alpha_ib_b, f_own, accel_terms)
    return e_gyro, e_accel


def in_run_increment(law: str, amplitude: np.ndarray, time: np.ndarray, t_start: float, t_end: float) -> np.ndarray:
    """∫ b(t) dt over the sample [t_start, t_end] (times since the start time) of the in-run bias
    (source §4.5, "constant, linear or asymptotic"): constant A·Δt; linear A/T·½(t_e² − t_s²);
    asymptotic A·(Δt − T·(e^(−t_s/T) − e^(−t_e/T)))."""
    if law == "constant":
        return amplitude * (t_end - t_start)
    if law == "linear":
        return amplitude / time * 0.5 * (t_end * t_end - t_start * t_start)
    return amplitude * ((t_end - t_start) - time * (np.exp(-t_start / time) - np.exp(-t_end / time)))


# --- step 3: random errors (imu_fmu.noise, IEEE Std 952 Annex C) ------------------------------
def uniform_error(maximum: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The source's dynamic error (§5.2), uniform in ±m: 2m·u − m, u uniform in [0, 1)."""
    return 2.0 * maximum * u - maximum


def bias_instability(state: np.ndarray, sigma: np.ndarray, phi: np.ndarray,
                     z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(bias, next state) of the Gauss-Markov processes x_j (N, 3, J) that approximate a bias
    instability (:func:`imu_fmu.noise.bias_instability_processes`): the bias over the sample is
    Σ_j x_j at its start; x_j ← φ_j·x_j + σ_j·√(1 − φ_j²)·z, φ_j = e^(−Δt/T_j)."""
    return state.sum(axis=-1), phi * state + (sigma * np.sqrt(1.0 - phi ** 2)) * z


def rate_random_walk(start: np.ndarray, k: np.ndarray, dt: float, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rate error, end value) of the rate random walk K: b_end = b_start + K·√Δt·z; the rate
    error over the sample is the mean of its end values, ½(b_start + b_end)."""
    end = start + k * math.sqrt(dt) * z
    return 0.5 * (start + end), end


def white_noise(random_walk: np.ndarray, dt: float, z: np.ndarray) -> np.ndarray:
    """Angle / velocity random walk N on the increment: N·√Δt·z."""
    return random_walk * math.sqrt(dt) * z


# --- steps 4 and 7: failures (imu_fmu.failures) -----------------------------------------------
def is_failed(failure: FailureInjection, t: float) -> bool:
    """Whether a sample ending at t is failed: t_f < t ≤ t_f + d (d = 0: no end).

    Today's block passes t since the start time for the bias step and the burst, and the
    epoch for stuck and dropout (the same when the start time is 0)."""
    if failure.mode == "none" or t <= failure.onset:
        return False
    return failure.duration == 0 or t <= failure.onset + failure.duration


def failure_rate(failure: FailureInjection, t_end: float, z: np.ndarray | None, n_runs: int) -> np.ndarray | None:
    """The rate a failure adds before range and quantisation, on its axes (0 off them), or None:
    bias step, its magnitude; noise burst, magnitude·z (z the ``failure`` stream's draw)."""
    if failure.mode not in ("bias_step", "noise_burst") or not is_failed(failure, t_end):
        return None
    rate = failure.magnitude if failure.mode == "bias_step" else failure.magnitude * z
    return np.where(failure.axes, rate, 0.0) * np.ones((n_runs, 1))


def failure_output(failure: FailureInjection, t: float, increment: np.ndarray,
                   last_healthy: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """The failed triad's final increment and whether the sample is valid: ``stuck``, the failed
    axes repeat the last healthy increment (pass unchanged while there is none); ``dropout``,
    the failed axes output 0 and the sample is not valid."""
    if not is_failed(failure, t):
        return increment, True
    if failure.mode == "stuck" and last_healthy is not None:
        return np.where(failure.axes, last_healthy, increment), True
    if failure.mode == "dropout":
        return np.where(failure.axes, 0.0, increment), False
    return increment, True


# --- steps 5 and 6: range and quantiser -------------------------------------------------------
def saturate(increment: np.ndarray, measurement_range: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(increment clamped to ±R·Δt, which elements were clamped): the rate is limited to the
    measurement range R (source §4.3.6); NaN passes and is flagged."""
    limit = measurement_range * dt
    clamped = np.clip(increment, -limit, limit)
    return clamped, clamped != increment


def quantise(increment: np.ndarray, residual: np.ndarray, lsb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(output, residual) of :mod:`imu_fmu.quantisation`: n = rint((Δ + r)/q), out = n·q,
    r ← Δ + r − out; an axis with q = 0 passes Δ + r."""
    on = lsb > 0
    total = increment + residual
    out = np.where(on, np.rint(total / np.where(on, lsb, 1.0)) * lsb, total)
    return out, total - out


# --- the sensor ------------------------------------------------------------------------------
class _Noise:
    """The random processes of one triad and where they stand: which terms are on (in some run),
    the bias-instability processes (σ_j, T_j, state), the rate-random-walk value, the quantiser
    residual."""

    def __init__(self, triad, tau_min: float, tau_max: float, streams: RandomStreams):
        self.uniform, self.white = bool(np.any(triad.random_max)), bool(np.any(triad.white))
        self.rrw = bool(np.any(triad.rate_random_walk))
        self.instability = bool(np.any(triad.instability))
        if self.instability:
            self.times, self.sigma = bias_instability_processes(triad.instability, tau_min, tau_max)
            self.state = self.sigma * streams.normal(f"{triad.sensor}_bias_instability", (3, self.times.shape[0]))
        self.rrw_value = np.zeros_like(triad.range)
        self.quantiser = bool(np.any(triad.lsb > 0))
        self.residual = triad.initial_residual.copy()


class ImuSensorReference:
    """The ImuSensor of ``block`` (an :class:`imu_fmu.imu_sensor.ImuSensorBlock`) in plain numpy.

    Parameters
    ----------
    block : ImuSensorBlock
        Gives the parameters and the construction draws: true coefficients (``true_gyro``,
        ``true_accel``), triads (``gyro``, ``accel``: in-run amplitudes, noise, limits, LSB),
        ``profile``, ``failure``, ``reference_temperature``, ``parameters``.
    seed : int or sequence of N ints
        The block's seed: the reference's streams then draw the block's numbers.

    :meth:`start` and :meth:`step` take and return what the block's do (outputs: the names of
    :data:`imu_fmu.imu_sensor.OUTPUTS`). The reference does not check the sample interval.
    """

    def __init__(self, block, seed: int | Sequence[int]):
        self.block, self.n_runs = block, block.n_runs
        self.streams = RandomStreams(seed, block.n_runs, STREAMS)
        p = block.parameters
        tau = float(p["bias_instability_tau_min_s"]), float(p["bias_instability_tau_max_s"])
        self.triads = {"gyro": block.gyro, "accel": block.accel}
        self.noise = {s: _Noise(self.triads[s], *tau, self.streams) for s in SENSORS}
        self.reading_every = int(round(float(p["sample_rate_hz"]) / float(p["temperature_rate_hz"])))
        self.max_error = real_parameter(p, "temperature_max_error_c", (block.n_runs,))
        shape = (block.n_runs, 3)
        self.outputs = {"dtheta": np.zeros(shape), "dv": np.zeros(shape), "omega_meas": np.zeros(shape),
                        "f_meas": np.zeros(shape), "temperature_measured": np.zeros(block.n_runs),
                        "temperature_true": np.zeros(block.n_runs), "saturated": np.zeros(block.n_runs, bool),
                        "valid": np.zeros(block.n_runs, bool), "t": np.zeros(block.n_runs)}

    def start(self, t0: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray) -> dict:
        """Hold the inputs at the start time t0 and take the first temperature reading."""
        self.t0 = self.epoch = float(t0)
        self.theta, self.nu, self.omega = (np.array(x, float).reshape(self.n_runs, 3)
                                           for x in (theta_b, nu_b, omega_ib_b))
        self.samples, self.last_healthy = 0, None
        temperature = true_temperature(self.block.profile, self.t0)
        self.measured = temperature_reading(temperature, self.max_error, self.streams.unit("temperature"))
        o = self.outputs
        o["temperature_true"][:], o["temperature_measured"][:], o["t"][:] = temperature, self.measured, self.t0
        o["valid"][:] = False
        return o

    def step(self, t: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray) -> dict:
        """The sample ending at the source epoch t (module docstring, steps 1-7)."""
        t, o = float(t), self.outputs
        dt = t - self.epoch
        if dt == 0.0:  # a held input: no sample; the block leaves its other outputs as they were
            o["dtheta"][:], o["dv"][:], o["valid"][:] = 0.0, 0.0, False
            return o
        theta, nu, omega = (np.array(x, float).reshape(self.n_runs, 3) for x in (theta_b, nu_b, omega_ib_b))
        d_theta, d_nu, d_omega = theta - self.theta, nu - self.nu, omega - self.omega
        self.theta, self.nu, self.omega = theta, nu, omega
        t_start, t_end = self.epoch - self.t0, t - self.t0
        self.epoch = t
        self.samples += 1
        block, gyro, accel = self.block, self.triads["gyro"], self.triads["accel"]
        temperature = true_temperature(block.profile, t)
        delta_temperature = temperature - block.reference_temperature
        omega_mean, f_mean, alpha_mean = d_theta / dt, d_nu / dt, d_omega / dt
        # step 1; with limits on, the increment is the limited mean times Δt on every axis
        omega_own = input_limits(omega_mean, gyro.dead_band, gyro.threshold) if gyro.input_limits else omega_mean
        f_own = input_limits(f_mean, accel.dead_band, accel.threshold) if accel.input_limits else f_mean
        increments = {"gyro": omega_own * dt if gyro.input_limits else d_theta,
                      "accel": f_own * dt if accel.input_limits else d_nu}
        # step 2
        errors = dict(zip(SENSORS, deterministic_errors(
            block.true_gyro.at(delta_temperature), block.true_accel.at(delta_temperature), omega_own, f_own,
            omega_mean, f_mean, alpha_mean, block.optical, block.true_gyro.active_terms(),
            block.true_accel.active_terms())))
        burst = self.streams.normal("failure", (3,)) if block.failure.mode == "noise_burst" else None
        out, saturated = {}, np.zeros(self.n_runs, bool)
        for sensor in SENSORS:
            out[sensor], clamped = self._triad_sample(sensor, increments[sensor], errors[sensor], dt, t_start, t_end,
                                                      burst)
            saturated |= clamped.any(axis=-1)
        valid = self._failure_output(t, out)
        if self.samples % self.reading_every == 0:
            self.measured = temperature_reading(temperature, self.max_error, self.streams.unit("temperature"))
        o["dtheta"][:], o["dv"][:] = out["gyro"], out["accel"]
        o["omega_meas"][:], o["f_meas"][:] = out["gyro"] / dt, out["accel"] / dt
        o["temperature_measured"][:], o["temperature_true"][:] = self.measured, temperature
        o["saturated"][:], o["valid"][:], o["t"][:] = saturated, valid, t
        return o

    def _triad_sample(self, sensor: str, increment: np.ndarray, error: np.ndarray, dt: float, t_start: float,
                      t_end: float, burst: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Steps 2 (in-run bias) to 6 of one triad: (output increment, clamped elements)."""
        triad, noise, streams, failure = self.triads[sensor], self.noise[sensor], self.streams, self.block.failure
        rate = error
        if noise.uniform:  # step 3: the rate errors
            rate = rate + uniform_error(triad.random_max, streams.unit(f"{sensor}_uniform", (3,)))
        if noise.instability:
            phi = np.exp(-dt / noise.times)
            bias, noise.state = bias_instability(noise.state, noise.sigma, phi,
                                                 streams.normal(f"{sensor}_bias_instability", noise.state.shape[1:]))
            rate = rate + bias
        if noise.rrw:
            walk, noise.rrw_value = rate_random_walk(noise.rrw_value, triad.rate_random_walk, dt,
                                                     streams.normal(f"{sensor}_rate_random_walk", (3,)))
            rate = rate + walk
        out = increment + rate * dt
        if triad.in_run.active:  # step 2: the in-run bias
            out = out + in_run_increment(triad.in_run.law, triad.in_run.amplitude, triad.in_run.time, t_start, t_end)
        if noise.white:  # step 3: the increment noise
            out = out + white_noise(triad.white, dt, streams.normal(f"{sensor}_white", (3,)))
        extra = failure_rate(failure, t_end, burst, self.n_runs) if failure.sensor == sensor else None
        if extra is not None:  # step 4
            out = out + extra * dt
        out, clamped = saturate(out, triad.range, dt)  # step 5
        if noise.quantiser:  # step 6
            out, noise.residual = quantise(out, noise.residual, triad.lsb)
        return out, clamped

    def _failure_output(self, t: float, out: dict) -> bool:
        """Step 7 on the failed triad of ``out`` (in place); the sample's validity."""
        failure = self.block.failure
        if failure.mode == "none":
            return True
        sensor = failure.sensor
        healthy = not is_failed(failure, t)
        out[sensor], valid = failure_output(failure, t, out[sensor], self.last_healthy)
        if failure.mode == "stuck" and healthy:
            self.last_healthy = out[sensor].copy()
        return valid
