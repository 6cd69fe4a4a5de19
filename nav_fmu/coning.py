"""Coning and sculling compensation of a single-speed strapdown algorithm.

The Strapdown updates attitude and velocity once per INS interval T from that
interval's angle and velocity increments Δθ_k = ∫ω_ib_b dt, Δν_k = ∫f_b dt (one
sample per interval: the single-speed structure). The terms that account for the
rotation of the sensor axes *within* the interval are built from the current increments
and the previous ones (previous-cycle algorithms: Savage 1998, "Strapdown inertial
navigation integration algorithm design", *J. Guidance* 21(1-2), Part 1 attitude and
Part 2 velocity, with one sub-interval per update; Ignagni 1996).

Rotation vector of the interval (Bortz 1971, *IEEE Trans. AES* 7(1), to second order):

    φ_k = Δθ_k + ½ ∫ α(t) × ω(t) dt,   α(t) = ∫_{t_{k−1}}^t ω dτ,

and the specific-force velocity increment in the body axes at t_{k−1} (Savage 1998
Part 2, rotation and sculling compensation):

    Δv_b = Δν_k + ½ Δθ_k × Δν_k + Δv_scul,

where ½ Δθ×Δν is the rotation compensation (exact to second order for constant rates)
and Δv_scul = ½ ∫(α × f + ν × ω) dt − ½ Δθ×Δν the sculling term. Each algorithm
approximates the coning integral by Σ_j c_j Δθ_{k−j} × Δθ_k and, by the duality of
coning and sculling algorithms (Ignagni 1998, *Navigation* 45(2)), the sculling term by
Σ_j c_j (Δθ_{k−j} × Δν_k + Δν_{k−j} × Δθ_k) with the same coefficients:

=============  ==================================  ==========================================
``coning``     coefficients c_j (lag j)            residual coning drift, x = Ω_c T, small β
=============  ==================================  ==========================================
``none``       —                                   ½ sin²β Ω_c (1 − sin x / x) ≈ sin²β Ω_c x²/12
``2-sample``   c_1 = 1/12                          ≈ sin²β Ω_c x⁴/60
``3-sample``   c_1 = 7/60, c_2 = −1/60             ≈ sin²β Ω_c x⁶/280
``savage``     c_1 = 1/12, plus the 3rd-order term  as ``2-sample``
=============  ==================================  ==========================================

* ``2-sample`` is exact for a rate linear in time over the two intervals [t_{k−2}, t_k]
  (Savage's recursive coning term ½(α_{l−1} + Δα_{l−1}/6) × Δα_l with one sub-interval
  per update, α_{l−1} = 0);
* ``3-sample`` takes the two previous increments; its coefficients make the coning
  term exact to O(x⁵) under classical coning, found as Ignagni (1996) does: with
  Δθ_{k−j} × Δθ_k = 4 sin²β sin²(x/2) sin(j x) along the cone axis (see
  :func:`coning_drift_rate`), match the series of the true ½ sin²β (x − sin x):
  c_1 + 2 c_2 = 1/12, c_1 + 6 c_2 = 1/60;
* ``savage`` is ``2-sample`` plus the third-order terms of Bortz's equation
  φ̇ = ω + ½ φ×ω + (1/12) φ×(φ×ω) for the same linear rate model ω = a + b t on the
  current interval (A = aT = (Δθ_k + Δθ_{k−1})/2, B = bT² = Δθ_k − Δθ_{k−1}): the
  (1/12) φ×(φ×ω) and ½ β×ω contributions add to −(1/240) B × (A × B). Under classical
  coning it does not rectify (its drift is that of ``2-sample``); it reduces the error
  when the rate vector changes direction and magnitude together (angular acceleration
  across a rotating rate).

The residual drift formulas are those of the second-order (in β) analysis of classical
coning, ω_ib_b = Ω_c (cos β − 1, −sin β sin Ω_c t, sin β cos Ω_c t) (Savage 2000,
*Strapdown Analytics* §7.1.1.1; Ignagni 1996, "Efficient class of optimized coning
compensation algorithms", *J. Guidance* 19(2) 424-429): :func:`coning_drift_rate`
evaluates them in closed form (not only the leading term), :func:`sculling_drift_rate`
the sculling counterparts.

At the first interval of a run the previous increments are taken equal to the current
ones (a constant rate: every cross term vanishes); at the second, the missing lag-2
increment is extrapolated for a linear rate, 2 Δθ_{k−1} − Δθ_k (``3-sample`` then
reduces to ``2-sample``).

The arithmetic of one run and one interval is the kernel :func:`compensate_run` (called
by the Strapdown's step kernel); :class:`ConingSculling` runs it over the runs.

Public: :data:`CONING_ORDERS`, :data:`COEFFICIENTS`, :data:`ORDER_CODES`,
:class:`ConingSculling`, :func:`compensate_run`, :func:`coning_drift_rate`,
:func:`sculling_drift_rate`, :func:`check_order`.
"""
from __future__ import annotations

