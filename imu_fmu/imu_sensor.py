"""The ImuSensor block: one ISA (three gyros, three accelerometers on the body axes).

**Read** :mod:`imu_fmu.imu_sensor_reference` **first**: the same sample in plain numpy, one
function per step of the output model below, each with its equation and source. This module
is the fast implementation of it (a kernel over packed arrays, whose comments name the
reference function of each step); ``tests/test_imu_sensor_reference.py`` checks that the two
agree bit for bit. Change the model in both, the reference first.

A leading run axis (DESIGN §10); a sample of every run is one numba kernel (:mod:`insfmu.numerics.jit`),
:func:`_step`, that loops over the runs with scalar arithmetic (the same machine code for
one run, the FMU, and a thousand, the batch engine) and writes the outputs in place into a
:class:`insfmu.fmi.ports.PortArrays` (the ports' own, no copy); the slave ``imu_sensor_slave.py`` only
copies values in and out. Its arguments are few arrays (numba's dispatch costs per array
argument at one run): the epoch, the three inputs, the coefficient bank, and packed arrays of
switches and counters, of the block's values and of each run's (layouts CONFIG, SHARED,
VALUES, DRAW, each declared once with :func:`insfmu.numerics.layout.layout`); it checks the
epochs itself and returns a status, from which the block raises the errors. It reads the
noise draws from one array holding the next few hundred samples'
draws of every stream (copied from :meth:`insfmu.numerics.random_streams.RandomStreams.ahead`); the few
exponentials (temperature bump, asymptotic in-run law, bias-instability decay) are numpy's,
computed before the call (the decay once per sample interval, kept), so that the numbers
are those of numpy to the bit. It allocates no array (its work array is the block's:
:func:`insfmu.numerics.jit.kernel` compiles it without numba's runtime).
One block instance is one ISA; redundancy is two instances
with different seeds (independent calibration draws and noise), each with its own
failure injection (:mod:`imu_fmu.failures`).

**Sampling.** The sensor is an integrating sensor sampled at ``sample_rate_hz`` (the INS
rate). It receives the truth's running integrals θ_b = ∫ω_ib_b dt and ν_b = ∫f_b dt with
their epoch t (the Trajectory's ``t`` output, passed on by the Mount), and forms the exact
increments of the sample [t_prev, t]: Δθ = θ(t) − θ(t_prev), Δν = ν(t) − ν(t_prev),
Δω = ω(t) − ω(t_prev), from the values it held at its previous sample. The interval comes
from the epochs, never from the step size; it must be the sample period 1/sample_rate_hz
(else ValueError: samples were missed, step the ImuSensor at its sample rate), or zero (a
held input: the source has not moved, as at the first steps of a Jacobi run; no new
sample, zero increments, ``valid`` false). The first sample may be shorter than the
period: the epochs a master hands over can be offset from the start time by the lag of
the source (a 1 ms truth read by a 5 ms sensor under Jacobi coupling gives 4, 9, 14 ms),
and the model integrates any interval (its noise, decay factors and quantiser take Δt).

**Output model of a sample** (per triad, per axis; rates are the sample means
ω̄ = Δθ/Δt, f̄ = Δν/Δt, ᾱ = Δω/Δt):

1. input mechanism: dead band then threshold on each sensor's own input
   (:mod:`imu_fmu.limits`; reference ``input_limits``);
2. deterministic errors of the output models — gyro :mod:`imu_fmu.gyro_model` (IEEE Std
   952/517 single-axis model, source Eq. 47), accelerometer
   :mod:`imu_fmu.accelerometer_model` (IEEE Std 1293 pendulous model, source Eq. 49) —
   with the run's *true* coefficients (:mod:`imu_fmu.calibration`) at the true temperature
   T(t) (:mod:`imu_fmu.temperature`), plus the in-run bias law (reference
   ``deterministic_errors``, ``in_run_increment``);
3. random errors (:mod:`imu_fmu.noise`): uniform dynamic error, white noise (ARW/VRW),
   bias instability, rate random walk (reference ``uniform_error``, ``white_noise``,
   ``bias_instability``, ``rate_random_walk``);
4. failure bias step / noise burst (reference ``failure_rate``);
5. measurement range: the rate is clamped to ±range (flag ``saturated``; reference
   ``saturate``);
6. quantisation with residual carry (:mod:`imu_fmu.quantisation`; reference ``quantise``);
7. failure stuck / dropout (reference ``failure_output``).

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

Public: :class:`ImuSensorBlock`, :func:`check_parameters`, :func:`imu_tick`, :data:`OUTPUTS`,
:data:`STREAMS`, :data:`BIAS_LAWS`.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from imu_fmu import units
from imu_fmu.accelerometer_model import accel_axis_error, term_mask as accel_mask
from imu_fmu.calibration import ACCEL, GYRO, CoefficientBank, calibrated_banks, coefficients_at, draw_true_bank, \
    real_parameter
from imu_fmu.failures import FAILURE_MODES, FAILURE_SENSORS, FailureInjection, failed
from imu_fmu.gyro_model import gyro_axis_error, term_mask as gyro_mask
from imu_fmu.limits import dead_band, saturate, threshold
from imu_fmu.noise import bias_instability_processes
from imu_fmu.presets import BIAS_LAWS, resolve_parameters
from imu_fmu.quantisation import quantise
from imu_fmu.temperature import TemperatureProfile, reading, temperature_at
from insfmu.fmi.ports import Port, PortArrays
from insfmu.numerics.jit import kernel
from insfmu.numerics.layout import check_columns, layout, port_layouts
from insfmu.numerics.pairwise import pairwise_sum
from insfmu.numerics.random_streams import BUFFER, RandomStreams

#: output name → components (None: scalar per run)
OUTPUTS = {"dtheta": 3, "dv": 3, "omega_meas": 3, "f_meas": 3, "temperature_measured": None,
           "temperature_true": None, "saturated": None, "valid": None, "t": None}
OUTPUT_KINDS = {"saturated": bool, "valid": bool}
#: random sources, in spawn order (append only: the order fixes every stream)
STREAMS = ("calibration", "in_run", "temperature", "gyro_uniform", "accel_uniform", "gyro_white",
           "accel_white", "gyro_bias_instability", "accel_bias_instability", "gyro_rate_random_walk",
           "accel_rate_random_walk", "failure", "quantiser_residue")
#: relative tolerance on the sample interval
INTERVAL_TOLERANCE = 1e-6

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
    if not isinstance(parameters.get("quantiser_residue_drawn"), (bool, np.bool_)):
        raise ValueError(f"sensor parameter quantiser_residue_drawn={parameters.get('quantiser_residue_drawn')!r} "
                         "must be a Boolean")
    if not isinstance(parameters.get("failure_axis"), (int, np.integer)) or isinstance(parameters.get("failure_axis"), bool):
        raise ValueError(f"sensor parameter failure_axis={parameters.get('failure_axis')!r} must be an Integer")


class _InRunBias:
    """The in-run bias law of one triad (module docstring): ``law``, the per-run and axis
    ``amplitude`` A (drawn) and ``time`` T, (N, 3); its exact integral over a sample is the
    step kernel's (:func:`_in_run_increment`)."""

    def __init__(self, law: str, amplitude: np.ndarray, time: np.ndarray):
        self.law, self.amplitude, self.time = law, amplitude, time
        self.active = bool(np.any(amplitude))


