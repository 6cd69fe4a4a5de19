"""The ImuSensor block: one ISA (three gyros, three accelerometers on the body axes).

Plain numpy with a leading run axis (DESIGN §10), writing its outputs in place into a
:class:`insfmu.ports.PortArrays` (the ports' own, no copy); the slave ``imu_sensor_slave.py`` only
copies values in and out. One block instance is one ISA; redundancy is two instances
with different seeds (independent calibration draws and noise), each with its own
failure injection (:mod:`imu_fmu.failures`).

**Sampling.** The sensor is an integrating sensor sampled at ``sample_rate_hz`` (the INS
rate). It receives the truth's running integrals θ_b = ∫ω_ib_b dt and ν_b = ∫f_b dt with
their epoch t (the Trajectory's ``t`` output, passed on by the Mount), and forms the exact
increments of the sample [t_prev, t]: Δθ = θ(t) − θ(t_prev), Δν = ν(t) − ν(t_prev),
Δω = ω(t) − ω(t_prev), from the values it held at its previous sample. The interval comes
from the epochs, never from the step size; it must be the sample period 1/sample_rate_hz
(else ValueError), or zero (the source has not moved, as at the first steps of a Jacobi
run: no new sample, zero increments, ``valid`` false; :data:`STALE_LIMIT` such steps in a
row are an error, an unconnected ``t_in``).

**Output model of a sample** (per triad, per axis; rates are the sample means
ω̄ = Δθ/Δt, f̄ = Δν/Δt, ᾱ = Δω/Δt):

1. input mechanism: dead band then threshold on each sensor's own input
   (:mod:`imu_fmu.limits`);
2. deterministic errors of the output models — gyro :mod:`imu_fmu.gyro_model` (IEEE Std
   952/517 single-axis model, source Eq. 47), accelerometer
   :mod:`imu_fmu.accelerometer_model` (IEEE Std 1293 pendulous model, source Eq. 49) —
   with the run's *true* coefficients (:mod:`imu_fmu.calibration`) at the true temperature
   T(t) (:mod:`imu_fmu.temperature`), plus the in-run bias law;
3. random errors (:mod:`imu_fmu.noise`): uniform dynamic error, white noise (ARW/VRW),
   bias instability, rate random walk;
4. failure bias step / noise burst;
5. measurement range: the rate is clamped to ±range (flag ``saturated``);
6. quantisation with residual carry (:mod:`imu_fmu.quantisation`);
7. failure stuck / dropout.

The increment is Δθ_out = Δθ_in + e·Δt + n: the terms linear in the inputs (scale
factor, misalignment, g-sensitivity, angular acceleration) are exact integrals over the
sample for any motion; the non-linear terms (asymmetry, K2, K3, g², anisoinertia,
cross-coupling, rate products) are evaluated at the sample-mean inputs (exact for inputs
constant over the sample, second order in their variation otherwise). With every error
off the outputs are the truth increments exactly.

In-run bias (time t since the start time t0, amplitude A drawn uniformly in ±A per axis
and run, time T): ``constant`` A, ``linear`` A·t/T, ``asymptotic`` A·(1 − e^(−t/T))
(source §4.5: "constant, linear or asymptotic"); its increment is its exact integral
over the sample.

Outputs (:data:`OUTPUTS`): ``dtheta`` [rad] and ``dv`` [m/s] (increments of the last
sample, sensor axes = body axes), ``omega_meas`` = dtheta/Δt, ``f_meas`` = dv/Δt,
``temperature_true``, ``temperature_measured`` (at ``temperature_rate_hz``, held),
``saturated`` (any axis clamped in the last sample), ``valid`` (a new sample, no
dropout), ``t`` (epoch of the end of the sample).

Parameters: every name of ``presets/quasar3000.ssv`` (:mod:`imu_fmu.presets`), all
validated here (ValueError naming parameter, value and what is valid).

Public: :class:`ImuSensorBlock`, :func:`check_parameters`, :data:`OUTPUTS`,
:data:`STREAMS`, :data:`BIAS_LAWS`.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from imu_fmu import units
from imu_fmu.accelerometer_model import accel_error
from imu_fmu.calibration import CoefficientBank, real_parameter, calibrated_banks, draw_true_bank
from imu_fmu.failures import FailureInjection
from imu_fmu.gyro_model import gyro_rate_error
from imu_fmu.limits import dead_band, saturate, threshold
from imu_fmu.noise import BiasInstability, RateRandomWalk, UniformError, WhiteNoise
from imu_fmu.presets import resolve_parameters
from imu_fmu.quantisation import Quantiser
from insfmu.ports import Port, PortArrays
from insfmu.random_streams import RandomStreams
from imu_fmu.temperature import TemperatureProfile, TemperatureSensor

#: output name → components (None: scalar per run)
OUTPUTS = {"dtheta": 3, "dv": 3, "omega_meas": 3, "f_meas": 3, "temperature_measured": None,
           "temperature_true": None, "saturated": None, "valid": None, "t": None}
OUTPUT_KINDS = {"saturated": bool, "valid": bool}
#: random sources, in spawn order (append only: the order fixes every stream)
STREAMS = ("calibration", "in_run", "temperature", "gyro_uniform", "accel_uniform", "gyro_white",
           "accel_white", "gyro_bias_instability", "accel_bias_instability", "gyro_rate_random_walk",
           "accel_rate_random_walk", "failure")
BIAS_LAWS = ("constant", "linear", "asymptotic")
#: relative tolerance on the sample interval
INTERVAL_TOLERANCE = 1e-6
#: consecutive steps without a new source epoch before it is an error (a Jacobi chain lags a few)
STALE_LIMIT = 10

# per triad: (parameter name, SI factor) of its error parameters
_TRIAD = {
    "gyro": {"in_run": ("gyro_bias_in_run_deg_h", units.DEG_H), "random_max": ("gyro_random_max_deg_h", units.DEG_H),
             "white": ("gyro_arw_deg_rt_h", units.DEG_RT_H),
             "bias_instability": ("gyro_bias_instability_deg_h", units.DEG_H),
             "rate_random_walk": ("gyro_rrw_deg_h_rt_h", units.DEG_H_RT_H),
             "dead_band": ("gyro_dead_band_deg_h", units.DEG_H), "threshold": ("gyro_threshold_deg_h", units.DEG_H),
             "lsb": ("gyro_lsb_rad", 1.0), "range": ("gyro_range_deg_s", units.DEG_S)},
    "accel": {"in_run": ("accel_bias_in_run_ug", units.UG), "random_max": ("accel_random_max_ug", units.UG),
              "white": ("accel_vrw_m_s_rt_h", units.M_S_RT_H),
              "bias_instability": ("accel_bias_instability_ug", units.UG),
              "rate_random_walk": ("accel_rrw_ug_rt_h", units.UG_RT_H),
              "dead_band": ("accel_dead_band_ug", units.UG), "threshold": ("accel_threshold_ug", units.UG),
              "lsb": ("accel_lsb_m_s", 1.0), "range": ("accel_range_g", units.G0)},
}
_NON_NEGATIVE = [name for triad in _TRIAD.values() for key, (name, _) in triad.items() if key != "range"] + [
    "temperature_max_error_c"]
_POSITIVE = ["sample_rate_hz", "temperature_rate_hz", "temperature_bump_width_s", "gyro_range_deg_s",
             "accel_range_g", "bias_instability_tau_min_s", "gyro_bias_in_run_time_s", "accel_bias_in_run_time_s"]


def _scalar(parameters: Mapping, name: str) -> float:
    try:
        value = float(parameters[name])
    except KeyError:
        raise ValueError(f"sensor parameter {name!r} is missing") from None
    except (TypeError, ValueError):
        raise ValueError(f"sensor parameter {name}={parameters[name]!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"sensor parameter {name}={value!r} must be finite")
    return value


def check_parameters(parameters: Mapping) -> None:
    """Raise ValueError naming the first parameter that is not valid, its value and the rule."""
    def values(name):  # scalar or per-run/axis array, as given
        return real_parameter(parameters, name, np.shape(parameters.get(name, 0.0)))

    for name in _NON_NEGATIVE:
        value = values(name)
        if np.any(value < 0):
            raise ValueError(f"sensor parameter {name}={parameters[name]!r} is negative; it must be >= 0 "
                             f"(0 turns the term off)")
    for name in _POSITIVE:
        value = values(name)
        if np.any(value <= 0):
            raise ValueError(f"sensor parameter {name}={parameters[name]!r} must be > 0")
    if _scalar(parameters, "bias_instability_tau_max_s") < _scalar(parameters, "bias_instability_tau_min_s"):
        raise ValueError(f"sensor parameter bias_instability_tau_max_s={parameters['bias_instability_tau_max_s']!r} "
                         f"must be >= bias_instability_tau_min_s={parameters['bias_instability_tau_min_s']!r}")
    ratio = _scalar(parameters, "sample_rate_hz") / _scalar(parameters, "temperature_rate_hz")
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ValueError(
            f"sensor parameter temperature_rate_hz={parameters['temperature_rate_hz']!r}: its period must be a "
            f"whole number of sample intervals of sample_rate_hz={parameters['sample_rate_hz']!r} "
            f"(sample_rate_hz / temperature_rate_hz = {ratio:g} is not an integer >= 1)")
    for sensor in ("gyro", "accel"):
        law = parameters.get(f"{sensor}_bias_in_run_law")
        if law not in BIAS_LAWS:
            raise ValueError(f"sensor parameter {sensor}_bias_in_run_law={law!r}: valid laws are {', '.join(BIAS_LAWS)}")
    if not isinstance(parameters.get("gyro_optical"), (bool, np.bool_)):
        raise ValueError(f"sensor parameter gyro_optical={parameters.get('gyro_optical')!r} must be a Boolean")
    if not isinstance(parameters.get("failure_axis"), (int, np.integer)) or isinstance(parameters.get("failure_axis"), bool):
        raise ValueError(f"sensor parameter failure_axis={parameters.get('failure_axis')!r} must be an Integer")


class _InRunBias:
    """The in-run bias law of one triad; :meth:`increment` is its exact integral."""

    def __init__(self, law: str, amplitude: np.ndarray, time: np.ndarray):
        self.law, self.amplitude, self.time = law, amplitude, time
        self.active = bool(np.any(amplitude))

    def increment(self, t_start: float, t_end: float) -> np.ndarray:
        """∫ b(t) dt over [t_start, t_end], times since the start time, (N, 3)."""
        a, tau = self.amplitude, self.time
        if self.law == "constant":
            return a * (t_end - t_start)
        if self.law == "linear":
            return a / tau * 0.5 * (t_end * t_end - t_start * t_start)
        return a * ((t_end - t_start) - tau * (np.exp(-t_start / tau) - np.exp(-t_end / tau)))


class _Triad:
    """Everything but the output model of one triad: in-run bias, noise, limits, quantiser."""

    def __init__(self, sensor: str, parameters: Mapping, n_runs: int, streams: RandomStreams,
                 true_bank: CoefficientBank):
        names = _TRIAD[sensor]
        shape = (n_runs, 3)

        def si(key):
            name, factor = names[key]
            return real_parameter(parameters, name, shape) * factor

        self.sensor, self.bank = sensor, true_bank
        amplitude = si("in_run")
        self.in_run = _InRunBias(parameters[f"{sensor}_bias_in_run_law"],
                                 amplitude * streams.uniform("in_run", (3,)),
                                 real_parameter(parameters, f"{sensor}_bias_in_run_time_s", shape))
        self.rates = []  # sources of a rate error per sample
        maximum = si("random_max")
        if np.any(maximum):
            self.rates.append(UniformError(maximum, streams, f"{sensor}_uniform").rate)
        instability = si("bias_instability")
        if np.any(instability):
            b = BiasInstability(instability, _scalar(parameters, "bias_instability_tau_min_s"),
                                _scalar(parameters, "bias_instability_tau_max_s"), streams,
                                f"{sensor}_bias_instability")
            self.rates.append(b.rate)
        k = si("rate_random_walk")
        if np.any(k):
            self.rates.append(RateRandomWalk(k, streams, f"{sensor}_rate_random_walk").rate)
        white = si("white")
        self.white = WhiteNoise(white, streams, f"{sensor}_white") if np.any(white) else None
        self.dead_band, self.threshold = si("dead_band"), si("threshold")
        self.input_limits = bool(np.any(self.dead_band) or np.any(self.threshold))
        self.range = si("range")
        self._dt = None
        self.quantiser = Quantiser(si("lsb"))

    def own_input(self, mean: np.ndarray) -> np.ndarray | None:
        """The input each sensor senses on its own axis after dead band and threshold (None: unchanged)."""
        if not self.input_limits:
            return None
        return threshold(dead_band(mean, self.dead_band), self.threshold)

    def finish(self, increment: np.ndarray, error_rate: np.ndarray, t_start: float, t_end: float,
               dt: float, failure: FailureInjection | None):
        """Add errors and noise, clamp, quantise: the (increment, saturated mask) of the sample."""
        for source in self.rates:
            error_rate = error_rate + source(dt)
        out = increment + error_rate * dt
        if self.in_run.active:
            out = out + self.in_run.increment(t_start, t_end)
        if self.white is not None:
            out = out + self.white.increment(dt)
        if failure is not None:
            extra = failure.rate_error(t_end, out.shape[0])
            if extra is not None:
                out = out + extra * dt
        if dt != self._dt:
            self._dt, self._limit = dt, self.range * dt
        out, clamped = saturate(out, self._limit)
        return self.quantiser(out), clamped


class ImuSensorBlock:
    """One ISA for ``n_runs`` runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        ISA parameters; resolved by :func:`imu_fmu.presets.resolve_parameters` (a
        ``preset`` name plus the values given). Reals may be arrays broadcasting to
        (n_runs, 3) (per run and axis) where the model allows.
    n_runs : int
    seed : int or sequence of n_runs ints (:mod:`insfmu.random_streams`)
    out : PortArrays of :data:`OUTPUTS`, optional
        Where the outputs are written (the ports' arrays); default the block's own.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, seed: int | Sequence[int] = 0,
                 out: PortArrays | None = None):
        p = resolve_parameters(parameters)
        check_parameters(p)
        self.parameters, self.n_runs = p, n_runs
        self.streams = RandomStreams(seed, n_runs, STREAMS)
        gyro_cal, accel_cal, uncertainty = calibrated_banks(p, n_runs)
        self.calibrated_gyro, self.calibrated_accel = gyro_cal, accel_cal
        #: the true coefficients of each run (never an output)
        self.true_gyro = draw_true_bank(gyro_cal, uncertainty["gyro"], self.streams)
        self.true_accel = draw_true_bank(accel_cal, uncertainty["accel"], self.streams)
        self.optical = bool(p["gyro_optical"])
        self.gyro = _Triad("gyro", p, n_runs, self.streams, self.true_gyro)
        self.accel = _Triad("accel", p, n_runs, self.streams, self.true_accel)
        self.period = 1.0 / _scalar(p, "sample_rate_hz")
        self.profile = TemperatureProfile(p["temperature_setpoint_c"], p["temperature_bump_c"],
                                          p["temperature_bump_time_s"], p["temperature_bump_width_s"], n_runs)
        self.gyro_terms, self.accel_terms = self.true_gyro.active_terms(), self.true_accel.active_terms()
        self.reference_temperature = real_parameter(p, "temperature_reference_c", (n_runs,))
        ratio = int(round(_scalar(p, "sample_rate_hz") / _scalar(p, "temperature_rate_hz")))
        self.thermometer = TemperatureSensor(ratio, real_parameter(p, "temperature_max_error_c", (n_runs,)), self.streams)
        self.failure = FailureInjection(p["failure_mode"], p["failure_sensor"], int(p["failure_axis"]),
                                        _scalar(p, "failure_time_s"), _scalar(p, "failure_duration_s"),
                                        _scalar(p, "failure_magnitude"), self.streams)
        self.out = PortArrays({name: Port(size, OUTPUT_KINDS.get(name, float)) for name, size in OUTPUTS.items()},
                              n_runs) if out is None else out
        self.outputs = self.out.views
        self.time = math.nan
        self.samples = 0
        self.stale = 0

    # ------------------------------------------------------------------------------
    def start(self, t0: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray) -> dict:
        """Take the inputs at the start time t0 (epoch of the source); outputs: no sample yet."""
        self.t0 = self.time = float(t0)
        self.theta, self.nu, self.omega = (np.array(x, dtype=float).reshape(self.n_runs, 3)
                                           for x in (theta_b, nu_b, omega_ib_b))
        true_temperature = self.profile.at(self.time)
        o = self.outputs
        o["temperature_true"][:] = true_temperature
        o["temperature_measured"][:] = self.thermometer.sample(0, true_temperature)
        o["t"][:] = self.time
        o["valid"][:] = False
        return o

    def step(self, t: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray,
             domega_ib_b: np.ndarray | None = None, f_b: np.ndarray | None = None) -> dict:
        """The sample ending at the source epoch ``t``; outputs updated in place and returned.

        ``domega_ib_b`` and ``f_b`` are not needed: the increments of θ_b, ν_b and ω_ib_b
        carry everything the models use (∫α dt = Δω).
        """
        if math.isnan(self.time):
            raise ValueError("ImuSensor: call start() before step()")
        t = float(t)
        dt = t - self.time
        o = self.outputs
        if dt == 0.0:  # the source has not moved: no new sample
            self.stale += 1
            if self.stale >= STALE_LIMIT:
                raise ValueError(
                    f"ImuSensor: the input epoch t_in has stayed at {t!r} s for {self.stale} steps; connect the "
                    f"source's t output (Mount.t or Trajectory.t) to t_in, and step the source at least as often")
            o["dtheta"][:] = 0.0
            o["dv"][:] = 0.0
            o["valid"][:] = False
            return o
        if abs(dt - self.period) > INTERVAL_TOLERANCE * self.period:
            raise ValueError(
                f"ImuSensor: sample interval {dt!r} s (source epochs {self.time!r} -> {t!r}) differs from the "
                f"sample period 1/sample_rate_hz = {self.period!r} s; step the ImuSensor at its sample rate and "
                f"connect the source's t output to its t_in input")
        # copies: the caller's buffers (an FMU's inputs) change in place before the next sample
        self.stale = 0
        theta = np.array(theta_b, dtype=float).reshape(self.n_runs, 3)
        nu = np.array(nu_b, dtype=float).reshape(self.n_runs, 3)
        omega = np.array(omega_ib_b, dtype=float).reshape(self.n_runs, 3)
        d_theta, d_nu, d_omega = theta - self.theta, nu - self.nu, omega - self.omega
        t_start, t_end = self.time - self.t0, t - self.t0
        self.theta, self.nu, self.omega, self.time = theta, nu, omega, t
        self.samples += 1

        true_temperature = self.profile.at(t)
        delta_t = true_temperature - self.reference_temperature
        w, a = d_theta / dt, d_nu / dt
        failure = self.failure if self.failure.mode != "none" else None

        w_own = self.gyro.own_input(w)
        g_error = gyro_rate_error(self.true_gyro.at(delta_t), w, a, self.optical, w_own, self.gyro_terms)
        g_in = d_theta if w_own is None else w_own * dt
        gyro, g_sat = self.gyro.finish(g_in, g_error, t_start, t_end, dt,
                                       failure if failure and failure.sensor == "gyro" else None)
        a_own = self.accel.own_input(a)
        a_error = accel_error(self.true_accel.at(delta_t), a, w, d_omega / dt, a_own, self.accel_terms)
        a_in = d_nu if a_own is None else a_own * dt
        accel, a_sat = self.accel.finish(a_in, a_error, t_start, t_end, dt,
                                         failure if failure and failure.sensor == "accel" else None)
        valid = True
        if failure is not None:
            if failure.sensor == "gyro":
                gyro, valid = failure.output(t, gyro)
            else:
                accel, valid = failure.output(t, accel)

        o["dtheta"][:] = gyro
        o["dv"][:] = accel
        o["omega_meas"][:] = gyro / dt
        o["f_meas"][:] = accel / dt
        o["temperature_true"][:] = true_temperature
        o["temperature_measured"][:] = self.thermometer.sample(self.samples, true_temperature)
        o["saturated"][:] = (g_sat | a_sat).any(axis=-1)
        o["valid"][:] = valid
        o["t"][:] = t
        return o
