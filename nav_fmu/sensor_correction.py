"""The SensorCorrection block: inversion of the ISA output models, dual-ISA averaging and
failure isolation.

Plain numpy with a leading run axis (DESIGN §10); the slave ``sensor_correction_slave.py``
only copies values in and out. Source: DESIGN §2 and §5, the source's "sensor
corrections" block (§4.5, Fig. 34): the navigation side inverts the output models of the
ImuSensor with the *calibrated* coefficients at the *measured* temperature.

**Models inverted** (the same functions the ImuSensor evaluates, with another bank):
gyro :func:`imu_fmu.gyro_model.gyro_rate_error` (IEEE Std 952/517, source Eq. 47),
accelerometer :func:`imu_fmu.accelerometer_model.accel_error` (IEEE Std 1293, source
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

so the recovered increments ω·Δt, f·Δt are within ≈ tol·(1 + |x_m|)·Δt of the exact
inverse. A model linear in the inputs converges at the first iteration; ``iterations``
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

Public: :class:`SensorCorrectionBlock`, :func:`invert_output_models`,
:func:`check_settings`, :data:`SETTINGS`, :data:`OUTPUTS`.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from imu_fmu.accelerometer_model import ALL_TERMS as ACCEL_TERMS, HINGE, PENDULUM, accel_error
from insfmu.attitude import max_abs
from imu_fmu.calibration import CoefficientBank, calibrated_banks, real_parameter
from imu_fmu.gyro_model import ALL_TERMS as GYRO_TERMS, NEXT, OTHER, gyro_rate_error
from imu_fmu.presets import resolve_parameters

#: the correction's own parameters (not in the ISA presets) and their defaults
SETTINGS = {
    "n_units": 1,
    "tolerance": 1e-12,
    "max_iterations": 20,
    "disagreement_dtheta_rad": 3 * math.pi * 2.0 ** -15,  # 3 LSB of the requirement's attitude increment
    "disagreement_dv_m_s": 3 * 0.04572,                    # 3 LSB of the requirement's speed increment
    "persistence_samples": 3,
}
SETTING_DESCRIPTIONS = {
    "n_units": "number of ISAs read: 1 or 2 (inputs *_1, *_2)",
    "tolerance": "Newton-Raphson tolerance on the model residuals, relative with a floor of 1 SI unit, > 0",
    "max_iterations": "iteration cap of the accelerometer/gyro Newton-Raphson loop, >= 1",
    "disagreement_dtheta_rad": "two-ISA check: corrected angle increments differing by more than this disagree [rad], > 0",
    "disagreement_dv_m_s": "two-ISA check: corrected velocity increments differing by more than this disagree [m/s], > 0",
    "persistence_samples": "two-ISA check: samples of disagreement in a row before a unit is isolated, >= 1",
}
#: output name → components (None: scalar per run)
OUTPUTS = {"dtheta_b": 3, "dv_b": 3, "omega_b": 3, "f_b": 3, "t": None, "converged": None, "iterations": None,
           "unit_failed_1": None, "unit_failed_2": None, "units_used": None}
OUTPUT_KINDS = {"converged": bool, "unit_failed_1": bool, "unit_failed_2": bool, "iterations": int, "units_used": int}
_AXES = np.arange(3)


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


def _gyro_jacobian(c: np.ndarray, omega: np.ndarray, terms: frozenset[str] | None = None) -> np.ndarray:
    """I + ∂e_g/∂ω, (M, 3, 3); only its diagonal, (M, 3), when no cross-axis term is in ``terms``."""
    on = GYRO_TERMS if terms is None else terms
    slope = 1.0 + c[..., 1]
    if "asymmetry" in on:
        slope = slope + c[..., 2] * np.sign(omega)
    if "k2" in on or "k3" in on:
        slope = slope + (2.0 * c[..., 3] + 3.0 * c[..., 4] * omega) * omega
    if "misalignment" not in on and "anisoinertia" not in on:
        return slope
    j = np.zeros(omega.shape + (3,))
    j[:, _AXES, _AXES] = slope
    j[:, _AXES, NEXT] += c[..., 5] + c[..., 16] * omega[:, OTHER]
    j[:, _AXES, OTHER] += c[..., 6] + c[..., 16] * omega[:, NEXT]
    return j


def _accel_jacobian(c: np.ndarray, f: np.ndarray, terms: frozenset[str] | None = None) -> np.ndarray:
    """I + ∂e_a/∂f, (M, 3, 3); only its diagonal, (M, 3), when no cross-axis term is in ``terms``."""
    on = ACCEL_TERMS if terms is None else terms
    fp, fo = f[:, PENDULUM], f[:, HINGE]
    slope = 1.0 + c[..., 1]
    if "asymmetry" in on:
        slope = slope + c[..., 2] * np.sign(f)
    if "k2" in on or "k3" in on:
        slope = slope + (2.0 * c[..., 3] + 3.0 * c[..., 4] * f) * f
    if "cross_coupling" in on:
        slope = slope + c[..., 7] * fp + c[..., 8] * fo
    elif "misalignment_hinge" not in on and "misalignment_pendulum" not in on:
        return slope
    j = np.zeros(f.shape + (3,))
    j[:, _AXES, _AXES] = slope
    j[:, _AXES, PENDULUM] += c[..., 5] + c[..., 7] * f
    j[:, _AXES, HINGE] += -c[..., 6] + c[..., 8] * f
    return j


def _newton_step(x: np.ndarray, jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """x − J⁻¹ r, for J (M, 3, 3) or a diagonal J given as (M, 3)."""
    if jacobian.ndim == 2:
        return x - residual / jacobian
    return x - np.linalg.solve(jacobian, residual[..., None])[..., 0]


def invert_output_models(gyro_c: np.ndarray, accel_c: np.ndarray, omega_m: np.ndarray, f_m: np.ndarray,
                         domega, tolerance: float, max_iterations: int, optical: bool = False,
                         gyro_terms: frozenset[str] | None = None, accel_terms: frozenset[str] | None = None):
    """Solve the coupled output models for the true mean rates (module docstring, "Solver").

    Parameters
    ----------
    gyro_c, accel_c : (M, 3, 17), (M, 3, 11) coefficients to remove, SI, at the measured temperature
    omega_m, f_m : (M, 3) measured mean rate [rad/s] and specific force [m/s²]
    domega : callable ω (M, 3) → angular acceleration α (M, 3) [rad/s²] used in the
        accelerometer model (held fixed during an accelerometer step)
    tolerance, max_iterations : the stopping rule
    optical : drop the gyro acceleration terms
    gyro_terms, accel_terms : the non-zero terms (speed only)

    Returns
    -------
    (omega, f, converged (M,) bool, iterations (M,) int): ``iterations`` is the first
    converged iteration, ``max_iterations`` where it did not converge.
    """
    omega, f = omega_m.copy(), f_m.copy()
    limit_a = tolerance * (1.0 + max_abs(f_m))
    limit_g = tolerance * (1.0 + max_abs(omega_m))
    converged = np.zeros(omega.shape[0], bool)
    iterations = np.full(omega.shape[0], max_iterations, dtype=int)
    alpha = domega(omega)
    r_a = f + accel_error(accel_c, f, omega, alpha, terms=accel_terms) - f_m
    for i in range(1, max_iterations + 1):
        f_new = _newton_step(f, _accel_jacobian(accel_c, f, accel_terms), r_a)
        r_g = omega + gyro_rate_error(gyro_c, omega, f_new, optical, terms=gyro_terms) - omega_m
        omega_new = _newton_step(omega, _gyro_jacobian(gyro_c, omega, gyro_terms), r_g)
        r_g = omega_new + gyro_rate_error(gyro_c, omega_new, f_new, optical, terms=gyro_terms) - omega_m
        alpha = domega(omega_new)
        r_a_new = f_new + accel_error(accel_c, f_new, omega_new, alpha, terms=accel_terms) - f_m
        if converged.any():  # a converged run keeps its solution while others iterate
            keep = converged[:, None]
            f, omega, r_a = np.where(keep, f, f_new), np.where(keep, omega, omega_new), np.where(keep, r_a, r_a_new)
        else:
            f, omega, r_a = f_new, omega_new, r_a_new
        done = (max_abs(r_a) <= limit_a) & (max_abs(r_g) <= limit_g)
        iterations = np.where(done & ~converged, i, iterations)
        converged |= done
        if converged.all():
            break
    return omega, f, converged, iterations


def _tiled(bank: CoefficientBank, units: int) -> CoefficientBank:
    """The bank repeated for ``units`` units along the run axis (unit-major)."""
    t = None if bank.temperature is None else np.concatenate([bank.temperature] * units)
    return CoefficientBank(bank.sensor, np.concatenate([bank.value] * units), t, dict(bank.corrected))


class SensorCorrectionBlock:
    """Correction of one or two ISAs for ``n_runs`` runs (module docstring).

    Parameters
    ----------
    parameters : mapping
        ISA parameters (a ``preset`` and the values that override it, resolved by
        :func:`imu_fmu.presets.resolve_parameters`: bind the same preset or ``.ssv`` as
        the ImuSensor), plus the correction settings of :data:`SETTINGS` (defaults there).
    n_runs : int
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1):
        settings = {**SETTINGS, **{k: v for k, v in parameters.items() if k in SETTINGS}}
        check_settings(settings)
        isa = {k: v for k, v in parameters.items() if k not in SETTINGS}
        p = resolve_parameters(isa)
        self.parameters, self.settings, self.n_runs = p, settings, n_runs
        self.n_units = int(settings["n_units"])
        self.tolerance, self.max_iterations = float(settings["tolerance"]), int(settings["max_iterations"])
        gyro, accel, _ = calibrated_banks(p, n_runs)
        #: the coefficients removed (flagged corrected), one block of n_runs rows per unit
        self.gyro_bank = _tiled(gyro.corrected_only(), self.n_units)
        self.accel_bank = _tiled(accel.corrected_only(), self.n_units)
        self.gyro_terms, self.accel_terms = self.gyro_bank.active_terms(), self.accel_bank.active_terms()
        self.optical = bool(p["gyro_optical"])
        self.reference_temperature = np.tile(real_parameter(p, "temperature_reference_c", (n_runs,)), self.n_units)
        self.thresholds = np.array([settings["disagreement_dtheta_rad"]] * 3 + [settings["disagreement_dv_m_s"]] * 3)
        self.persistence = int(settings["persistence_samples"])
        m = self.n_units * n_runs
        self.history = []                         # recovered mean rates of the last two samples, (M, 3)
        # the isolation's state (two units only, :meth:`_isolate`)
        self.raw_previous = None                  # raw increments of the last sample, (U, N, 6)
        self.constant_run = np.zeros((self.n_units, n_runs, 6), int)  # samples each raw channel repeated
        self.corrected_history = []               # corrected increments of the last three samples, (U, N, 6)
        self.disagreement_run = np.zeros(n_runs, int)
        self.roughness = np.zeros((self.n_units, n_runs))
        self.latched = np.zeros((self.n_units, n_runs), bool)
        self.time = math.nan
        self.outputs = {name: np.zeros((n_runs,) if size is None else (n_runs, size), dtype=OUTPUT_KINDS.get(name, float))
                        for name, size in OUTPUTS.items()}
        self._m = m

    def start(self, t0: float) -> dict:
        """Take the input epoch at the start time; outputs: no sample yet."""
        self.time = float(t0)
        o = self.outputs
        o["t"][:] = self.time
        o["converged"][:] = True
        return o

    # ------------------------------------------------------------------------------
    def _domega(self, dt: float):
        """α(ω) of the module docstring from the recovered rate history."""
        h = self.history
        if not h:
            return lambda omega: np.zeros_like(omega)
        if len(h) == 1:
            return lambda omega: (omega - h[-1]) / dt
        return lambda omega: (1.5 * (omega - h[-1]) - 0.5 * (h[-1] - h[-2])) / dt

    def correct(self, dt: float, dtheta: np.ndarray, dv: np.ndarray, temperature: np.ndarray):
        """The corrected increments of every unit: (dtheta, dv, converged, iterations), unit-major (M, ...)."""
        delta_t = temperature.reshape(-1) - self.reference_temperature
        d_theta, d_v = dtheta.reshape(-1, 3), dv.reshape(-1, 3)
        omega_m, f_m = d_theta / dt, d_v / dt
        omega, f, converged, iterations = invert_output_models(
            self.gyro_bank.at(delta_t), self.accel_bank.at(delta_t), omega_m, f_m, self._domega(dt),
            self.tolerance, self.max_iterations, self.optical, self.gyro_terms, self.accel_terms)
        self.history = (self.history + [omega])[-2:]
        # the raw increment less the error removed: nothing removed gives the input bit for bit
        return d_theta - (omega_m - omega) * dt, d_v - (f_m - f) * dt, converged, iterations

    def step(self, t: float, dtheta: np.ndarray, dv: np.ndarray, temperature: np.ndarray,
             saturated: np.ndarray, valid: np.ndarray) -> dict:
        """The sample ending at the input epoch ``t``; outputs updated in place and returned.

        Parameters (unit axis first, then runs): dtheta, dv (n_units, N, 3) raw
        increments; temperature (n_units, N) measured [°C]; saturated, valid (n_units, N).
        """
        if math.isnan(self.time):
            raise ValueError("SensorCorrection: call start() before step()")
        t = float(t)
        dt = t - self.time
        o = self.outputs
        U, N = self.n_units, self.n_runs
        if dt == 0.0:  # no new sample
            for name in ("dtheta_b", "dv_b", "omega_b", "f_b"):
                o[name][:] = 0.0
            o["units_used"][:] = 0
            o["iterations"][:] = 0
            o["converged"][:] = True
            return o
        if dt < 0:
            raise ValueError(f"SensorCorrection: the input epoch t_in went back from {self.time!r} to {t!r} s; "
                             f"connect the ImuSensor's t output to t_in")
        self.time = t
        dtheta = np.asarray(dtheta, float).reshape(U, N, 3)
        dv = np.asarray(dv, float).reshape(U, N, 3)
        saturated = np.asarray(saturated, bool).reshape(U, N)
        valid = np.asarray(valid, bool).reshape(U, N)
        d_theta, d_v, converged, iterations = self.correct(dt, dtheta, dv, np.asarray(temperature, float).reshape(U, N))
        d_theta, d_v = d_theta.reshape(U, N, 3), d_v.reshape(U, N, 3)
        converged, iterations = converged.reshape(U, N), iterations.reshape(U, N)

        usable = valid & ~saturated & ~self.latched
        if U == 2:
            self._isolate(dtheta, dv, d_theta, d_v, usable)
            usable &= ~self.latched
        weights = usable.copy()
        none = ~weights.any(axis=0)
        if none.any():
            fallback = ~self.latched
            fallback[:, ~fallback.any(axis=0)] = True
            weights[:, none] = fallback[:, none]
        count = weights.sum(axis=0)
        w = weights / count
        o["dtheta_b"][:] = (w[..., None] * d_theta).sum(axis=0)
        o["dv_b"][:] = (w[..., None] * d_v).sum(axis=0)
        o["omega_b"][:] = o["dtheta_b"] / dt
        o["f_b"][:] = o["dv_b"] / dt
        o["t"][:] = t
        o["converged"][:] = (converged | ~weights).all(axis=0)
        o["iterations"][:] = np.where(weights, iterations, 0).max(axis=0)
        o["unit_failed_1"][:] = ~usable[0]
        o["unit_failed_2"][:] = ~usable[1] if U == 2 else False
        o["units_used"][:] = count
        return o

    def _isolate(self, dtheta: np.ndarray, dv: np.ndarray, d_theta: np.ndarray, d_v: np.ndarray,
                 usable: np.ndarray) -> None:
        """The two-unit disagreement check and isolation (module docstring) from the raw
        (dtheta, dv) and corrected (d_theta, d_v) increments, (U, N, 3); latches a unit."""
        corrected = np.concatenate([d_theta, d_v], axis=-1)  # (U, N, 6)
        raw = np.concatenate([dtheta, dv], axis=-1)
        self.constant_run = (np.where(raw == self.raw_previous, self.constant_run + 1, 0)
                             if self.raw_previous is not None else self.constant_run)
        self.raw_previous = raw
        self.corrected_history = (self.corrected_history + [corrected])[-3:]
        both = usable.all(axis=0)
        difference = np.abs(corrected[0] - corrected[1]) > self.thresholds  # (N, 6)
        disagree = both & difference.any(axis=-1)
        self.disagreement_run = np.where(disagree, self.disagreement_run + 1, 0)
        h = self.corrected_history
        if len(h) == 3:
            second = (h[2] - 2.0 * h[1] + h[0]) / self.thresholds
            rough = np.sum(second * second, axis=-1)
        else:
            rough = np.zeros(self.roughness.shape)
        self.roughness = np.where(disagree, self.roughness + rough, 0.0)
        isolate = self.disagreement_run >= self.persistence
        if not isolate.any():
            return
        stuck = np.any((self.constant_run >= self.persistence - 1) & difference, axis=-1)  # (U, N)
        blame_1 = np.where(stuck[0] != stuck[1], stuck[0], self.roughness[0] > self.roughness[1])
        self.latched[0] |= isolate & blame_1
        self.latched[1] |= isolate & ~blame_1
        self.disagreement_run[isolate] = 0
