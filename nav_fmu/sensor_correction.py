"""The SensorCorrection block: inversion of the ISA output models, dual-ISA averaging and
failure isolation.

A leading run axis (DESIGN §10); the slave ``sensor_correction_slave.py`` only copies
values in and out. The equations read as numpy and scipy in
:mod:`nav_fmu.sensor_correction_reference` (one function per step, solved by a root
finder instead of Newton-Raphson): open it first. A step, :meth:`SensorCorrectionBlock.step`, is
one call of the numba kernel :func:`correction_kernel` (:mod:`insfmu.numerics.jit`) on the inputs'
two flat arrays (float, bool: a :class:`insfmu.fmi.ports.PortArrays`, as an FMU and the batch
engine hold them), that checks the epoch (a status back) and loops over the runs with scalar
arithmetic: the same machine code for one run (the FMU) and a thousand (the batch engine); it
writes the outputs in place into the block's :class:`insfmu.fmi.ports.PortArrays`. Per run its
vectors are tuples and its only arrays the block's work arrays (GYRO_WORK, ACCEL_WORK: a unit's
coefficients at its temperature, with the Newton step's [J | r]; the units' corrected increments),
allocated once by the block, not per sample. Source: DESIGN §2 and §5, the source's "sensor
corrections" block (§4.5, Fig. 34): the navigation side inverts the output models of the
ImuSensor with the *calibrated* coefficients at the *measured* temperature.

**Models inverted** (the same compiled functions the ImuSensor evaluates, with another
bank): gyro :func:`imu_fmu.gyro_model.gyro_axis_error` (IEEE Std 952/517, source Eq. 47),
accelerometer :func:`imu_fmu.accelerometer_model.accel_axis_error` (IEEE Std 1293, source
Eq. 49). Per sample of length Δt = t_k − t_(k−1) (from the input epochs) the measured
mean rates are ω_m = Δθ_out/Δt and f_m = Δv_out/Δt, and the true mean rates ω, f solve

    f + e_a(c_a(T_m), f, ω, α(ω)) = f_m                         (accelerometers, 3 equations)
    ω + e_g(c_g(T_m), ω, f)        = ω_m                         (gyros, 3 equations)

with c(T_m) the calibrated coefficients (:func:`imu_fmu.calibration.calibrated_banks`)
at ΔT = T_m − T_ref, T_m the measured temperature, and only the coefficients flagged
``<coef>_corrected`` (:meth:`~imu_fmu.calibration.CoefficientBank.corrected_only`): a
term not corrected is left in the data unchanged.

**Solver** (block Gauss-Seidel / Newton-Raphson, DESIGN §2 "iterative, Newton-Raphson,
set tolerance"): start from f⁰ = f_m, ω⁰ = ω_m; iteration i does

1. one Newton-Raphson step on the accelerometer polynomial with ω fixed:
   f ← f − J_a⁻¹ r_a,  r_a = f + e_a − f_m,  J_a = I + ∂e_a/∂f (full 3×3: own-axis slope
   1 + K1 + A·sgn a + 2K2·a + 3K3·a² + Kip·a_p + Kio·a_o, misalignment and
   cross-coupling on the pendulum and hinge axes);
2. one Newton-Raphson step on the gyro equations with the updated f:
   ω ← ω − J_g⁻¹ r_g,  J_g = I + ∂e_g/∂ω (own slope 1 + S + A·sgn ω + 2K2·ω + 3K3·ω²,
   misalignment and anisoinertia on the other axes);
3. converged when both residuals, evaluated at the new (f, ω), satisfy
   max_k |r_a,k| ≤ tol·(1 + max_k |f_m,k|) [m/s²] and max_k |r_g,k| ≤ tol·(1 + max_k |ω_m,k|)
   [rad/s] (``tolerance`` = tol, relative with a floor of one SI unit).

(J⁻¹r: a division when J is diagonal — no cross-axis term corrected —, else Gaussian
elimination with partial pivoting, :func:`_solve3`) so the recovered increments ω·Δt, f·Δt
are within ≈ tol·(1 + |x_m|)·Δt of the exact inverse. Each run iterates until it has
converged (its own loop exit). A model linear in the inputs converges at the first iteration; ``iterations``
is the count of the first converged iteration, ``converged`` false when
``max_iterations`` iterations did not reach the tolerance (the last iterate is output).

**Angular acceleration.** The accelerometer's P·α_o term needs the rate change over the
sample, Δω = ω(t_k) − ω(t_(k−1)), which the ISA does not output. It is estimated from the
recovered mean rates (mid-interval values) by linear extrapolation to the interval ends:
Δω ≈ 3/2 (ω̄_k − ω̄_(k−1)) − 1/2 (ω̄_(k−1) − ω̄_(k−2)) (exact for a rate linear in time),
ω̄_k − ω̄_(k−1) after one sample, 0 at the first sample. This is the only term whose
inversion is not exact; its residual is P·(Δω_true − Δω_est) on the velocity increment.

Not inverted (not calibrated coefficients): in-run bias, random errors, dead band,
threshold, range, quantisation.

**Dual ISA** (DESIGN §5, "averaged while healthy"; ``n_units`` = 1 or 2, the same
calibrated bank for both, each unit with its own measured temperature). Each sample,
unit u is *usable* when it is present, its ``valid`` input is true, its ``saturated``
input is false (transient checks, this sample only) and it is not latched failed. The
outputs are the mean of the corrections of the usable units; when none is usable, the
mean of the units not latched failed (then of every present unit): degraded data rather
than none, with ``unit_failed_u`` true for each unit that is not usable and
``units_used`` the number averaged.

Latched failure (two units only): the corrected increments of the two usable units are
compared channel by channel (Δθ x, y, z and Δv x, y, z); when some channel differs by
more than ``disagreement_dtheta_rad`` / ``disagreement_dv_m_s`` for
``persistence_samples`` consecutive samples, one unit is declared failed for the rest of
the run. With two units the disagreement alone does not say which one is wrong, so it is
isolated by the signature of the failure on each unit's own signal:

1. *stuck*: a unit whose raw output on a disagreeing channel repeated bit for bit over
   the whole disagreement window, while the other unit's did not, is the failed one;
2. otherwise the unit with the larger *roughness* over the window, the sum of its squared
   second differences x_k − 2x_(k−1) + x_(k−2) over every channel (each divided by its
   channel's threshold), is the failed one: a bias step, a jump or a noise burst shows
   in the failed unit's own signal and not in the healthy one's; a tie blames unit 2.

A slow drift (no jump) cannot be isolated this way: rule 2 then picks a unit on the
noise of the two signals. A single unit has no latched check (nothing to compare it
with); its transient checks only set ``unit_failed_1``.

Outputs (:data:`OUTPUTS`, run axis first): ``dtheta_b`` [rad], ``dv_b`` [m/s] (corrected
increments of the last sample, body axes), ``omega_b`` = dtheta_b/Δt, ``f_b`` = dv_b/Δt,
``t`` (epoch of the sample's end, the input epoch), ``converged``, ``iterations`` (of the
units used; the worst of them), ``unit_failed_1``, ``unit_failed_2``, ``units_used``. A
step whose input epoch has not moved (no new sample) outputs zero increments and
``units_used`` 0.

Public: :class:`SensorCorrectionBlock` (the solver is the kernel ``_invert``),
:func:`correction_kernel`, :func:`correction_tick`, :func:`check_settings`, :data:`SETTINGS`, :data:`INPUTS`,
:data:`INPUT_KINDS`, :data:`OUTPUTS`, :data:`OUTPUT_KINDS`, the layouts :data:`IN_F`, :data:`IN_B`.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from imu_fmu.accelerometer_model import TERM as ACCEL_TERM, accel_axis_error, term_mask as accel_mask
from imu_fmu.calibration import ACCEL, GYRO, calibrated_banks, coefficients_at, real_parameter
from imu_fmu.gyro_model import TERM as GYRO_TERM, gyro_axis_error, term_mask as gyro_mask
from imu_fmu.presets import resolve_parameters
from insfmu.fmi import units as fmi
from insfmu.fmi.domains import integer, one_of, positive
from insfmu.fmi.ports import Port, PortArrays
from insfmu.numerics.jit import kernel
from insfmu.numerics.layout import check_columns, layout, port_layouts

#: the correction's own parameters (not in the ISA presets) and their defaults
SETTINGS = {
    "n_units": 1,
    "tolerance": 1e-12,
    "max_iterations": 20,
    "disagreement_dtheta_rad": 3 * math.pi * 2.0 ** -15,  # 3 LSB of the requirement's attitude increment
    "disagreement_dv_m_s": 3 * 0.04572,                    # 3 LSB of the requirement's speed increment
    "persistence_samples": 3,
}
#: setting → (unit of a Real or None, description, domain)
SETTING_DECLARATIONS = {
    "n_units": (None, "number of ISAs read: 1 or 2 (inputs *_1, *_2)", one_of(1, 2)),
    "tolerance": (fmi.ONE, "Newton-Raphson tolerance on the model residuals, relative with a floor of 1 SI unit "
                           "[1], > 0", positive(1e-3, "a relative tolerance; above 1e-3 the correction is not one")),
    "max_iterations": (None, "iteration cap of the accelerometer/gyro Newton-Raphson loop, >= 1",
                       integer(1, 1000, "Newton-Raphson converges in a few; the cap bounds a sample's cost")),
    "disagreement_dtheta_rad": (fmi.RAD, "two-ISA check: corrected angle increments differing by more than this "
                                         "disagree [rad], > 0", positive()),
    "disagreement_dv_m_s": (fmi.M_S, "two-ISA check: corrected velocity increments differing by more than this "
                                     "disagree [m/s], > 0", positive()),
    "persistence_samples": (None, "two-ISA check: samples of disagreement in a row before a unit is isolated, >= 1",
                            integer(1, None)),
}
#: input name → components (None: scalar per run): Δθ, Δv, measured temperature, saturated, valid of unit u = 1, 2,
#: and the epoch of the sample's end
INPUTS = {**{f"{name}_{u}": size for u in (1, 2)
             for name, size in (("dtheta", 3), ("dv", 3), ("temperature", None), ("saturated", None), ("valid", None))},
          "t_in": None}
INPUT_KINDS = {f"{name}_{u}": bool for u in (1, 2) for name in ("saturated", "valid")}
#: output name → components (None: scalar per run)
OUTPUTS = {"dtheta_b": 3, "dv_b": 3, "omega_b": 3, "f_b": 3, "t": None, "converged": None, "iterations": None,
           "unit_failed_1": None, "unit_failed_2": None, "units_used": None}
OUTPUT_KINDS = {"converged": bool, "unit_failed_1": bool, "unit_failed_2": bool, "iterations": int, "units_used": int}


def check_settings(settings: Mapping) -> None:
    """ValueError naming the first correction setting that is not valid, its value and the rule."""
    n = settings["n_units"]
    if isinstance(n, bool) or n not in (1, 2):
        raise ValueError(f"sensor correction parameter n_units={n!r}: valid values are 1 and 2 (ISAs read)")
    tol = settings["tolerance"]
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"sensor correction parameter tolerance={tol!r} must be a finite number > 0")
    for name in ("max_iterations", "persistence_samples"):
        k = settings[name]
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"sensor correction parameter {name}={k!r} must be an Integer >= 1")
    for name in ("disagreement_dtheta_rad", "disagreement_dv_m_s"):
        x = settings[name]
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
            raise ValueError(f"sensor correction parameter {name}={x!r} must be a finite number > 0")


# --- the step kernel ---------------------------------------------------------------
#: config (int): the settings, the "has a temperature law" flags of the gyro and accelerometer coefficients, then
#: the counters the kernel keeps: samples in the rate history (≤ 2), raw increments held (0/1), samples in the
#: corrected history (≤ 3)
CONFIG = layout("Config", ("units", 1), ("max_iterations", 1), ("optical", 1), ("gyro_terms", 1), ("accel_terms", 1),
                ("persistence", 1), ("gyro_thermal", GYRO.size), ("accel_thermal", ACCEL.size), ("history", 1),
                ("raw", 1), ("corrected", 1))
#: limits (float): the input epoch of the last sample (nan before the start; the kernel keeps it), the tolerance,
#: the disagreement thresholds of dtheta x, y, z and dv x, y, z
LIMITS = layout("Limits", ("epoch", 1), ("tolerance", 1), ("thresholds", 6))
#: runs (float, per unit and run): T_ref, the recovered mean rates of the last two samples (newest first), the raw
#: increments (Δθ, Δv) of the last sample, the corrected increments of the last three (oldest first), the roughness
RUN = layout("Run", ("reference", 1), ("history", 6), ("raw", 6), ("corrected", 18), ("roughness", 1))
#: flags (int, per unit and run): samples each raw channel repeated, the latch; unit 0 also the disagreement run
FLAG = layout("Flag", ("constant", 6), ("latched", 1), ("disagreement", 1))
_OUT = port_layouts("SensorCorrection", OUTPUTS, OUTPUT_KINDS)
#: the output columns in the PortArrays flat arrays (checked against the ports' by the block)
OUT_F, OUT_I, OUT_B = _OUT[float], _OUT[int], _OUT[bool]
#: a unit's work arrays, per axis: its coefficients at its temperature, then the Newton step's 3×4 [J | r]
GYRO_WORK = layout("GyroWork", ("coefficients", GYRO.size), ("jacobian", 3), ("residual", 1))
ACCEL_WORK = layout("AccelWork", ("coefficients", ACCEL.size), ("jacobian", 3), ("residual", 1))
#: the input columns in the flat arrays of a PortArrays of INPUTS (checked against the ports' by them)
IN_LAYOUTS = port_layouts("SensorCorrectionInputs", INPUTS, INPUT_KINDS)
IN_F, IN_B = IN_LAYOUTS[float], IN_LAYOUTS[bool]
# what a step kernel did: the sample corrected; no new sample (zero increments out); nothing, start() not called;
# nothing, the epoch went back
STEPPED, NO_SAMPLE, NOT_STARTED, WENT_BACK = 0, 1, 2, 3


@kernel
def _sign(x):
    """np.sign: ±1, 0 for zero, nan for nan."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0 if x == 0.0 else x