class _Triad:
    """The parameters of one triad besides its output model: in-run bias, noise terms,
    limits, LSB (SI, (N, 3)); the draws at construction (in-run amplitudes, the
    bias-instability processes' stationary start)."""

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
        self.random_max = si("random_max")
        self.instability = si("bias_instability")
        self.bias_times = self.bias_sigma = self.bias_state = None
        if np.any(self.instability):
            self.bias_times, self.bias_sigma = bias_instability_processes(
                self.instability, _scalar(parameters, "bias_instability_tau_min_s"),
                _scalar(parameters, "bias_instability_tau_max_s"))
            count = self.bias_times.shape[0]
            self.bias_state = self.bias_sigma * streams.normal(f"{sensor}_bias_instability", (3, count))  # stationary
        self.rate_random_walk = si("rate_random_walk")
        self.white = si("white")
        self.dead_band, self.threshold = si("dead_band"), si("threshold")
        self.input_limits = bool(np.any(self.dead_band) or np.any(self.threshold))
        self.range = si("range")
        self.lsb = si("lsb")
        #: r_0 of the quantiser (imu_fmu.quantisation): zero, or drawn uniform in ±q/2 (quantiser_residue_drawn)
        self.initial_residual = 0.5 * self.lsb * streams.uniform("quantiser_residue", (3,)) \
            if parameters["quantiser_residue_drawn"] else np.zeros(shape)


# --- the step kernel ---------------------------------------------------------------
# Its arrays: config (int), shared (float, the block's) and values (float, per run), with the layouts below;
# draws (float, per run: the draws in hand of each stream of DRAWS); the inputs and the output arrays.
# A triad s is 0 for the gyros, 1 for the accelerometers (TRIADS).
TRIADS = ("gyro", "accel")
# the draws the kernel reads, in this order: (name, streams, method); two streams: one per triad, "<triad>_<name>"
_DRAWN = (("temperature", 1, "random"), ("uniform", 2, "random"), ("white", 2, "standard_normal"),
          ("bias_instability", 2, "standard_normal"), ("rate_random_walk", 2, "standard_normal"),
          ("failure", 1, "standard_normal"))
#: the index d of a draw's stream in DRAWS (+ s for triad s)
DRAW = layout("Draw", *((name, streams) for name, streams, _ in _DRAWN))
#: the streams the kernel reads, in the order of DRAW, and how they are drawn
DRAWS = tuple((name if streams == 1 else f"{TRIADS[s]}_{name}", method)
              for name, streams, method in _DRAWN for s in range(streams))
#: samples' worth of draws taken in hand at a time (at most BUFFER per run and stream)
IN_HAND = 256
#: sample intervals whose bias-instability decay factors are kept
DECAY_ROWS = 64
#: config, per triad s at CONFIG.triads + SWITCH.size·s: input limits on, quantiser (0 off, 1 some axes,
#: 2 all), in-run law (-1 off, else its index in BIAS_LAWS), then whether each noise term is on
SWITCH = layout("Switch", ("limits", 1), ("quantiser", 1), ("law", 1), ("uniform", 1),
                      ("instability", 1), ("rrw", 1), ("white", 1))
