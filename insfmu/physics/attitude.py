"""Attitude algebra: quaternions, direction cosine matrices, rotation vectors, frame rates.

**The convention, stated once for the whole project.** A name reads "to b from i":

* ``C_bi`` maps inertial components to body components, v_b = C_bi v_i;
* ``q_bi`` is the same rotation as a unit quaternion, scalar first, Hamilton product
  (i j = k), acting as v_b = q_bi ⊗ v_i ⊗ q_bi*; hence
  ``C_bi == Rotation.from_quat(q_bi, scalar_first=True).as_matrix()``;
* composition follows the names: C_ci = C_cb C_bi, q_ci = q_cb ⊗ q_bi;
* ``omega_ib_b`` is the angular velocity of b relative to i in b components; the
  kinematics are dC_bi/dt = −[ω_ib_b ×] C_bi and dq_bi/dt = −½ (0, ω_ib_b) ⊗ q_bi;
* a frame b obtained from a by turning it by the angle φ about one of its axes has
  C_ba = R(axis, −φ) (the passive rotation) and ω_ab_b = φ̇ along that axis.

Every function takes arrays with any leading shape (a leading run axis, possibly a node
axis), the vector or quaternion components last.

Public functions: :func:`cross`, :func:`quat_multiply`, :func:`quat_conjugate`, :func:`quat_normalise`,
:func:`quat_to_dcm`, :func:`dcm_to_quat`, :func:`quat_from_rotvec`,
:func:`quat_to_rotvec`, :func:`quat_about_axis`, :func:`rotate`, :func:`compose_rates`,
:func:`velocity_frame`, :func:`broadcast_flat`; for kernels, on components: :func:`cross3`,
:func:`dot3`, :func:`rotate3`, :func:`normalised_product`.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from insfmu.numerics.jit import kernel


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis, any leading shape: the products and differences of
    :func:`numpy.cross`, cheaper. Few vectors (one FMU run): the components cycled by one
    concatenation, then sliced; many (a batch): component by component."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size <= 48 and b.size <= 48:
        a2 = np.concatenate((a, a[..., :2]), -1)
        b2 = np.concatenate((b, b[..., :2]), -1)
        return a2[..., 1:4] * b2[..., 2:5] - a2[..., 2:5] * b2[..., 1:4]
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q of scalar-first quaternions, (..., 4).

    (p0, p) ⊗ (q0, q) = (p0 q0 − p·q, p0 q + q0 p + p × q).
    """
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    scalar = p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True)
    vector = p0 * qv + q0 * pv + cross(pv, qv)
    lead = np.broadcast_shapes(scalar.shape[:-1], vector.shape[:-1])
    return np.concatenate([np.broadcast_to(scalar, lead + (1,)),
                           np.broadcast_to(vector, lead + (3,))], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """q* = (q0, −q): the inverse rotation of a unit quaternion (q_ib = q_bi*)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def quat_normalise(q: np.ndarray) -> np.ndarray:
    """q / |q|."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _flat(a: np.ndarray, width: int) -> tuple[np.ndarray, tuple[int, ...]]:
    a = np.asarray(a, dtype=float)
    return a.reshape(-1, *a.shape[a.ndim - width:]), a.shape[:a.ndim - width]


def quat_to_dcm(q_bi: np.ndarray) -> np.ndarray:
    """C_bi of q_bi, (..., 3, 3) (scipy ``Rotation.as_matrix``; q is normalised first)."""
    flat, lead = _flat(q_bi, 1)
    return Rotation.from_quat(flat, scalar_first=True).as_matrix().reshape(*lead, 3, 3)


def dcm_to_quat(c_bi: np.ndarray) -> np.ndarray:
    """q_bi of C_bi, (..., 4), with a non-negative scalar part (scipy ``from_matrix``)."""
    flat, lead = _flat(c_bi, 2)
    return Rotation.from_matrix(flat).as_quat(canonical=True, scalar_first=True).reshape(*lead, 4)


def quat_from_rotvec(phi: np.ndarray) -> np.ndarray:
    """q = (cos(|φ|/2), sin(|φ|/2) φ/|φ|): the active rotation by the rotation vector φ."""
    flat, lead = _flat(phi, 1)
    return Rotation.from_rotvec(flat).as_quat(scalar_first=True).reshape(*lead, 4)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector of q, |φ| ≤ π (scipy ``as_rotvec``)."""
    flat, lead = _flat(q, 1)
    return Rotation.from_quat(flat, scalar_first=True).as_rotvec().reshape(*lead, 3)


def quat_about_axis(axis: int, angle: np.ndarray | float) -> np.ndarray:
    """q_ba of the frame b obtained by turning frame a by ``angle`` about its axis 0, 1 or 2.

    q_ba = (cos(φ/2), −sin(φ/2) e_axis): the passive rotation, so that v_b = q_ba ⊗ v_a ⊗ q_ba*.
    """
    angle = np.asarray(angle, dtype=float)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = -np.sin(angle / 2)
    return q


def rotate(q_ba: np.ndarray, v_a: np.ndarray) -> np.ndarray:
    """v_b = q_ba ⊗ v_a ⊗ q_ba* = C_ba v_a, (..., 3).

    Written as v + 2 q0 (q × v) + 2 q × (q × v) with q the vector part (unit q_ba).
    """
    q_ba, v_a = np.asarray(q_ba, dtype=float), np.asarray(v_a, dtype=float)
    q0, qv = q_ba[..., :1], q_ba[..., 1:]
    t = 2.0 * cross(qv, v_a)
    return v_a + q0 * t + cross(qv, t)


def compose_rates(q_cb: np.ndarray, omega_bc_c: np.ndarray, domega_bc_c: np.ndarray,
                  q_ba: np.ndarray, omega_ab_b: np.ndarray, domega_ab_b: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attitude, rate and angular acceleration of c relative to a, from c/b and b/a.

        q_ca = q_cb ⊗ q_ba,
        ω_ac_c = ω_bc_c + C_cb ω_ab_b,
        dω_ac_c/dt = dω_bc_c/dt + C_cb dω_ab_b/dt − ω_bc_c × (C_cb ω_ab_b),

    the last from d(C_cb u)/dt = C_cb du/dt − ω_bc_c × C_cb u. Rates are derivatives of
    the components in their own frame.
    """
    omega_ab_c = rotate(q_cb, omega_ab_b)
    return (quat_multiply(q_cb, q_ba),
            omega_bc_c + omega_ab_c,
            domega_bc_c + rotate(q_cb, domega_ab_b) - cross(omega_bc_c, omega_ab_c))


def velocity_frame(r_i: np.ndarray, v_i: np.ndarray, a_i: np.ndarray, j_i: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attitude and rates of the velocity frame v: x along v_i, z along r_i × v_i, y = z × x.

    With h = r × v, ḣ = r × a, ḧ = v × a + r × j (j the jerk) and unit axes x, y, z in
    ECI, the rate ω_iv_v = (ω_x, ω_y, ω_z) follows from ẋ = ω × x and ż = ω × z:

        ω_x = −(ḣ·y)/|h|,   ω_y = −(a·z)/|v|,   ω_z = (a·y)/|v|,

    and, differentiating with ẋ = ω_z y − ω_y z, ẏ = ω_x z − ω_z x, ż = ω_y x − ω_x y,

        ω̇_x = −(ḧ·y + ḣ·ẏ)/|h| − ω_x (h·ḣ)/|h|²,
        ω̇_y = −(j·z + a·ż)/|v| − ω_y (v·a)/|v|²,
        ω̇_z = (j·y + a·ẏ)/|v| − ω_z (v·a)/|v|².

    q_vi is that of C_vi = [x y z]ᵀ by Shepperd's branch on the largest of C_00, C_11,
    C_22 and the trace, in the canonical sign (scipy ``from_matrix`` of an orthogonal
    matrix then ``as_quat(canonical=True)``, operation for operation: the results are the
    same to the bit, tested). Needs v ≠ 0 and r × v ≠ 0 (not for a purely radial motion).

    Returns
    -------
    q_vi : (..., 4), omega_iv_v : (..., 3), domega_iv_v : (..., 3)
    """
    vectors, lead = broadcast_flat(r_i, v_i, a_i, j_i)
    q, omega, domega = _velocity_frame(*vectors)
    return q.reshape(*lead, 4), omega.reshape(*lead, 3), domega.reshape(*lead, 3)


def broadcast_flat(*arrays: np.ndarray) -> tuple[list[np.ndarray], tuple[int, ...]]:
    """The ``arrays`` (..., k) broadcast against each other over their leading axes, each as
    a C-contiguous float (M, k) array for a kernel, and the common leading shape (no
    broadcasting, the cost of a few numpy calls, when they have one already)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    lead = arrays[0].shape[:-1]
    if any(a.shape[:-1] != lead for a in arrays):
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        arrays = [np.broadcast_to(a, lead + a.shape[-1:]) for a in arrays]
    return [np.ascontiguousarray(a).reshape(-1, a.shape[-1]) for a in arrays], lead


@kernel
def cross3(a0, a1, a2, b0, b1, b2):
    """a × b of 3-vectors given by components, for kernels (the products of :func:`cross`)."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
def normalised_product(a0, a1, a2, a3, b0, b1, b2, b3):
    """(a ⊗ b) / |a ⊗ b| of scalar-first quaternions given by components, for kernels: the
    Hamilton product of :func:`quat_multiply`, (a0 b0 − a·b, a0 b + b0 a + a × b), then
    normalised (the re-normalisation of an attitude update)."""
    x1, x2, x3 = cross3(a1, a2, a3, b1, b2, b3)
    c0 = a0 * b0 - ((a1 * b1 + a2 * b2) + a3 * b3)
    c1 = a0 * b1 + b0 * a1 + x1
    c2 = a0 * b2 + b0 * a2 + x2
    c3 = a0 * b3 + b0 * a3 + x3
    norm = math.sqrt(((c0 * c0 + c1 * c1) + c2 * c2) + c3 * c3)
    return c0 / norm, c1 / norm, c2 / norm, c3 / norm


@kernel
def turn_between(p0, p1, p2, p3, q0, q1, q2, q3):
    """The rotation vector φ (3 components, body axes) of the turn from the attitude p = q_bi(t_(k−1))
    to q = q_bi(t_k), both "to b from i": q = q(−φ) ⊗ p (the strapdown's attitude update,
    :func:`nav_fmu.strapdown_reference.attitude_update`), so φ = −rotvec(q ⊗ p*), |φ| ≤ π, for
    kernels. q ⊗ p* = (q0 p0 + q·p, p0 q − q0 p − q × p)."""
    x1, x2, x3 = cross3(q1, q2, q3, p1, p2, p3)
    m0 = q0 * p0 + ((q1 * p1 + q2 * p2) + q3 * p3)
    m1, m2, m3 = p0 * q1 - q0 * p1 - x1, p0 * q2 - q0 * p2 - x2, p0 * q3 - q0 * p3 - x3
    if m0 < 0.0:   # q and −q are one attitude: the shorter turn
        m0, m1, m2, m3 = -m0, -m1, -m2, -m3
    sine = math.sqrt((m1 * m1 + m2 * m2) + m3 * m3)
    scale = -2.0 * math.atan2(sine, m0) / sine if sine > 0.0 else -2.0
    return scale * m1, scale * m2, scale * m3


@kernel
def rotate3(q0, q1, q2, q3, v0, v1, v2):
    """:func:`rotate` of one vector by one unit quaternion, given by components, for kernels:
    v + q0 t + q × t with t = 2 q × v (q the vector part), the operations of :func:`rotate`
    in its order."""
    t0, t1, t2 = cross3(q1, q2, q3, v0, v1, v2)
    t0, t1, t2 = 2.0 * t0, 2.0 * t1, 2.0 * t2
    x0, x1, x2 = cross3(q1, q2, q3, t0, t1, t2)
    return (v0 + q0 * t0) + x0, (v1 + q0 * t1) + x1, (v2 + q0 * t2) + x2


@kernel
def dot3(p0, p1, p2, q0, q1, q2):
    """a · b of 3-vectors given by components, for kernels (numpy's order for 3 terms)."""
    return p0 * q0 + p1 * q1 + p2 * q2


@kernel(allocates=True)
def _velocity_frame(r, v, a, j):
    """:func:`velocity_frame` for (M, 3) arrays, point by point in numpy's operation order."""
    m = r.shape[0]
    q = np.empty((m, 4))
    omega = np.empty((m, 3))
    domega = np.empty((m, 3))
    c = np.empty((3, 3))
    quat = np.empty(4)
    for n in range(m):
        r0, r1, r2 = r[n, 0], r[n, 1], r[n, 2]
        v0, v1, v2 = v[n, 0], v[n, 1], v[n, 2]
        a0, a1, a2 = a[n, 0], a[n, 1], a[n, 2]
        j0, j1, j2 = j[n, 0], j[n, 1], j[n, 2]
        h0, h1, h2 = cross3(r0, r1, r2, v0, v1, v2)
        dh0, dh1, dh2 = cross3(r0, r1, r2, a0, a1, a2)
        va0, va1, va2 = cross3(v0, v1, v2, a0, a1, a2)
        rj0, rj1, rj2 = cross3(r0, r1, r2, j0, j1, j2)
        ddh0, ddh1, ddh2 = va0 + rj0, va1 + rj1, va2 + rj2
        speed = np.sqrt(dot3(v0, v1, v2, v0, v1, v2))
        h_norm = np.sqrt(dot3(h0, h1, h2, h0, h1, h2))
        x0, x1, x2 = v0 / speed, v1 / speed, v2 / speed
        z0, z1, z2 = h0 / h_norm, h1 / h_norm, h2 / h_norm
        y0, y1, y2 = cross3(z0, z1, z2, x0, x1, x2)
        w_x = -dot3(dh0, dh1, dh2, y0, y1, y2) / h_norm
        w_y = -dot3(a0, a1, a2, z0, z1, z2) / speed
        w_z = dot3(a0, a1, a2, y0, y1, y2) / speed
        dy0, dy1, dy2 = w_x * z0 - w_z * x0, w_x * z1 - w_z * x1, w_x * z2 - w_z * x2
        dz0, dz1, dz2 = w_y * x0 - w_x * y0, w_y * x1 - w_x * y1, w_y * x2 - w_x * y2
        va = dot3(v0, v1, v2, a0, a1, a2)
        omega[n, 0], omega[n, 1], omega[n, 2] = w_x, w_y, w_z
        domega[n, 0] = (-(dot3(ddh0, ddh1, ddh2, y0, y1, y2) + dot3(dh0, dh1, dh2, dy0, dy1, dy2)) / h_norm
                        - w_x * dot3(h0, h1, h2, dh0, dh1, dh2) / (h_norm * h_norm))
        domega[n, 1] = (-(dot3(j0, j1, j2, z0, z1, z2) + dot3(a0, a1, a2, dz0, dz1, dz2)) / speed
                        - w_y * va / (speed * speed))
        domega[n, 2] = ((dot3(j0, j1, j2, y0, y1, y2) + dot3(a0, a1, a2, dy0, dy1, dy2)) / speed
                        - w_z * va / (speed * speed))
        c[0, 0], c[0, 1], c[0, 2] = x0, x1, x2
        c[1, 0], c[1, 1], c[1, 2] = y0, y1, y2
        c[2, 0], c[2, 1], c[2, 2] = z0, z1, z2
        trace = c[0, 0] + c[1, 1] + c[2, 2]
        choice = 3
        best = trace
        for i in (2, 1, 0):  # the first of equal maxima wins, as argmax
            if c[i, i] >= best:
                choice, best = i, c[i, i]
        # quat = (x, y, z, w) as scipy builds it
        if choice == 3:
            quat[0] = c[2, 1] - c[1, 2]
            quat[1] = c[0, 2] - c[2, 0]
            quat[2] = c[1, 0] - c[0, 1]
            quat[3] = 1.0 + trace
        else:
            i = choice
            k1 = (i + 1) % 3
            k2 = (k1 + 1) % 3
            quat[i] = 1.0 - trace + 2.0 * c[i, i]
            quat[k1] = c[k1, i] + c[i, k1]
            quat[k2] = c[k2, i] + c[i, k2]
            quat[3] = c[k2, k1] - c[k1, k2]
        norm = np.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3])
        sign = 1.0  # scipy's canonical form: w ≥ 0, and for w = 0 the first non-zero part > 0
        if quat[3] < 0.0:
            sign = -1.0
        elif quat[3] == 0.0:
            for i in range(3):
                if quat[i] != 0.0:
                    sign = -1.0 if quat[i] < 0.0 else 1.0
                    break
        q[n, 0] = sign * (quat[3] / norm)
        q[n, 1] = sign * (quat[0] / norm)
        q[n, 2] = sign * (quat[1] / norm)
        q[n, 3] = sign * (quat[2] / norm)
    return q, omega, domega