@kernel
def _max_abs(x):
    """max_k |x_k| of a 3-vector, nan if any is nan (np.maximum)."""
    m = abs(x[0])
    for k in (1, 2):
        a = abs(x[k])
        if not (m >= a or m != m):
            m = a
    return m


@kernel
def _row(a, n, first):
    """Columns ``first`` … ``first`` + 2 of row n of an array as a 3-tuple."""
    return a[n, first], a[n, first + 1], a[n, first + 2]


# The kernels below run once per run and unit: their vectors are tuples and their only
# arrays are the block's work arrays, handed on by the step kernel.
@kernel
def _solve3(w, first):
    """x = A⁻¹ b for the augmented 3×4 [A | b] in columns ``first`` … ``first`` + 3 of
    ``w`` (overwritten; x returned as a tuple): Gaussian elimination with partial pivoting (LAPACK's getf2/getrs steps; a
    singular A gives inf/nan)."""
    for j in range(3):
        p = j
        for i in range(j + 1, 3):
            if abs(w[i, first + j]) > abs(w[p, first + j]):
                p = i
        if p != j:
            for k in range(first, first + 4):
                w[j, k], w[p, k] = w[p, k], w[j, k]
        r = 1.0 / w[j, first + j]
        for i in range(j + 1, 3):
            w[i, first + j] *= r
            for k in range(j + 1, 3):
                w[i, first + k] -= w[i, first + j] * w[j, first + k]
    b = first + 3
    for j in range(3):
        for i in range(j + 1, 3):
            w[i, b] -= w[i, first + j] * w[j, b]
    for j in range(2, -1, -1):
        w[j, b] /= w[j, first + j]
        for i in range(j):
            w[i, b] -= w[i, first + j] * w[j, b]
    return w[0, b], w[1, b], w[2, b]


