"""Gyro output model of a triad of single-axis gyros on the body axes (rate form).

The single-axis model equations of IEEE Std 952-1997 (interferometric fibre-optic gyro)
and IEEE Std 517/529 (single-degree-of-freedom spinning-wheel gyros),
extended as the source does in its Eq. 47 (§4.5): for the gyro whose input axis is body
axis k, with j, l the two other body axes taken cyclically (j = k+1, l = k+2),

    ω_out,k = ω_k + e_k,

    e_k = B_k(t, T)                                        bias (fixed + turn-on + in-run)
        + (S_k + A_k·sgn ω_k)·ω_k + K2_k·ω_k² + K3_k·ω_k³     scale factor, asymmetry, non-linearity
        + M_kj·ω_j + M_kl·ω_l                              misalignment / cross-coupling
        + Σ_m D_km·f_m                                     g-sensitivity (mass unbalance)
        + Σ_(m≤n) D_kmn·f_m·f_n                            g²-sensitivity (anisoelasticity),
                                                           products fx², fy², fz², fx·fy, fx·fz, fy·fz
        + I_k·ω_j·ω_l                                      anisoinertia
        + ε_k                                              random drift (:mod:`imu_fmu.noise`)

with ω = ω_ib_b the body rate and f = f_b the specific force. Notes:

* the acceleration terms use the *specific force*, the non-gravitational acceleration
  that the mass unbalance feels (a gyro in free fall has none); the source's wording
  ("accelerations sensed by the accelerometers and the gravity") is read this way;
* the a_x·a_y term the source adds to its Eq. 47 is the ``fx*fy`` element of the
  g²-sensitivity; the source's Eq. 38 (IEEE) has the input-, spin- and output-axis
  products, which for a triad on the body axes are these six products;
* anisoinertia: "the output signal in one axis depends on the input signal of the two
  perpendicular axes" (source §4.3.10), the term (I_s − I_i)/H·ω_i·ω_s of IEEE 517;
* optical gyros (ring laser, fibre optic): every acceleration term is zero (source
  §4.5), whatever the coefficients say;
* asymmetry: the slope is 1 + S + A for positive and 1 + S − A for negative rates.

The coefficient array ``c`` is (N, 3, 17) in SI, its columns
:data:`imu_fmu.calibration.GYRO` (from :data:`~imu_fmu.calibration.COEFFICIENTS`); the same function evaluated with the
calibrated coefficients is the model that SensorCorrection inverts.

**Implementation.** :func:`gyro_axis_error` is the model of one sensor of one run, scalar
arithmetic in a numba kernel (:mod:`insfmu.numerics.jit`): the ImuSensor's and the
SensorCorrection's step kernels call it, so both blocks evaluate the same compiled
function; :func:`gyro_rate_error` loops it over runs and axes (tests, analysis). The
terms in use are a bit mask (:func:`term_mask`, bit i for key i of :data:`KEYS`); a term
off is skipped, not added as zero. The sums are in one fixed order (the g-sensitivity
products even elements, then odd ones), the one the regression references
(``scenarios/reference/``) were recorded with: another order changes the last bits.

Public: :func:`gyro_axis_error`, :func:`gyro_rate_error`, :func:`gyro_output`,
:func:`term_mask`, :data:`KEYS`, :data:`TERM`, :data:`NEXT`, :data:`OTHER`,
:data:`ALL_TERMS`.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from imu_fmu.calibration import GYRO
from insfmu.numerics.jit import kernel

#: for sensor axis k, the cyclically next axis j = k + 1 and the other l = k + 2
NEXT = np.array([1, 2, 0])
OTHER = np.array([2, 0, 1])
#: coefficient keys in column order (bit i of a term mask is KEYS[i])
KEYS = tuple(GYRO.widths)
ALL_TERMS = frozenset(KEYS)
#: the bit of each term in a term mask (:func:`term_mask`): TERM.<key> = 1 << KEYS.index(key)
TERM = namedtuple("GyroTerms", KEYS)(*(1 << i for i in range(len(KEYS))))


def term_mask(terms: frozenset[str] | None = None) -> int:
    """The bit mask of ``terms`` (default all) for :func:`gyro_axis_error`."""
    return sum(1 << i for i, key in enumerate(KEYS) if terms is None or key in terms)


@kernel
def gyro_axis_error(c, k, w, wj, wl, fx, fy, fz, optical, terms):
    """e_k of the module docstring (without the random drift) for one run.

    c : (3, ≥ GYRO.size) coefficients of the run, SI (columns :data:`imu_fmu.calibration.GYRO`);
    k : sensor axis; w : the rate the gyro senses on its own axis (ω_k, or after a dead band /
    threshold); wj, wl : ω_j, ω_l (j = k+1, l = k+2 cyclic); fx, fy, fz : specific force;
    optical : drop the acceleration terms; terms : bit mask (:func:`term_mask`) of the non-zero
    terms.
    """
    e = c[k, GYRO.bias] + c[k, GYRO.scale_factor] * w
    e = e + c[k, GYRO.asymmetry] * abs(w) if terms & TERM.asymmetry else e
    e = e + (c[k, GYRO.k2] + c[k, GYRO.k3] * w) * (w * w) if terms & (TERM.k2 | TERM.k3) else e
    e = e + c[k, GYRO.misalignment] * wj + c[k, GYRO.misalignment + 1] * wl if terms & TERM.misalignment else e
    e = e + c[k, GYRO.anisoinertia] * (wj * wl) if terms & TERM.anisoinertia else e
    if optical:
        return e
    # Σ_m D_km f_m, even elements then odd ones: the order the regression references were recorded with
    d, d2 = GYRO.g_sensitivity, GYRO.g2_sensitivity   # D_kx, D_ky, D_kz; D_kxx, D_kyy, D_kzz, D_kxy, D_kxz, D_kyz
    e = e + (0.0 + ((c[k, d] * fx + c[k, d + 2] * fz) + c[k, d + 1] * fy)) if terms & TERM.g_sensitivity else e
    e = e + (0.0 + (((c[k, d2] * (fx * fx) + c[k, d2 + 2] * (fz * fz)) + c[k, d2 + 4] * (fx * fz)) +
                    ((c[k, d2 + 1] * (fy * fy) + c[k, d2 + 3] * (fx * fy)) + c[k, d2 + 5] * (fy * fz)))) \
        if terms & TERM.g2_sensitivity else e
    return e


@kernel
def _rate_error(c, omega, f, optical, own, terms, out):
    for n in range(omega.shape[0]):
        for k in range(3):
            j, m = (k + 1) % 3, (k + 2) % 3
            out[n, k] = gyro_axis_error(c[n], k, own[n, k], omega[n, j], omega[n, m], f[n, 0], f[n, 1], f[n, 2],
                                        optical, terms)


def gyro_rate_error(c: np.ndarray, omega: np.ndarray, f: np.ndarray, optical: bool = False,
                    omega_own: np.ndarray | None = None, terms: frozenset[str] | None = None) -> np.ndarray:
    """Deterministic rate error e_k of the module docstring (without the random drift),
    :func:`gyro_axis_error` for every run and axis.

    Parameters
    ----------
    c : (N, 3, GYRO.size) coefficients, SI (rad/s, 1, s/rad, s²/rad², rad, (rad/s)/(m/s²), ...)
    omega : (N, 3) body rate [rad/s]
    f : (N, 3) specific force [m/s²]
    optical : bool
        Drop the acceleration terms.
    omega_own : (N, 3), optional
        The rate each gyro senses along its own input axis, if it differs from ``omega``
        (after a dead band or threshold, :mod:`imu_fmu.limits`); default ``omega``.
    terms : set of coefficient keys, optional
        Evaluate only these terms (the others are known to be zero); default all.

    Returns
    -------
    (N, 3) rate error [rad/s].
    """
    omega, f = np.asarray(omega, float), np.asarray(f, float)
    out = np.empty(omega.shape)
    _rate_error(np.asarray(c, float), omega, f, bool(optical), omega if omega_own is None else np.asarray(omega_own, float),
                term_mask(terms), out)
    return out


def gyro_output(c: np.ndarray, omega: np.ndarray, f: np.ndarray, optical: bool = False) -> np.ndarray:
    """ω_out = ω + e(ω, f): the gyro triad's rate output without random drift, (N, 3)."""
    return omega + gyro_rate_error(c, omega, f, optical)