#: config (int): the block's switches and counters (shared_factor: one temperature factor for all runs; in_run,
#: decays: where those parts of shared begin; decay_rows: the rows of decays filled); per triad SWITCH; per
#: stream d of DRAWS its draws per run and sample (0: unused) at draws + d, the column of draws where its next is
#: at cursor + d, the end of the ones in hand at end + d; the "has a temperature law" flags of the gyro and
#: accelerometer coefficients
CONFIG = layout("Config", ("gyro_terms", 1), ("accel_terms", 1), ("optical", 1), ("processes", 1), ("ratio", 1),
                ("samples", 1), ("flat", 1), ("failure_mode", 1), ("failure_sensor", 1), ("failure_axes", 3),
                ("held", 1), ("shared_factor", 1), ("in_run", 1), ("decays", 1), ("decay_rows", 1),
                ("triads", 2 * SWITCH.size), ("draws", DRAW.size), ("cursor", DRAW.size), ("end", DRAW.size),
                ("gyro_thermal", GYRO.size), ("accel_thermal", ACCEL.size))
#: shared (float): the epoch of the last sample (NaN before the start), the start time t0, the sample period, the
#: failure onset, duration, magnitude, then numpy's exp factors: the temperature profile's exp(−½x²) (one, or one
#: per run: config[CONFIG.shared_factor]), at config[CONFIG.in_run] the asymptotic in-run laws' e^(−t_end/T)
#: (triad, run, axis), at config[CONFIG.decays] DECAY_ROWS rows of a sample interval dt and the bias-instability
#: φ_j = e^(−dt/T_j) and √(1 − φ_j²), (1 + 2·J) each
SHARED = layout("Shared", ("epoch", 1), ("start", 1), ("period", 1), ("onset", 1), ("duration", 1),
                ("magnitude", 1), ("factor", 0))
#: values, a triad's parameters (3 axes each): uniform m, 2m, N (white), K (RRW), dead band, threshold, range,
#: LSB (1 where off), LSB on (0/1), in-run A, T
PARAM = layout("Param", ("max", 3), ("width", 3), ("white", 3), ("rrw", 3), ("dead_band", 3),
                      ("threshold", 3), ("range", 3), ("lsb", 3), ("on", 3), ("amplitude", 3), ("time", 3))
#: values, a triad's state: quantiser residual, RRW state, e^(−t/T) at the last sample end
STATE = layout("State", ("residual", 3), ("rrw", 3), ("decay", 3))
#: values (float, per run): T_ref, thermometer e_max, T_set, ΔT_bump, each triad's PARAM; θ, ν, ω of the
#: last sample, the temperature reading, the stuck increment, each triad's STATE; then the bias-instability
#: σ of the gyro (3·J, axis-major) and of the accelerometer, then their states
VALUES = layout("Values", ("reference", 1), ("max_error", 1), ("setpoint", 1), ("bump", 1),
                ("triads", 2 * PARAM.size), ("theta", 3), ("nu", 3), ("omega", 3), ("measured", 1),
                ("stuck", 3), ("triad_states", 2 * STATE.size), ("sigma", 0))
_OUT = port_layouts("ImuSensor", OUTPUTS, OUTPUT_KINDS)
#: the output columns in the PortArrays flat arrays (checked against the ports' by the block)
OUT_F, OUT_B = _OUT[float], _OUT[bool]
#: the columns of the wider of the two banks
_BANK_WIDTH = max(GYRO.size, ACCEL.size)
# what a kernel returns: done, or done nothing because the draws in hand are too few, the sample interval has no
# decay factors yet, or the error of the epochs
DONE, REFILL, NEW_INTERVAL, NOT_STARTED, BAD_INTERVAL = range(5)
#: what :func:`imu_tick` returns, having done nothing, for an epoch whose bump factor it was not given
UNFORESEEN = 5
#: ticks before its own at whose foreseen epochs :func:`imu_tick` looks too (a source that lags, Jacobi coupling)
FORESEEN_LAG = 4
_LINEAR = BIAS_LAWS.index("linear")
_STUCK, _BIAS_STEP, _NOISE_BURST, _DROPOUT = (FAILURE_MODES.index(m) for m in FAILURE_MODES[1:])


@kernel
def _in_run_increment(law, a, tau, t_start, t_end, e_start, e_end):
    """∫ b(t) dt over [t_start, t_end] (times since the start time) of the in-run law:
    constant A·Δt; linear A/T·½(t_e² − t_s²); asymptotic A·(Δt − T·(e^(−t_s/T) − e^(−t_e/T)))."""
    if law == 0:
        return a * (t_end - t_start)
    if law == _LINEAR:
        return a / tau * 0.5 * (t_end * t_end - t_start * t_start)
    return a * ((t_end - t_start) - tau * (e_start - e_end))


