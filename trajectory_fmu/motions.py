"""Test motions with analytic truth, and what every motion of the Trajectory block provides.

A *motion* gives the truth kinematics at any time for N runs at once
(:class:`Kinematics`, arrays with the run axis first) and says where its derivatives
jump (``knots``), where the specific force is unbounded but integrable (``singular_knots``,
the ignition of a powered phase whose thrust law has an exponent below 1) and where the
velocity steps (``shocks``). :mod:`trajectory_fmu.increments` uses these to integrate
exactly across them.

Motions here (DESIGN §4, "other trajectories the validation needs"):

* :class:`Stationary`: fixed to the rotating Earth at a geodetic site, body attitude
  given by roll, pitch, yaw relative to the local north-east-down frame;
* :class:`ConstantRotation`: constant ω_ib_b from C_bi = I at t = 0;
* :class:`Coning`: body x describes a cone of half-angle β about ECI x at the angular
  frequency Ω_c;
* :class:`Sculling`: angular oscillation about body x in phase with a linear
  oscillation along ECI y;
* :class:`CircularOrbit`: point-mass Keplerian circular orbit, body in the velocity frame.

The laboratory motions (rotation, coning, sculling) sit at the site's position taken at
t = 0 and held fixed in ECI (a hovering laboratory: the accelerometers read −C_bi g).
Parameter names are listed in ``trajectory_fmu/aldebaran.ssv``, which holds the defaults.

Public: :class:`Kinematics`, :class:`Shock`, :class:`Motion`, :func:`per_run`,
:func:`run_times`, :func:`specific_force_b` (kernel :func:`specific_force_kernel`), and the motion
classes above.
"""
from __future__ import annotations

from typing import Mapping, NamedTuple

import numpy as np

from insfmu.numerics.jit import kernel
from insfmu.physics.attitude import (
    broadcast_flat, compose_rates, cross, dcm_to_quat, quat_about_axis, quat_from_rotvec, quat_multiply, rotate,
    rotate3, velocity_frame)
from insfmu.physics.earth import (
    A_WGS84, GRAVITY_ORDERS, MU_EARTH, OMEGA_EARTH, dcm_ie, dcm_ne, earth_rotation_angle, geodetic_to_ecef,
    gravity_point)


class Kinematics(NamedTuple):
    """Truth state, each array (N, ..., 3) or (N, ..., 4) for times of shape (N, ...)."""

    r_i: np.ndarray           #: position, ECI [m]
    v_i: np.ndarray           #: velocity, ECI [m/s]
    a_i: np.ndarray           #: acceleration, ECI [m/s²]
    q_bi: np.ndarray          #: attitude quaternion, ECI to body
    omega_ib_b: np.ndarray    #: body angular rate [rad/s]
    domega_ib_b: np.ndarray   #: body angular acceleration [rad/s²]


class Shock(NamedTuple):
    """A velocity step Δv_i, applied just after ``t`` (state at ``t`` is before it)."""

    t: np.ndarray     #: (N,) [s]
    dv_i: np.ndarray  #: (N, 3) [m/s]


def per_run(parameters: Mapping, name: str, n_runs: int) -> np.ndarray:
    """The value of a Real parameter for each run, shape (N,) (a scalar is shared)."""
    try:
        value = np.asarray(parameters[name], dtype=float)
    except KeyError:
        raise ValueError(f"trajectory parameter {name!r} is missing") from None
    try:
        return np.broadcast_to(value, (n_runs,)).copy()
    except ValueError:
        raise ValueError(f"trajectory parameter {name!r} has shape {value.shape}; "
                         f"give a scalar or one value per run ({n_runs},)") from None


def run_times(t: np.ndarray | float, n_runs: int) -> np.ndarray:
    """Times as an array whose first axis is the run axis: a scalar becomes (N,)."""
    t = np.asarray(t, dtype=float)
    if t.ndim == 0:
        return np.full(n_runs, float(t))
    if t.shape[0] != n_runs:
        raise ValueError(f"times of shape {t.shape} do not start with the run axis ({n_runs})")
    return t


