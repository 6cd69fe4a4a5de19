"""Output quantisation of integrating sensors, with residual carry.

A digital integrating sensor (pulse-rebalanced accelerometer, ring-laser gyro fringe
counter) outputs whole counts of its resolution q (LSB) per sample and keeps what did not
make a whole count for the next sample. With the running residual r (r_0 = 0 for an ISA that
starts with the run; drawn uniform in ±q/2 per axis, ``quantiser_residue_drawn``, for one that
was running before the hand-over: its residue there is any value):

    n_k = round((Δ_k + r_(k−1)) / q),   out_k = n_k·q,   r_k = Δ_k + r_(k−1) − out_k,

so |r_k| ≤ q/2 and the sum of the outputs over any window of samples j..k differs from
the sum of the true increments by r_(j−1) − r_k: **at most one LSB over any window**
(source §4.3.6 resolution; DESIGN §5: 0.04572 m/s and π·2⁻¹⁵ rad). Its error on each
increment is the IEEE 952 quantisation noise Q = q/√12 when the signal crosses many
counts (Allan σ(τ) = √3·Q/τ, :func:`imu_fmu.noise.allan_quantisation`).

A zero LSB turns quantisation off for that axis (the value passes unchanged); with every
LSB zero there is no quantiser at all (no residual either).

**Implementation**: :func:`quantise`, one axis of one run, compiled into the ImuSensor's
step kernel (:mod:`insfmu.numerics.jit`); round half to even as numpy's ``rint``.

Public: :func:`quantise` (scalar kernel), :func:`quantisation_noise`.
"""
from __future__ import annotations

import math

import numpy as np

from insfmu.numerics.jit import kernel


def quantisation_noise(lsb: float | np.ndarray) -> float | np.ndarray:
    """Q = q/√12, the IEEE 952 quantisation-noise coefficient of an LSB q."""
    return lsb / math.sqrt(12.0)


@kernel
def quantise(increment, residual, lsb, on):
    """(out_k, r_k) of the module docstring for an increment Δ_k and the residual r_(k−1);
    ``lsb`` is q (any non-zero value where ``on`` is false: the total passes unchanged)."""
    total = increment + residual
    out = np.rint(total / lsb) * lsb if on else total
    return out, total - out
