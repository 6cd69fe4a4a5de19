"""Input and output limits of a sensor: dead band, threshold, measurement range.

Source §4.3.6 and DESIGN §5, per sensor axis, on the rate (or specific force) over the
sample interval:

* **dead band** d: "the near-zero input range where no output is detected"; the input
  mechanism passes sgn(x)·max(|x| − d, 0) (the dead-zone non-linearity: nothing inside
  ±d, the input less d outside);
* **threshold** h: "the minimum input that produces an output"; inputs with |x| < h give
  no output, larger ones pass whole;
* **measurement range** R: the output is clamped to ±R (saturation) and flagged.

A zero dead band or threshold is off (the value passes unchanged, bit for bit).

**Implementation**: scalar functions of one sensor's value, compiled into the ImuSensor's
step kernel (:mod:`insfmu.numerics.jit`); NaN propagates as in numpy's ``maximum`` and
``minimum`` (a NaN input passes, and is flagged by :func:`saturate`).

Public: :func:`dead_band`, :func:`threshold`, :func:`saturate` (scalar kernels).
"""
from __future__ import annotations

from insfmu.numerics.jit import kernel


@kernel
def dead_band(x, width):
    """sgn(x)·max(|x| − d, 0)."""
    m = abs(x) - width
    m = m if (m >= 0.0 or m != m) else 0.0
    if x > 0.0:
        return m
    if x < 0.0:
        return -m
    return 0.0 * m if x == 0.0 else x


@kernel
def threshold(x, level):
    """x where |x| ≥ h, else 0."""
    return 0.0 if abs(x) < level else x


@kernel
def saturate(x, limit):
    """(x clamped to ±R, whether it was clamped)."""
    c = x if (x >= -limit or x != x) else -limit
    c = c if (c <= limit or c != c) else limit
    return c, c != x
