"""The Trajectory FMU through the master: analytic coning, the Aldebaran end of stage 1,
and a bad parameter reported at initialisation."""
import math

import numpy as np
import pytest
from conftest import component, scenario
from scipy.spatial.transform import Rotation

from insfmu.cosim.master import SimulationError, run

BETA, OMEGA_C = 0.02, 2 * math.pi * 3.0  # cone half-angle [rad], cone frequency [rad/s]


def _columns(result, name, size):
    return np.column_stack([result.column(f"Trajectory.{name}[{k}]") for k in range(1, size + 1)])


def test_coning_through_the_fmu_matches_the_analytic_motion(product_fmus):
    """C_ib = R_x(Ωt) R_y(β) R_x(−Ωt); ω_ib_b = Ω(cos β − 1, −sin β sin Ωt, sin β cos Ωt)
    (Savage 2000, §7.1.1.1), whose integral θ_b is (Ω(cos β − 1)t, sin β (cos Ωt − 1), sin β sin Ωt)."""
    s = scenario([component(product_fmus, "Trajectory", "Trajectory", "0.01",
                            {"motion": "coning", "coning_half_angle": BETA,
                             "coning_angular_frequency": OMEGA_C})], stop="1")
    result = run(s)
    t = result.time
    omega = _columns(result, "omega_ib_b", 3)
    expected = OMEGA_C * np.column_stack([np.full_like(t, math.cos(BETA) - 1), -math.sin(BETA) * np.sin(OMEGA_C * t),
                                          math.sin(BETA) * np.cos(OMEGA_C * t)])
    assert np.abs(omega - expected).max() < 1e-12
    theta = _columns(result, "theta_b", 3)
    integral = np.column_stack([OMEGA_C * (math.cos(BETA) - 1) * t, math.sin(BETA) * (np.cos(OMEGA_C * t) - 1),
                                math.sin(BETA) * np.sin(OMEGA_C * t)])
    assert np.abs(theta - integral).max() < 1e-12
    C_ib = (Rotation.from_euler("x", (OMEGA_C * t)[:, None]) * Rotation.from_euler("y", BETA)
            * Rotation.from_euler("x", (-OMEGA_C * t)[:, None]))
    q_bi = C_ib.inv().as_quat(scalar_first=True)
    q = _columns(result, "q_bi", 4)
    assert np.abs(np.abs(np.sum(q * q_bi, axis=1)) - 1).max() < 1e-12  # same rotation, up to sign


def test_aldebaran_end_of_stage_one_through_the_fmu(product_fmus):
    """DESIGN §4: r(55 s) = 6404140 m (26 km), speed 1200 m/s."""
    s = scenario([component(product_fmus, "Trajectory", "Trajectory", "0.5")], stop="55")
    result = run(s)
    r = np.linalg.norm(_columns(result, "r_i", 3)[-1])
    v = np.linalg.norm(_columns(result, "v_i", 3)[-1])
    assert r == pytest.approx(6404140, abs=0.01)
    assert v == pytest.approx(1200, abs=0.01)
    assert np.allclose(result.column("Trajectory.r_i[2]")[0], 0.0)  # y = 0 at release
    assert np.array_equal(result.column("Trajectory.t"), result.time)  # the epoch of the outputs


def test_unknown_motion_is_reported_at_initialisation(product_fmus):
    s = scenario([component(product_fmus, "Trajectory", "Trajectory", "0.5", {"motion": "warp"})])
    with pytest.raises(SimulationError, match=r"(?s)'Trajectory': fmi2ExitInitializationMode.*warp"):
        run(s)


def test_tabulated_steps_accumulate_the_integrals_and_keep_the_quaternion_continuous():
    """The kernel that tabulates the steps integrated ahead against the step-by-step rule:
    θ ← θ + Δθ, ν ← ν + Δν, dv_i = v_i − v_i before, q negated where q·q_previous < 0."""
    from trajectory_fmu.motions import Kinematics
    from trajectory_fmu.trajectory import COLUMNS, OUTPUTS, ROW_WIDTH, tabulate_steps

    rng = np.random.default_rng(5)
    n, m = 3, 40
    q = np.cumsum(rng.normal(scale=0.05, size=(n, m, 4)), axis=1) + np.array([1.0, 0.0, 0.0, 0.0])
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[:, ::7] *= -1  # sign jumps for the kernel to undo
    kinematics = Kinematics(*(rng.normal(size=(n, m, 3)) if name != "q_bi" else q for name in Kinematics._fields))
    d_theta, d_nu, f_b = (rng.normal(size=(n, m, 3)) for _ in range(3))
    row = rng.normal(size=(n, ROW_WIDTH))
    table = np.empty((n, m, ROW_WIDTH))
    tabulate_steps(table, row, d_theta, d_nu, *kinematics, f_b)

    def column(name):
        return table[..., COLUMNS[name]:COLUMNS[name] + OUTPUTS[name]]

    theta, nu, v, q_previous = (row[:, COLUMNS[k]:COLUMNS[k] + OUTPUTS[k]].copy() for k in ("theta_b", "nu_b", "v_i", "q_bi"))
    for k in range(m):
        theta += d_theta[:, k]
        nu += d_nu[:, k]
        q_k = kinematics.q_bi[:, k].copy()
        q_k[np.sum(q_k * q_previous, axis=-1) < 0] *= -1
        assert np.array_equal(column("theta_b")[:, k], theta) and np.array_equal(column("nu_b")[:, k], nu)
        assert np.array_equal(column("dv_i")[:, k], kinematics.v_i[:, k] - v)
        assert np.array_equal(column("q_bi")[:, k], q_k)
        assert np.array_equal(column("f_b")[:, k], f_b[:, k])
        for name in ("r_i", "v_i", "a_i", "omega_ib_b", "domega_ib_b"):
            assert np.array_equal(column(name)[:, k], getattr(kinematics, name)[:, k]), name
        v, q_previous = kinematics.v_i[:, k], q_k
    assert np.all(np.sum(column("q_bi")[:, 1:] * column("q_bi")[:, :-1], axis=-1) > 0)