@kernel
def _start(t, theta, nu, omega, config, shared, values, draws, out_f, out_b):
    """The start of every run at the epoch t: the inputs held, the first temperature reading,
    outputs without a sample. REFILL (nothing done) if the temperature draws in hand are too few.
    Reference: ``ImuSensorReference.start``."""
    at = config[CONFIG.cursor + DRAW.temperature]
    if at + 1 > config[CONFIG.end + DRAW.temperature]:
        return REFILL
    flat, shared_factor = config[CONFIG.flat] != 0, config[CONFIG.shared_factor] != 0
    for n in range(values.shape[0]):
        for k in range(3):
            values[n, VALUES.theta + k], values[n, VALUES.nu + k], values[n, VALUES.omega + k] = \
                theta[n, k], nu[n, k], omega[n, k]
            for s in range(2):
                values[n, VALUES.triad_states + STATE.size * s + STATE.decay + k] = 1.0  # e^(−0/T)
        # reference.true_temperature, reference.temperature_reading
        true = temperature_at(values[n, VALUES.setpoint], values[n, VALUES.bump],
                              shared[SHARED.factor if shared_factor else SHARED.factor + n], flat)
        values[n, VALUES.measured] = reading(true, values[n, VALUES.max_error], draws[n, at])
        out_f[n, OUT_F.temperature_true], out_f[n, OUT_F.temperature_measured] = true, values[n, VALUES.measured]
        out_f[n, OUT_F.t] = t
        out_b[n, OUT_B.valid] = False
    config[CONFIG.cursor + DRAW.temperature] = at + 1
    shared[SHARED.epoch] = shared[SHARED.start] = t
    return DONE


