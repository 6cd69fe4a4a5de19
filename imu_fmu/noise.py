"""Random errors of the inertial sensors: the source's uniform "dynamic" error and the
IEEE Std 952-1997 noise terms, with the conversions between the two descriptions.

**Dynamic (uniform) error** (source §5.2, DESIGN §5): every sample gets a rate error
drawn uniformly in ±m (the "maximum random walk error", e.g. 2.616 °/h for the default
ISA: a worst case that is never underestimated). Over a sample of length τ0 its
increment is e·τ0; its variance is m²/3.

**IEEE Std 952-1997 terms** (Annex C, the Allan-variance model; the same forms hold for
accelerometers, IEEE Std 1293-1998 Annex, with velocity for angle):

=========================  =======================================  ==========================
term                       discrete model, sample τ0                Allan deviation σ(τ)
=========================  =======================================  ==========================
angle / velocity random    increment noise N·√τ0·z                  N/√τ (σ(1 s) = N)
walk N (ARW, VRW)          (rate PSD N², white)
bias instability B         sum of first-order Gauss-Markov rates    ≈ 0.664·B flat floor
                           approximating the flicker PSD B²/(2πf)   (√(2 ln 2/π) = 0.6643)
rate random walk K (RRW)   rate b_(k+1) = b_k + K·√τ0·z             K·√(τ/3) (σ(3 s) = K)
quantisation noise Q       the quantiser itself, Q = q/√12          √3·Q/τ
                           (:mod:`imu_fmu.quantisation`)
=========================  =======================================  ==========================

(z standard normal, independent per sample and axis.) σ(τ) is the Allan deviation of the
rate averaged over τ (IEEE 952 Annex C); the PSD S(f) in
σ²(τ) = 4∫S(f) sin⁴(πfτ)/(πfτ)² df is two-sided, in (rad/s)²/Hz.

Bias instability: 1/f noise has no finite-state model; it is approximated over the
correlation times [τ_min, τ_max] by ``per_decade`` Gauss-Markov processes per decade at
log-spaced correlation times T_j, each of variance σ_j² = B²·ln(r)/π (r the ratio of
successive T_j): Σ_j 2σ_j²T_j/(1 + (2πfT_j)²) ≈ B²/(2πf) between the corners (the
Lorentzian sum over a log grid integrates to (π/2)/ln r per unit weight). The Allan
deviation is then flat at (0.95–0.99)·0.664·B for τ between about 10·τ_min and
τ_max/5. Each process is discretised exactly, x ← φx + σ_j√(1 − φ²)·z, φ = e^(−τ0/T_j),
and starts stationary.

**Conversion between the descriptions** (IEEE 952 C.1.1, as the source's §5.2 uses it):
a uniform per-sample rate error ±m at sample interval τ0 is a white rate noise of
variance m²/3, that is the random walk

    N = m·√(τ0/3)        and back        m = N·√(3/τ0),

with the same Allan deviation for τ ≥ τ0. The uniform description depends on the sample
rate; the IEEE one does not (the worst-case bound m of a datasheet is given for a rate).

**Implementation**: the ImuSensor's step kernel (:mod:`imu_fmu.imu_sensor`) draws and
steps these processes per run and axis, from the seeded streams of each term (its
``<sensor>_uniform``, ``_white``, ``_bias_instability``, ``_rate_random_walk``), in the
forms of the table: uniform 2m·u − m (u in [0, 1)); white N·√τ0·z on the increment;
rate random walk b_(k+1) = b_k + K·√τ0·z, the sample's rate the mean of its end values;
bias instability :func:`bias_instability_processes`, its decay factors φ_j computed by
numpy (``exp``, once per sample interval).

Public: :func:`bias_instability_processes`, :func:`uniform_max_to_random_walk`,
:func:`random_walk_to_uniform_max`, :func:`allan_white`, :func:`allan_rate_random_walk`,
:data:`FLICKER_FLOOR`, :func:`allan_quantisation`, :func:`gauss_markov_allan_variance`.
"""
from __future__ import annotations

import math

import numpy as np

#: σ(τ)/B on the flat part of a flicker (bias-instability) Allan deviation: √(2 ln 2/π)
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


def uniform_max_to_random_walk(maximum: float | np.ndarray, sample_interval: float) -> float | np.ndarray:
    """N = m·√(τ0/3): the random walk [unit·√s] of a uniform per-sample rate error ±m."""
    return maximum * np.sqrt(sample_interval / 3.0)


def random_walk_to_uniform_max(random_walk: float | np.ndarray, sample_interval: float) -> float | np.ndarray:
    """m = N·√(3/τ0): the uniform per-sample bound with the random walk N."""
    return random_walk * np.sqrt(3.0 / sample_interval)


def allan_white(random_walk, tau):
    """σ(τ) = N/√τ of a white rate noise (ARW or VRW N)."""
    return random_walk / np.sqrt(tau)


def allan_rate_random_walk(k, tau):
    """σ(τ) = K·√(τ/3) of a rate random walk K."""
    return k * np.sqrt(np.asarray(tau) / 3.0)


def allan_quantisation(q_noise, tau):
    """σ(τ) = √3·Q/τ of quantisation noise Q."""
    return math.sqrt(3.0) * q_noise / np.asarray(tau)


def gauss_markov_allan_variance(variance, correlation_time, tau):
    """Allan variance of a first-order Gauss-Markov rate of ``variance`` and correlation
    time T: (2σ²T/τ)·[1 − (T/2τ)(3 − 4e^(−τ/T) + e^(−2τ/T))]."""
    x = np.asarray(tau) / correlation_time
    return 2 * variance * correlation_time / np.asarray(tau) * (1 - (3 - 4 * np.exp(-x) + np.exp(-2 * x)) / (2 * x))


def bias_instability_processes(instability: np.ndarray, tau_min: float, tau_max: float,
                                per_decade: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """The Gauss-Markov processes approximating a bias instability B (module docstring):
    ``(times, sigma)``, the correlation times T_j (J,) log-spaced over [τ_min, τ_max]
    (``per_decade`` per decade, at least one) and the standard deviations σ_j = B·√(ln r/π),
    (..., J) for B of shape (...). Each process starts stationary (x_0 = σ_j·z) and steps
    exactly over a sample τ0: x_(k+1) = φ_j·x_k + σ_j·√(1 − φ_j²)·z, φ_j = e^(−τ0/T_j); the
    bias over a sample is Σ_j x_j at its start (:func:`insfmu.numerics.pairwise.pairwise_sum`)."""
    decades = math.log10(tau_max / tau_min)
    count = max(1, int(round(decades * per_decade)) + 1)
    times = np.geomspace(tau_min, tau_max, count)
    ratio = 10.0 ** (1.0 / per_decade) if count > 1 else math.e
    return times, instability[..., None] * math.sqrt(math.log(ratio) / math.pi)