@kernel
def _gyro_slope(c, k, w, terms):
    """∂e_g,k/∂ω_k + 1."""
    slope = 1.0 + c[k, GYRO.scale_factor]
    slope = slope + c[k, GYRO.asymmetry] * _sign(w) if terms & GYRO_TERM.asymmetry else slope
    k2, k3 = c[k, GYRO.k2], c[k, GYRO.k3]
    return slope + (2.0 * k2 + 3.0 * k3 * w) * w if terms & (GYRO_TERM.k2 | GYRO_TERM.k3) else slope


@kernel
def _gyro_newton(c, omega, r, terms):
    """ω − J_g⁻¹ r, J_g = I + ∂e_g/∂ω (module docstring); only its diagonal when no
    cross-axis term (misalignment, anisoinertia) is in ``terms``. [J_g | r] is solved in
    the work columns of ``c`` after its coefficients (GYRO_WORK)."""
    jac = GYRO_WORK.jacobian
    s0, s1, s2 = _gyro_slope(c, 0, omega[0], terms), _gyro_slope(c, 1, omega[1], terms), \
        _gyro_slope(c, 2, omega[2], terms)
    if not terms & (GYRO_TERM.misalignment | GYRO_TERM.anisoinertia):
        return omega[0] - r[0] / s0, omega[1] - r[1] / s1, omega[2] - r[2] / s2
    c[0, jac], c[1, jac + 1], c[2, jac + 2] = s0, s1, s2
    for k in range(3):
        j, m = (k + 1) % 3, (k + 2) % 3
        c[k, jac + j] = 0.0 + (c[k, GYRO.misalignment] + c[k, GYRO.anisoinertia] * omega[m])
        c[k, jac + m] = 0.0 + (c[k, GYRO.misalignment + 1] + c[k, GYRO.anisoinertia] * omega[j])
        c[k, GYRO_WORK.residual] = r[k]
    step = _solve3(c, jac)
    return omega[0] - step[0], omega[1] - step[1], omega[2] - step[2]