@kernel
def _step(t, theta, nu, omega, gyro_bank, accel_bank, config, shared, values, draws, out_f, out_b, coefficients):
    """The sample ending at the source epoch t of every run (module docstring, steps 1-7): the
    outputs into the flat output arrays ``out_f`` (float) and ``out_b`` (bool), the state in
    ``values``, ``shared`` and ``config``; the draws read in place from ``draws`` at the
    columns config[CONFIG.cursor + d], which it advances. Returns DONE; or, having done nothing,
    REFILL if a stream's draws in hand are too few for the sample, NEW_INTERVAL if the
    bias-instability decay factors of its interval are not in ``shared`` (add them, call
    again), or the error of the epochs: NOT_STARTED, BAD_INTERVAL (the interval is not the
    sample period). An epoch that has not moved
    is no sample: zero increments, not valid.

    ``gyro_bank``, ``accel_bank``: the true coefficients (:meth:`imu_fmu.calibration.CoefficientBank.packed`);
    ``coefficients``: (2, 3, ≥ the banks' widths), where a run's coefficients at its temperature
    are written (the block's, not allocated per sample); ``shared`` holds numpy's exp factors
    (temperature bump, asymptotic in-run law, bias-instability decay), computed before the call.
    Reference: ``ImuSensorReference.step`` (the steps' functions are named where they are done).
    """
    last = shared[SHARED.epoch]
    if math.isnan(last):
        return NOT_STARTED
    dt = t - last
    if dt == 0.0:  # the source has not moved (a held input): no new sample
        for n in range(out_f.shape[0]):
            for k in range(3):
                out_f[n, OUT_F.dtheta + k] = 0.0
                out_f[n, OUT_F.dv + k] = 0.0
            out_b[n, OUT_B.valid] = False
        return DONE
    if abs(dt - shared[SHARED.period]) > INTERVAL_TOLERANCE * shared[SHARED.period] and not (
            config[CONFIG.samples] == 0 and dt < shared[SHARED.period]):  # a short first sample is one
        return BAD_INTERVAL
    for d in range(DRAW.size):
        per_sample = config[CONFIG.draws + d]
        if per_sample > 0 and config[CONFIG.cursor + d] + per_sample > config[CONFIG.end + d]:
            return REFILL
    count = config[CONFIG.processes]
    decay = -1  # where φ_j of dt start in shared
    for row in range(config[CONFIG.decay_rows]):
        if shared[config[CONFIG.decays] + (1 + 2 * count) * row] == dt:
            decay = config[CONFIG.decays] + (1 + 2 * count) * row + 1
            break
    if count and decay < 0:
        return NEW_INTERVAL
    t_start, t_end = last - shared[SHARED.start], t - shared[SHARED.start]
    samples = config[CONFIG.samples] + 1
    new_reading = samples % config[CONFIG.ratio] == 0
    gyro_terms, accel_terms = config[CONFIG.gyro_terms], config[CONFIG.accel_terms]
    optical = config[CONFIG.optical] != 0
    flat, shared_factor = config[CONFIG.flat] != 0, config[CONFIG.shared_factor] != 0
    gyro_in_limits = config[CONFIG.triads + SWITCH.limits] != 0
    accel_in_limits = config[CONFIG.triads + SWITCH.size + SWITCH.limits] != 0
    mode = config[CONFIG.failure_mode]
    rate_on = (mode == _BIAS_STEP or mode == _NOISE_BURST) and failed(mode, shared[SHARED.onset],
                                                                      shared[SHARED.duration], t_end)
    output_failed = failed(mode, shared[SHARED.onset], shared[SHARED.duration], t)
    stuck, dropout = mode == _STUCK and output_failed, mode == _DROPOUT and output_failed
    failure_triad = config[CONFIG.failure_sensor]
    held = config[CONFIG.held] != 0
    sqrt_dt = math.sqrt(dt)
    n_runs = values.shape[0]
    processes = VALUES.sigma + 6 * count
    cg, ca = coefficients[0], coefficients[1]
    for n in range(n_runs):
        d_theta = (theta[n, 0] - values[n, VALUES.theta], theta[n, 1] - values[n, VALUES.theta + 1],
                   theta[n, 2] - values[n, VALUES.theta + 2])
        d_nu = (nu[n, 0] - values[n, VALUES.nu], nu[n, 1] - values[n, VALUES.nu + 1],
                nu[n, 2] - values[n, VALUES.nu + 2])
        d_omega = (omega[n, 0] - values[n, VALUES.omega], omega[n, 1] - values[n, VALUES.omega + 1],
                   omega[n, 2] - values[n, VALUES.omega + 2])
        for k in range(3):
            values[n, VALUES.theta + k], values[n, VALUES.nu + k], values[n, VALUES.omega + k] = \
                theta[n, k], nu[n, k], omega[n, k]
        # reference.true_temperature; the coefficients at it: CoefficientBank.at
        true = temperature_at(values[n, VALUES.setpoint], values[n, VALUES.bump],
                              shared[SHARED.factor if shared_factor else SHARED.factor + n], flat)
        delta_t = true - values[n, VALUES.reference]
        coefficients_at(gyro_bank, config, CONFIG.gyro_thermal, n, delta_t, cg)
        coefficients_at(accel_bank, config, CONFIG.accel_thermal, n, delta_t, ca)
        w = (d_theta[0] / dt, d_theta[1] / dt, d_theta[2] / dt)
        a = (d_nu[0] / dt, d_nu[1] / dt, d_nu[2] / dt)
        saturated = False
        for k in range(3):
            j, m = (k + 1) % 3, (k + 2) % 3
            own = w[k]
            if gyro_in_limits:  # step 1: reference.input_limits
                own = threshold(dead_band(own, values[n, VALUES.triads + PARAM.dead_band + k]),
                                values[n, VALUES.triads + PARAM.threshold + k])
            # step 2: reference.deterministic_errors
            gyro_error = gyro_axis_error(cg, k, own, w[j], w[m], a[0], a[1], a[2], optical, gyro_terms)
            gyro_in = own * dt if gyro_in_limits else d_theta[k]
            own = a[k]
            if accel_in_limits:  # step 1: reference.input_limits
                p = VALUES.triads + PARAM.size
                own = threshold(dead_band(own, values[n, p + PARAM.dead_band + k]),
                                values[n, p + PARAM.threshold + k])
            accel_error = accel_axis_error(ca, k, own, a[j], a[m], d_omega[m] / dt, w[k], w[j], accel_terms)
            accel_in = own * dt if accel_in_limits else d_nu[k]
            # each triad's axis k: rate noise, in-run bias, white noise, failure rate, range, quantiser
            for s in range(2):
                increment, e = (gyro_in, gyro_error) if s == 0 else (accel_in, accel_error)
                base, p = CONFIG.triads + SWITCH.size * s, VALUES.triads + PARAM.size * s
                q = VALUES.triad_states + STATE.size * s
                if config[base + SWITCH.uniform]:  # step 3: reference.uniform_error
                    u = draws[n, config[CONFIG.cursor + DRAW.uniform + s] + k]
                    e = e + (values[n, p + PARAM.width + k] * u - values[n, p + PARAM.max + k])
                if config[base + SWITCH.instability]:  # step 3: reference.bias_instability
                    first = processes + 3 * count * s + count * k
                    e = e + pairwise_sum(values, n, first, count)
                    sigma = VALUES.sigma + 3 * count * s + count * k
                    z = config[CONFIG.cursor + DRAW.bias_instability + s] + count * k
                    for i in range(count):
                        values[n, first + i] = shared[decay + i] * values[n, first + i] + \
                            (values[n, sigma + i] * shared[decay + count + i]) * draws[n, z + i]
                if config[base + SWITCH.rrw]:  # step 3: reference.rate_random_walk
                    start = values[n, q + STATE.rrw + k]
                    draw = draws[n, config[CONFIG.cursor + DRAW.rate_random_walk + s] + k]
                    end = start + values[n, p + PARAM.rrw + k] * sqrt_dt * draw
                    values[n, q + STATE.rrw + k] = end
                    e = e + 0.5 * (start + end)
                out = increment + e * dt
                law = config[base + SWITCH.law]  # step 2: reference.in_run_increment
                if law >= 0:
                    e_end = shared[config[CONFIG.in_run] + 3 * (n_runs * s + n) + k]
                    out = out + _in_run_increment(law, values[n, p + PARAM.amplitude + k],
                                                  values[n, p + PARAM.time + k], t_start, t_end,
                                                  values[n, q + STATE.decay + k], e_end)
                    values[n, q + STATE.decay + k] = e_end
                if config[base + SWITCH.white]:  # step 3: reference.white_noise
                    draw = draws[n, config[CONFIG.cursor + DRAW.white + s] + k]
                    out = out + values[n, p + PARAM.white + k] * sqrt_dt * draw
                # step 4: reference.failure_rate; bias step or burst: its rate, 0 off its axes
                if rate_on and failure_triad == s:
                    extra = 0.0
                    if config[CONFIG.failure_axes + k]:
                        extra = shared[SHARED.magnitude] if mode == _BIAS_STEP else \
                            shared[SHARED.magnitude] * draws[n, config[CONFIG.cursor + DRAW.failure] + k]
                    out = out + extra * dt
                out, clamped = saturate(out, values[n, p + PARAM.range + k] * dt)  # step 5: reference.saturate
                saturated = saturated or clamped
                if config[base + SWITCH.quantiser]:  # step 6: reference.quantise
                    out, values[n, q + STATE.residual + k] = quantise(
                        out, values[n, q + STATE.residual + k], values[n, p + PARAM.lsb + k],
                        values[n, p + PARAM.on + k] != 0.0)
                out_f[n, (OUT_F.dtheta if s == 0 else OUT_F.dv) + k] = out
        # step 7: reference.failure_output; stuck: the axis repeats its last healthy increment; dropout: nothing,
        # not valid
        column = OUT_F.dtheta if failure_triad == 0 else OUT_F.dv
        for k in range(3):
            value = out_f[n, column + k]
            if mode == _STUCK:
                if stuck:
                    if config[CONFIG.failure_axes + k] and held:
                        out_f[n, column + k] = values[n, VALUES.stuck + k]
                else:
                    values[n, VALUES.stuck + k] = value
            elif dropout and config[CONFIG.failure_axes + k]:
                out_f[n, column + k] = 0.0
            out_f[n, OUT_F.omega_meas + k] = out_f[n, OUT_F.dtheta + k] / dt
            out_f[n, OUT_F.f_meas + k] = out_f[n, OUT_F.dv + k] / dt
        if new_reading:  # reference.temperature_reading
            values[n, VALUES.measured] = reading(true, values[n, VALUES.max_error],
                                                 draws[n, config[CONFIG.cursor + DRAW.temperature]])
        out_f[n, OUT_F.temperature_measured], out_f[n, OUT_F.temperature_true] = values[n, VALUES.measured], true
        out_f[n, OUT_F.t] = t
        out_b[n, OUT_B.saturated], out_b[n, OUT_B.valid] = saturated, not dropout
    config[CONFIG.samples] = samples
    if mode == _STUCK and not stuck:
        config[CONFIG.held] = 1
    for d in range(1, DRAW.size):
        config[CONFIG.cursor + d] += config[CONFIG.draws + d]
    if new_reading:
        config[CONFIG.cursor + DRAW.temperature] += 1
    shared[SHARED.epoch] = t
    return DONE