import numpy as np

from insfmu.numerics.jit import kernel
from insfmu.physics.attitude import cross3

#: coning orders → coefficients c_j of Δθ_{k−j} × Δθ_k, by lag j = 1, 2
COEFFICIENTS = {
    "none": (),
    "2-sample": (1.0 / 12.0,),
    "3-sample": (7.0 / 60.0, -1.0 / 60.0),
    "savage": (1.0 / 12.0,),
}
CONING_ORDERS = tuple(COEFFICIENTS)
#: coning order → the integer the kernels take
ORDER_CODES = {order: code for code, order in enumerate(CONING_ORDERS)}
SAVAGE = ORDER_CODES["savage"]
#: columns of the previous increments in a run's row of the state: Δθ_{k−1}, Δθ_{k−2}, Δν_{k−1}, Δν_{k−2}
THETA_1, THETA_2, NU_1, NU_2 = 0, 3, 6, 9
STATE_WIDTH = 12


def check_order(order: str) -> str:
    """``order`` if it is one of :data:`CONING_ORDERS`, else a ValueError naming them."""
    if order not in COEFFICIENTS:
        raise ValueError(f"strapdown parameter coning={order!r}: valid orders are "
                         f"{', '.join(repr(o) for o in CONING_ORDERS)}")
    return order


