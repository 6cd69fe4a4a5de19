"""The Strapdown's navigation equations in plain numpy: the reference of its step kernel.

Open this module first. :func:`nav_fmu.strapdown.step_kernel` implements the same
equations run by run in scalar arithmetic for speed; ``tests/test_strapdown_reference.py``
runs both on the same increments over many configurations and asserts that they agree.
One function per step of the algorithm (Savage 1998, "Strapdown inertial navigation
integration algorithm design", *J. Guidance* 21(1) part 1 attitude, 21(2) part 2
velocity and position, in the inertial frame; one update per INS interval [t_{k−1}, t_k]
from that interval's corrected increments Δθ_k, Δν_k, body axes):

1. :func:`rotation_vector` and :func:`body_velocity_increment`: coning, rotation and
   sculling compensation (:mod:`nav_fmu.coning` for the algorithms and their errors);
2. :func:`attitude_update`: q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}), normalised;
3. :func:`specific_force_increment_i`: Δv_sf,i = C_ib(t_{k−1}) Δv_b;
4. :func:`translate`: the trapezoid position-velocity-gravity loop;
5. :func:`mean_rate`, :func:`rate_at_window_end` and :func:`euler_angles`: the rate and
   attitude outputs.

Free-inertial navigation only: the GNSS hybridisation is numpy already
(:mod:`nav_fmu.hybridisation`), and the block applies it between kernel calls.

Public: :class:`StrapdownReference` and the step functions.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from insfmu.physics.attitude import cross, quat_conjugate, quat_from_rotvec, quat_multiply, quat_normalise, rotate
from insfmu.physics.earth import gravity_i
from nav_fmu.coning import COEFFICIENTS


def lagged_increments(current: np.ndarray, previous: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The increments of lags 1 and 2 (N, 3) for the interval whose increments are
    ``current``, ``previous`` holding the earlier ones, newest first: before the first
    interval a constant rate (lag 1 = current), before the second a rate linear in time
    (lag 2 = 2·lag 1 − current)."""
    lag_1 = previous[0] if previous else current
    lag_2 = previous[1] if len(previous) > 1 else 2.0 * lag_1 - current
    return lag_1, lag_2


def rotation_vector(d_theta: np.ndarray, lags: tuple[np.ndarray, np.ndarray], order: str,
                    first: bool) -> np.ndarray:
    """φ_k = Δθ_k + Σ_j c_j Δθ_{k−j} × Δθ_k (Bortz 1971 to second order, the coning integral
    by the previous-cycle algorithms; c_j of :data:`nav_fmu.coning.COEFFICIENTS`), and for
    ``savage`` past the first interval the third-order term −(1/240) B × (A × B) with
    A = (Δθ_k + Δθ_{k−1})/2, B = Δθ_k − Δθ_{k−1} (:mod:`nav_fmu.coning`)."""
    phi = d_theta.copy()
    for c, lag in zip(COEFFICIENTS[order], lags):
        phi += c * cross(lag, d_theta)
    if order == "savage" and not first:
        a, b = 0.5 * (d_theta + lags[0]), d_theta - lags[0]
        phi -= cross(b, cross(a, b)) / 240.0
    return phi


def body_velocity_increment(d_theta: np.ndarray, d_nu: np.ndarray, theta_lags: tuple[np.ndarray, np.ndarray],
                            nu_lags: tuple[np.ndarray, np.ndarray], order: str) -> np.ndarray:
    """Δv_b = Δν_k + ½ Δθ_k × Δν_k + Σ_j c_j (Δθ_{k−j} × Δν_k + Δν_{k−j} × Δθ_k): rotation
    compensation and the sculling term dual to the coning algorithm (Savage 1998 part 2;
    Ignagni 1998, *Navigation* 45(2)), in the body axes at t_{k−1}."""
    dv_b = d_nu + 0.5 * cross(d_theta, d_nu)
    for c, theta_lag, nu_lag in zip(COEFFICIENTS[order], theta_lags, nu_lags):
        dv_b += c * (cross(theta_lag, d_nu) + cross(nu_lag, d_theta))
    return dv_b


def attitude_update(q_bi: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}), normalised: b(t_k) is b(t_{k−1}) turned by φ_k
    (q(φ) = (cos |φ|/2, sin(|φ|/2) φ/|φ|), :func:`insfmu.physics.attitude.quat_from_rotvec`)."""
    return quat_normalise(quat_multiply(quat_from_rotvec(-phi), q_bi))


def specific_force_increment_i(q_bi: np.ndarray, dv_b: np.ndarray) -> np.ndarray:
    """Δv_sf,i = C_ib(t_{k−1}) Δv_b, with q_ib = q_bi* the attitude at the interval's start."""
    return rotate(quat_conjugate(q_bi), dv_b)