@kernel
def _accel_slope(c, k, f, terms):
    """∂e_a,k/∂f_k + 1."""
    p, o = (k + 1) % 3, (k + 2) % 3
    slope = 1.0 + c[k, ACCEL.scale_factor]
    slope = slope + c[k, ACCEL.asymmetry] * _sign(f[k]) if terms & ACCEL_TERM.asymmetry else slope
    k2, k3 = c[k, ACCEL.k2], c[k, ACCEL.k3]
    slope = slope + (2.0 * k2 + 3.0 * k3 * f[k]) * f[k] if terms & (ACCEL_TERM.k2 | ACCEL_TERM.k3) else slope
    kip, kio = c[k, ACCEL.cross_coupling], c[k, ACCEL.cross_coupling + 1]
    return slope + kip * f[p] + kio * f[o] if terms & ACCEL_TERM.cross_coupling else slope


@kernel
def _accel_newton(c, f, r, terms):
    """f − J_a⁻¹ r, J_a = I + ∂e_a/∂f (module docstring); only its diagonal when no
    cross-axis term (misalignment, cross-coupling) is in ``terms``. [J_a | r] is solved in
    the work columns of ``c`` after its coefficients (ACCEL_WORK)."""
    jac = ACCEL_WORK.jacobian
    s0, s1, s2 = _accel_slope(c, 0, f, terms), _accel_slope(c, 1, f, terms), _accel_slope(c, 2, f, terms)
    if not terms & (ACCEL_TERM.cross_coupling | ACCEL_TERM.misalignment_hinge |
                     ACCEL_TERM.misalignment_pendulum):
        return f[0] - r[0] / s0, f[1] - r[1] / s1, f[2] - r[2] / s2
    c[0, jac], c[1, jac + 1], c[2, jac + 2] = s0, s1, s2
    for k in range(3):
        p, o = (k + 1) % 3, (k + 2) % 3
        kip, kio = c[k, ACCEL.cross_coupling], c[k, ACCEL.cross_coupling + 1]
        c[k, jac + p] = 0.0 + (c[k, ACCEL.misalignment_hinge] + kip * f[k])
        c[k, jac + o] = 0.0 + (-c[k, ACCEL.misalignment_pendulum] + kio * f[k])
        c[k, ACCEL_WORK.residual] = r[k]
    step = _solve3(c, jac)
    return f[0] - step[0], f[1] - step[1], f[2] - step[2]


