"""The Mount's equations integrated numerically: the reference of its kernel.

Open this module first. :func:`imu_fmu.mount.mount_kernel` steps the same filter by its
exact zero-order-hold discretisation for speed; ``tests/test_mount_reference.py`` runs
both on the same inputs and asserts that they agree. Here each step integrates the
differential equation itself (:func:`scipy.integrate.solve_ivp`, DOP853), independent of
the matrix exponential.

Per body axis, on the specific force and on the angular rate (source §5.4 Eq. 62), the
assembly's second-order transfer function G(s) = K ωn² / (s² + 2ζωn s + ωn²) with the
integral of its output (:func:`filter_step`), driven over each step by the mean input
that the source's running integrals give (:func:`mean_input`), the vibration added to
the specific force before the filter; a rigid mount is G(s) = K (:func:`rigid_outputs`).
The filter starts in steady state (:func:`steady_state`).

Public: :class:`MountReference` and the step functions.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def mean_input(integral: np.ndarray, integral_before: np.ndarray, dt: float,
               vibration_integral: np.ndarray | float = 0.0) -> np.ndarray:
    """u = (∫ over the step of the input [+ of the vibration]) / Δt, from the running integrals."""
    return (integral - integral_before + vibration_integral) / dt


def steady_state(u0: np.ndarray, integral0: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """(y, ẏ, z) = (K u0, 0, K ∫u) per axis, (3, 3): the filter at rest on its input."""
    return np.stack([gain * u0, np.zeros_like(u0), gain * integral0], axis=-1)


def filter_step(x: np.ndarray, u: np.ndarray, dt: float, gain: np.ndarray, natural_frequency: np.ndarray,
                damping: np.ndarray) -> np.ndarray:
    """(y, ẏ, z) (..., 3) after Δt of ÿ = K ωn² u − 2ζωn ẏ − ωn² y, ż = y from ``x`` with u
    held, for every filter of the leading axes at once (independent equations)."""
    shape = x.shape
    w2 = natural_frequency ** 2

    def derivative(_, s):
        y, dy = s.reshape(shape)[..., 0], s.reshape(shape)[..., 1]
        return np.stack([dy, gain * w2 * u - 2.0 * damping * natural_frequency * dy - w2 * y, y], -1).ravel()

    solution = solve_ivp(derivative, (0.0, dt), x.ravel(), method="DOP853", rtol=1e-13, atol=1e-16)
    return solution.y[:, -1].reshape(shape)


def rigid_outputs(gain: np.ndarray, f_b: np.ndarray, omega: np.ndarray, domega: np.ndarray,
                  theta: np.ndarray, nu: np.ndarray, vibration: np.ndarray, vibration_integral: np.ndarray) -> dict:
    """G(s) = K: every signal times its channel's K, the vibration added to f_b and its
    running integral to ν_b (``gain`` (2, 3): linear then angular)."""
    k_lin, k_ang = gain
    return {"f_b": k_lin * (f_b + vibration), "nu_b": k_lin * (nu + vibration_integral),
            "omega_ib_b": k_ang * omega, "domega_ib_b": k_ang * domega, "theta_b": k_ang * theta}


class MountReference:
    """The Mount of N runs by the functions above, with the gains, frequencies, damping
    and vibration environment of a :class:`imu_fmu.mount.MountBlock`."""

    def __init__(self, block):
        self.rigid, self.vibration = block.rigid, block.vibration
        self.gain, self.omega_n, self.damping = block.gain, block.omega_n, block.damping
        self.n_runs = block.n_runs
        self.t = None

    def start(self, t0: float, f_b, omega, domega, theta, nu) -> dict:
        self.t = t0
        self.theta_in, self.nu_in = theta.copy(), nu.copy()
        vibration = self.vibration.value(t0) if self.vibration.active else np.zeros((self.n_runs, 3))
        self.vibration_integral = np.zeros((self.n_runs, 3))
        if self.rigid:
            return self._rigid(f_b, omega, domega, theta, nu, vibration)
        # state[n, channel, axis] = (y, ẏ, z)
        self.state = np.stack([np.stack([steady_state(f_b[n] + vibration[n], nu[n], self.gain[n, 0]),
                                         steady_state(omega[n], theta[n], self.gain[n, 1])]) for n in range(self.n_runs)])
        return self._filtered()

    def step(self, t: float, f_b, omega, domega, theta, nu) -> dict:
        dt, before = t - self.t, self.t
        self.t = t
        shaken = self.vibration.integral(before, t) if self.vibration.active else np.zeros((self.n_runs, 3))
        if self.rigid:
            self.vibration_integral = self.vibration_integral + shaken
            vibration = self.vibration.value(t) if self.vibration.active else np.zeros((self.n_runs, 3))
            out = self._rigid(f_b, omega, domega, theta, nu, vibration)
        else:
            u = np.stack([mean_input(nu, self.nu_in, dt, shaken), mean_input(theta, self.theta_in, dt)], 1)
            self.state = filter_step(self.state, u, dt, self.gain, self.omega_n, self.damping)
            out = self._filtered()
        self.theta_in, self.nu_in = theta.copy(), nu.copy()
        return out

    def _rigid(self, f_b, omega, domega, theta, nu, vibration) -> dict:
        outputs = [rigid_outputs(self.gain[n], f_b[n], omega[n], domega[n], theta[n], nu[n], vibration[n],
                                 self.vibration_integral[n]) for n in range(self.n_runs)]
        return {name: np.stack([o[name] for o in outputs]) for name in outputs[0]}

    def _filtered(self) -> dict:
        linear, angular = self.state[:, 0], self.state[:, 1]
        return {"f_b": linear[..., 0], "nu_b": linear[..., 2], "omega_ib_b": angular[..., 0],
                "domega_ib_b": angular[..., 1], "theta_b": angular[..., 2]}
