"""insfmu.physics.earth: zonal gravity against closed forms, frames against known points."""
import numpy as np
import pytest

from insfmu.physics.earth import (
    A_WGS84, E2_WGS84, F_WGS84, J_ZONAL, MU_EARTH, OMEGA_EARTH, dcm_ie, dcm_ne, ecef_to_eci, eci_to_ecef,
    geodetic_to_ecef, gravity_i)

RNG = np.random.default_rng(7)
CLOSED_FORM = 1e-12      # relative: the same formula evaluated another way
GRADIENT = 1e-8          # m/s²: central difference (h = 10 m) of the potential
SOMIGLIANA = 1e-4        # m/s²: our J2..J4 field vs the normal field (J3, J4 differ, J6 absent)
NORMAL_DIRECTION = 1e-5  # rad: effective gravity vs the ellipsoid normal


def test_zonal_coefficients_are_egm96():
    """J_n = −√(2n+1) C̄n0 with EGM96's normalised C̄20, C̄30, C̄40 (Lemoine et al. 1998)."""
    normalised = {2: -4.84165371736e-4, 3: 9.57254173792e-7, 4: 5.39873863789e-7}
    for n, c in normalised.items():
        digit = 1e-8 if n == 2 else 1e-11                 # J2 is given to 6 digits in DESIGN §3
        assert abs(J_ZONAL[n] + np.sqrt(2 * n + 1) * c) < digit, n


def test_point_mass_is_order_zero():
    r = RNG.normal(size=(10, 3)) * 7e6
    expected = -MU_EARTH * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3
    assert np.abs(gravity_i(r, 0) - expected).max() < CLOSED_FORM * np.abs(expected).max()


def test_far_field_tends_to_point_mass():
    r = np.array([[3e8, 1e8, 2e8]])
    relative = np.linalg.norm(gravity_i(r, 4) - gravity_i(r, 0)) / np.linalg.norm(gravity_i(r, 0))
    assert relative < 2 * J_ZONAL[2] * (A_WGS84 / np.linalg.norm(r)) ** 2


@pytest.mark.parametrize("radius", [A_WGS84, 7.2e6])
def test_j2_at_equator_and_pole(radius):
    """Equator: −μ/r² (1 + 3/2 J2 (a/r)²) radial; pole: −μ/r² (1 − 3 J2 (a/r)²) along z."""
    ratio = (A_WGS84 / radius) ** 2
    equator = gravity_i(np.array([radius, 0.0, 0.0]), 2)
    pole = gravity_i(np.array([0.0, 0.0, radius]), 2)
    expected_equator = -MU_EARTH / radius**2 * (1 + 1.5 * J_ZONAL[2] * ratio)
    expected_pole = -MU_EARTH / radius**2 * (1 - 3 * J_ZONAL[2] * ratio)
    assert abs(equator[0] / expected_equator - 1) < CLOSED_FORM and abs(equator[1:]).max() == 0
    assert abs(pole[2] / expected_pole - 1) < CLOSED_FORM and abs(pole[:2]).max() < 1e-20


def test_j2_against_cartesian_textbook_form():
    """g = −μ r/r³ [1 − 3/2 J2 (a/r)² (5 z²/r² − 1)] in x, y; (5 z²/r² − 3) in z."""
    r = RNG.normal(size=(20, 3)) * 7e6
    x, y, z = r.T
    rn = np.linalg.norm(r, axis=-1)
    k = 1.5 * J_ZONAL[2] * (A_WGS84 / rn) ** 2
    u2 = (z / rn) ** 2
    expected = -MU_EARTH / rn[:, None] ** 3 * np.stack(
        [x * (1 - k * (5 * u2 - 1)), y * (1 - k * (5 * u2 - 1)), z * (1 - k * (5 * u2 - 3))], -1)
    assert np.abs(gravity_i(r, 2) - expected).max() < CLOSED_FORM * np.abs(expected).max()


def potential(r, order):
    """U = μ/r [1 − Σ J_n (a/r)^n P_n(z/r)] with P2..P4 written out."""
    rn = np.linalg.norm(r, axis=-1)
    u = r[..., 2] / rn
    legendre = {2: (3 * u**2 - 1) / 2, 3: (5 * u**3 - 3 * u) / 2, 4: (35 * u**4 - 30 * u**2 + 3) / 8}
    return MU_EARTH / rn * (1 - sum(J_ZONAL[n] * (A_WGS84 / rn) ** n * legendre[n]
                                    for n in range(2, order + 1)))