@kernel
def _gyro_r(c, k, omega, f, omega_m, optical, terms):
    j, m = (k + 1) % 3, (k + 2) % 3
    return omega[k] + gyro_axis_error(c, k, omega[k], omega[j], omega[m], f[0], f[1], f[2], optical, terms) - omega_m[k]


@kernel
def _gyro_residual(c, omega, f, omega_m, optical, terms):
    """r = ω + e_g(ω, f) − ω_m (reference.gyro_residual)."""
    return (_gyro_r(c, 0, omega, f, omega_m, optical, terms), _gyro_r(c, 1, omega, f, omega_m, optical, terms),
            _gyro_r(c, 2, omega, f, omega_m, optical, terms))


@kernel
def _accel_r(c, k, f, omega, f_m, last, before, n_history, dt, terms):
    p, o = (k + 1) % 3, (k + 2) % 3
    if n_history == 0:
        alpha = 0.0
    elif n_history == 1:
        alpha = (omega[o] - last[o]) / dt
    else:
        alpha = (1.5 * (omega[o] - last[o]) - 0.5 * (last[o] - before[o])) / dt
    return f[k] + accel_axis_error(c, k, f[k], f[p], f[o], alpha, omega[k], omega[p], terms) - f_m[k]


@kernel
def _accel_residual(c, f, omega, f_m, last, before, n_history, dt, terms):
    """r = f + e_a(f, ω, α(ω)) − f_m, α from the recovered rates of the last two samples
    (``last``, ``before``; module docstring; reference.accelerometer_residual,
    reference.angular_acceleration)."""
    return (_accel_r(c, 0, f, omega, f_m, last, before, n_history, dt, terms),
            _accel_r(c, 1, f, omega, f_m, last, before, n_history, dt, terms),
            _accel_r(c, 2, f, omega, f_m, last, before, n_history, dt, terms))


@kernel
def _invert(cg, ca, omega_m, f_m, last, before, n_history, dt, tolerance, max_iterations, optical,
            gyro_terms, accel_terms):
    """The solver of the module docstring for one run: (ω, f, converged, iterations)
    (reference.true_rates)."""
    omega, f = omega_m, f_m
    limit_a = tolerance * (1.0 + _max_abs(f_m))
    limit_g = tolerance * (1.0 + _max_abs(omega_m))
    r_a = _accel_residual(ca, f, omega, f_m, last, before, n_history, dt, accel_terms)
    for i in range(1, max_iterations + 1):
        f = _accel_newton(ca, f, r_a, accel_terms)
        r_g = _gyro_residual(cg, omega, f, omega_m, optical, gyro_terms)
        omega = _gyro_newton(cg, omega, r_g, gyro_terms)
        r_g = _gyro_residual(cg, omega, f, omega_m, optical, gyro_terms)
        r_a = _accel_residual(ca, f, omega, f_m, last, before, n_history, dt, accel_terms)
        if _max_abs(r_a) <= limit_a and _max_abs(r_g) <= limit_g:
            return omega, f, True, i
    return omega, f, False, max_iterations