@kernel
def compensate_run(code: int, c1: float, c2: float, stored: int, d_theta: np.ndarray, d_nu: np.ndarray,
                   previous: np.ndarray, n: int):
    """φ_k and Δv_b of run ``n`` (6 floats: φ then Δv_b) for the increments ``d_theta[n]``,
    ``d_nu[n]``; stores them in ``previous[n]`` (columns :data:`THETA_1` …) as the lag-1
    increments, the lag-1 ones as lag 2.

    ``code``: :data:`ORDER_CODES`; ``c1``, ``c2``: its coefficients (0 where absent);
    ``stored``: intervals seen before this one (0, 1, 2 or more).
    """
    d0, d1, d2 = d_theta[n, 0], d_theta[n, 1], d_theta[n, 2]
    n0, n1, n2 = d_nu[n, 0], d_nu[n, 1], d_nu[n, 2]
    row = previous[n]
    if stored == 0:                      # the first interval: a constant rate
        t10, t11, t12, u10, u11, u12 = d0, d1, d2, n0, n1, n2
    else:
        t10, t11, t12 = row[THETA_1], row[THETA_1 + 1], row[THETA_1 + 2]
        u10, u11, u12 = row[NU_1], row[NU_1 + 1], row[NU_1 + 2]
    if stored < 2:                       # not there yet: the linear-rate extrapolation
        t20, t21, t22 = 2.0 * t10 - d0, 2.0 * t11 - d1, 2.0 * t12 - d2
        u20, u21, u22 = 2.0 * u10 - n0, 2.0 * u11 - n1, 2.0 * u12 - n2
    else:
        t20, t21, t22 = row[THETA_2], row[THETA_2 + 1], row[THETA_2 + 2]
        u20, u21, u22 = row[NU_2], row[NU_2 + 1], row[NU_2 + 2]
    x0, x1, x2 = cross3(d0, d1, d2, n0, n1, n2)
    p0, p1, p2 = d0, d1, d2
    v0, v1, v2 = n0 + 0.5 * x0, n1 + 0.5 * x1, n2 + 0.5 * x2
    lags = 0 if code == 0 else (2 if code == 2 else 1)
    if lags >= 1:
        a0, a1, a2 = cross3(t10, t11, t12, d0, d1, d2)
        b0, b1, b2 = cross3(t10, t11, t12, n0, n1, n2)
        e0, e1, e2 = cross3(u10, u11, u12, d0, d1, d2)
        p0, p1, p2 = p0 + c1 * a0, p1 + c1 * a1, p2 + c1 * a2
        v0, v1, v2 = v0 + c1 * (b0 + e0), v1 + c1 * (b1 + e1), v2 + c1 * (b2 + e2)
    if lags >= 2:
        a0, a1, a2 = cross3(t20, t21, t22, d0, d1, d2)
        b0, b1, b2 = cross3(t20, t21, t22, n0, n1, n2)
        e0, e1, e2 = cross3(u20, u21, u22, d0, d1, d2)
        p0, p1, p2 = p0 + c2 * a0, p1 + c2 * a1, p2 + c2 * a2
        v0, v1, v2 = v0 + c2 * (b0 + e0), v1 + c2 * (b1 + e1), v2 + c2 * (b2 + e2)
    if code == SAVAGE and stored > 0:   # −(1/240) B × (A × B)
        a0, a1, a2 = 0.5 * (d0 + t10), 0.5 * (d1 + t11), 0.5 * (d2 + t12)
        b0, b1, b2 = d0 - t10, d1 - t11, d2 - t12
        e0, e1, e2 = cross3(a0, a1, a2, b0, b1, b2)
        f0, f1, f2 = cross3(b0, b1, b2, e0, e1, e2)
        p0, p1, p2 = p0 - f0 / 240.0, p1 - f1 / 240.0, p2 - f2 / 240.0
    if stored > 0:
        row[THETA_2], row[THETA_2 + 1], row[THETA_2 + 2] = t10, t11, t12
        row[NU_2], row[NU_2 + 1], row[NU_2 + 2] = u10, u11, u12
    row[THETA_1], row[THETA_1 + 1], row[THETA_1 + 2] = d0, d1, d2
    row[NU_1], row[NU_1 + 1], row[NU_1 + 2] = n0, n1, n2
    return p0, p1, p2, v0, v1, v2


@kernel
def _compensate_kernel(code, c1, c2, stored, d_theta, d_nu, previous, phi, dv_b):
    for n in range(d_theta.shape[0]):
        phi[n, 0], phi[n, 1], phi[n, 2], dv_b[n, 0], dv_b[n, 1], dv_b[n, 2] = compensate_run(
            code, c1, c2, stored, d_theta, d_nu, previous, n)


