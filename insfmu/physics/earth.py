"""Earth model: WGS84 constants, zonal-harmonic gravity, Earth rotation, geodetic frames.

The truth trajectory (J2..J4) and the navigation algorithm (J2, a requirement) call the
same :func:`gravity_i` with a different ``order``.

Frames (DESIGN §3): ECI ``i`` has x toward the vernal equinox and z toward the north
pole; ECEF ``e`` shares its z axis and turns at :data:`OMEGA_EARTH` about it. A zonal
field is symmetric about z, so the gravity vector has the same formula in both frames.

Constants
---------
``A_WGS84``, ``F_WGS84``, ``E2_WGS84``: WGS84 ellipsoid (NIMA TR8350.2, 3rd ed., 2000).
``MU_EARTH``: 3.986004418e14 m³/s², atmosphere included (TR8350.2 table 3.1).
``OMEGA_EARTH``: 7.292115e-5 rad/s (TR8350.2).
``J_ZONAL``: unnormalised zonal coefficients J2, J3, J4 of EGM96, the WGS84 Earth
gravitational model (TR8350.2 §5; Lemoine et al., NASA/TP-1998-206861), from its
normalised C̄20 = −4.84165371736e-4, C̄30 = 9.57254173792e-7, C̄40 = 5.39873863789e-7
through J_n = −√(2n+1)·C̄n0: J2 = 1.08263e-3 (as DESIGN §3 states; 1.0826267e-3
unrounded), J3 = −2.53266e-6, J4 = −1.61962e-6.

Public functions: :func:`gravity_i` (kernels :func:`gravity_point`, :func:`gravity_kernel`),
:func:`earth_rotation_angle`, :func:`dcm_ie`,
:func:`ecef_to_eci`, :func:`eci_to_ecef`, :func:`geodetic_to_ecef`,
:func:`dcm_ne`.
"""
from __future__ import annotations

import math

import numpy as np

from insfmu.numerics.jit import kernel

A_WGS84 = 6378137.0
F_WGS84 = 1.0 / 298.257223563
E2_WGS84 = F_WGS84 * (2.0 - F_WGS84)
MU_EARTH = 3.986004418e14
OMEGA_EARTH = 7.292115e-5
#: degree n → unnormalised zonal coefficient J_n
J_ZONAL = {2: 1.08263e-3, 3: -2.53266e-6, 4: -1.61962e-6}
#: orders :func:`gravity_i` accepts: 0 is the point mass, n adds J2..Jn
GRAVITY_ORDERS = (0, 2, 3, 4)
#: J_ZONAL by degree as a tuple for the kernels (index n: J_n; 0 below degree 2)
_J = (0.0, 0.0, J_ZONAL[2], J_ZONAL[3], J_ZONAL[4])


def gravity_i(r_i: np.ndarray, order: int = 4) -> np.ndarray:
    """Gravitational acceleration of the zonal field truncated at J_order.

    The potential is (Heiskanen & Moritz, *Physical Geodesy*, 1967, eq. 2-84 with only
    zonal terms)

        U = μ/r · [1 − Σ_{n=2}^{order} J_n (a/r)^n P_n(u)],   u = z/r,

    and its gradient, term by term, with r̂ = r/r:

        g = −μ/r² r̂ + Σ_n μ/r² J_n (a/r)^n [((n+1) P_n + u P_n') r̂ − P_n' ẑ].

    P_n and P_n' come from Bonnet's recursion (n+1) P_{n+1} = (2n+1) u P_n − n P_{n−1}
    and P'_{n+1} = P'_{n−1} + (2n+1) P_n, regular at the poles. The arithmetic is the
    kernel :func:`gravity_point` (one position), run over the positions by
    :func:`gravity_kernel`.

    Parameters
    ----------
    r_i : array (..., 3)
        Position [m], ECI or ECEF (the zonal field is symmetric about z).
    order : int
        0 (point mass), 2, 3 or 4.

    Returns
    -------
    array (..., 3)
        Gravitational acceleration [m/s²] in the frame of ``r_i`` (no centrifugal term).
    """
    if order not in GRAVITY_ORDERS:
        raise ValueError(f"gravity order {order!r} is not one of {GRAVITY_ORDERS}")
    r_i = np.asarray(r_i, dtype=float)
    flat = r_i.reshape(-1, 3)
    g = np.empty(flat.shape)
    gravity_kernel(flat, int(order), g)
    return g.reshape(r_i.shape)


