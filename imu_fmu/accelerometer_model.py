"""Accelerometer output model of a triad of pendulous accelerometers on the body axes.

The model equation of IEEE Std 1293-1998 (linear, single-axis, non-gyroscopic
accelerometers; the pendulous form the source quotes as its Eq. 41–42 and uses in its
Eq. 49, §4.4.2 and §4.5), in acceleration units (the output divided by the nominal
scale factor): for the accelerometer whose input axis i is body axis k, its pendulum axis
p = k+1 and its hinge (output) axis o = k+2 (cyclic, a right-handed i, p, o triad),

    a_out,k = a_i + e_k,

    e_k = K0_k(t, T)                                       bias (fixed + turn-on + in-run)
        + (K1_k + A_k·sgn a_i)·a_i + K2_k·a_i² + K3_k·a_i³   scale factor, asymmetry, non-linearity
        + δo_k·a_p − δp_k·a_o                              misalignment about the hinge / pendulum axis
        + Kip_k·a_i·a_p + Kio_k·a_i·a_o                    cross-coupling
        + P_k·α_o                                          angular acceleration about the hinge axis
        + R_k·ω_i·ω_p                                      angular rate (rates about the input and
                                                           pendulum axes, the pendulum's inertia terms)
        + ε_k                                              random error (:mod:`imu_fmu.noise`)

with a = f_b the specific force (what an accelerometer measures: it reads zero in free
fall, +g upward at rest on the ground), ω = ω_ib_b and α = dω_ib_b/dt. IEEE 1293's
misalignment signs are kept (δo multiplies a_p, −δp multiplies a_o). Asymmetry: slope
1 + K1 + A for positive, 1 + K1 − A for negative input (the source's K1⁺ξ⁺ + K1⁻ξ⁻).

Integrated over a sample interval the angular-acceleration term is exact for any motion:
∫P·α_o dt = P·Δω_o (:class:`imu_fmu.imu_sensor.ImuSensorBlock` passes the mean
α = Δω/Δt).

The coefficient array ``c`` is (N, 3, 11) in SI, its columns
:data:`imu_fmu.calibration.ACCEL` (from :data:`~imu_fmu.calibration.COEFFICIENTS`).

**Implementation** (as :mod:`imu_fmu.gyro_model`): :func:`accel_axis_error` is the model
of one accelerometer of one run in a numba kernel, called by the ImuSensor's and the
SensorCorrection's step kernels; :func:`accel_error` loops it over runs and axes. Terms
as a bit mask (:func:`term_mask`).

Public: :func:`accel_axis_error`, :func:`accel_error`, :func:`accel_output`,
:func:`term_mask`, :data:`KEYS`, :data:`TERM`, :data:`ALL_TERMS`.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from imu_fmu.calibration import ACCEL
from imu_fmu.gyro_model import NEXT, OTHER
from insfmu.numerics.jit import kernel

#: pendulum axis p and hinge axis o of the accelerometer on body axis k
PENDULUM, HINGE = NEXT, OTHER
#: coefficient keys in column order (bit i of a term mask is KEYS[i])
KEYS = tuple(ACCEL.widths)
ALL_TERMS = frozenset(KEYS)
#: the bit of each term in a term mask (:func:`term_mask`): TERM.<key> = 1 << KEYS.index(key)
TERM = namedtuple("AccelTerms", KEYS)(*(1 << i for i in range(len(KEYS))))


def term_mask(terms: frozenset[str] | None = None) -> int:
    """The bit mask of ``terms`` (default all) for :func:`accel_axis_error`."""
    return sum(1 << i for i, key in enumerate(KEYS) if terms is None or key in terms)


@kernel
def accel_axis_error(c, k, a, fp, fo, alpha_o, w, wp, terms):
    """e_k of the module docstring (without the random error) for one run.

    c : (3, ≥ ACCEL.size) coefficients of the run, SI (columns :data:`imu_fmu.calibration.ACCEL`);
    k : sensor (input) axis; a : the input the accelerometer senses on its own axis (f_k, or
    after a dead band / threshold); fp, fo : specific force on its pendulum and hinge axes;
    alpha_o : angular acceleration about the hinge axis; w, wp : body rate about the input and
    pendulum axes; terms : bit mask (:func:`term_mask`) of the non-zero terms.
    """
    e = c[k, ACCEL.bias] + c[k, ACCEL.scale_factor] * a
    e = e + c[k, ACCEL.asymmetry] * abs(a) if terms & TERM.asymmetry else e
    e = e + (c[k, ACCEL.k2] + c[k, ACCEL.k3] * a) * (a * a) if terms & (TERM.k2 | TERM.k3) else e
    e = e + c[k, ACCEL.misalignment_hinge] * fp - c[k, ACCEL.misalignment_pendulum] * fo \
        if terms & (TERM.misalignment_hinge | TERM.misalignment_pendulum) else e
    kip, kio = c[k, ACCEL.cross_coupling], c[k, ACCEL.cross_coupling + 1]
    e = e + a * (kip * fp + kio * fo) if terms & TERM.cross_coupling else e
    e = e + c[k, ACCEL.angular_acceleration] * alpha_o if terms & TERM.angular_acceleration else e
    e = e + c[k, ACCEL.angular_rate] * w * wp if terms & TERM.angular_rate else e
    return e


@kernel
def _error(c, f, omega, domega, own, terms, out):
    for n in range(f.shape[0]):
        for k in range(3):
            p, o = (k + 1) % 3, (k + 2) % 3
            out[n, k] = accel_axis_error(c[n], k, own[n, k], f[n, p], f[n, o], domega[n, o], omega[n, k],
                                         omega[n, p], terms)


def accel_error(c: np.ndarray, f: np.ndarray, omega: np.ndarray, domega: np.ndarray,
                f_own: np.ndarray | None = None, terms: frozenset[str] | None = None) -> np.ndarray:
    """Deterministic error e_k of the module docstring (without the random error),
    :func:`accel_axis_error` for every run and axis.

    Parameters
    ----------
    c : (N, 3, ACCEL.size) coefficients, SI
    f : (N, 3) specific force [m/s²]
    omega : (N, 3) body rate [rad/s]
    domega : (N, 3) body angular acceleration [rad/s²]
    f_own : (N, 3), optional
        The input each accelerometer senses along its own axis if it differs from ``f``
        (dead band, threshold); default ``f``.
    terms : set of coefficient keys, optional
        Evaluate only these terms (the others are known to be zero); default all.

    Returns
    -------
    (N, 3) error [m/s²].
    """
    f, omega, domega = (np.asarray(x, float) for x in (f, omega, domega))
    out = np.empty(f.shape)
    _error(np.asarray(c, float), f, omega, domega, f if f_own is None else np.asarray(f_own, float),
           term_mask(terms), out)
    return out


def accel_output(c: np.ndarray, f: np.ndarray, omega: np.ndarray, domega: np.ndarray) -> np.ndarray:
    """a_out = f + e(f, ω, α): the triad's output without random error, (N, 3)."""
    return f + accel_error(c, f, omega, domega)