def expand(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A per-run array (N, ...) shaped to broadcast against times (N, K, ...)."""
    return p.reshape(p.shape[:1] + (1,) * (t.ndim - 1) + p.shape[1:])


def specific_force_b(kinematics: Kinematics, gravity_order: int) -> np.ndarray:
    """f_b = C_bi (a_i − g(r_i)): what an ideal accelerometer triad measures (DESIGN §2).

    At rest on the ground a_i − g points up, so the accelerometers read +g upward. The
    arithmetic is the kernel :func:`specific_force_kernel`, point by point.
    """
    if gravity_order not in GRAVITY_ORDERS:
        raise ValueError(f"gravity order {gravity_order!r} is not one of {GRAVITY_ORDERS}")
    (q_bi, a_i, r_i), lead = broadcast_flat(kinematics.q_bi, kinematics.a_i, kinematics.r_i)
    f_b = np.empty(a_i.shape)
    specific_force_kernel(q_bi, a_i, r_i, int(gravity_order), f_b)
    return f_b.reshape(lead + (3,))


@kernel
def specific_force_kernel(q_bi, a_i, r_i, gravity_order, f_b):
    """f_b[m] = C_bi (a_i − g(r_i)) for (M, ...) arrays: the operations of
    :func:`~insfmu.physics.earth.gravity_point` and :func:`~insfmu.physics.attitude.rotate3`."""
    for m in range(a_i.shape[0]):
        g0, g1, g2 = gravity_point(r_i[m, 0], r_i[m, 1], r_i[m, 2], gravity_order)
        f_b[m, 0], f_b[m, 1], f_b[m, 2] = rotate3(q_bi[m, 0], q_bi[m, 1], q_bi[m, 2], q_bi[m, 3],
                                                  a_i[m, 0] - g0, a_i[m, 1] - g1, a_i[m, 2] - g2)


class Motion:
    """Base of the motions: N runs, no knots, no shocks. Subclasses define :meth:`evaluate`."""

    def __init__(self, n_runs: int):
        self.n_runs = n_runs
        self.knots = np.empty(0)           #: sorted times where derivatives jump
        self.singular_knots = np.empty(0)  #: sorted knots after which f_b ~ τ^β, −1 < β < 0
        self.shocks: tuple[Shock, ...] = ()
        self.t_end = np.inf  #: the motion is defined up to this time

    def evaluate(self, t: np.ndarray | float) -> Kinematics:
        """Truth kinematics at times ``t`` (scalar, (N,) or (N, K))."""
        raise NotImplementedError


def site_position_i(parameters: Mapping, n_runs: int) -> np.ndarray:
    """ECI position (N, 3) at t = 0 of the geodetic site ``site_latitude/longitude/height``."""
    r_e = geodetic_to_ecef(per_run(parameters, "site_latitude", n_runs),
                           per_run(parameters, "site_longitude", n_runs),
                           per_run(parameters, "site_height", n_runs))
    angle0 = per_run(parameters, "earth_rotation_angle0", n_runs)
    return np.einsum("njk,nk->nj", dcm_ie(angle0), r_e)


class Stationary(Motion):
    """At rest on the rotating Earth at a geodetic site.

    r_i = C_ie(t) r_e, v_i = ω_ie × r_i, a_i = ω_ie × (ω_ie × r_i), with the Earth
    rotation angle ``earth_rotation_angle0`` + Ω_E t; attitude
    q_bi = q_bn ⊗ q_ne ⊗ q_ei(t), q_bn from yaw ψ, pitch θ, roll φ (z-y-x turns from
    NED); ω_ib_b = C_bi (0, 0, Ω_E), constant; dω_ib_b/dt = 0.
    """

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(n_runs)
        lat = per_run(parameters, "site_latitude", n_runs)
        lon = per_run(parameters, "site_longitude", n_runs)
        self.r_e = geodetic_to_ecef(lat, lon, per_run(parameters, "site_height", n_runs))
        self.angle0 = per_run(parameters, "earth_rotation_angle0", n_runs)
        q_bn = quat_multiply(quat_about_axis(0, per_run(parameters, "site_roll", n_runs)),
                             quat_multiply(quat_about_axis(1, per_run(parameters, "site_pitch", n_runs)),
                                           quat_about_axis(2, per_run(parameters, "site_yaw", n_runs))))
        self.q_be = quat_multiply(q_bn, dcm_to_quat(dcm_ne(lat, lon)))
        self.omega_ib_b = rotate(self.q_be, np.array([0.0, 0.0, OMEGA_EARTH]))

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        angle = earth_rotation_angle(t, expand(self.angle0, t))
        omega_ie_i = np.array([0.0, 0.0, OMEGA_EARTH])
        r_i = np.einsum("...jk,...k->...j", dcm_ie(angle), expand(self.r_e, t))
        v_i = cross(omega_ie_i, r_i)
        q_bi = quat_multiply(expand(self.q_be, t), quat_about_axis(2, angle))
        omega = np.broadcast_to(expand(self.omega_ib_b, t), r_i.shape)
        return Kinematics(r_i, v_i, cross(omega_ie_i, v_i), q_bi, omega, np.zeros_like(r_i))


class _Laboratory(Motion):
    """A motion about the site position held fixed in ECI."""

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(n_runs)
        self.r0_i = site_position_i(parameters, n_runs)

    def _at_rest(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r_i = np.broadcast_to(expand(self.r0_i, t), t.shape + (3,))
        return r_i, np.zeros(t.shape + (3,))


class ConstantRotation(_Laboratory):
    """Constant body rate ω = (``rotation_rate_x``, ``_y``, ``_z``): q_bi(t) = q{−ω t}.

    From dC_bi/dt = −[ω×] C_bi with C_bi(0) = I: C_bi(t) = exp(−[ω t ×]).
    """

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(parameters, n_runs)
        self.omega_ib_b = np.stack([per_run(parameters, f"rotation_rate_{axis}", n_runs)
                                    for axis in "xyz"], -1)

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        r_i, zero = self._at_rest(t)
        omega = np.broadcast_to(expand(self.omega_ib_b, t), zero.shape)
        return Kinematics(r_i, zero, zero, quat_from_rotvec(-omega * t[..., None]), omega, zero)


class Coning(_Laboratory):
    """Classical coning: C_ib = R_x(Ω_c t) R_y(β) R_x(−Ω_c t) (active rotations).

    Body x describes a cone of half-angle β (``coning_half_angle``) about ECI x at the
    angular frequency Ω_c (``coning_angular_frequency``). Built as three turns
    i → a (Ω_c t about x) → c (β about y) → b (−Ω_c t about x) whose rates compose
    (:func:`insfmu.physics.attitude.compose_rates`) to the known body rate (Savage, *Strapdown
    Analytics*, 2000, §7.1.1.1)

        ω_ib_b = Ω_c (cos β − 1, −sin β sin Ω_c t, sin β cos Ω_c t).
    """

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(parameters, n_runs)
        self.beta = per_run(parameters, "coning_half_angle", n_runs)
        self.rate = per_run(parameters, "coning_angular_frequency", n_runs)

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        r_i, zero = self._at_rest(t)
        rate, beta = expand(self.rate, t), expand(self.beta, t)
        axis_x = np.array([1.0, 0.0, 0.0])
        spin = rate[..., None] * axis_x * np.ones_like(zero)
        q_ci, omega_ic_c, domega_ic_c = compose_rates(
            quat_about_axis(1, beta * np.ones_like(t)), zero, zero,
            quat_about_axis(0, rate * t), spin, zero)
        q_bi, omega, domega = compose_rates(quat_about_axis(0, -rate * t), -spin, zero,
                                            q_ci, omega_ic_c, domega_ic_c)
        return Kinematics(r_i, zero, zero, q_bi, omega, domega)


class Sculling(_Laboratory):
    """Sculling: angle θ0 sin Ω t about body x, displacement d0 sin Ω t along ECI y.

    θ0 = ``sculling_angle_amplitude``, d0 = ``sculling_displacement_amplitude``,
    Ω = ``sculling_angular_frequency``. The body is the frame turned by θ(t) about ECI x
    (q_bi = (cos θ/2, −sin θ/2, 0, 0)); ω_ib_b = (θ̇, 0, 0); r_i = r0 + d0 sin(Ω t) y,
    so that the rotated acceleration rectifies into a mean specific force along body z.
    """

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(parameters, n_runs)
        self.angle = per_run(parameters, "sculling_angle_amplitude", n_runs)
        self.displacement = per_run(parameters, "sculling_displacement_amplitude", n_runs)
        self.rate = per_run(parameters, "sculling_angular_frequency", n_runs)

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        r0, zero = self._at_rest(t)
        w, th0, d0 = expand(self.rate, t), expand(self.angle, t), expand(self.displacement, t)
        s, c = np.sin(w * t), np.cos(w * t)
        axis_x, axis_y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
        return Kinematics(r0 + (d0 * s)[..., None] * axis_y,
                          (d0 * w * c)[..., None] * axis_y,
                          (-d0 * w**2 * s)[..., None] * axis_y,
                          quat_about_axis(0, th0 * s),
                          (th0 * w * c)[..., None] * axis_x,
                          (-th0 * w**2 * s)[..., None] * axis_x)


class CircularOrbit(Motion):
    """Keplerian circular orbit about the point-mass Earth, body in the velocity frame.

    Radius R = a_WGS84 + ``orbit_altitude``, mean motion n = √(μ/R³), argument of
    latitude u = ``orbit_argument_of_latitude`` + n t, node ``orbit_raan``, inclination
    ``orbit_inclination``: r_i = R (cos u P + sin u Q) with P = (cos Ω, sin Ω, 0),
    Q = (−cos i sin Ω, cos i cos Ω, sin i); v = ṙ, a = −n² r, jerk = −n² v. Body x along
    v_i, z along the orbit normal: ω_ib_b = (0, 0, n).
    """

    def __init__(self, parameters: Mapping, n_runs: int):
        super().__init__(n_runs)
        self.radius = A_WGS84 + per_run(parameters, "orbit_altitude", n_runs)
        self.n = np.sqrt(MU_EARTH / self.radius**3)
        self.u0 = per_run(parameters, "orbit_argument_of_latitude", n_runs)
        inc = per_run(parameters, "orbit_inclination", n_runs)
        raan = per_run(parameters, "orbit_raan", n_runs)
        zero = np.zeros(n_runs)
        self.p = np.stack([np.cos(raan), np.sin(raan), zero], -1)
        self.q = np.stack([-np.cos(inc) * np.sin(raan), np.cos(inc) * np.cos(raan), np.sin(inc)], -1)

    def evaluate(self, t):
        t = run_times(t, self.n_runs)
        n, radius = expand(self.n, t)[..., None], expand(self.radius, t)[..., None]
        u = (expand(self.u0, t) + expand(self.n, t) * t)[..., None]
        p, q = expand(self.p, t), expand(self.q, t)
        r_i = radius * (np.cos(u) * p + np.sin(u) * q)
        v_i = radius * n * (-np.sin(u) * p + np.cos(u) * q)
        a_i = -n**2 * r_i
        q_bi, omega, domega = velocity_frame(r_i, v_i, a_i, -n**2 * v_i)
        return Kinematics(r_i, v_i, a_i, q_bi, omega, domega)