@pytest.mark.parametrize("order", [0, 2, 3, 4])
def test_gravity_is_gradient_of_potential(order):
    r = geodetic_to_ecef(RNG.uniform(-1.5, 1.5, 6), RNG.uniform(-3, 3, 6), RNG.uniform(0, 1e6, 6))
    h = 10.0
    gradient = np.stack([(potential(r + h * e, order) - potential(r - h * e, order)) / (2 * h)
                         for e in np.eye(3)], -1)
    assert np.abs(gravity_i(r, order) - gradient).max() < GRADIENT


def test_each_order_adds_its_term():
    """Order n differs from order n−1 by the J_n term, of the size μ/r² |J_n| (a/r)^n."""
    r = geodetic_to_ecef(0.6, 0.2, 0.0)
    g = {n: gravity_i(r, n) for n in (0, 2, 3, 4)}
    scale = MU_EARTH / A_WGS84**2
    assert 0.5 < np.linalg.norm(g[2] - g[0]) / (scale * J_ZONAL[2]) < 5
    assert 0.1 < np.linalg.norm(g[3] - g[2]) / (scale * abs(J_ZONAL[3])) < 5
    assert 0.1 < np.linalg.norm(g[4] - g[3]) / (scale * abs(J_ZONAL[4])) < 5


def test_invalid_order_is_refused():
    with pytest.raises(ValueError, match="gravity order 5"):
        gravity_i(np.array([7e6, 0, 0]), 5)


@pytest.mark.parametrize("latitude_deg", [0.0, 23.0, 45.0, 67.0, 90.0])
def test_effective_gravity_matches_somigliana_on_the_ellipsoid(latitude_deg):
    """|g + centrifugal| on the ellipsoid vs WGS84 normal gravity (TR8350.2 eq. 4-1)."""
    lat = np.deg2rad(latitude_deg)
    r_e = geodetic_to_ecef(lat, 0.3, 0.0)
    omega = np.array([0.0, 0.0, OMEGA_EARTH])
    effective = gravity_i(r_e, 4) - np.cross(omega, np.cross(omega, r_e))
    gamma_e, k = 9.7803253359, 0.00193185265241
    normal = gamma_e * (1 + k * np.sin(lat) ** 2) / np.sqrt(1 - E2_WGS84 * np.sin(lat) ** 2)
    assert abs(np.linalg.norm(effective) - normal) < SOMIGLIANA
    down = dcm_ne(lat, 0.3)[2]
    angle = np.arccos(np.clip(effective @ down / np.linalg.norm(effective), -1, 1))
    assert angle < NORMAL_DIRECTION


def test_geodetic_known_points():
    assert np.allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [A_WGS84, 0, 0], atol=1e-9)
    assert np.allclose(geodetic_to_ecef(np.pi / 2, 0.0, 100.0), [0, 0, A_WGS84 * (1 - F_WGS84) + 100],
                       atol=1e-6)
    assert np.allclose(geodetic_to_ecef(0.0, np.pi / 2, 10.0), [0, A_WGS84 + 10, 0], atol=1e-6)


def test_local_frame_at_origin():
    c_ne = dcm_ne(0.0, 0.0)
    assert np.allclose(c_ne, [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)


def test_eci_ecef_round_trip_and_surface_speed():
    r_e = geodetic_to_ecef(np.zeros(3), np.array([0.0, 1.0, 2.0]), np.zeros(3))
    angle = np.array([0.1, 1.0, 3.0])
    r_i, v_i = ecef_to_eci(r_e, angle)
    assert np.allclose(np.linalg.norm(v_i, axis=-1), OMEGA_EARTH * A_WGS84, rtol=1e-12)
    back, v_e = eci_to_ecef(r_i, angle, v_i)
    assert np.abs(back - r_e).max() < 1e-8 and np.abs(v_e).max() < 1e-9
    assert np.allclose(dcm_ie(np.pi / 2) @ [1.0, 0, 0], [0, 1, 0], atol=1e-15)
