"""The Aldebaran mission profile, release to the end of the 180° turn (DESIGN §4).

Source: X. Laguna Benet, *Study of the performance of an inertial measurement unit on
board a launcher*, ETSEIAT, 2014, §5.1 and tables 3-9; DESIGN §4 restates the numbers.

Translation, in polar coordinates (r, θ) in the ECI x-y plane, θ = 0 at release
(r_i = r (cos θ, sin θ, 0)); γ is the flight-path angle, tan γ = ṙ / (r θ̇). Each phase
owns its end time: a phase covers (t_start, t_end], so the state at a boundary is the
end state of the phase that ends there, and a shock at that time acts just after it.

* free fall and coast (:class:`Ballistic`), the source's flat-Earth law: ṙ = ṙ0 − g τ
  with g = ``free_fall_gravity``, and constant horizontal speed r θ̇ = v_h;
* stages 1 and 2 (:class:`ConstantGammaPowered`): ṙ = ṙ0 + a τ^x + b τ^y,
  r = r0 + ṙ0 τ + a τ^(x+1)/(x+1) + b τ^(y+1)/(y+1), and γ held at its value at
  ignition: θ̇ = ṙ / (r tan γ), so θ = θ0 + ln(r/r0) / tan γ;
* stage 3 (:class:`Stage3Powered`): the same radial law; the source does not give the
  horizontal law. Ours: θ̇ rises in proportion to the fall of ṙ,
  θ̇ = θ̇0 + K (ṙ0 − ṙ), K = (θ̇f − θ̇0)/(ṙ0 − ṙf), θ̇f = √(vf² − ṙf²)/rf, hence
  θ = θ0 + θ̇0 τ + K (ṙ0 τ − (r − r0)). While ṙ decreases (r̈ < 0, true of the fitted
  default law over the whole burn) θ̇ and r both rise, so the horizontal speed r θ̇, the
  speed, and the decrease of γ are all monotone;
* orbit (:class:`Kepler`): two-body propagation with μ (Kepler's equation) from the
  stage-3 cut-off to the apogee passage;
* circularisation at constant radius (:class:`ConstantRadius`), starting at the apogee
  and lasting ``circularisation_duration``: θ̇ linear in time from the apogee rate to
  the circular rate √(μ/r³); then the circular orbit.

The coefficients a, b of a powered phase are fitted to its boundary values
(``stageK_altitude_end`` above ``earth_radius_profile``, ``stageK_rdot_end``) when
``stageK_fit`` is true, by solving the two linear equations ṙ(T) = ṙf, r(T) = rf
(:func:`fit_power_law`); otherwise ``stageK_a``, ``stageK_b`` are used as given.

Shocks (stage separations): velocity steps of ``shock_stage1_dv`` at ``t_stage1_end``
and ``shock_stage2_dv`` at ``t_stage3_start`` (the jettison of stage 2 before stage-3
ignition), along the velocity. They scale (ṙ, r θ̇) of the next phase's initial state,
so γ is unchanged and the fitted next phase still meets the table's end state.

Attitude: body x along the ECI velocity (zero angle of attack), z along the orbit
normal (velocity frame v, :func:`insfmu.physics.attitude.velocity_frame`), then the 180° turn
ψ about y_v (frame t) and the spin φ about x_t (body):
q_bi = q_x(φ) ⊗ q_y(ψ) ⊗ q_vi. Spin rate: raised-cosine ramp from 0 to
``spin_rate_peak`` over [``t_spin_start``, ``t_spin_end``], held after. Turn rate:
raised-cosine ramp up to ``turn_rate_peak``, hold, ramp down, over
[``t_turn_start``, ``t_turn_end``], the ramp length set so that the turn is
``turn_angle``: τ_ramp = T − angle/peak, which needs angle/T ≤ peak ≤ 2 angle/T.

Optional attitude law (``attitude_law``, default ``"none"``; the source's §7.1.2 test of
the sensitivity to attitude functions): a body rate ω_e(t) about the fixed body axis
``attitude_law_axis`` (1, 2, 3 = body x, y, z) superposed on the attitude above. The body
frame is the profile's turned by α(t) = ∫ω_e dt about that axis,
q_bi = q_axis(α) ⊗ q_bi,profile, so ω_ib_b = ω_e e_axis + C_axis(α) ω_profile and
dω_ib_b/dt follow by :func:`insfmu.physics.attitude.compose_rates` (the translation, hence a_i,
is unchanged and f_b = C_bi (a_i − g) turns with the body). With τ = t − t_s over
[t_s, t_e] = [``attitude_law_start``, ``attitude_law_end``], T = t_e − t_s,
A = ``attitude_law_rate``, P = ``attitude_law_period`` (:func:`attitude_law_rate`):

* ``"sine"``: ω_e = A sin(2π τ/P) · sin²(π τ/T), a sine under a Hann window; ω_e and its
  first two derivatives vanish at both ends (C², ω_e ~ τ³), α is closed form and returns
  to 0 at t_e when T is a whole number of periods;
* ``"ramp"``: ω_e rises from 0 to A over [t_s, t_s + P] as A s(τ/P),
  s(u) = u − sin(2πu)/(2π) (s′ = 1 − cos 2πu and s″ vanish at both ends: C²), holds A,
  and falls back to 0 over [t_e − P, t_e]: a lasting turn by α = A (T − P).

The law's ends (and the ramp's corners) are knots of the quadrature; outside [t_s, t_e]
ω_e = 0 and α holds its end value. The default ``"none"`` leaves the profile's outputs
bit for bit as they are (the composition is not even evaluated).

Where this departs from DESIGN §4's table, and why:

* the orbit's half period is π/n = 2854 s, so the apogee is passed at 3199.0 s, not in
  the table's 3330-3345 s; circularising "at constant radius" is only possible at the
  apogee (ṙ = 0), and only there does it give the table's circular speed (7451.83 m/s;
  on the ellipse at 3345 s the radius is 3.3 km lower and ṙ = −45 m/s, for a circular
  speed of 7453.5 m/s). The circularisation therefore starts at the apogee; the
  spin-up, release and turn keep the table's times;
* the table's a = 6903147 m and r_a = 7178155 m follow from μ = 3.986e14 m³/s²; with
  DESIGN's μ = 3.986004418e14 they are 6903140.1 m and 7178140.3 m (800.0003 km);
* the table rounds the stage-2 cut-off ṙ to 2384.808 m/s; the default set uses the
  source's 2384.80779506736 (its table 7), which gives the coast end state to all the
  digits of the source;
* the orbit is a point-mass ellipse: with the J2..J4 truth gravity the accelerometers
  read the difference, about 1e-2 m/s² (set ``gravity_order`` 0 for a true free fall);
* the source's laws make f_b unbounded, though integrable, just after the stage-1 and
  stage-3 ignitions (r̈ ~ τ^(x−1) with x = 0.5, y = 0.9): these knots are ``singular``.

Public: :class:`AldebaranProfile`, :class:`Polar`, :class:`KeplerOrbit`,
:func:`fit_power_law`, :func:`polar_to_eci` (kernel :func:`polar_to_eci_kernel`), :func:`raised_cosine_step`,
:func:`attitude_law_rate`, :data:`ATTITUDE_LAWS`; kernel :func:`eccentric_anomaly`.
"""
from __future__ import annotations

