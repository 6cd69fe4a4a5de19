"""The Strapdown with the error-state filter as its hybridisation, for N runs (issue 18).

:class:`StrapdownEkfBlock` is the :class:`nav_fmu.strapdown.StrapdownBlock` (the same
mechanisation, step kernel and history) whose GNSS hybridisation is the error-state filter
of :mod:`nav_fmu.ekf` instead of the uncoupled designs, closing the loop on the attitude
and the sensor biases:

* the increments it receives (the SensorCorrection's) are corrected by the filter's bias
  and scale-factor estimates, Δθ − ŝ_g ⊙ Δθ − b̂_g Δt and Δν − ŝ_a ⊙ Δν − b̂_a Δt, before the
  mechanisation;
* after a fix, the attitude too comes from the re-propagated history (the filter resets
  it at the fix epoch, :func:`nav_fmu.ekf.correct_kernel`);
* its outputs are the Strapdown's and the filter's (:data:`nav_fmu.ekf.OUTPUTS`: σ of the
  error states, the bias estimates, the NIS).

Its own FMU (``StrapdownEkf``) rather than a mode of the Strapdown's: the filter adds
outputs and parameters, and the Strapdown's interface (and the regression references
recorded from it) stays as it is. Parameters: the Strapdown's but the uncoupled designs'
(:data:`UNCOUPLED`), and the filter's (:data:`nav_fmu.ekf.SETTINGS`).

Public: :class:`StrapdownEkfBlock`, :data:`UNCOUPLED`, :data:`OUTPUTS`.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from insfmu.fmi.ports import Port, PortArrays
from nav_fmu import ekf
from nav_fmu.euler import euler_zyx
from nav_fmu.strapdown import OUTPUTS as STRAPDOWN_OUTPUTS, StrapdownBlock

#: the Strapdown parameters of the uncoupled designs, not the filter's
UNCOUPLED = ("hybridisation", "velocity_update", "t_velocity_update", "velocity_update_fixes")
#: output → (number of components or None, Python kind): the Strapdown's, then the filter's
OUTPUTS = {**STRAPDOWN_OUTPUTS, **{name: (size, float) for name, (size, *_) in ekf.OUTPUTS.items()}}


class StrapdownEkfBlock(StrapdownBlock):
    """Strapdown INS of N runs hybridised by the error-state filter.

    Parameters
    ----------
    parameters : mapping
        The Strapdown's (missing names take ``strapdown.ssv``'s defaults) but
        :data:`UNCOUPLED`, and the filter's (:data:`nav_fmu.ekf.SETTINGS`).
    n_runs, t_start, t_stop, outputs
        As for :class:`~nav_fmu.strapdown.StrapdownBlock` (``outputs``: :data:`OUTPUTS`).
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, t_start: float = 0.0,
                 t_stop: float | None = None, outputs: PortArrays | None = None):
        uncoupled = sorted(set(parameters) & set(UNCOUPLED))
        if uncoupled:
            raise ValueError(f"strapdown parameter(s) {', '.join(uncoupled)} set the uncoupled designs, not the "
                             f"error-state filter: leave them out (its parameters: {', '.join(ekf.DEFAULTS)})")
        self.filter_settings = {name: float(value) for name, value in parameters.items() if name in ekf.DEFAULTS}
        navigation = {name: value for name, value in parameters.items() if name not in ekf.DEFAULTS}
        if outputs is None:
            outputs = PortArrays({name: Port(size, kind) for name, (size, kind) in OUTPUTS.items()}, int(n_runs))
        super().__init__(navigation, n_runs, t_start, t_stop, outputs)

    def _hybridisation(self, p: Mapping, n_runs: int, t_start: float) -> ekf.ErrorStateFilter:
        return ekf.ErrorStateFilter(self.filter_settings, n_runs, t_start, self.repropagate, self.gravity,
                                    0.5 * self.history_duration, self.outputs)

    def advance(self, d_theta_b: np.ndarray, d_nu_b: np.ndarray, t_imu: np.ndarray, fix_count: np.ndarray,
                fix: Mapping[str, np.ndarray] | None) -> None:
        """:meth:`StrapdownBlock.advance` on the increments less the estimated scale factor
        and bias errors over the interval, Δθ − ŝ_g ⊙ Δθ − b̂_g Δt, Δν − ŝ_a ⊙ Δν − b̂_a Δt (the
        output models f̃ = (1 + s) f + b inverted to first order in s)."""
        dt = float(np.asarray(t_imu).flat[0]) - self.t
        if dt > 0.0:
            shape, f = (self.n_runs, 3), self.hybridisation
            d_theta_b = np.reshape(d_theta_b, shape)
            d_theta_b = d_theta_b - f.gyro_scale_factor_b * d_theta_b - f.gyro_bias_b * dt
            d_nu_b = np.reshape(d_nu_b, shape)
            d_nu_b = d_nu_b - f.accel_scale_factor_b * d_nu_b - f.accel_bias_b * dt
        self._advance(d_theta_b, d_nu_b, t_imu, fix_count, fix)

    def _take_newest(self) -> None:
        super()._take_newest()
        self.q_bi[...] = self.history.q[self.history.newest]
        self.outputs["q_bi"][...] = self.q_bi
        self.outputs["euler"][...] = euler_zyx(self.q_bi, self.outputs["euler"][:, 0])