@kernel
def _isolate(n, raw, corrected, usable_0, usable_1, thresholds, runs, flags, held, n_corrected, persistence):
    """The two-unit disagreement check and isolation of run n (module docstring); may
    latch a unit. ``raw``: the raw increments (Δθ, Δv) of unit 1 then 2, a 12-tuple."""
    slot = min(n_corrected, 2)
    for u in range(2):
        for c in range(6):
            value = raw[6 * u + c]
            if held:
                repeated = value == runs[u, n, RUN.raw + c]
                flags[u, n, FLAG.constant + c] = flags[u, n, FLAG.constant + c] + 1 if repeated else 0
            runs[u, n, RUN.raw + c] = value
            if n_corrected == 3:
                runs[u, n, RUN.corrected + c] = runs[u, n, RUN.corrected + 6 + c]
                runs[u, n, RUN.corrected + 6 + c] = runs[u, n, RUN.corrected + 12 + c]
            runs[u, n, RUN.corrected + 6 * slot + c] = corrected[u, c]
    disagree = False
    for c in range(6):
        if abs(corrected[0, c] - corrected[1, c]) > thresholds[c]:
            disagree = True
    disagree = disagree and usable_0 and usable_1
    run = flags[0, n, FLAG.disagreement] + 1 if disagree else 0
    for u in range(2):
        rough = 0.0
        if n_corrected >= 2:  # three samples in the history now
            for c in range(6):
                second = ((runs[u, n, RUN.corrected + 12 + c] - 2.0 * runs[u, n, RUN.corrected + 6 + c]) +
                          runs[u, n, RUN.corrected + c]) / thresholds[c]
                rough += second * second
        runs[u, n, RUN.roughness] = runs[u, n, RUN.roughness] + rough if disagree else 0.0
    if run >= persistence:
        stuck_0 = stuck_1 = False
        for c in range(6):
            if abs(corrected[0, c] - corrected[1, c]) > thresholds[c]:
                stuck_0 = stuck_0 or flags[0, n, FLAG.constant + c] >= persistence - 1
                stuck_1 = stuck_1 or flags[1, n, FLAG.constant + c] >= persistence - 1
        blame_1 = stuck_0 if stuck_0 != stuck_1 else runs[0, n, RUN.roughness] > runs[1, n, RUN.roughness]
        if blame_1:
            flags[0, n, FLAG.latched] = 1
        else:
            flags[1, n, FLAG.latched] = 1
        run = 0
    flags[0, n, FLAG.disagreement] = run


@kernel
def _epoch(t, limits, out_f, out_i, out_b):
    """(status, Δt) of a step to the input epoch ``t``, the epoch kept when it is a new sample;
    no new sample: zero increments, ``converged``, 0 iterations and units used."""
    time = limits[LIMITS.epoch]
    if time != time:
        return NOT_STARTED, 0.0
    dt = t - time
    if dt == 0.0:
        for n in range(out_f.shape[0]):
            for c in range(OUT_F.t):
                out_f[n, c] = 0.0
            out_i[n, OUT_I.iterations] = out_i[n, OUT_I.units_used] = 0
            out_b[n, OUT_B.converged] = True
        return NO_SAMPLE, dt
    if dt < 0.0:
        return WENT_BACK, dt
    limits[LIMITS.epoch] = t
    return STEPPED, dt


