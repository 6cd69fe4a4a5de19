"""Failure injection of one ISA (issue 4, redundancy: DESIGN §5).

One failure per ImuSensor instance, from the parameters

=====================  =================================================================
``failure_mode``       ``none`` | ``stuck`` | ``bias_step`` | ``noise_burst`` | ``dropout``
``failure_sensor``     ``gyro`` | ``accel`` (which triad)
``failure_axis``       1, 2, 3 (body x, y, z), or 0 for the three axes
``failure_time_s``     onset t_f [s, scenario time]
``failure_duration_s`` duration d [s]; 0: until the end of the run
``failure_magnitude``  SI: the bias step [rad/s or m/s²], or the standard deviation of
                       the burst's white rate noise per sample [rad/s or m/s²]
=====================  =================================================================

A sample ending at t is failed when t_f < t ≤ t_f + d. Effects:

* ``stuck``: the axis repeats the increment of its last sample before the onset (the
  output rate freezes);
* ``bias_step``: the magnitude is added to the rate, before range and quantisation;
* ``noise_burst``: white rate noise of standard deviation ``magnitude`` per sample is
  added, before range and quantisation (seeded ``failure`` stream);
* ``dropout``: the triad outputs nothing (zero increments) and the ISA's ``valid`` output
  is false.

**Implementation**: :class:`FailureInjection` checks and holds the parameters; the
ImuSensor's step kernel applies the effects per run and axis (:func:`failed` is the test
above). The bias step and burst are tested at the sample's end time since the start time,
stuck and dropout at its end epoch (as before the kernel).

Public: :class:`FailureInjection`, :func:`failed`, :data:`FAILURE_MODES`.
"""
from __future__ import annotations

import numpy as np

from insfmu.numerics.jit import kernel
from insfmu.numerics.random_streams import RandomStreams

FAILURE_MODES = ("none", "stuck", "bias_step", "noise_burst", "dropout")
FAILURE_SENSORS = ("gyro", "accel")


class FailureInjection:
    """One failure of the module docstring, for N runs (the same for every run)."""

    def __init__(self, mode: str, sensor: str, axis: int, onset: float, duration: float,
                 magnitude: float, streams: RandomStreams):
        if mode not in FAILURE_MODES:
            raise ValueError(f"sensor parameter failure_mode={mode!r}: valid modes are {', '.join(FAILURE_MODES)}")
        if sensor not in FAILURE_SENSORS:
            raise ValueError(f"sensor parameter failure_sensor={sensor!r}: valid values are gyro, accel")
        if axis not in (0, 1, 2, 3):
            raise ValueError(f"sensor parameter failure_axis={axis!r}: valid values are 1, 2, 3 (x, y, z) or 0 (all)")
        if not duration >= 0:
            raise ValueError(f"sensor parameter failure_duration_s={duration!r} must be >= 0 (0: until the end)")
        if mode == "noise_burst" and not magnitude >= 0:
            raise ValueError(f"sensor parameter failure_magnitude={magnitude!r}: a noise standard deviation "
                             f"must be >= 0")
        self.mode, self.sensor, self.onset, self.duration = mode, sensor, onset, duration
        self.magnitude, self.streams = magnitude, streams
        self.axes = np.zeros(3, bool)
        self.axes[:] = axis == 0
        if axis:
            self.axes[axis - 1] = True

    @property
    def code(self) -> int:
        """The mode as its index in :data:`FAILURE_MODES` (the step kernel's)."""
        return FAILURE_MODES.index(self.mode)


@kernel
def failed(mode, onset, duration, t_end):
    """Whether the sample ending at ``t_end`` is failed (mode code 0: none)."""
    if mode == 0 or t_end <= onset:
        return False
    return duration == 0 or t_end <= onset + duration