@kernel
def gravity_point(x: float, y: float, z: float, order: int) -> tuple[float, float, float]:
    """:func:`gravity_i` of one position (x, y, z) [m]: (g_x, g_y, g_z) [m/s²] (``order``
    valid). The operations of the formula in its order; (a/r)^n is a product for n = 2
    and ``pow`` (the C library's) for n = 3, 4."""
    r = np.sqrt((x * x + y * y) + z * z)
    hx, hy, hz = x / r, y / r, z / r
    u = hz
    central = -MU_EARTH / (r * r)
    gx, gy, gz = central * hx, central * hy, central * hz
    p_prev, p = 1.0, u                 # P_0, P_1
    dp_prev, dp = 0.0, 1.0             # P_0', P_1'
    for n in range(1, order):
        p_prev, p = p, ((2 * n + 1) * u * p - n * p_prev) / (n + 1)
        dp_prev, dp = dp, dp_prev + (2 * n + 1) * p_prev
        degree = n + 1
        ratio = A_WGS84 / r
        power = ratio * ratio if degree == 2 else math.pow(ratio, float(degree))
        scale = MU_EARTH / (r * r) * _J[degree] * power
        radial = (degree + 1) * p + u * dp
        gx = gx + scale * (radial * hx - dp * 0.0)     # − P_n' ẑ, component by component
        gy = gy + scale * (radial * hy - dp * 0.0)
        gz = gz + scale * (radial * hz - dp * 1.0)
    return gx, gy, gz


@kernel
def gravity_kernel(r_i: np.ndarray, order: int, g_i: np.ndarray) -> None:
    """g_i[m] = :func:`gravity_point` (r_i[m]) for (M, 3) arrays (any layout)."""
    for m in range(r_i.shape[0]):
        g_i[m, 0], g_i[m, 1], g_i[m, 2] = gravity_point(r_i[m, 0], r_i[m, 1], r_i[m, 2], order)


def earth_rotation_angle(t: np.ndarray | float, angle0: np.ndarray | float = 0.0) -> np.ndarray:
    """Angle from the ECI x axis to the ECEF x axis: angle0 + Ω_E t [rad]."""
    return np.asarray(angle0, dtype=float) + OMEGA_EARTH * np.asarray(t, dtype=float)


def dcm_ie(angle: np.ndarray | float) -> np.ndarray:
    """C_ie (ECEF components → ECI components) for the Earth rotation ``angle``, (..., 3, 3).

    C_ie = R_z(angle), the active rotation by ``angle`` about z.
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, -s, zero], -1),
                     np.stack([s, c, zero], -1),
                     np.stack([zero, zero, one], -1)], -2)


def ecef_to_eci(r_e: np.ndarray, angle: np.ndarray | float,
                v_e: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ECI position and velocity of an ECEF point: r_i = C_ie r_e, v_i = C_ie (v_e + ω_ie × r_e).

    ``v_e`` defaults to zero (a point fixed to the Earth).
    """
    r_e = np.asarray(r_e, dtype=float)
    v_e = np.zeros_like(r_e) if v_e is None else np.asarray(v_e, dtype=float)
    omega_ie_e = np.array([0.0, 0.0, OMEGA_EARTH])
    c_ie = dcm_ie(angle)
    return (np.einsum("...jk,...k->...j", c_ie, r_e),
            np.einsum("...jk,...k->...j", c_ie, v_e + np.cross(omega_ie_e, r_e)))


def eci_to_ecef(r_i: np.ndarray, angle: np.ndarray | float,
                v_i: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`ecef_to_eci`: r_e = C_ei r_i, v_e = C_ei v_i − ω_ie × r_e."""
    r_i = np.asarray(r_i, dtype=float)
    v_i = np.zeros_like(r_i) if v_i is None else np.asarray(v_i, dtype=float)
    omega_ie_e = np.array([0.0, 0.0, OMEGA_EARTH])
    c_ei = np.swapaxes(dcm_ie(angle), -1, -2)
    r_e = np.einsum("...jk,...k->...j", c_ei, r_i)
    return r_e, np.einsum("...jk,...k->...j", c_ei, v_i) - np.cross(omega_ie_e, r_e)


def geodetic_to_ecef(latitude: np.ndarray | float, longitude: np.ndarray | float,
                     height: np.ndarray | float) -> np.ndarray:
    """ECEF position [m] of geodetic latitude, longitude [rad] and ellipsoidal height [m].

    x = (N + h) cos φ cos λ, y = (N + h) cos φ sin λ, z = (N (1 − e²) + h) sin φ, with
    the prime-vertical radius N = a / √(1 − e² sin² φ) (TR8350.2 eq. 4-14).
    """
    lat, lon, h = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                        for x in (latitude, longitude, height)))
    n = A_WGS84 / np.sqrt(1.0 - E2_WGS84 * np.sin(lat) ** 2)
    return np.stack([(n + h) * np.cos(lat) * np.cos(lon),
                     (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - E2_WGS84) + h) * np.sin(lat)], -1)


def dcm_ne(latitude: np.ndarray | float, longitude: np.ndarray | float) -> np.ndarray:
    """C_ne (ECEF components → local north-east-down components), (..., 3, 3).

    Rows are the north, east and down unit vectors in ECEF (Groves, *Principles of GNSS,
    Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed., eq. 2.150).
    """
    lat, lon = np.broadcast_arrays(np.asarray(latitude, dtype=float),
                                   np.asarray(longitude, dtype=float))
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    zero = np.zeros_like(lat)
    return np.stack([np.stack([-sl * co, -sl * so, cl], -1),
                     np.stack([-so, co, zero], -1),
                     np.stack([-cl * co, -cl * so, -sl], -1)], -2)