@kernel
def imu_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:func:`_step` as a tick kernel (:mod:`insfmu.fmi.ticks`) on the flat inputs ``x_f``,
    ``state`` = (the input columns of θ_b, ν_b, ω_ib_b, t_in; the gyro bank, the accelerometer
    bank, config, shared, values, draws; the epochs foreseen, their bump factors, the tick
    of the first; the coefficients' work array: :meth:`ImuSensorBlock.tick_state`). The bump factor (numpy's exp, as
    :meth:`ImuSensorBlock.sample` computes it) is that of the input epoch among the ones
    foreseen at ticks n − :data:`FORESEEN_LAG` … n; another epoch: :data:`UNFORESEEN`."""
    columns, config, shared = state[0], state[3], state[4]
    epoch = x_f[0, columns[3]]
    if config[CONFIG.flat] == 0:
        epochs, j = state[7], n - state[9]
        last = max(j - FORESEEN_LAG, 0)
        while j >= last and epochs[j] != epoch:
            j -= 1
        if j < last:
            return UNFORESEEN
        shared[SHARED.factor] = state[8][j]
    theta, nu, omega = columns[0], columns[1], columns[2]
    return _step(epoch, x_f[:, theta:theta + 3], x_f[:, nu:nu + 3], x_f[:, omega:omega + 3], state[1], state[2],
                 config, shared, state[5], state[6], y_f, y_b, state[10])


class ImuSensorBlock:
    """One ISA for ``n_runs`` runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        ISA parameters; resolved by :func:`imu_fmu.presets.resolve_parameters` (a
        ``preset`` name plus the values given). Reals may be arrays broadcasting to
        (n_runs, 3) (per run and axis) where the model allows.
    n_runs : int
    seed : int or sequence of n_runs ints (:mod:`insfmu.numerics.random_streams`)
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
        self.failure = FailureInjection(p["failure_mode"], p["failure_sensor"], int(p["failure_axis"]),
                                        _scalar(p, "failure_time_s"), _scalar(p, "failure_duration_s"),
                                        _scalar(p, "failure_magnitude"), self.streams)
        self.out = PortArrays({name: Port(size, OUTPUT_KINDS.get(name, float)) for name, size in OUTPUTS.items()},
                              n_runs) if out is None else out
        self.outputs = self.out.views
        check_columns("ImuSensor outputs", self.out.column, _OUT)
        self._out_f, self._out_b = self.out.flat[float], self.out.flat[bool]
        self._pack(ratio, real_parameter(p, "temperature_max_error_c", (n_runs,)))
        self._shape = (n_runs, 3)
        self.t0 = math.nan
        self._foreseen = None   # what tick_state computed last: epochs, their factors, first tick, stop, h

    def _pack(self, ratio: int, max_error: np.ndarray) -> None:
        """The kernel's arrays (layouts: CONFIG, SHARED, VALUES, DRAW)."""
        n_runs, triads = self.n_runs, (self.gyro, self.accel)
        count = 0 if self.gyro.bias_times is None and self.accel.bias_times is None else \
            (self.gyro.bias_times if self.gyro.bias_times is not None else self.accel.bias_times).shape[0]
        factors = 1 if self.profile.shared else n_runs
        config = np.zeros(CONFIG.size, np.int64)
        config[CONFIG.gyro_terms], config[CONFIG.accel_terms] = gyro_mask(self.gyro_terms), accel_mask(self.accel_terms)
        config[CONFIG.optical], config[CONFIG.processes], config[CONFIG.ratio] = self.optical, count, ratio
        config[CONFIG.flat], config[CONFIG.shared_factor] = self.profile.flat, self.profile.shared
        config[CONFIG.in_run] = SHARED.factor + factors
        config[CONFIG.decays] = config[CONFIG.in_run] + 2 * n_runs * 3
        config[CONFIG.failure_mode] = self.failure.code
        config[CONFIG.failure_sensor] = FAILURE_SENSORS.index(self.failure.sensor)
        config[CONFIG.span("failure_axes")] = self.failure.axes
        shared = np.zeros(config[CONFIG.decays] + (DECAY_ROWS * (1 + 2 * count) if count else 0))
        shared[SHARED.epoch], shared[SHARED.period] = math.nan, self.period
        shared[SHARED.onset], shared[SHARED.duration], shared[SHARED.magnitude] = \
            self.failure.onset, self.failure.duration, self.failure.magnitude
        values = np.zeros((n_runs, VALUES.sigma + 12 * count))
        values[:, VALUES.reference], values[:, VALUES.max_error] = self.reference_temperature, max_error
        values[:, VALUES.setpoint], values[:, VALUES.bump] = self.profile.setpoint, self.profile.bump
        draws = np.zeros(DRAW.size, np.int64)
        draws[DRAW.temperature] = 1
        for s, triad in enumerate(triads):
            c, x = CONFIG.triads + SWITCH.size * s, VALUES.triads + PARAM.size * s
            on = triad.lsb > 0
            config[c + SWITCH.limits] = triad.input_limits
            config[c + SWITCH.quantiser] = 0 if not np.any(on) else 2 if np.all(on) else 1
            config[c + SWITCH.law] = BIAS_LAWS.index(triad.in_run.law) if triad.in_run.active else -1
            for flag, value, stream in ((SWITCH.uniform, triad.random_max, DRAW.uniform),
                                        (SWITCH.rrw, triad.rate_random_walk, DRAW.rate_random_walk),
                                        (SWITCH.white, triad.white, DRAW.white)):
                config[c + flag] = bool(np.any(value))
                draws[stream + s] = 3 * config[c + flag]
            if triad.bias_state is not None:
                config[c + SWITCH.instability] = 1
                draws[DRAW.bias_instability + s] = 3 * count
                values[:, VALUES.sigma + 3 * count * s:VALUES.sigma + 3 * count * (s + 1)] = \
                    np.broadcast_to(triad.bias_sigma, (n_runs, 3, count)).reshape(n_runs, -1)
                states = VALUES.sigma + 6 * count + 3 * count * s
                values[:, states:states + 3 * count] = triad.bias_state.reshape(n_runs, -1)
            for column, value in ((PARAM.max, triad.random_max), (PARAM.width, 2.0 * triad.random_max),
                                  (PARAM.white, triad.white), (PARAM.rrw, triad.rate_random_walk),
                                  (PARAM.dead_band, triad.dead_band), (PARAM.threshold, triad.threshold),
                                  (PARAM.range, triad.range), (PARAM.lsb, np.where(on, triad.lsb, 1.0)), (PARAM.on, on),
                                  (PARAM.amplitude, triad.in_run.amplitude), (PARAM.time, triad.in_run.time)):
                values[:, x + column:x + column + 3] = value
            residual = VALUES.triad_states + STATE.size * s + STATE.residual
            values[:, residual:residual + 3] = triad.initial_residual
        if self.failure.mode == "noise_burst":
            draws[DRAW.failure] = 3
        config[CONFIG.span("draws")] = draws
        config[CONFIG.span("gyro_thermal")] = self.true_gyro.packed()[1]
        config[CONFIG.span("accel_thermal")] = self.true_accel.packed()[1]
        self._config, self._shared, self._values = config, shared, values
        self._coefficients = np.empty((2, 3, _BANK_WIDTH))   # a run's coefficients at its temperature (_step)
        self._gyro_bank, self._accel_bank = self.true_gyro.packed()[0], self.true_accel.packed()[0]
        # numpy's exp factors, written into shared (contiguous views): the temperature bump; the asymptotic in-run
        # laws' e^(−t_end/T) (per sample); the bias-instability decay (per new sample interval)
        self._factor = shared[SHARED.factor:SHARED.factor + factors]
        in_run = shared[config[CONFIG.in_run]:config[CONFIG.decays]].reshape(2, n_runs, 3)
        self._asymptotic = [(triad.in_run.time, in_run[s]) for s, triad in enumerate(triads)
                            if triad.in_run.active and triad.in_run.law == "asymptotic"]
        self._times = next((t.bias_times for t in triads if t.bias_times is not None), None)
        self._decays = shared[config[CONFIG.decays]:].reshape(DECAY_ROWS, 1 + 2 * count) if count else None
        # the draws in hand: a region of columns per stream of DRAWS in use, the same number of samples' worth
        # for all (they run out together: a refill copies what was read)
        samples = max(1, min([IN_HAND] + [BUFFER // int(per_step) for per_step in draws if per_step]))
        self._regions, first = [], 0
        for d, (name, method) in enumerate(DRAWS):
            if draws[d]:
                size = int(draws[d]) * samples
                self._regions.append((d, name, method, int(draws[d]), first, size))
                config[CONFIG.cursor + d] = config[CONFIG.end + d] = first
                first += size
        self._draws = np.zeros((n_runs, first))

    def _refill(self) -> None:
        """Consume what the kernels read and take the streams' next draws in hand."""
        config = self._config
        for d, name, method, per_step, first, size in self._regions:
            used = int(config[CONFIG.cursor + d]) - first
            if used:
                self.streams.advance(name, used)
            buffer, start = self.streams.ahead(name, method, per_step, size)
            self._draws[:, first:first + size] = buffer[:, start:start + size]
            config[CONFIG.cursor + d], config[CONFIG.end + d] = first, first + size

    def _add_decay(self, dt: float) -> None:
        """φ_j = e^(−dt/T_j) and √(1 − φ_j²) of the bias-instability processes for the sample
        interval dt, into the table of the last DECAY_ROWS intervals (begun again when full)."""
        row = int(self._config[CONFIG.decay_rows]) % DECAY_ROWS
        phi = np.exp(-dt / self._times)
        count = phi.shape[0]
        self._decays[row, 0], self._decays[row, 1:1 + count], self._decays[row, 1 + count:] = \
            dt, phi, np.sqrt(1.0 - phi ** 2)
        self._config[CONFIG.decay_rows] = row + 1

    @property
    def samples(self) -> int:
        """Samples taken since the start."""
        return int(self._config[CONFIG.samples])

    def _rows(self, x) -> np.ndarray:
        if type(x) is not np.ndarray or x.dtype != np.float64 or x.shape != self._shape:
            x = np.array(x, dtype=float).reshape(self._shape)
        return x

    # ------------------------------------------------------------------------------
    def start(self, t0: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray) -> dict:
        """Take the inputs at the start time t0 (epoch of the source); outputs: no sample yet."""
        self.t0 = float(t0)
        self.profile.bump_factor(self.t0, self._factor)
        args = (self.t0, self._rows(theta_b), self._rows(nu_b), self._rows(omega_ib_b), self._config, self._shared,
                self._values)
        while _start(*args, self._draws, self._out_f, self._out_b):
            self._refill()
        return self.outputs

    def step(self, t: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray,
             domega_ib_b: np.ndarray | None = None, f_b: np.ndarray | None = None) -> dict:
        """The sample ending at the source epoch ``t``; outputs updated in place and returned.

        ``domega_ib_b`` and ``f_b`` are not needed: the increments of θ_b, ν_b and ω_ib_b
        carry everything the models use (∫α dt = Δω). Inputs of any form that converts to
        (n_runs, 3); :meth:`sample` does the work.
        """
        return self.sample(float(t), self._rows(theta_b), self._rows(nu_b), self._rows(omega_ib_b))

    def sample(self, t: float, theta_b: np.ndarray, nu_b: np.ndarray, omega_ib_b: np.ndarray) -> dict:
        """:meth:`step` with the inputs as the ports hold them: ``t`` a float, the others
        (n_runs, 3) float arrays. One call of the kernel :func:`_step`, after numpy's exp
        factors (temperature bump, asymptotic in-run law) where they are on; it checks the
        epochs and says what it lacks (draws, the decay factors of a new interval)."""
        self.profile.bump_factor(t, self._factor)
        if self._asymptotic:
            t_end = t - self.t0
            for tau, e_end in self._asymptotic:
                np.exp(np.divide(-t_end, tau, out=e_end), out=e_end)
        while status := _step(t, theta_b, nu_b, omega_ib_b, self._gyro_bank, self._accel_bank, self._config, self._shared, self._values,
                              self._draws, self._out_f, self._out_b, self._coefficients):
            self._resolve(status, t)
        return self.outputs

    @property
    def ticks_ahead(self) -> bool:
        """Whether :func:`imu_tick` can take its samples: the factors it needs beyond numpy's
        bump factor of one profile for all runs are none (no asymptotic in-run law)."""
        return not self._asymptotic and (self.profile.flat or self.profile.shared)

    def tick_state(self, columns: np.ndarray, first: int, stop: int, times: np.ndarray, h_source: float) -> tuple:
        """The ``state`` of :func:`imu_tick` for the ticks ``first`` … ``stop`` − 1 of the tick
        times ``times``, the inputs at ``columns`` (θ_b, ν_b, ω_ib_b, t_in): the epochs
        foreseen are t_k + ``h_source``, the source's epoch when it steps at the tick k (from
        :data:`FORESEEN_LAG` ticks before ``first``)."""
        low = max(first - FORESEEN_LAG, 0)
        foreseen = self._foreseen
        if foreseen is None or not (foreseen[2] <= low and foreseen[3] == stop and foreseen[4] == h_source):
            # a stretch goes back to Python now and then: the factors of its epochs are kept for the rest of it
            epochs = times[low:stop] + h_source if not self.profile.flat else times[:0]
            foreseen = self._foreseen = (epochs, self.profile.bump_factors(epochs), low, stop, h_source)
        return (columns, self._gyro_bank, self._accel_bank, self._config, self._shared, self._values, self._draws,
                *foreseen[:3], self._coefficients)

    def _resolve(self, status: int, t: float) -> None:
        """What :func:`_step` returned for the sample ending at ``t`` when it did nothing."""
        last = float(self._shared[SHARED.epoch])
        if status == REFILL:
            self._refill()
        elif status == NEW_INTERVAL:
            self._add_decay(t - last)
        elif status == NOT_STARTED:
            raise ValueError("ImuSensor: call start() before step()")
        else:
            raise ValueError(
                f"ImuSensor: sample interval {t - last!r} s (source epochs {last!r} -> {t!r}) differs from the "
                f"sample period 1/sample_rate_hz = {self.period!r} s; step the ImuSensor at its sample rate and "
                f"connect the source's t output to its t_in input")
