"""Euler angles of the navigation output: roll, pitch, yaw of the body w.r.t. the ECI axes.

Sequence z-y-x (DESIGN §6: Euler angles only as an output): the body frame is the ECI
frame turned by the yaw ψ about z, then the pitch θ about the new y, then the roll φ
about the new x, so that (passive rotations, :mod:`insfmu.physics.attitude` conventions)

    C_bi = R_x(φ) R_y(θ) R_z(ψ) =
        [ cθ cψ              cθ sψ              −sθ   ]
        [ sφ sθ cψ − cφ sψ   sφ sθ sψ + cφ cψ    sφ cθ ]
        [ cφ sθ cψ + sφ sψ   cφ sθ sψ − sφ cψ    cφ cθ ]

(Titterton & Weston, *Strapdown Inertial Navigation Technology*, 2nd ed., §3.6.3), hence

    θ = atan2(−C₀₂, √(C₀₀² + C₀₁²)),  φ = atan2(C₁₂, C₂₂),  ψ = atan2(C₀₁, C₀₀),

with θ ∈ [−π/2, π/2], φ and ψ ∈ (−π, π].

Pitch ±90° (cos θ below :data:`GIMBAL_LOCK_COS`): only φ − ψ (θ = +90°) or φ + ψ
(θ = −90°) is defined:

    θ = +90°: C₁₀ = sin(φ − ψ), C₁₁ = cos(φ − ψ);
    θ = −90°: C₁₀ = −sin(φ + ψ), C₁₁ = cos(φ + ψ).

The roll is then held at the value given as ``roll_hint`` (the previous output, so that
the angles stay continuous through the singularity) and the yaw follows from the
defined combination.

The arithmetic is the kernel :func:`euler_of_quaternion` (one attitude, called by the
Strapdown's step kernel), run over an array of attitudes by :func:`euler_zyx`.

Public: :func:`euler_zyx`, :func:`euler_of_quaternion`, :data:`GIMBAL_LOCK_COS`.
"""
from __future__ import annotations

import math

import numpy as np

from insfmu.numerics.jit import kernel

#: cos θ below which the pitch is taken as ±90° (θ within 2e-8 rad, 4 mas, of ±90°)
GIMBAL_LOCK_COS = 2e-8


@kernel
def euler_of_quaternion(q0: float, q1: float, q2: float, q3: float,
                        roll_hint: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of the unit quaternion q_bi = (q0, q1, q2, q3), the roll
    held at ``roll_hint`` at pitch ±90° (module docstring).

    C₀₀, C₀₁, C₀₂, C₁₀, C₁₁, C₁₂, C₂₂ of C_bi = :func:`insfmu.physics.attitude.quat_to_dcm` (q_bi)
    by the quaternion formula (Hamilton, v_b = q ⊗ v_i ⊗ q*); the yaw at pitch ±90° is
    wrapped to (−π, π] as the argument of e^{iψ}.
    """
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    c00 = q00 + q11 - q22 - q33
    c01 = 2.0 * (q1 * q2 - q0 * q3)
    c02 = 2.0 * (q1 * q3 + q0 * q2)
    c10 = 2.0 * (q1 * q2 + q0 * q3)
    c11 = q00 - q11 + q22 - q33
    c12 = 2.0 * (q2 * q3 - q0 * q1)
    c22 = q00 - q11 - q22 + q33
    horizontal = math.hypot(c00, c01)
    if horizontal < GIMBAL_LOCK_COS:
        if c02 < 0:                     # sin θ = −C₀₂ > 0: θ = +90°
            combination = roll_hint - math.atan2(c10, c11)
            pitch = math.pi / 2
        else:
            combination = math.atan2(-c10, c11) - roll_hint
            pitch = -math.pi / 2
        return roll_hint, pitch, math.atan2(math.sin(combination), math.cos(combination))
    return math.atan2(c12, c22), math.atan2(-c02, horizontal), math.atan2(c01, c00)


@kernel
def _euler_kernel(q_bi: np.ndarray, roll_hint: np.ndarray, angles: np.ndarray) -> None:
    for m in range(q_bi.shape[0]):
        angles[m, 0], angles[m, 1], angles[m, 2] = euler_of_quaternion(
            q_bi[m, 0], q_bi[m, 1], q_bi[m, 2], q_bi[m, 3], roll_hint[m])


def euler_zyx(q_bi: np.ndarray, roll_hint: np.ndarray | None = None) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of ``q_bi`` (..., 4) → (..., 3).

    Parameters
    ----------
    q_bi : array (..., 4)
        Unit attitude quaternions, ECI to body.
    roll_hint : array (...), optional
        Roll to keep where the pitch is ±90° (default 0).
    """
    q_bi = np.asarray(q_bi, dtype=float)
    lead = q_bi.shape[:-1]
    hint = np.zeros(lead) if roll_hint is None else np.broadcast_to(np.asarray(roll_hint, dtype=float), lead)
    angles = np.empty(lead + (3,))
    _euler_kernel(q_bi.reshape(-1, 4), np.ascontiguousarray(hint).reshape(-1), angles.reshape(-1, 3))
    return angles
