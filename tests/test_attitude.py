"""insfmu.physics.attitude: the convention (v_b = q_bi ⊗ v_i ⊗ q_bi*), algebra, and frame rates."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from insfmu.physics.attitude import (
    compose_rates, cross, dcm_to_quat, quat_about_axis, quat_conjugate, quat_from_rotvec, quat_multiply, quat_normalise,
    quat_to_dcm, quat_to_rotvec, rotate, velocity_frame)

RNG = np.random.default_rng(20240603)
ROUNDING = 1e-14          # algebra in double precision
FINITE_DIFFERENCE = 1e-7  # central differences with h = 1e-4 s on rates of order 1


def random_quaternions(shape):
    return quat_normalise(RNG.normal(size=shape + (4,)))


def rate_from_quaternions(q_before, q_after, dt):
    """ω_ib_b from q_bi at t ± dt/2: q(t+)⊗q(t−)* = exp(−ω dt) (second-order accurate)."""
    return -quat_to_rotvec(quat_multiply(q_after, quat_conjugate(q_before))) / dt


def test_hamilton_product_unit_rules():
    one, i, j, k = np.eye(4)
    assert np.allclose(quat_multiply(i, j), k)
    assert np.allclose(quat_multiply(j, k), i)
    assert np.allclose(quat_multiply(k, i), j)
    assert np.allclose(quat_multiply(i, i), -one)
    assert np.allclose(quat_multiply(np.stack([i, j]), np.stack([j, i])), np.stack([k, -k]))


def test_name_convention_matches_scipy_matrix():
    q_bi = random_quaternions((5, 3))
    c_bi = Rotation.from_quat(q_bi.reshape(-1, 4), scalar_first=True).as_matrix().reshape(5, 3, 3, 3)
    assert np.abs(quat_to_dcm(q_bi) - c_bi).max() < ROUNDING


def test_rotate_is_sandwich_product_and_matrix():
    q_bi = random_quaternions((7,))
    v_i = RNG.normal(size=(7, 3))
    pure = np.concatenate([np.zeros((7, 1)), v_i], -1)
    sandwich = quat_multiply(quat_multiply(q_bi, pure), quat_conjugate(q_bi))[:, 1:]
    assert np.abs(rotate(q_bi, v_i) - sandwich).max() < 10 * ROUNDING
    assert np.abs(rotate(q_bi, v_i) - np.einsum("njk,nk->nj", quat_to_dcm(q_bi), v_i)).max() < 10 * ROUNDING


def test_frame_turned_about_z_sees_its_own_x_axis_as_x():
    angle = 0.7
    q_ba = quat_about_axis(2, angle)
    x_b_in_a = np.array([np.cos(angle), np.sin(angle), 0.0])
    assert np.allclose(rotate(q_ba, x_b_in_a), [1.0, 0.0, 0.0], atol=ROUNDING)


def test_composition_follows_names():
    q_cb, q_ba = random_quaternions((4,)), random_quaternions((4,))
    c_ca = np.einsum("nij,njk->nik", quat_to_dcm(q_cb), quat_to_dcm(q_ba))
    assert np.abs(quat_to_dcm(quat_multiply(q_cb, q_ba)) - c_ca).max() < 10 * ROUNDING


def test_conjugate_is_inverse():
    q = random_quaternions((6,))
    assert np.allclose(quat_multiply(q, quat_conjugate(q)), [1, 0, 0, 0], atol=ROUNDING)


def test_dcm_and_rotation_vector_round_trips_over_leading_axes():
    q = random_quaternions((3, 4))
    q = q * np.sign(q[..., :1])                     # dcm_to_quat returns q0 >= 0
    assert np.abs(dcm_to_quat(quat_to_dcm(q)) - q).max() < 10 * ROUNDING
    phi = RNG.uniform(-1, 1, size=(3, 4, 3))
    assert np.abs(quat_to_rotvec(quat_from_rotvec(phi)) - phi).max() < 10 * ROUNDING


def test_cross_matches_numpy():
    a, b = RNG.normal(size=(5, 2, 3)), RNG.normal(size=(5, 2, 3))
    assert np.abs(cross(a, b) - np.cross(a, b)).max() < ROUNDING


def test_constant_rate_kinematics_sign():
    """dC_bi/dt = −[ω×] C_bi: a body turning at +ω about z sees inertial x turn at −ω."""
    omega, t = 0.3, 2.0
    q_bi = quat_about_axis(2, omega * t)            # b = i turned by ω t about z
    x_i_in_b = rotate(q_bi, [1.0, 0.0, 0.0])
    assert np.allclose(x_i_in_b, [np.cos(omega * t), -np.sin(omega * t), 0.0], atol=ROUNDING)
    dt = 1e-4
    rate = rate_from_quaternions(quat_about_axis(2, omega * (t - dt / 2)),
                                 quat_about_axis(2, omega * (t + dt / 2)), dt)
    assert np.allclose(rate, [0, 0, omega], atol=FINITE_DIFFERENCE)


def test_compose_rates_against_finite_differences():
    """c/a from c/b (turn about x by sin t) and b/a (turn about y by t²/2)."""
    def chain(t):
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        q_cb, w_cb, dw_cb = (quat_about_axis(0, np.sin(t)), np.stack([np.cos(t), zero, zero], -1),
                             np.stack([-np.sin(t), zero, zero], -1))
        q_ba, w_ba, dw_ba = (quat_about_axis(1, t**2 / 2), np.stack([zero, t, zero], -1),
                             np.stack([zero, 1 + zero, zero], -1))
        return compose_rates(q_cb, w_cb, dw_cb, q_ba, w_ba, dw_ba)

    t, dt = np.array([0.3, 1.1, 2.5]), 1e-4
    q, omega, domega = chain(t)
    assert np.abs(rate_from_quaternions(chain(t - dt / 2)[0], chain(t + dt / 2)[0], dt) - omega).max() \
        < FINITE_DIFFERENCE
    assert np.abs((chain(t + dt / 2)[1] - chain(t - dt / 2)[1]) / dt - domega).max() < FINITE_DIFFERENCE


def helix(t):
    """A climbing, turning, out-of-plane trajectory with r, v, a, jerk analytic."""
    t = np.asarray(t, dtype=float)[..., None]
    w = np.array([0.3, 0.7, 0.0])
    p = np.array([7e6, 6e6, 1e5])
    phase = w * t + np.array([0, -np.pi / 2, 0])
    e_z = np.array([0.0, 0.0, 1.0])
    r = p * np.cos(phase) + 50 * t**2 * e_z
    v = -p * w * np.sin(phase) + 100 * t * e_z
    a = -p * w**2 * np.cos(phase) + 100 * e_z
    j = p * w**3 * np.sin(phase)
    return r, v, a, j


def test_velocity_frame_axes_and_rates():
    t, dt = np.array([0.5, 1.0, 1.7]), 1e-4
    r, v, a, j = helix(t)
    q_vi, omega, domega = velocity_frame(r, v, a, j)
    assert np.allclose(rotate(q_vi, v), np.linalg.norm(v, axis=-1, keepdims=True) * [1, 0, 0], rtol=1e-12)
    assert np.abs(rotate(q_vi, np.cross(r, v))[:, :2]).max() < 1e-12 * np.linalg.norm(np.cross(r, v))
    q_minus = velocity_frame(*helix(t - dt / 2))
    q_plus = velocity_frame(*helix(t + dt / 2))
    assert np.abs(rate_from_quaternions(q_minus[0], q_plus[0], dt) - omega).max() < FINITE_DIFFERENCE
    assert np.abs((q_plus[1] - q_minus[1]) / dt - domega).max() < FINITE_DIFFERENCE


def test_velocity_frame_quaternion_is_scipys_of_the_axes_to_the_bit():
    """The kernel's Shepperd branch and canonical sign against scipy's from_matrix on the
    axes x = v/|v|, z = h/|h|, y = z × x, over orbits of every orientation (every branch)."""
    r = RNG.normal(size=(20000, 3)) * 7e6
    v = RNG.normal(size=(20000, 3)) * 7e3
    q_vi, _, _ = velocity_frame(r, v, RNG.normal(size=(20000, 3)), RNG.normal(size=(20000, 3)))
    x = v / np.linalg.norm(v, axis=-1, keepdims=True)
    h = np.cross(r, v)
    z = h / np.linalg.norm(h, axis=-1, keepdims=True)
    c_vi = np.stack([x, np.cross(z, x), z], axis=-2)
    expected = Rotation.from_matrix(c_vi).as_quat(canonical=True, scalar_first=True)
    assert np.array_equal(q_vi, expected)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_quat_about_axis_is_passive(axis):
    angle = 0.4
    e = np.eye(3)
    expected = Rotation.from_rotvec(-angle * e[axis]).as_matrix()
    assert np.abs(quat_to_dcm(quat_about_axis(axis, angle)) - expected).max() < ROUNDING
