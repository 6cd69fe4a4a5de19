"""The SensorCorrection's inversion in plain numpy and scipy: the reference of its kernel.

Open this module first. :func:`nav_fmu.sensor_correction.correction_kernel` solves the
same equations run by run by block Newton-Raphson for speed;
``tests/test_sensor_correction_reference.py`` runs both on the same samples and asserts
that they agree to the kernel's tolerance. Here the equations are solved by
:func:`scipy.optimize.root` (MINPACK's hybrid method), independent of that solver.

Per unit and sample of length Δt (the source's "sensor corrections" block, §4.5, Fig. 34;
DESIGN §2): the measured mean rates ω_m = Δθ_out/Δt, f_m = Δv_out/Δt; the true mean
rates ω, f solve

    ω + e_g(c_g(T_m), ω, f)        = ω_m     (:func:`gyro_residual`)
    f + e_a(c_a(T_m), f, ω, α(ω)) = f_m     (:func:`accelerometer_residual`)

with the output models of the ImuSensor (:func:`imu_fmu.gyro_model.gyro_axis_error`,
IEEE Std 952/517, source Eq. 47; :func:`imu_fmu.accelerometer_model.accel_axis_error`,
IEEE Std 1293, source Eq. 49) and the calibrated coefficients flagged corrected at the
measured temperature (:func:`coefficients_at_temperature`); α is the hinge-axis angular
acceleration estimated from the recovered rates (:func:`angular_acceleration`). The
corrected increment is the raw one less the error removed (:func:`corrected_increments`),
and the units usable this sample are averaged (:func:`average_of_usable_units`).

Not here: the latched isolation of a failed unit of two (the kernel's ``_isolate``); the
reference is for healthy or transiently unusable units.

Public: :class:`SensorCorrectionReference` and the step functions.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import root

from imu_fmu.accelerometer_model import accel_axis_error, term_mask as accel_mask
from imu_fmu.calibration import coefficients_at, real_parameter
from imu_fmu.gyro_model import gyro_axis_error, term_mask as gyro_mask

ALL_GYRO_TERMS, ALL_ACCEL_TERMS = gyro_mask(), accel_mask()


def coefficients_at_temperature(bank, n: int, delta_t: float) -> np.ndarray:
    """The coefficients (3 axes, elements) of run ``n`` of a :class:`imu_fmu.calibration.
    CoefficientBank` at ΔT = T_m − T_ref: c + ΔT c_t1 + ΔT² c_t2 + ΔT³ c_t3."""
    packed, thermal = bank.packed()
    out = np.empty(packed.shape[1:3])
    coefficients_at(packed, thermal, 0, n, delta_t, out)
    return out


def angular_acceleration(omega: np.ndarray, recovered: list[np.ndarray], dt: float) -> np.ndarray:
    """α ≈ Δω/Δt over the sample from the recovered mean rates (mid-interval values),
    extrapolated linearly to the interval's ends: (3/2 (ω̄_k − ω̄_{k−1}) − 1/2 (ω̄_{k−1} −
    ω̄_{k−2}))/Δt, (ω̄_k − ω̄_{k−1})/Δt after one sample, 0 at the first; ``recovered``
    newest first."""
    if not recovered:
        return np.zeros(3)
    if len(recovered) == 1:
        return (omega - recovered[0]) / dt
    return (1.5 * (omega - recovered[0]) - 0.5 * (recovered[0] - recovered[1])) / dt


def gyro_residual(c_g: np.ndarray, omega: np.ndarray, f: np.ndarray, omega_m: np.ndarray,
                  optical: bool) -> np.ndarray:
    """r_g,k = ω_k + e_g,k(ω_k, ω_j, ω_l, f) − ω_m,k, (j, l) = (k+1, k+2) cyclic."""
    return np.array([omega[k] + gyro_axis_error(c_g, k, omega[k], omega[(k + 1) % 3], omega[(k + 2) % 3],
                                                f[0], f[1], f[2], optical, ALL_GYRO_TERMS) - omega_m[k]
                     for k in range(3)])


def accelerometer_residual(c_a: np.ndarray, f: np.ndarray, omega: np.ndarray, alpha: np.ndarray,
                           f_m: np.ndarray) -> np.ndarray:
    """r_a,k = f_k + e_a,k(f_k, f_p, f_o, α_o, ω_k, ω_p) − f_m,k, pendulum axis p = k+1 and
    hinge axis o = k+2 (cyclic)."""
    return np.array([f[k] + accel_axis_error(c_a, k, f[k], f[(k + 1) % 3], f[(k + 2) % 3], alpha[(k + 2) % 3],
                                             omega[k], omega[(k + 1) % 3], ALL_ACCEL_TERMS) - f_m[k]
                     for k in range(3)])


def true_rates(c_g: np.ndarray, c_a: np.ndarray, omega_m: np.ndarray, f_m: np.ndarray,
               recovered: list[np.ndarray], dt: float, optical: bool) -> tuple[np.ndarray, np.ndarray]:
    """(ω, f) solving both models at once from (ω_m, f_m), to machine precision."""
    def residuals(x):
        omega, f = x[:3], x[3:]
        alpha = angular_acceleration(omega, recovered, dt)
        return np.concatenate([gyro_residual(c_g, omega, f, omega_m, optical),
                               accelerometer_residual(c_a, f, omega, alpha, f_m)])

    solution = root(residuals, np.concatenate([omega_m, f_m]), method="hybr", tol=1e-15)
    if not np.all(np.isfinite(solution.x)):
        raise ArithmeticError(f"no inverse of the output models at ω_m = {omega_m}, f_m = {f_m}")
    return solution.x[:3], solution.x[3:]


def corrected_increments(d_theta: np.ndarray, d_v: np.ndarray, omega_m: np.ndarray, f_m: np.ndarray,
                         omega: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
    """The raw increments less the error removed, Δθ − (ω_m − ω) Δt and Δv − (f_m − f) Δt
    (6,): nothing removed gives the raw increments bit for bit."""
    return np.concatenate([d_theta - (omega_m - omega) * dt, d_v - (f_m - f) * dt])


def average_of_usable_units(corrected: list[np.ndarray], usable: list[bool]) -> tuple[np.ndarray, int]:
    """The mean of the usable units' corrected increments, and how many; when none is
    usable, the mean of every unit (degraded data rather than none)."""
    chosen = [c for c, ok in zip(corrected, usable) if ok] or corrected
    return np.mean(chosen, axis=0), len(chosen)


class SensorCorrectionReference:
    """The correction of one or two units for N runs, from the calibrated banks, settings
    and reference temperatures of a :class:`nav_fmu.sensor_correction.SensorCorrectionBlock`."""

    def __init__(self, block):
        self.gyro_bank, self.accel_bank, self.optical = block.gyro_bank, block.accel_bank, block.optical
        self.n_units, self.n_runs = block.n_units, block.n_runs
        self.reference_temperature = real_parameter(block.parameters, "temperature_reference_c", (block.n_runs,))
        self.recovered = [[[] for _ in range(block.n_runs)] for _ in range(block.n_units)]   # ω̄, newest first
        self.t = None

    def start(self, t0: float) -> None:
        self.t = t0

    def step(self, t: float, dtheta, dv, temperature, saturated, valid) -> dict[str, np.ndarray]:
        """The sample ending at ``t``; per unit (lists) the (N, 3) raw increments, (N,)
        measured temperatures, saturated and valid flags. Outputs dtheta_b, dv_b, units_used."""
        dt, self.t = t - self.t, t
        out = {"dtheta_b": np.empty((self.n_runs, 3)), "dv_b": np.empty((self.n_runs, 3)),
               "units_used": np.empty(self.n_runs, dtype=int)}
        for n in range(self.n_runs):
            corrected, usable = [], []
            for u in range(self.n_units):
                delta_t = temperature[u][n] - self.reference_temperature[n]
                c_g = coefficients_at_temperature(self.gyro_bank, n, delta_t)
                c_a = coefficients_at_temperature(self.accel_bank, n, delta_t)
                omega_m, f_m = dtheta[u][n] / dt, dv[u][n] / dt
                history = self.recovered[u][n]
                omega, f = true_rates(c_g, c_a, omega_m, f_m, history, dt, self.optical)
                self.recovered[u][n] = [omega, *history][:2]
                corrected.append(corrected_increments(dtheta[u][n], dv[u][n], omega_m, f_m, omega, f, dt))
                usable.append(bool(valid[u][n]) and not bool(saturated[u][n]))
            mean, count = average_of_usable_units(corrected, usable)
            out["dtheta_b"][n], out["dv_b"][n], out["units_used"][n] = mean[:3], mean[3:], count
        return out