import math
from typing import Mapping, NamedTuple

import numpy as np

from insfmu.numerics.jit import kernel
from insfmu.physics.attitude import compose_rates, quat_about_axis, velocity_frame
from insfmu.physics.earth import MU_EARTH
from trajectory_fmu.motions import Kinematics, Motion, Shock, per_run, run_times


class Polar(NamedTuple):
    """r, θ and their first three time derivatives; arrays of one shape."""

    r: np.ndarray
    dr: np.ndarray
    d2r: np.ndarray
    d3r: np.ndarray
    th: np.ndarray
    dth: np.ndarray
    d2th: np.ndarray
    d3th: np.ndarray

    @property
    def speed(self) -> np.ndarray:
        """|v| = √(ṙ² + (r θ̇)²)."""
        return np.hypot(self.dr, self.r * self.dth)

    @property
    def flight_path_angle(self) -> np.ndarray:
        """γ = atan2(ṙ, r θ̇)."""
        return np.arctan2(self.dr, self.r * self.dth)


def polar_to_eci(p: Polar) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration and jerk in ECI from polar coordinates in x-y.

    With e_r = (cos θ, sin θ, 0), e_θ = (−sin θ, cos θ, 0):

        r_i = r e_r,  v_i = ṙ e_r + r θ̇ e_θ,
        a_i = (r̈ − r θ̇²) e_r + (r θ̈ + 2 ṙ θ̇) e_θ,
        j_i = (r⃛ − 3 ṙ θ̇² − 3 r θ̇ θ̈) e_r + (r θ⃛ + 3 ṙ θ̈ + 3 r̈ θ̇ − r θ̇³) e_θ.

    θ̇³ is numpy's power; the rest is the kernel :func:`polar_to_eci_kernel`.
    """
    fields = [np.asarray(x, dtype=float) for x in p]
    if any(x.shape != fields[0].shape for x in fields):
        fields = np.broadcast_arrays(*fields)
    shape = fields[0].shape
    flat = [np.ascontiguousarray(x).reshape(-1) for x in (fields[5] ** 3, *fields)]
    r_i, v_i, a_i, j_i = (np.empty((flat[0].size, 3)) for _ in range(4))
    polar_to_eci_kernel(*flat, r_i, v_i, a_i, j_i)
    return tuple(x.reshape(shape + (3,)) for x in (r_i, v_i, a_i, j_i))


@kernel
def polar_to_eci_kernel(dth3, r, dr, d2r, d3r, th, dth, d2th, d3th, r_i, v_i, a_i, j_i):
    """:func:`polar_to_eci` point by point (flat arrays; ``dth3`` = θ̇³), in numpy's
    operation order: each vector is radial e_r + tangential e_θ, component by component.
    cos θ and sin θ are the C library's, as numpy's are (:mod:`insfmu.numerics.jit`, "sin and cos")."""
    for m in range(r.shape[0]):
        c, s = math.cos(th[m]), math.sin(th[m])
        square = dth[m] * dth[m]
        for out, radial, tangential in (
                (r_i, r[m], 0.0),
                (v_i, dr[m], r[m] * dth[m]),
                (a_i, d2r[m] - r[m] * square, r[m] * d2th[m] + 2.0 * dr[m] * dth[m]),
                (j_i, d3r[m] - 3.0 * dr[m] * square - 3.0 * r[m] * dth[m] * d2th[m],
                 r[m] * d3th[m] + 3.0 * dr[m] * d2th[m] + 3.0 * d2r[m] * dth[m] - r[m] * dth3[m])):
            out[m, 0] = radial * c + tangential * -s
            out[m, 1] = radial * s + tangential * c
            out[m, 2] = radial * 0.0 + tangential * 0.0


def fit_power_law(duration, rdot0, rdot_end, dr_total, x, y):
    """a, b of ṙ = ṙ0 + a τ^x + b τ^y meeting ṙ(T) = ṙf and r(T) − r0 = Δr.

        a T^x + b T^y = ṙf − ṙ0,
        a T^(x+1)/(x+1) + b T^(y+1)/(y+1) = Δr − ṙ0 T,

    solved by Cramer's rule for each run.
    """
    t = duration
    m11, m12 = t**x, t**y
    m21, m22 = t ** (x + 1) / (x + 1), t ** (y + 1) / (y + 1)
    c1, c2 = rdot_end - rdot0, dr_total - rdot0 * t
    det = m11 * m22 - m12 * m21
    if np.any(det == 0):
        raise ValueError(f"powered phase: exponents x={x}, y={y} give a singular fit; "
                         f"choose x ≠ y")
    return (c1 * m22 - m12 * c2) / det, (m11 * c2 - c1 * m21) / det


def _power(coefficient, tau, exponent):
    """coefficient · τ^exponent, zero where the coefficient is zero (even at τ = 0); the
    per-run ``coefficient`` and ``exponent`` broadcast against τ (call under
    ``np.errstate(divide="ignore", invalid="ignore")``: 0^x for x < 0).

    The exponent is spread to τ's shape first: numpy's power takes shortcuts for an
    exponent it sees as one scalar (0.5 as a square root, 2 as a square, …) that do not
    round as its pow does."""
    spread = np.empty(np.shape(tau))
    spread[...] = exponent
    product = coefficient * tau**spread
    return product if coefficient.all() else np.where(coefficient == 0, 0.0, product)


class RadialPowerLaw(NamedTuple):
    """ṙ = ṙ0 + a τ^x + b τ^y from r0 (per-run arrays)."""

    r0: np.ndarray
    rdot0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def at(self, tau, k):
        """(Δr, ṙ, r̈, r⃛) at τ for the runs k (an index array broadcasting against τ)."""
        a, b, x, y = self.a[k], self.b[k], self.x[k], self.y[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            dr = (self.rdot0[k] * tau + _power(a / (x + 1), tau, x + 1)
                  + _power(b / (y + 1), tau, y + 1))
            rdot = self.rdot0[k] + _power(a, tau, x) + _power(b, tau, y)
            d2r = _power(a * x, tau, x - 1) + _power(b * y, tau, y - 1)
            d3r = _power(a * x * (x - 1), tau, x - 2) + _power(b * y * (y - 1), tau, y - 2)
        return dr, rdot, d2r, d3r


class Phase:
    """A part of the profile starting at ``t0`` (N,) from the polar state ``start``."""

    powered_singular = False  #: f_b ~ τ^β with −1 < β < 0 just after t0

    def __init__(self, t0: np.ndarray, start: Polar):
        self.t0 = t0
        self.start = start

    def polar(self, tau: np.ndarray, k: np.ndarray) -> Polar:
        """Polar state at τ = t − t0 for the runs ``k``, an index array of τ's shape or
        broadcasting against it (the fields have τ's shape)."""
        raise NotImplementedError


class Ballistic(Phase):
    """ṙ = ṙ0 − g τ, r θ̇ = v_h constant (the source's free-fall law, flat Earth).

    θ = θ0 + v_h ∫ dτ / r, with r = (g/2)(τ − τa)(τb − τ) and √D = √(ṙ0² + 2 g r0):
    ∫_0^τ dτ'/r = [ln(1 − τ/τa) − ln(1 − τ/τb)] / √D.
    """

    def __init__(self, t0, start, gravity):
        super().__init__(t0, start)
        self.g = gravity
        self.v_h = start.r * start.dth
        self.sqrt_d = np.sqrt(start.dr**2 + 2 * gravity * start.r)
        self.tau_b = (start.dr + self.sqrt_d) / gravity
        self.tau_a = -2 * start.r / (gravity * self.tau_b)

    def polar(self, tau, k):
        s, g, v_h = self.start, self.g[k], self.v_h[k]
        r = s.r[k] + s.dr[k] * tau - 0.5 * g * tau**2
        rdot = s.dr[k] - g * tau
        d2r = -g * np.ones_like(tau)
        integral = (np.log1p(-tau / self.tau_a[k]) - np.log1p(-tau / self.tau_b[k])) / self.sqrt_d[k]
        return Polar(r, rdot, d2r, np.zeros_like(tau),
                     s.th[k] + v_h * integral, v_h / r, -v_h * rdot / r**2,
                     -v_h * (d2r / r**2 - 2 * rdot**2 / r**3))


class ConstantGammaPowered(Phase):
    """Radial power law at constant γ: θ̇ = ṙ/(r tan γ), θ = θ0 + ln(r/r0)/tan γ.

    θ̈ = (r̈/r − ṙ²/r²)/tan γ,  θ⃛ = (r⃛/r − 3 ṙ r̈/r² + 2 ṙ³/r³)/tan γ.
    """

    def __init__(self, t0, start, law: RadialPowerLaw):
        super().__init__(t0, start)
        self.law = law
        self.tan_gamma = start.dr / (start.r * start.dth)
        self.powered_singular = bool(np.any(np.minimum(law.x, law.y) < 1))

    def polar(self, tau, k):
        dr, rdot, d2r, d3r = self.law.at(tau, k)
        r0, tg = self.start.r[k], self.tan_gamma[k]
        r = r0 + dr
        return Polar(r, rdot, d2r, d3r,
                     self.start.th[k] + np.log1p(dr / r0) / tg,
                     rdot / (r * tg),
                     (d2r / r - rdot**2 / r**2) / tg,
                     (d3r / r - 3 * rdot * d2r / r**2 + 2 * rdot**3 / r**3) / tg)


class Stage3Powered(Phase):
    """Radial power law; θ̇ = θ̇0 + K (ṙ0 − ṙ), θ = θ0 + θ̇0 τ + K (ṙ0 τ − Δr)."""

    def __init__(self, t0, start, law: RadialPowerLaw, rdot_end, dth_end):
        super().__init__(t0, start)
        self.law = law
        if np.any(start.dr == rdot_end):
            raise ValueError("stage 3: the radial speed at ignition equals stage3_rdot_end; "
                             "the horizontal law θ̇ = θ̇0 + K (ṙ0 − ṙ) needs them to differ")
        self.k = (dth_end - start.dth) / (start.dr - rdot_end)
        self.powered_singular = bool(np.any(np.minimum(law.x, law.y) < 1))

    def polar(self, tau, k):
        dr, rdot, d2r, d3r = self.law.at(tau, k)
        s, gain = self.start, self.k[k]
        return Polar(s.r[k] + dr, rdot, d2r, d3r,
                     s.th[k] + s.dth[k] * tau + gain * (s.dr[k] * tau - dr),
                     s.dth[k] + gain * (s.dr[k] - rdot),
                     -gain * d2r, -gain * d3r)


class KeplerOrbit(NamedTuple):
    """Elements of the two-body orbit (per-run arrays)."""

    h: np.ndarray          #: specific angular momentum r² θ̇ [m²/s]
    p: np.ndarray          #: semi-latus rectum h²/μ [m]
    e: np.ndarray          #: eccentricity
    a: np.ndarray          #: semi-major axis p/(1 − e²) [m]
    n: np.ndarray          #: mean motion √(μ/a³) [rad/s]
    nu0: np.ndarray        #: true anomaly at the phase start [rad]
    m0: np.ndarray         #: mean anomaly at the phase start [rad]
    t_apogee: np.ndarray   #: time of the next apogee passage [s]

    @property
    def r_perigee(self) -> np.ndarray:
        return self.a * (1 - self.e)

    @property
    def r_apogee(self) -> np.ndarray:
        return self.a * (1 + self.e)


class Kepler(Phase):
    """Two-body motion from the polar state ``start``.

    From h = r² θ̇, p = h²/μ, e cos ν0 = p/r − 1, e sin ν0 = ṙ h/μ: a = p/(1 − e²),
    n = √(μ/a³); E0 = atan2(√(1−e²) sin ν0, e + cos ν0), M0 = E0 − e sin E0. At τ:
    E − e sin E = M0 + n τ (Newton), ν = E + 2 atan2(β sin E, 1 − β cos E) with
    β = e/(1 + √(1 − e²)) (continuous over revolutions), r = a (1 − e cos E),
    ṙ = √(μ a) e sin E / r, θ = θ0 + ν − ν0, θ̇ = h/r², r̈ = h²/r³ − μ/r²,
    θ̈ = −2 h ṙ/r³, r⃛ = (2μ/r³ − 3h²/r⁴) ṙ, θ⃛ = −2h (r̈/r³ − 3 ṙ²/r⁴)
    (Vallado 2013, §2.2-2.3).
    """

    def __init__(self, t0, start):
        super().__init__(t0, start)
        h = start.r**2 * start.dth
        p = h**2 / MU_EARTH
        e_cos, e_sin = p / start.r - 1, start.dr * h / MU_EARTH
        e = np.hypot(e_cos, e_sin)
        if np.any(e >= 1):
            raise ValueError(f"stage-3 cut-off state gives an orbit of eccentricity {e.max():.4g}; "
                             f"an ellipse (e < 1) is needed")
        nu0 = np.arctan2(e_sin, e_cos)
        a = p / (1 - e**2)
        n = np.sqrt(MU_EARTH / a**3)
        e0 = np.arctan2(np.sqrt(1 - e**2) * np.sin(nu0), e + np.cos(nu0))
        m0 = e0 - e * np.sin(e0)
        self.orbit = KeplerOrbit(h, p, e, a, n, nu0, m0, t0 + (np.pi - m0) / n)
        # the kernel of Kepler's equation compiles now, with the block, not at the phase's first
        # evaluation mid-run (insfmu.cosim.warmup compiles what building and starting a block calls)
        self.polar(np.zeros(len(t0)), np.arange(len(t0)))

    def polar(self, tau, k):
        o = self.orbit
        h, e, a, n = o.h[k], o.e[k], o.a[k], o.n[k]
        mean = o.m0[k] + n * tau
        spread, ecc, sin_ecc, cos_ecc = (np.empty(mean.shape) for _ in range(4))
        spread[...] = e
        eccentric_anomaly(*(x.reshape(-1) for x in (mean, spread, ecc, sin_ecc, cos_ecc)))
        beta = e / (1 + np.sqrt(1 - e**2))
        nu = ecc + 2 * np.arctan2(beta * sin_ecc, 1 - beta * cos_ecc)
        r = a * (1 - e * cos_ecc)
        rdot = np.sqrt(MU_EARTH * a) * e * sin_ecc / r
        d2r = h**2 / r**3 - MU_EARTH / r**2
        return Polar(r, rdot, d2r, (2 * MU_EARTH / r**3 - 3 * h**2 / r**4) * rdot,
                     self.start.th[k] + nu - o.nu0[k], h / r**2, -2 * h * rdot / r**3,
                     -2 * h * (d2r / r**3 - 3 * rdot**2 / r**4))


@kernel
def eccentric_anomaly(mean, e, ecc, sin_ecc, cos_ecc):
    """E of Kepler's equation E − e sin E = M at every point (flat arrays; M ``mean``):
    Newton's iterations E ← E − (E − e sin E − M)/(1 − e cos E) from E = M + e sin M,
    all points together until every step is below 1e-15 max(1, |E|) (at most 30: each
    point takes as many iterations as the slowest), then sin E and cos E. numpy's
    arithmetic in its order, sin and cos the C library's as numpy's are
    (:mod:`insfmu.numerics.jit`, "sin and cos")."""
    for i in range(mean.shape[0]):
        ecc[i] = mean[i] + e[i] * math.sin(mean[i])
    for _ in range(30):
        converged = True
        for i in range(mean.shape[0]):
            step = (ecc[i] - e[i] * math.sin(ecc[i]) - mean[i]) / (1 - e[i] * math.cos(ecc[i]))
            ecc[i] = ecc[i] - step
            if not abs(step) < 1e-15 * max(1.0, abs(ecc[i])):
                converged = False
        if converged:
            break
    for i in range(mean.shape[0]):
        sin_ecc[i], cos_ecc[i] = math.sin(ecc[i]), math.cos(ecc[i])


class ConstantRadius(Phase):
    """r constant, θ̇ = θ̇0 + c τ (circularisation; c = 0: circular orbit)."""

    def __init__(self, t0, start, dth_rate):
        super().__init__(t0, start)
        self.c = dth_rate

    def polar(self, tau, k):
        s, c = self.start, self.c[k]
        zero = np.zeros_like(tau)
        return Polar(s.r[k] + zero, zero, zero, zero,
                     s.th[k] + s.dth[k] * tau + 0.5 * c * tau**2,
                     s.dth[k] + c * tau, c + zero, zero)


def raised_cosine_step(t, t_start, duration):
    """Smooth step s from 0 (t ≤ t_start) to 1 (t ≥ t_start + T), its integral and derivative.

    s = (1 − cos π u)/2 with u = (t − t_start)/T; ∫ s dt = T (u − sin(π u)/π)/2
    (then t − t_start − T/2 after the step); ds/dt = π sin(π u)/(2T). The derivative
    is continuous, the second derivative jumps at both ends (knots).
    """
    u = np.clip((t - t_start) / duration, 0.0, 1.0)
    value = 0.5 * (1 - np.cos(np.pi * u))
    sine = np.sin(np.pi * u)
    integral = np.where(t > t_start + duration, t - t_start - 0.5 * duration,
                        0.5 * duration * (u - sine / np.pi))
    return value, integral, 0.5 * np.pi / duration * sine


#: values of the String parameter ``attitude_law``
ATTITUDE_LAWS = ("none", "sine", "ramp")


def _one_minus_cos_over(c, tau):
    """(1 − cos cτ)/c = 2 sin²(cτ/2)/c, and 0 for c = 0 (∫_0^τ sin(c s) ds)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(c == 0, 0.0, 2 * np.sin(0.5 * c * tau) ** 2 / np.where(c == 0, 1.0, c))


def attitude_law_rate(law: str, t, start, end, rate, period):
    """α, ω_e, dω_e/dt of the attitude law ``law`` ("sine" or "ramp", see the module) at
    ``t``; the parameters are arrays broadcasting against ``t``.

    sine, a = 2π/P, b = 2π/T: ω_e = A sin(aτ)(1 − cos bτ)/2,
    dω_e/dt = A [a cos(aτ)(1 − cos bτ)/2 + (b/2) sin(aτ) sin(bτ)],
    α = (A/2) [g(a) − (g(a + b) + g(a − b))/2] with g(c) = (1 − cos cτ)/c (0 for c = 0),
    from sin(aτ) cos(bτ) = [sin((a + b)τ) + sin((a − b)τ)]/2.

    ramp, u = τ/P, v = (T − τ)/P, S(u) = ∫_0^u s = u²/2 + (cos 2πu − 1)/(4π²):
    rising α = A P S(u), ω_e = A s(u), dω_e/dt = A s′(u)/P; holding α = A (τ − P/2),
    ω_e = A; falling α = A (T − P − P S(v)), ω_e = A s(v), dω_e/dt = −A s′(v)/P.
    """
    duration = end - start
    tau = np.clip(t - start, 0.0, duration)
    inside = (t > start) & (t < end)
    if law == "sine":
        a, b = 2 * np.pi / period, 2 * np.pi / duration
        window = 0.5 * (1 - np.cos(b * tau))
        omega = rate * np.sin(a * tau) * window
        domega = rate * (a * np.cos(a * tau) * window + 0.5 * b * np.sin(a * tau) * np.sin(b * tau))
        alpha = 0.5 * rate * (_one_minus_cos_over(a, tau)
                              - 0.5 * (_one_minus_cos_over(a + b, tau) + _one_minus_cos_over(a - b, tau)))
    elif law == "ramp":
        u = np.clip(tau / period, 0.0, 1.0)
        v = np.clip((duration - tau) / period, 0.0, 1.0)

        def s(x):
            return x - np.sin(2 * np.pi * x) / (2 * np.pi)

        def s_integral(x):
            return 0.5 * x**2 + (np.cos(2 * np.pi * x) - 1) / (4 * np.pi**2)

        rising, falling = tau < period, tau > duration - period
        alpha = rate * np.where(rising, period * s_integral(u),
                                np.where(falling, duration - period - period * s_integral(v),
                                         tau - 0.5 * period))
        omega = rate * np.where(rising, s(u), np.where(falling, s(v), 1.0))
        domega = rate / period * np.where(rising, 1 - np.cos(2 * np.pi * u),
                                          np.where(falling, np.cos(2 * np.pi * v) - 1, 0.0))
    else:
        raise ValueError(f"attitude_law={law!r}: valid laws are {', '.join(ATTITUDE_LAWS)}")
    return alpha, np.where(inside, omega, 0.0), np.where(inside, domega, 0.0)


class AldebaranProfile(Motion):
    """The Aldebaran mission for N runs (parameters: see ``aldebaran.ssv``)."""

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(n_runs)

        def value(name):
            return per_run(parameters, name, n_runs)

        radius = value("earth_radius_profile")
        times = [value(name) for name in ("t_stage1_start", "t_stage1_end", "t_stage2_end",
                                          "t_stage3_start", "t_stage3_end")]
        for earlier, later, names in zip(times, times[1:], ["t_stage1_start < t_stage1_end",
                                                            "t_stage1_end < t_stage2_end",
                                                            "t_stage2_end < t_stage3_start",
                                                            "t_stage3_start < t_stage3_end"]):
            if np.any(later <= earlier):
                raise ValueError(f"Aldebaran phase times must satisfy {names}")
        t_ff, t1, t2, t3s, t3e = times
        gravity = value("free_fall_gravity")
        if np.any(gravity <= 0):
            raise ValueError("free_fall_gravity must be positive")

        speed0, gamma0 = value("release_speed"), value("release_flight_path_angle")
        r0 = radius + value("release_altitude")
        zero = np.zeros(n_runs)
        release = Polar(r0, speed0 * np.sin(gamma0), zero, zero,
                        zero, speed0 * np.cos(gamma0) / r0, zero, zero)

        self.fitted: dict[str, tuple[np.ndarray, np.ndarray]] = {}

        def radial_law(stage, start, t_start, t_end):
            x, y = value(f"{stage}_x"), value(f"{stage}_y")
            if parameters[f"{stage}_fit"]:
                r_end = radius + value(f"{stage}_altitude_end")
                a, b = fit_power_law(t_end - t_start, start.dr, value(f"{stage}_rdot_end"),
                                     r_end - start.r, x, y)
            else:
                a, b = value(f"{stage}_a"), value(f"{stage}_b")
            self.fitted[stage] = (a, b)
            return RadialPowerLaw(start.r, start.dr, a, b, x, y)

        def end_state(phase, t_end):
            return phase.polar(t_end - phase.t0, np.arange(n_runs))

        def after_shock(state, name, t):
            dv = value(name)
            scale = 1 + dv / state.speed
            _, v_i, _, _ = polar_to_eci(state)
            shocks.append(Shock(t, dv[:, None] * v_i / state.speed[:, None]))
            return state._replace(dr=state.dr * scale, dth=state.dth * scale)

        shocks: list[Shock] = []
        free_fall = Ballistic(zero, release, gravity)
        start = end_state(free_fall, t_ff)
        stage1 = ConstantGammaPowered(t_ff, start, radial_law("stage1", start, t_ff, t1))
        start = after_shock(end_state(stage1, t1), "shock_stage1_dv", t1)
        stage2 = ConstantGammaPowered(t1, start, radial_law("stage2", start, t1, t2))
        coast = Ballistic(t2, end_state(stage2, t2), gravity)
        start = after_shock(end_state(coast, t3s), "shock_stage2_dv", t3s)
        rdot_end, speed_end = value("stage3_rdot_end"), value("stage3_speed_end")
        if np.any(speed_end <= np.abs(rdot_end)):
            raise ValueError("stage3_speed_end must exceed |stage3_rdot_end|")
        r3_end = radius + value("stage3_altitude_end")
        stage3 = Stage3Powered(t3s, start, radial_law("stage3", start, t3s, t3e), rdot_end,
                               np.sqrt(speed_end**2 - rdot_end**2) / r3_end)
        orbit = Kepler(t3e, end_state(stage3, t3e))
        self.orbit = orbit.orbit
        t_apo = self.orbit.t_apogee
        o = self.orbit
        apogee = Polar(o.r_apogee, zero, zero, zero, orbit.start.th + np.pi - o.nu0,
                       o.h / o.r_apogee**2, zero, zero)
        duration = value("circularisation_duration")
        if np.any(duration <= 0):
            raise ValueError("circularisation_duration must be positive")
        dth_circular = np.sqrt(MU_EARTH / o.r_apogee**3)
        circularisation = ConstantRadius(t_apo, apogee, (dth_circular - apogee.dth) / duration)
        circular = ConstantRadius(t_apo + duration, end_state(circularisation, t_apo + duration), zero)

        self.phases = (free_fall, stage1, stage2, coast, stage3, orbit, circularisation, circular)
        #: the phases' bounds: phase k covers (bounds[k], bounds[k + 1]] (per-run arrays)
        self.phase_bounds = (np.full(n_runs, -np.inf), *(phase.t0 for phase in self.phases[1:]),
                             np.full(n_runs, np.inf))
        self.phase_names = ("free fall", "stage 1", "stage 2", "coast", "stage 3", "orbit",
                            "circularisation", "circular orbit")
        self.shocks = tuple(shocks)

        self.spin = (value("t_spin_start"), value("t_spin_end") - value("t_spin_start"),
                     value("spin_rate_peak"))
        if np.any(self.spin[1] <= 0):
            raise ValueError("t_spin_end must be after t_spin_start")
        t_turn0, t_turn1 = value("t_turn_start"), value("t_turn_end")
        angle, peak = value("turn_angle"), value("turn_rate_peak")
        span = t_turn1 - t_turn0
        if np.any(span <= 0) or np.any(peak < angle / span) or np.any(peak > 2 * angle / span):
            raise ValueError(f"turn_rate_peak must lie in [turn_angle/T, 2 turn_angle/T] = "
                             f"[{np.min(angle / span):.6g}, {np.max(2 * angle / span):.6g}] rad/s "
                             f"for the turn of T = t_turn_end − t_turn_start; got {peak.tolist()}")
        ramp = span - angle / peak
        self.turn = (t_turn0, t_turn1, ramp, peak)

        ends = [phase.t0 for phase in self.phases[1:]]
        self.knots = np.unique(np.concatenate(
            ends + [self.spin[0], self.spin[0] + self.spin[1],
                    t_turn0, t_turn0 + ramp, t_turn1 - ramp, t_turn1]))
        self.singular_knots = np.unique(np.concatenate(
            [phase.t0 for phase in self.phases if phase.powered_singular]))

        law = parameters.get("attitude_law", "none")
        if law not in ATTITUDE_LAWS:
            raise ValueError(f"attitude_law={law!r}: valid laws are {', '.join(ATTITUDE_LAWS)}")
        self.attitude_law = None
        if law != "none":
            axis = int(parameters["attitude_law_axis"])
            if axis not in (1, 2, 3):
                raise ValueError(f"attitude_law_axis={axis}: give 1, 2 or 3 (body x, y, z)")
            start, end = value("attitude_law_start"), value("attitude_law_end")
            rate, period = value("attitude_law_rate"), value("attitude_law_period")
            if np.any(end <= start):
                raise ValueError("attitude_law_end must be after attitude_law_start")
            if np.any(period <= 0):
                raise ValueError("attitude_law_period must be positive")
            corners = [start, end]
            if law == "ramp":
                if np.any(2 * period > end - start):
                    raise ValueError("attitude_law ramp: attitude_law_period (the ramp length) must be at most "
                                     "half of attitude_law_end − attitude_law_start")
                corners += [start + period, end - period]
            self.attitude_law = (law, axis - 1, start, end, rate, period)
            self.knots = np.unique(np.concatenate([self.knots, *corners]))

    def polar(self, t: np.ndarray | float) -> Polar:
        """Polar state of the translation at times ``t`` (scalar, (N,) or (N, K))."""
        t = run_times(t, self.n_runs)
        runs = np.arange(self.n_runs).reshape((-1,) + (1,) * (t.ndim - 1))  # broadcasts against t
        first = t.reshape(self.n_runs, -1).min(axis=1, initial=np.inf)
        last = t.reshape(self.n_runs, -1).max(axis=1, initial=-np.inf)
        for phase, lower, upper in zip(self.phases, self.phase_bounds[:-1], self.phase_bounds[1:]):
            if ((first > lower) & (last <= upper)).all():  # one phase holds every time (most calls):
                return phase.polar(t - phase.t0[runs], runs)  # its per-run values broadcast
        fields = [np.empty(t.shape) for _ in Polar._fields]
        lower = -np.inf
        for phase, upper in zip(self.phases, self.phase_bounds[1:]):
            mask = (t > lower) & (t <= upper[runs])
            if np.any(mask):
                k = np.broadcast_to(runs, t.shape)[mask]
                for field, part in zip(fields, phase.polar(t[mask] - phase.t0[k], k)):
                    field[mask] = part
            lower = upper[runs]
        return Polar(*fields)

    def _spin_turn(self, t):
        """φ, φ̇, φ̈ (spin about x) and ψ, ψ̇, ψ̈ (turn about y) at ``t``."""
        def per(p):
            return p.reshape((-1,) + (1,) * (t.ndim - 1))

        t_spin, spin_span, spin_peak = (per(p) for p in self.spin)
        s, s_int, s_rate = raised_cosine_step(t, t_spin, spin_span)
        t0, t1, ramp, peak = (per(p) for p in self.turn)
        u, u_int, u_rate = raised_cosine_step(t, t0, ramp)
        d, d_int, d_rate = raised_cosine_step(t, t1 - ramp, ramp)
        return (spin_peak * s_int, spin_peak * s, spin_peak * s_rate,
                peak * (u_int - d_int), peak * (u - d), peak * (u_rate - d_rate))

    def evaluate(self, t):
        kinematics = self._profile(t)
        if self.attitude_law is None:
            return kinematics
        t = run_times(t, self.n_runs)
        law, axis, *values = self.attitude_law
        alpha, rate, d_rate = attitude_law_rate(law, t, *(p.reshape((-1,) + (1,) * (t.ndim - 1))
                                                          for p in values))
        omega_e, domega_e = np.zeros(t.shape + (3,)), np.zeros(t.shape + (3,))
        omega_e[..., axis], domega_e[..., axis] = rate, d_rate
        q_bi, omega, domega = compose_rates(quat_about_axis(axis, alpha), omega_e, domega_e,
                                            kinematics.q_bi, kinematics.omega_ib_b, kinematics.domega_ib_b)
        return kinematics._replace(q_bi=q_bi, omega_ib_b=omega, domega_ib_b=domega)

    def _profile(self, t):
        """The kinematics of the profile without the attitude law."""
        t = run_times(t, self.n_runs)
        r_i, v_i, a_i, j_i = polar_to_eci(self.polar(t))
        q_vi, omega_iv_v, domega_iv_v = velocity_frame(r_i, v_i, a_i, j_i)
        if (t <= np.minimum(self.spin[0], self.turn[0]).reshape((-1,) + (1,) * (t.ndim - 1))).all():
            return Kinematics(r_i, v_i, a_i, q_vi, omega_iv_v, domega_iv_v)   # before the spin-up and the turn
        phi, dphi, d2phi, psi, dpsi, d2psi = self._spin_turn(t)
        if not (np.any(dphi) or np.any(dpsi) or np.any(phi) or np.any(psi)):
            return Kinematics(r_i, v_i, a_i, q_vi, omega_iv_v, domega_iv_v)   # body = v frame
        zero = np.zeros_like(t)
        q_ti, omega_it_t, domega_it_t = compose_rates(
            quat_about_axis(1, psi), np.stack([zero, dpsi, zero], -1), np.stack([zero, d2psi, zero], -1),
            q_vi, omega_iv_v, domega_iv_v)
        q_bi, omega, domega = compose_rates(
            quat_about_axis(0, phi), np.stack([dphi, zero, zero], -1), np.stack([d2phi, zero, zero], -1),
            q_ti, omega_it_t, domega_it_t)
        return Kinematics(r_i, v_i, a_i, q_bi, omega, domega)
