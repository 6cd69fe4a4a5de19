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

Public: :data:`CONING_ORDERS`, :data:`COEFFICIENTS`, :class:`ConingSculling`,
:func:`coning_drift_rate`, :func:`sculling_drift_rate`, :func:`check_order`.
"""
from __future__ import annotations

import numpy as np

from insfmu.attitude import cross


#: coning orders → coefficients c_j of Δθ_{k−j} × Δθ_k, by lag j = 1, 2
COEFFICIENTS = {
    "none": (),
    "2-sample": (1.0 / 12.0,),
    "3-sample": (7.0 / 60.0, -1.0 / 60.0),
    "savage": (1.0 / 12.0,),
}
CONING_ORDERS = tuple(COEFFICIENTS)


def check_order(order: str) -> str:
    """``order`` if it is one of :data:`CONING_ORDERS`, else a ValueError naming them."""
    if order not in COEFFICIENTS:
        raise ValueError(f"strapdown parameter coning={order!r}: valid orders are "
                         f"{', '.join(repr(o) for o in CONING_ORDERS)}")
    return order


class ConingSculling:
    """Rotation vector and body velocity increment of each interval, for N runs.

    Keeps the increments of the two previous intervals (the state of the previous-cycle
    algorithms). :meth:`compensate` is called once per interval, in order.

    Parameters
    ----------
    order : str
        One of :data:`CONING_ORDERS`.
    n_runs : int
    """

    def __init__(self, order: str, n_runs: int):
        self.order = check_order(order)
        self.coefficients = COEFFICIENTS[order]
        self.previous_theta: list[np.ndarray | None] = [None, None]   # lag 1, lag 2
        self.previous_nu: list[np.ndarray | None] = [None, None]
        self.n_runs = n_runs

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
        first = self.previous_theta[0] is None
        theta_1, nu_1 = (d_theta, d_nu) if first else (self.previous_theta[0], self.previous_nu[0])
        theta_2, nu_2 = self.previous_theta[1], self.previous_nu[1]
        if theta_2 is None:                  # not there yet: the linear-rate extrapolation
            theta_2, nu_2 = 2 * theta_1 - d_theta, 2 * nu_1 - d_nu
        lags = list(zip(self.coefficients, (theta_1, theta_2), (nu_1, nu_2)))
        left = [d_theta] + [x for _, theta_j, nu_j in lags for x in (theta_j, theta_j, nu_j)]
        right = [d_nu] + [x for _ in lags for x in (d_theta, d_nu, d_theta)]
        products = cross(np.array(left), np.array(right))
        phi = d_theta.copy()
        dv_b = d_nu + 0.5 * products[0]
        for j, (c, _, _) in enumerate(lags):
            phi += c * products[1 + 3 * j]
            dv_b += c * (products[2 + 3 * j] + products[3 + 3 * j])
        if self.order == "savage" and not first:
            a = 0.5 * (d_theta + self.previous_theta[0])
            b = d_theta - self.previous_theta[0]
            phi -= cross(b, cross(a, b)) / 240.0
        self.previous_theta = [d_theta.copy(), self.previous_theta[0]]
        self.previous_nu = [d_nu.copy(), self.previous_nu[0]]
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
