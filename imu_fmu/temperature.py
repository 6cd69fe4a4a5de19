"""ISA temperature: the true profile and the temperature measurement.

**Profile** (source §6.1.2): the avionics module is temperature controlled, but the heat
flux peaks near maximum dynamic pressure (as on Pegasus, which the source takes as
Aldebaran's analogue). The ISA temperature is a controlled set point plus a heating bump,

    T(t) = T_set + ΔT_bump·exp(−½((t − t_bump)/w)²)   [°C],

with t the time of the run (the scenario's clock). Defaults (presets): T_set = 24 °C,
the zero-error temperature of the default ISA; the bump of +5 °C at t = 45 s, w = 15 s,
are our choice (maximum dynamic pressure of the Aldebaran ascent is reached late in the
stage-1 burn, 5–55 s; the source gives no figure).

**Measurement** (source §6.1.2, DESIGN §5): a resistance temperature device read at its
own rate (0.5 Hz by default), held between readings, with an error drawn uniformly in
±e_max (1.5 °C by default; "the sum of the sensor error and the error due to the time
delay", a worst-case bound as for the dynamic random error) for every reading, from the
seeded ``temperature`` stream. The first reading is at the start time.

**Implementation**: the ImuSensor's step kernel evaluates the profile and the readings
per run (:func:`temperature_at`, :func:`reading`); the Gaussian factor
exp(−½x²) is numpy's (:meth:`TemperatureProfile.bump_factor`, before the kernel: numba's
``exp`` is the C library's, which differs from numpy's by an ulp in a few per cent of
cases).

Public: :class:`TemperatureProfile`, :func:`temperature_at`, :func:`reading`.
"""
from __future__ import annotations

import numpy as np

from insfmu.numerics.jit import kernel

#: exp(y) rounds to 0 below y = ln 2^−1075 ≈ −745.133 (half the smallest subnormal): the
#: bump's exp(−½x²) is 0 for x² above 1490.27; this bound keeps a margin
UNDERFLOW_X2 = 1500.0


class TemperatureProfile:
    """T(t) of the module docstring; each parameter a scalar or (N,). The bump's factor
    exp(−½((t − t_bump)/w)²) is one value when t_bump and w are the same for every run
    (``shared``), else one per run."""

    def __init__(self, setpoint, bump, bump_time, bump_width, n_runs: int):
        shape = (n_runs,)
        self.setpoint = np.broadcast_to(np.asarray(setpoint, float), shape).copy()
        self.bump = np.broadcast_to(np.asarray(bump, float), shape).copy()
        self.bump_time = np.broadcast_to(np.asarray(bump_time, float), shape).copy()
        self.bump_width = np.broadcast_to(np.asarray(bump_width, float), shape).copy()
        self.flat = not np.any(self.bump)
        self.shared = bool(np.all(self.bump_time == self.bump_time[0]) and np.all(self.bump_width == self.bump_width[0]))
        self._time, self._width = float(self.bump_time[0]), float(self.bump_width[0])

    def bump_factor(self, t: float, out: np.ndarray) -> None:
        """The factor at time t into ``out``, (1,) if ``shared`` else (N,) (numpy's exp;
        nothing to do for a flat profile). Shared, it is 0 without an exp where x² >
        :data:`UNDERFLOW_X2`: there exp(−½x²) rounds to 0 in double precision, so the
        value is the same (most of a mission lies there)."""
        if self.flat:
            return
        if self.shared:
            out[0] = self._shared_factor(t)
        else:
            x = (t - self.bump_time) / self.bump_width
            np.exp(-0.5 * x * x, out=out)

    def bump_factors(self, t: np.ndarray) -> np.ndarray:
        """:meth:`bump_factor` of a ``shared`` profile at each of the times ``t``, the same
        numbers: numpy's exp rounds an element of an array as it rounds one value (one loop
        whatever the length; the test of the skip checks both)."""
        x = (t - self._time) / self._width
        x2 = x * x
        return np.where(x2 <= UNDERFLOW_X2, np.exp(-0.5 * x2), 0.0)

    def _shared_factor(self, t: float) -> float:
        x = (t - self._time) / self._width
        x2 = x * x
        return np.exp(-0.5 * x2) if x2 <= UNDERFLOW_X2 else 0.0


@kernel
def temperature_at(setpoint, bump, factor, flat):
    """T = T_set + ΔT_bump·factor (T_set for a flat profile)."""
    return setpoint if flat else setpoint + bump * factor


@kernel
def reading(true_temperature, max_error, u):
    """A reading of the thermometer: T + e_max·(2u − 1), u in [0, 1) from the ``temperature`` stream."""
    return true_temperature + max_error * (2.0 * u - 1.0)