@kernel
def _correct(t, dt, x, b, gyro_bank, accel_bank, config, limits, runs, flags, out_f, out_i, out_b, cg, ca, corrected):
    """One sample of every run (module docstring) but the epoch: the inputs from ``x`` (float)
    and ``b`` (bool) in the columns IN_F, IN_B (the unit-2 inputs read when config[CONFIG.units]
    = 2 only), the outputs into the flat output arrays ``out_f`` (float), ``out_i`` (int),
    ``out_b`` (bool), the state in ``config``, ``runs``, ``flags``. Per run and unit everything is
    scalars and tuples but the work arrays ``cg`` (3, GYRO_WORK.size), ``ca`` (3, ACCEL_WORK.size)
    and ``corrected`` (2, 6), the block's (see above)."""
    units = config[CONFIG.units]
    n_history, held, n_corrected = config[CONFIG.history], config[CONFIG.raw], config[CONFIG.corrected]
    tolerance, max_iterations = limits[LIMITS.tolerance], config[CONFIG.max_iterations]
    persistence, optical = config[CONFIG.persistence], config[CONFIG.optical] != 0
    gyro_terms, accel_terms = config[CONFIG.gyro_terms], config[CONFIG.accel_terms]
    thresholds = (limits[LIMITS.thresholds], limits[LIMITS.thresholds + 1], limits[LIMITS.thresholds + 2],
                  limits[LIMITS.thresholds + 3], limits[LIMITS.thresholds + 4], limits[LIMITS.thresholds + 5])
    for n in range(out_f.shape[0]):
        dtheta_1, dv_1 = _row(x, n, IN_F.dtheta_1), _row(x, n, IN_F.dv_1)
        temperature_1, saturated_1, valid_1 = x[n, IN_F.temperature_1], b[n, IN_B.saturated_1], b[n, IN_B.valid_1]
        dtheta_2, dv_2 = _row(x, n, IN_F.dtheta_2), _row(x, n, IN_F.dv_2)
        temperature_2, saturated_2, valid_2 = x[n, IN_F.temperature_2], b[n, IN_B.saturated_2], b[n, IN_B.valid_2]
        converged_0 = converged_1 = True
        iterations_0 = iterations_1 = 0
        usable_0 = valid_1 and not saturated_1 and flags[0, n, FLAG.latched] == 0
        usable_1 = units == 2 and valid_2 and not saturated_2 and flags[1, n, FLAG.latched] == 0
        for u in range(units):
            dtheta, dv, temperature = (dtheta_1, dv_1, temperature_1) if u == 0 else (dtheta_2, dv_2, temperature_2)
            delta_t = temperature - runs[u, n, RUN.reference]
            coefficients_at(gyro_bank, config, CONFIG.gyro_thermal, n, delta_t, cg)
            coefficients_at(accel_bank, config, CONFIG.accel_thermal, n, delta_t, ca)
            omega_m = (dtheta[0] / dt, dtheta[1] / dt, dtheta[2] / dt)
            f_m = (dv[0] / dt, dv[1] / dt, dv[2] / dt)
            last = (runs[u, n, RUN.history], runs[u, n, RUN.history + 1], runs[u, n, RUN.history + 2])
            before = (runs[u, n, RUN.history + 3], runs[u, n, RUN.history + 4], runs[u, n, RUN.history + 5])
            omega, f, converged, iterations = _invert(cg, ca, omega_m, f_m, last, before, n_history, dt,
                                                      tolerance, max_iterations, optical, gyro_terms, accel_terms)
            for k in range(3):
                runs[u, n, RUN.history + 3 + k] = last[k]
                runs[u, n, RUN.history + k] = omega[k]
                # the raw increment less the error removed: nothing removed gives the input bit for bit
                corrected[u, k] = dtheta[k] - (omega_m[k] - omega[k]) * dt
                corrected[u, 3 + k] = dv[k] - (f_m[k] - f[k]) * dt
            if u == 0:
                converged_0, iterations_0 = converged, iterations
            else:
                converged_1, iterations_1 = converged, iterations
        if units == 2:
            raw = dtheta_1 + dv_1 + dtheta_2 + dv_2
            _isolate(n, raw, corrected, usable_0, usable_1, thresholds, runs, flags, held, n_corrected, persistence)
            usable_0 = usable_0 and flags[0, n, FLAG.latched] == 0
            usable_1 = usable_1 and flags[1, n, FLAG.latched] == 0
        # weights: the usable units; if none, those not latched; if none, every unit
        count = usable_0 + usable_1
        if count > 0:
            weight_0, weight_1 = 1.0 if usable_0 else 0.0, 1.0 if usable_1 else 0.0
        else:
            free_0, free_1 = flags[0, n, FLAG.latched] == 0, units == 2 and flags[1, n, FLAG.latched] == 0
            weight_0, weight_1 = 1.0 if free_0 else 0.0, 1.0 if free_1 else 0.0
            count = free_0 + free_1
            if count == 0:
                weight_0, weight_1 = 1.0, 1.0
                count = units
        weight_0, weight_1 = weight_0 / count, weight_1 / count
        for c in range(6):
            value = weight_0 * corrected[0, c]
            if units == 2:
                value = value + weight_1 * corrected[1, c]
            out_f[n, OUT_F.dtheta_b + c] = value  # OUT_F.dv_b = OUT_F.dtheta_b + 3
            out_f[n, OUT_F.omega_b + c] = value / dt  # OUT_F.f_b = OUT_F.omega_b + 3
        out_f[n, OUT_F.t] = t
        all_converged, worst = True, 0
        if weight_0 != 0.0:
            all_converged, worst = converged_0, iterations_0
        if units == 2 and weight_1 != 0.0:
            all_converged, worst = all_converged and converged_1, max(worst, iterations_1)
        out_b[n, OUT_B.converged] = all_converged
        out_i[n, OUT_I.iterations] = worst
        out_b[n, OUT_B.unit_failed_1] = not usable_0
        out_b[n, OUT_B.unit_failed_2] = units == 2 and not usable_1
        out_i[n, OUT_I.units_used] = count
    config[CONFIG.history] = min(n_history + 1, 2)
    if units == 2:
        config[CONFIG.raw] = 1
        config[CONFIG.corrected] = min(n_corrected + 1, 3)


@kernel
def correction_kernel(x, b, gyro_bank, accel_bank, config, limits, runs, flags, out_f, out_i, out_b, cg, ca,
                      corrected):
    """One step of every run to the input epoch x[0, IN_F.t_in], the inputs in the flat arrays
    ``x`` (float) and ``b`` (bool), columns IN_F, IN_B (:func:`_correct`, its work arrays ``cg``,
    ``ca``, ``corrected``): the status, STEPPED, NO_SAMPLE, NOT_STARTED or WENT_BACK."""
    t = x[0, IN_F.t_in]
    status, dt = _epoch(t, limits, out_f, out_i, out_b)
    if status == STEPPED:
        _correct(t, dt, x, b, gyro_bank, accel_bank, config, limits, runs, flags, out_f, out_i, out_b, cg, ca,
                 corrected)
    return status