class ConingSculling:
    """Rotation vector and body velocity increment of each interval, for N runs.

    Keeps the increments of the two previous intervals (the state of the previous-cycle
    algorithms: ``previous``, (N, :data:`STATE_WIDTH`), and :attr:`stored`, the number
    of intervals seen). :meth:`compensate` is called once per interval, in order. (The
    Strapdown's step kernel runs :func:`compensate_run` on ``previous`` itself.)

    Parameters
    ----------
    order : str
        One of :data:`CONING_ORDERS`.
    n_runs : int
    previous : array (N, STATE_WIDTH), optional
        Where to keep the previous increments (a view of the caller's state); new zeros
        by default.
    counter : int array (1,), optional
        Where to keep ``stored`` (likewise).
    """

    def __init__(self, order: str, n_runs: int, previous: np.ndarray | None = None,
                 counter: np.ndarray | None = None):
        self.order = check_order(order)
        self.coefficients = COEFFICIENTS[order]
        self.code = ORDER_CODES[order]
        self.c1, self.c2 = (tuple(self.coefficients) + (0.0, 0.0))[:2]
        self.previous = np.zeros((n_runs, STATE_WIDTH)) if previous is None else previous
        self.counter = np.zeros(1, dtype=np.int64) if counter is None else counter
        self.n_runs = n_runs

    @property
    def stored(self) -> int:
        """Intervals seen so far, up to 2 (``counter[0]``)."""
        return int(self.counter[0])

    def compensate(self, d_theta: np.ndarray, d_nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ_k (N, 3) [rad] and Δv_b (N, 3) [m/s] of the interval ending now.

        Parameters
        ----------
        d_theta, d_nu : (N, 3)
            Δθ_k [rad] and Δν_k [m/s], body axes.

        Returns
        -------
        phi : (N, 3)
            Rotation vector of b(t_k) relative to b(t_{k−1}), in b(t_{k−1}) axes.
        dv_b : (N, 3)
            Specific-force velocity increment in b(t_{k−1}) axes (rotation and sculling
            compensated).
        """
        d_theta = np.asarray(d_theta, dtype=float).reshape(self.n_runs, 3)
        d_nu = np.asarray(d_nu, dtype=float).reshape(self.n_runs, 3)
        phi, dv_b = np.empty((self.n_runs, 3)), np.empty((self.n_runs, 3))
        _compensate_kernel(self.code, self.c1, self.c2, self.stored, d_theta, d_nu, self.previous, phi, dv_b)
        self.counter[0] = min(self.stored + 1, 2)
        return phi, dv_b


def _algorithm_sum(order: str, x: float) -> float:
    """Σ_j c_j sin(j x): what the algorithm's cross products give under harmonic motion."""
    return sum(c * np.sin((j + 1) * x) for j, c in enumerate(COEFFICIENTS[check_order(order)]))


def coning_drift_rate(order: str, half_angle: float, angular_frequency: float,
                      interval: float) -> float:
    """Attitude drift [rad/s] of the algorithm about the cone axis under classical coning.

    Second order in the half-angle β, exact in x = Ω_c T (Savage 2000 §7.1.1.1;
    Ignagni 1996): per interval the true coning term along the cone axis is
    ½ sin²β (x − sin x), and the algorithm's Σ_j c_j Δθ_{k−j} × Δθ_k gives
    4 sin²β sin²(x/2) Σ_j c_j sin(j x) (the components of Δθ across the axis are
    sin β (e^{iΩt_k} − e^{iΩt_{k−1}}) as a complex number), so that the computed attitude
    turns less than the true one about the axis, at the rate

        drift = −sin²β / T · [½ (x − sin x) − 4 sin²(x/2) Σ_j c_j sin(j x)]

    (computed minus true; the body rate about the axis is Ω_c (cos β − 1) < 0, so the
    missed term has the sign of −(1 − cos β)). Leading terms: −sin²β Ω_c x²/12 (none),
    −sin²β Ω_c x⁴/60 (2-sample), −sin²β Ω_c x⁶/280 (3-sample).
    """
    x = angular_frequency * interval
    a2 = np.sin(half_angle) ** 2
    return float(-a2 / interval * (0.5 * (x - np.sin(x)) - 4.0 * np.sin(x / 2) ** 2 * _algorithm_sum(order, x)))


def sculling_drift_rate(order: str, angle_amplitude: float, force_amplitude: float,
                        angular_frequency: float, interval: float) -> float:
    """Velocity drift [m/s²] of the algorithm under classical sculling.

    Sculling: angular oscillation θ0 sin Ωt about body x and specific force
    A sin Ωt along body y, in phase (Savage 2000, ch. 7; the ``sculling`` motion with
    A = d0 Ω²). The true velocity increment rectifies along body z at ½ θ0 A; by the
    duality of coning and sculling (Ignagni 1998) the algorithm of coefficients c_j
    recovers the same fraction as under coning, and the computed velocity gains along z,
    relative to the truth, at the rate

        drift = ½ θ0 A [(1 − sin x / x) − (8/x) sin²(x/2) Σ_j c_j sin(j x)],   x = Ω T

    (first order in θ0; terms in θ0² g T², from the gravity sensed by the oscillating
    body, are neglected).
    """
    x = angular_frequency * interval
    return float(0.5 * angle_amplitude * force_amplitude
                 * ((1.0 - np.sin(x) / x) - 8.0 / x * np.sin(x / 2) ** 2 * _algorithm_sum(order, x)))