def translate(r_i: np.ndarray, v_i: np.ndarray, g_i: np.ndarray, dv_sf_i: np.ndarray, dt: float,
              gravity_order: int, tolerance: float, max_iterations: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """r, v, g at t_k and the passes made, per run, by the trapezoid rule iterated from the
    first guess g(r_k) = g(r_{k−1}) (DESIGN §6):

        v_k = v_{k−1} + Δv_sf,i + ½ (g(r_{k−1}) + g(r_k)) Δt,
        r_k = r_{k−1} + ½ (v_{k−1} + v_k) Δt,

    until no component of r_k moves by ``tolerance`` [m] or more, at most
    ``max_iterations`` passes; g(r_k) is the last gravity evaluated (zonal to
    ``gravity_order``, :func:`insfmu.physics.earth.gravity_i`)."""
    r_k = r_i + (v_i + 0.5 * (dv_sf_i + g_i * dt)) * dt
    v_k, g_k = np.empty_like(v_i), np.empty_like(g_i)
    passes = np.zeros(len(r_i), dtype=int)
    moving = np.ones(len(r_i), dtype=bool)
    for iteration in range(1, max_iterations + 1):
        g_k[moving] = gravity_i(r_k[moving], gravity_order)
        v_k[moving] = v_i[moving] + dv_sf_i[moving] + 0.5 * (g_i[moving] + g_k[moving]) * dt
        r_next = r_i[moving] + 0.5 * (v_i[moving] + v_k[moving]) * dt
        settled = np.all(np.abs(r_next - r_k[moving]) < tolerance, axis=-1)
        r_k[moving] = r_next
        passes[moving] = iteration
        moving[moving] = ~settled
        if not moving.any():
            break
    return r_k, v_k, g_k, passes


def mean_rate(d_thetas: list[np.ndarray], dts: list[float]) -> np.ndarray:
    """ω_ib_b = Σ Δθ / Σ Δt over the last ``rate_window`` intervals (fewer at the start)."""
    return np.sum(d_thetas, axis=0) / np.sum(dts)


def rate_at_window_end(mean: np.ndarray, mean_before: np.ndarray, window_length: float) -> np.ndarray:
    """The window mean (the rate at the window's midpoint) carried to the window's end, for
    a vehicle spinning about x whose turns are about inertial axes: ω_x + (ω̄_x − ω̄_x(t − T))/2
    about x (``mean_before``: the mean of the window before), and the transverse part, which
    the body axes see turning at −ω_x, turned by −ω_x T/2 about x and divided by
    sinc(ω_x T/2), its attenuation by the mean."""
    half = 0.5 * mean[:, 0] * window_length
    gain = half / np.sin(half, out=np.ones_like(half), where=half != 0)
    gain[half == 0] = 1.0
    y, z = mean[:, 1], mean[:, 2]
    return np.column_stack([mean[:, 0] + 0.5 * (mean[:, 0] - mean_before[:, 0]),
                            gain * (y * np.cos(half) + z * np.sin(half)),
                            gain * (z * np.cos(half) - y * np.sin(half))])


def euler_angles(q_bi: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of the body w.r.t. the ECI axes, z-y-x: C_bi = C_x(φ) C_y(θ) C_z(ψ),
    so C_ib is the intrinsic z-y-x rotation by (ψ, θ, φ) (scipy's ``as_euler('ZYX')``, an
    implementation independent of :mod:`nav_fmu.euler`). Away from pitch ±90°."""
    c_ib = Rotation.from_quat(q_bi, scalar_first=True).inv()
    return c_ib.as_euler("ZYX")[:, ::-1]


class StrapdownReference:
    """Free-inertial navigation of N runs by the functions above, from the initial state
    and settings of a :class:`nav_fmu.strapdown.StrapdownBlock` (its hand-over state: the
    initial values plus the initial errors)."""

    def __init__(self, block):
        self.order, self.gravity_order = block.coning.order, block.gravity_order
        self.tolerance, self.max_iterations, self.window = block.tolerance, block.max_iterations, block.rate_window
        self.r_i, self.v_i, self.q_bi = block.r_i.copy(), block.v_i.copy(), block.q_bi.copy()
        self.g_i = gravity_i(self.r_i, self.gravity_order)
        self.theta_history: list[np.ndarray] = []   # Δθ of the previous intervals, newest first
        self.nu_history: list[np.ndarray] = []
        self.rate_thetas: list[np.ndarray] = []
        self.rate_dts: list[float] = []
        self.extrapolate = bool(block.parameters["rate_extrapolation"])
        self.means: list[np.ndarray] = []          # window means, newest first (the extrapolation's)
        self.intervals = 0

    def step(self, d_theta_b: np.ndarray, d_nu_b: np.ndarray, dt: float) -> dict[str, np.ndarray]:
        """One interval of length ``dt`` [s] with the increments (N, 3); its outputs."""
        first = not self.theta_history
        theta_lags = lagged_increments(d_theta_b, self.theta_history)
        nu_lags = lagged_increments(d_nu_b, self.nu_history)
        phi = rotation_vector(d_theta_b, theta_lags, self.order, first)
        dv_b = body_velocity_increment(d_theta_b, d_nu_b, theta_lags, nu_lags, self.order)
        dv_sf_i = specific_force_increment_i(self.q_bi, dv_b)
        self.q_bi = attitude_update(self.q_bi, phi)
        v_before = self.v_i
        self.r_i, self.v_i, self.g_i, passes = translate(self.r_i, self.v_i, self.g_i, dv_sf_i, dt,
                                                         self.gravity_order, self.tolerance, self.max_iterations)
        self.theta_history = [d_theta_b.copy(), *self.theta_history][:2]
        self.nu_history = [d_nu_b.copy(), *self.nu_history][:2]
        self.rate_thetas = [d_theta_b.copy(), *self.rate_thetas][:self.window]
        self.rate_dts = [dt, *self.rate_dts][:self.window]
        dv_i = self.v_i - v_before
        omega = mean_rate(self.rate_thetas, self.rate_dts)
        self.means = [omega, *self.means][:self.window + 1]
        self.intervals += 1
        if self.extrapolate:   # from the mean of the whole window before, once there is one
            before = self.means[self.window] if self.intervals >= 2 * self.window else omega
            omega = rate_at_window_end(omega, before, float(np.sum(self.rate_dts)))
        return {"r_i": self.r_i, "v_i": self.v_i, "dv_i": dv_i, "phi_b": phi, "a_i": dv_i / dt, "q_bi": self.q_bi,
                "euler": euler_angles(self.q_bi), "omega_ib_b": omega, "loop_iterations": passes}