@kernel
def correction_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:func:`correction_kernel` as a tick kernel (:mod:`insfmu.fmi.ticks`): ``state`` = (gyro
    bank, accelerometer bank, config, limits, runs, flags, the work arrays); STEPPED for a sample or none (a
    held input), the error statuses else."""
    status = correction_kernel(x_f, x_b, state[0], state[1], state[2], state[3], state[4], state[5], y_f, y_i, y_b,
                               state[6], state[7], state[8])
    return STEPPED if status == NO_SAMPLE else status


def _outputs(n_runs: int) -> PortArrays:
    return PortArrays({name: Port(size, OUTPUT_KINDS.get(name, float)) for name, size in OUTPUTS.items()}, n_runs)


class SensorCorrectionBlock:
    """Correction of one or two ISAs for ``n_runs`` runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        ISA parameters (a ``preset`` and the values that override it, resolved by
        :func:`imu_fmu.presets.resolve_parameters`: bind the same preset or ``.ssv`` as
        the ImuSensor), plus the correction settings of :data:`SETTINGS` (defaults there).
    n_runs : int
    out : PortArrays of :data:`OUTPUTS`, optional
        Where the outputs are written (the ports' arrays); default the block's own.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, out: PortArrays | None = None):
        settings = {**SETTINGS, **{k: v for k, v in parameters.items() if k in SETTINGS}}
        check_settings(settings)
        isa = {k: v for k, v in parameters.items() if k not in SETTINGS}
        p = resolve_parameters(isa)
        self.parameters, self.settings, self.n_runs = p, settings, n_runs
        self.n_units = int(settings["n_units"])
        self.tolerance, self.max_iterations = float(settings["tolerance"]), int(settings["max_iterations"])
        gyro, accel, _ = calibrated_banks(p, n_runs)
        #: the coefficients removed (flagged corrected), shared by the units
        self.gyro_bank, self.accel_bank = gyro.corrected_only(), accel.corrected_only()
        self.gyro_terms, self.accel_terms = self.gyro_bank.active_terms(), self.accel_bank.active_terms()
        self.optical = bool(p["gyro_optical"])
        self.persistence = int(settings["persistence_samples"])
        (self._gyro, gyro_thermal), (self._accel, accel_thermal) = self.gyro_bank.packed(), self.accel_bank.packed()
        self._config = np.zeros(CONFIG.size, np.int64)
        self._config[[CONFIG.units, CONFIG.max_iterations, CONFIG.optical, CONFIG.gyro_terms, CONFIG.accel_terms,
                      CONFIG.persistence]] = (self.n_units, self.max_iterations, self.optical,
                                              gyro_mask(self.gyro_terms), accel_mask(self.accel_terms),
                                              self.persistence)
        self._config[CONFIG.span("gyro_thermal")] = gyro_thermal
        self._config[CONFIG.span("accel_thermal")] = accel_thermal
        self._limits = np.array([math.nan, self.tolerance] + [settings["disagreement_dtheta_rad"]] * 3 +
                                [settings["disagreement_dv_m_s"]] * 3, dtype=float)
        self._runs = np.zeros((2, n_runs, RUN.size))
        self._runs[..., RUN.reference] = real_parameter(p, "temperature_reference_c", (n_runs,))
        self._flags = np.zeros((2, n_runs, FLAG.size), np.int64)
        #: the kernel's work arrays (_correct): a unit's coefficients and Newton step, the units' corrected increments
        self._work = (np.empty((3, GYRO_WORK.size)), np.empty((3, ACCEL_WORK.size)), np.empty((2, 6)))
        self.out = _outputs(n_runs) if out is None else out
        check_columns("SensorCorrection outputs", self.out.column, _OUT)
        self.outputs = self.out.views
        self._f, self._i, self._b = self.out.flat[float], self.out.flat[int], self.out.flat[bool]

    @property
    def time(self) -> float:
        """The input epoch of the last sample (nan before the start)."""
        return float(self._limits[LIMITS.epoch])

    @property
    def latched(self) -> np.ndarray:
        """(n_units, N): the units latched failed."""
        return self._flags[:self.n_units, :, FLAG.latched] != 0

    def start(self, t0: float) -> dict:
        """Take the input epoch at the start time; outputs: no sample yet."""
        self._limits[LIMITS.epoch] = t0
        o = self.outputs
        o["t"][:] = self.time
        o["converged"][:] = True
        return o

    def step(self, x: np.ndarray, b: np.ndarray) -> dict:
        """The sample ending at the input epoch ``x[0, IN_F.t_in]``; outputs updated in place
        and returned. ``x`` (N, IN_F.size) float and ``b`` (N, IN_B.size) bool hold the inputs
        (:data:`INPUTS`) in the columns IN_F, IN_B: the flat arrays of a
        :class:`insfmu.fmi.ports.PortArrays` of the inputs, as an FMU holds them."""
        status = correction_kernel(x, b, self._gyro, self._accel, self._config, self._limits, self._runs,
                                   self._flags, self._f, self._i, self._b, *self._work)
        if status >= NOT_STARTED:
            self._refuse(status, float(x[0, IN_F.t_in]))
        return self.outputs

    def tick_state(self) -> tuple:
        """The ``state`` of :func:`correction_tick`."""
        return (self._gyro, self._accel, self._config, self._limits, self._runs, self._flags, *self._work)

    def _refuse(self, status: int, t: float) -> None:
        if status == NOT_STARTED:
            raise ValueError("SensorCorrection: call start() before step()")
        raise ValueError(f"SensorCorrection: the input epoch t_in went back from {self.time!r} to {t!r} s; "
                         f"connect the ImuSensor's t output to t_in")
