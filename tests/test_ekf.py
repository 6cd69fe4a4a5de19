"""The error-state filter (issue 18): its kernels against the numpy reference, its noise from
the ISA's parameters, the stationary-site covariance against the closed-form tilt/bias
coupling, and the StrapdownEkf FMU: the batch engine bit for bit, the scenario
``aldebaran-ekf``, bad input."""
import dataclasses
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from imu_fmu.imu_sensor_reference import quantise
from imu_fmu.presets import read_preset
from insfmu.cli import main
from insfmu.cosim import ssp
from insfmu.cosim.batch import LaneRecorder, run_lanes, run_seeds
from insfmu.cosim.master import run
from insfmu.physics.attitude import (quat_conjugate, quat_from_rotvec, quat_multiply, quat_normalise,
                                     quat_to_dcm, quat_to_rotvec, rotate)
from nav_fmu import ekf, ekf_reference as reference
from nav_fmu.handover import release_state
from nav_fmu.hybridisation import ENTRY_COLUMNS, History
from nav_fmu.strapdown_ekf import StrapdownEkfBlock
from trajectory_fmu.trajectory import TrajectoryBlock

EKF_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran-ekf"
ROUNDING = 1e-9          # relative: the kernels' sums in another order than numpy's
H = 0.005                # s: the INS interval
G_SITE = 9.80            # m/s²: gravity at the test site, near enough for the closed forms (|g| = 9.80–9.81)


def spd(rng, n_runs):
    """Random symmetric positive definite covariances with the scales of the filter's states."""
    scales = np.repeat([1e-3, 0.1, 3.0, 1e-3, 1e-7, 1e-4, 1e-5, 2.0, 0.02, 3e-5, 0.01], 3)
    a = rng.normal(size=(n_runs, ekf.N_STATES, ekf.N_STATES))
    return (a @ np.swapaxes(a, 1, 2) / ekf.N_STATES + np.eye(ekf.N_STATES)) * np.outer(scales, scales)


def random_history(rng, n_runs, entries):
    """A history of ``entries`` INS epochs: a position near the Earth, specific-force increments of up to
    50 m/s² and attitudes turning by up to 3 rad/s."""
    history = History(entries, n_runs)
    q = quat_normalise(rng.normal(size=(n_runs, 4)))
    for k in range(entries):
        history.push(k * H, rng.normal(size=(n_runs, 3)) * 3e6 + [6.7e6, 0, 0], rng.normal(size=(n_runs, 3)) * 7e3,
                     np.zeros((n_runs, 3)), rng.normal(size=(n_runs, 3)) * 50 * H, q)
        q = quat_normalise(quat_multiply(quat_from_rotvec(-rng.normal(size=(n_runs, 3)) * 3 * H), q))
    return history


def reference_propagation(P, history, psd, markov, lsb=(0.0, 0.0)):
    """P over every interval of ``history`` by the reference functions, run by run (``lsb``: the
    quantisation's (q_g, q_a))."""
    slots = history.slots()
    for before, after in zip(slots[:-1], slots[1:]):
        dt = history.t[after] - history.t[before]
        c_ib = np.swapaxes(quat_to_dcm(history.q[before]), 1, 2)
        f_i = history.dv[after] / dt
        f_b = np.einsum("nji,nj->ni", c_ib, f_i)
        omega_b = -quat_to_rotvec(quat_multiply(history.q[after], quat_conjugate(history.q[before]))) / dt
        F = reference.system_matrix(f_i, c_ib, reference.gravity_gradient(history.r[before]), f_b, omega_b)
        decay_g = reference.residue_decay(omega_b * dt, lsb[0])
        decay_a = reference.residue_decay(f_b * dt, lsb[1])
        phi = reference.residue_transition(reference.transition_matrix(F, dt, markov[0], markov[2]), c_ib, decay_g,
                                           decay_a, dt, omega_b, f_b)
        P = reference.propagate(P, phi, reference.process_noise(psd, markov, dt)
                                + reference.quantisation_noise(c_ib, decay_g, decay_a, *lsb))
    return P


def test_propagation_kernel_is_the_reference():
    rng = np.random.default_rng(1)
    history = random_history(rng, 3, 40)
    P = spd(rng, 3)
    psd = np.array([1e-12, 1e-8, 1e-12, 1e-16])
    markov = np.array([0.5, 2.0, 0.05, 0.02])        # τ short enough for the GNSS states to matter over 0.2 s
    lsb = (0.02, 0.3)        # LSBs of the order of the increments (3 rad/s, 50 m/s² over 5 ms): 0 < φ < 1
    expected = reference_propagation(P.copy(), history, psd, markov, lsb)
    ekf.propagate_kernel(P, history.table, np.ascontiguousarray(history.slots()), psd, markov, np.array(lsb))
    assert np.array_equal(P, np.swapaxes(P, 1, 2))      # symmetric by construction
    scale = np.sqrt(np.einsum("nii,njj->nij", expected, expected))
    assert np.max(np.abs(P - expected) / scale) < ROUNDING


def spinning_history(spin, force, entries):
    """One run spinning at ``spin`` [rad/s] about its x axis, the ECI x axis (q_bi = 1 at the start),
    with the specific force ``force`` [m/s²] along it."""
    history = History(entries, 1)
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    for k in range(entries):
        history.push(k * H, np.array([[6.7e6, 0.0, 0.0]]), np.array([[0.0, 7.7e3, 0.0]]), np.zeros((1, 3)),
                     np.array([[force * H, 0.0, 0.0]]), q)
        q = quat_normalise(quat_multiply(quat_from_rotvec(np.array([[-spin * H, 0.0, 0.0]])), q))
    return history


def test_the_residue_of_a_fast_spin_is_bounded_not_a_random_walk():
    """A spin at π rad/s about x (164 LSB a sample: φ_x = e⁻¹⁶⁴) and a specific force along x of
    10 LSB a sample (φ = e⁻¹⁰), P = 0, no other noise: the residue decorrelates every sample, but the
    navigation's error is the telescoped sum Ĉ (x_0 − x_K) = −x_K along the spin axis (the rotation
    keeps it): after K intervals Var ψ_x = q_g²/12, Var δv_x = q_a²/12 (up to the gravity
    gradient's coupling through δr, 1e-6 of it), Cov(ψ_x, x_g,x) = −q_g²/12, Var x_g,x = q_g²/12,
    nothing about y and z (their increments zero: φ = 1, the residue stays r_0 = 0); the kernel
    and the reference alike. With the LSBs zero, nothing."""
    lsb = np.array([ekf.GYRO_LSB, ekf.SPEED_LSB])
    history = spinning_history(math.pi, 10 * ekf.SPEED_LSB / H, 101)
    slots = np.ascontiguousarray(history.slots())
    markov = np.array([600.0, 2.0, 60.0, 0.02])
    P = np.zeros((1, ekf.N_STATES, ekf.N_STATES))
    ekf.propagate_kernel(P, history.table, slots, np.zeros(4), markov, lsb)
    expected = reference_propagation(np.zeros((1, ekf.N_STATES, ekf.N_STATES)), history, np.zeros(4), markov, lsb)
    s = ekf.STATES
    for nav, residue, q_lsb, tolerance in ((s.psi, s.gyro_residue, lsb[0], 1e-9), (s.v, s.speed_residue, lsb[1],
                                                                                   1e-5)):
        closed = q_lsb ** 2 / 12.0 * np.array([[1.0, -1.0], [-1.0, 1.0]])
        for covariance in (P[0], expected[0]):
            block = covariance[np.ix_([nav, residue], [nav, residue])]
            assert np.allclose(block, closed, rtol=tolerance, atol=0.0), (block, closed)
            for k in (nav, residue):     # y and z: nothing
                assert np.abs(covariance[k + 1:k + 3, :]).max() < 1e-12 * closed[0, 0]
    unquantised = np.zeros((1, ekf.N_STATES, ekf.N_STATES))
    ekf.propagate_kernel(unquantised, history.table, slots, np.zeros(4), markov, np.zeros(2))
    assert not unquantised[0, :6, :6].any() and not unquantised[0, ekf.ESTIMATED:, :].any()


def test_the_residue_model_grows_as_the_quantiser_does_under_a_slow_steady_input():
    """The quantiser itself (imu_fmu's reference ``quantise``), 10⁶ runs with r_0 uniform in ±q/2 and a
    steady input of u = 0.5 % of an LSB a sample: Var(r_m − r_0), the navigation's increment error summed
    over m samples, is q² (m u − (m u)²) (a count of q with chance m u); the filter's Markov residue
    gives 2 (1 − φ^m) q²/12 with φ = exp(−6 u) (reference.residue_decay): within 6 % for m u ≤ 0.02 (its
    second-order term, 4 % there, and the sampling's 1 %), where the old φ = exp(−u) gave a sixth of it."""
    q, u, runs = ekf.GYRO_LSB, 0.005, 1_000_000
    rng = np.random.default_rng(2)
    r0 = q * rng.uniform(-0.5, 0.5, runs)
    residual, lsb = r0.copy(), np.full(runs, q)
    decay = float(reference.residue_decay(np.array([[u * q, 0.0, 0.0]]), q)[0, 0])
    for m in range(1, 5):
        _, residual = quantise(np.full(runs, u * q), residual, lsb)
        if m == 1:
            continue                       # a count in 0.5 % of the runs: too few for 1 %
        sawtooth = np.var(residual - r0) / q ** 2
        assert sawtooth == pytest.approx(m * u - (m * u) ** 2, rel=0.04)      # the quantiser: the closed form
        markov = 2.0 * (1.0 - decay ** m) / 12.0
        assert markov == pytest.approx(sawtooth, rel=0.06)
        assert 2.0 * (1.0 - math.exp(-u * m)) / 12.0 < 0.2 * sawtooth


def test_a_residue_that_crosses_no_count_is_kept_and_hides_the_bias():
    """Without rotation or specific force φ = 1: a residue variance put into P stays and leaves ψ
    alone (its change, none, is the increment's error), and a gyro bias of variance σ_b² goes
    into the residue, not into ψ (the quantiser outputs nothing: the sub-LSB increment b_g Δt
    stays in r): after K intervals Var x_g = q_g²/12 + σ_b² (K Δt)², Cov(x_g, b_g) = σ_b² K Δt,
    ψ untouched. With a slow rate of 0.01 LSB a sample about x (no bias) the x residue decays as
    exp(−6 · 0.01 K) (reference.SAWTOOTH_SLOPE) and ψ_x takes what it loses."""
    lsb = np.array([ekf.GYRO_LSB, ekf.SPEED_LSB])
    markov = np.array([600.0, 2.0, 60.0, 0.02])
    x, b = ekf.STATES.gyro_residue, ekf.STATES.gyro_bias
    v_g, s_b, intervals = lsb[0] ** 2 / 12.0, 1e-6, 100
    for spin, decay, bias in ((0.0, 1.0, s_b), (0.01 * ekf.GYRO_LSB / H, math.exp(-6.0 * 0.01 * intervals), 0.0)):
        history = spinning_history(spin, 0.0, intervals + 1)
        P = np.zeros((1, ekf.N_STATES, ekf.N_STATES))
        P[0, ekf.ESTIMATED:, ekf.ESTIMATED:] = np.eye(6) * np.repeat(np.square(lsb) / 12.0, 3)
        P[0, b:b + 3, b:b + 3] = np.eye(3) * bias ** 2
        ekf.propagate_kernel(P, history.table, np.ascontiguousarray(history.slots()), np.zeros(4), markov, lsb)
        # x_K = φ^K x_0 + Σ w (+ the bias it keeps): Var x_K = v_g + σ_b² (K Δt)²; ψ_x = x_0 − x_K
        assert P[0, x, x] == pytest.approx(v_g + (bias * intervals * H) ** 2, rel=1e-9)
        assert P[0, x, b] == pytest.approx(bias ** 2 * intervals * H, rel=1e-9, abs=1e-30)
        assert P[0, 0, x] == pytest.approx(v_g * (decay - 1.0), rel=1e-6, abs=1e-15 * v_g)
        assert P[0, 0, 0] == pytest.approx(2.0 * v_g * (1.0 - decay), rel=1e-6, abs=1e-15 * v_g)
        assert P[0, 0, b] == 0.0


def test_the_sigma_outputs_are_p_and_the_velocity_fix_its_white_noise():
    """The σ outputs and navigation_covariance are P itself (the residue's share is in ψ, δv),
    the residues' prior zero (r_0 = 0), and the velocity fix's variance σ_v² alone."""
    block = StrapdownEkfBlock({}, 2)
    f = block.hybridisation
    assert np.array_equal(f.navigation_covariance(), f.P)
    assert not f.P[:, ekf.ESTIMATED:, :].any()
    sigma = np.sqrt(np.diagonal(f.P, axis1=1, axis2=2))
    assert np.array_equal(block.outputs["sigma_attitude_i"], sigma[:, 0:3])
    assert np.array_equal(block.outputs["sigma_v_i"], sigma[:, 3:6])
    assert np.array_equal(block.outputs["sigma_r_i"], sigma[:, 6:9])
    assert np.array_equal(f.variances[3:], np.full(3, ekf.DEFAULTS["ekf_velocity_sigma"] ** 2))
    with pytest.raises(ValueError, match="ekf_gyro_lsb=-1.0"):
        StrapdownEkfBlock({"ekf_gyro_lsb": -1.0})
    StrapdownEkfBlock({"ekf_gyro_lsb": 0.0, "ekf_speed_lsb": 0.0})     # no quantiser
    with pytest.raises(ValueError, match="ekf_initial_speed_residue_sigma=0.01: a residue's prior needs a quantiser"):
        StrapdownEkfBlock({"ekf_speed_lsb": 0.0, "ekf_initial_speed_residue_sigma": 0.01})


def test_update_kernel_is_the_reference_joseph_form():
    rng = np.random.default_rng(2)
    P = spd(rng, 4)
    z = rng.normal(size=(4, 6)) * [3, 3, 3, 0.1, 0.1, 0.1]
    variances = np.array([4.0, 4.0, 4.0, 3e-3, 3e-3, 3e-3])
    valid = np.array([True, True, False, True])
    dx_ref, P_ref, nis_ref = reference.update(P, z, variances)
    dx, nis, failed = np.zeros((4, ekf.N_STATES)), np.zeros(4), np.zeros(1, dtype=np.int64)
    P_kernel = P.copy()
    assert ekf.update_kernel(P_kernel, z, variances, valid, dx, nis, failed) == ekf.SPD
    scale = np.sqrt(np.einsum("nii,njj->nij", P_ref, P_ref))
    assert np.max(np.abs(P_kernel - P_ref)[valid] / scale[valid]) < ROUNDING
    assert np.array_equal(P_kernel[~valid], P[~valid]) and not dx[~valid].any()     # a run without a fix
    assert np.max(np.abs(dx - dx_ref)[valid] / np.sqrt(np.diagonal(P, axis1=1, axis2=2))[valid]) < ROUNDING
    assert np.allclose(nis[valid], nis_ref[valid], rtol=ROUNDING)
    # Schmidt: the consider states take no correction, their block of P is left as it was
    assert not dx[:, ekf.ESTIMATED:].any()
    consider = slice(ekf.ESTIMATED, None)
    assert np.allclose(P_kernel[:, consider, consider], P[:, consider, consider], rtol=ROUNDING, atol=0.0)
    assert not np.allclose(P_kernel[valid, :ekf.ESTIMATED, consider], P[valid, :ekf.ESTIMATED, consider])


def test_a_covariance_that_is_not_positive_definite_is_refused():
    rng = np.random.default_rng(3)
    P = spd(rng, 2)
    P[1, 6, 6] = -1.0                                    # run 1: a negative position variance
    dx, nis, failed = np.zeros((2, ekf.N_STATES)), np.zeros(2), np.zeros(1, dtype=np.int64)
    status = ekf.update_kernel(P, np.zeros((2, 6)), np.full(6, 1e6), np.ones(2, bool), dx, nis, failed)
    assert status in (ekf.S_NOT_SPD, ekf.P_NOT_SPD) and failed[0] == 1
    assert not ekf.positive_definite(P, failed)
    # a state known exactly (a zero LSB's residue: zero row and column) is allowed, a zero variance with
    # covariances is not
    exact = spd(rng, 1)
    exact[0, ekf.ESTIMATED:, :] = exact[0, :, ekf.ESTIMATED:] = 0.0
    assert ekf.positive_definite(exact, failed)
    exact[0, ekf.ESTIMATED, 0] = exact[0, 0, ekf.ESTIMATED] = 1e-9
    assert not ekf.positive_definite(exact, failed)


def test_correction_kernel_is_the_reference_reset():
    rng = np.random.default_rng(4)
    history = random_history(rng, 2, 6)
    before = history.table.copy()
    dx = rng.normal(size=(2, ekf.N_STATES)) * 1e-3
    valid = np.array([True, False])
    slots = np.ascontiguousarray(history.slots()[2:])
    ekf.correct_kernel(history.table, slots, dx, valid)
    old = History(6, 2)
    old.table[...] = before
    assert np.array_equal(history.table[:, 1 + ENTRY_COLUMNS.size:], before[:, 1 + ENTRY_COLUMNS.size:])  # run 1
    first = slots[0]
    assert np.allclose(history.r[first, 0], old.r[first, 0] - dx[0, 6:9], rtol=1e-15)
    assert np.allclose(history.v[first, 0], old.v[first, 0] - dx[0, 3:6], rtol=1e-15)
    for slot in slots:
        assert np.allclose(history.q[slot, 0], reference.corrected_attitude(old.q[slot, :1], dx[:1, :3])[0],
                           rtol=0, atol=1e-15)
    for slot in slots[1:]:    # Δv_sf,i = C_ib Δv_b with the corrected attitude: (I − [ψ×]) Δv_sf,i
        c_ib = quat_to_dcm(history.q[slot - 1, :1])[0].T
        c_ib_old = quat_to_dcm(old.q[slot - 1, :1])[0].T
        assert np.allclose(history.dv[slot, 0], c_ib @ c_ib_old.T @ old.dv[slot, 0], rtol=0, atol=1e-13)
        assert np.allclose(history.dv[slot, 0], rotate(quat_from_rotvec(-dx[:1, :3]), old.dv[slot, :1])[0],
                           rtol=0, atol=1e-13)


def test_the_noise_defaults_are_the_quasar_3000s_converted():
    """SETTINGS' defaults are isa_noise of the preset the default scenario binds (imu_fmu/presets)."""
    converted = ekf.isa_noise(read_preset("quasar3000"))
    assert converted == pytest.approx({name: ekf.DEFAULTS[name] for name in converted}, rel=1e-12)
    # the dynamic model's ±2.616 °/h uniform at 200 Hz: variance m²/3 per sample, N² = m² Δt / 3
    m = 2.616 * math.pi / 180 / 3600
    draws = np.random.default_rng(5).uniform(-m, m, 2_000_000)
    angle_variance_per_second = np.var(draws.reshape(-1, 200).sum(axis=1) * H)
    assert angle_variance_per_second == pytest.approx(ekf.DEFAULTS["ekf_gyro_arw"] ** 2, rel=0.01)


# -- the stationary site (DESIGN §4 "stationary on the Earth's surface"), error-free GNSS fixes at 1 Hz
SITE = {"motion": "stationary", "site_latitude": 0.76}
ACCEL_BIAS = np.array([[3e-4, -2e-4, 5e-4]])     # m/s², body: x north, y east, z down
GYRO_BIAS = np.array([[2e-8, -1e-8, 1e-8]])      # rad/s
#: the fixes error-free: white sigmas of 0.1 m, 0.01 m/s in the filter, its GNSS Gauss-Markov states negligible
SIGMAS = {"ekf_initial_attitude_sigma": 0.01, "ekf_accel_bias_sigma": 1e-3, "ekf_accel_scale_factor_sigma": 1e-6,
          "ekf_position_sigma": 0.1, "ekf_velocity_sigma": 0.01, "ekf_gnss_position_markov_sigma": 1e-6,
          "ekf_gnss_velocity_markov_sigma": 1e-7, "ekf_gyro_lsb": 0.0, "ekf_speed_lsb": 0.0}   # not quantised
STATIONARY = 300.0      # s


@pytest.fixture(scope="module")
def stationary():
    """The filter over 300 s at a stationary site from biased increments: (epochs, its covariances
    every 10 s, the block, the truth's r_i at the end). The navigation's gravity is the truth's
    (J2..J4), so that a gravity difference does not pose as a vertical accelerometer bias."""
    truth = TrajectoryBlock(SITE, 1)
    out = truth.outputs_at_start()
    theta, nu = out["theta_b"].copy(), out["nu_b"].copy()
    nav = StrapdownEkfBlock({**release_state(SITE), **SIGMAS, "gravity_order": 4}, 1)
    epochs, covariances = [], []
    for k in range(int(round(STATIONARY / H))):
        out = truth.step(k * H, H)
        t = (k + 1) * H
        fix = {"fix_r_i": out["r_i"], "fix_v_i": out["v_i"], "fix_t": np.array([float(round(t))]),
               "fix_arrival_t": np.array([0.0]), "fix_count": np.array([int(t)]), "fix_valid": np.array([True])}
        nav.step(out["theta_b"] - theta + GYRO_BIAS * H, out["nu_b"] - nu + ACCEL_BIAS * H, t, fix)
        theta, nu = out["theta_b"].copy(), out["nu_b"].copy()
        if (k + 1) % 2000 == 0:
            epochs.append(t)
            covariances.append(nav.hybridisation.P[0].copy())
    return np.array(epochs), np.array(covariances), nav, out["r_i"][0]


def test_stationary_covariance_stays_symmetric_positive_definite(stationary):
    _, covariances, _, _ = stationary
    assert all(np.array_equal(P, P.T) for P in covariances)
    estimated = slice(0, ekf.ESTIMATED)
    assert min(np.linalg.eigvalsh(P[estimated, estimated]).min() for P in covariances) > 0
    assert not any(P[ekf.ESTIMATED:].any() for P in covariances)     # not quantised: the residues stay zero


def test_stationary_level_attitude_converges_to_the_closed_form_tilt_bias_coupling(stationary):
    """A level tilt ψ_h and the horizontal accelerometer bias b_h make one measured error, g ψ_h + b_h
    (the gravity tilted into the horizontal): with the fixes perfect the filter learns that sum,
    whose posterior is Var ψ_h = σ_ψ² σ_b² / (g² σ_ψ² + σ_b²) (σ_ψ, σ_b the initial sigmas: the
    conditional variance of ψ_h given g ψ_h + b_h; for σ_ψ ≫ σ_b/g the levelling limit σ_b/g of Titterton &
    Weston 2004 ch. 10), 1.02e-4 rad here: within 5 % of it from 150 s on, 1 % at 300 s (the fixes at
    0.1 m, 0.01 m/s); the horizontal biases keep their prior."""
    epochs, covariances, nav, r_i = stationary
    up = r_i / np.linalg.norm(r_i)
    east = np.cross([0.0, 0.0, 1.0], up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    s_psi, s_b = SIGMAS["ekf_initial_attitude_sigma"], SIGMAS["ekf_accel_bias_sigma"]
    closed_form = s_psi * s_b / math.sqrt(G_SITE ** 2 * s_psi ** 2 + s_b ** 2)
    after = epochs >= 150.0
    for axis in (north, east):
        sigma = np.sqrt(np.einsum("i,nij,j->n", axis, covariances[:, :3, :3], axis))
        assert np.all(np.abs(sigma[after] / closed_form - 1) < 0.05), (axis, sigma[after], closed_form)
        assert abs(sigma[-1] / closed_form - 1) < 0.01
    sigma_bias_h = np.sqrt(np.diagonal(covariances[-1])[9:11])
    assert np.all(sigma_bias_h > 0.99 * s_b * G_SITE * s_psi / math.sqrt(G_SITE ** 2 * s_psi ** 2 + s_b ** 2))


def test_stationary_vertical_accelerometer_bias_converges_and_heading_does_not(stationary):
    """The bias along the vertical is seen directly (σ below 2 µg = 2e-5 m/s² from 120 s on, from 1 mg;
    with a scale factor σ of 1 ppm: bias and scale factor along g are one error at a stationary site,
    whose closed form σ_b g σ_s / √(σ_b² + g² σ_s²) = 1e-5 m/s² is the floor) and its estimate holds the
    bias; the heading (the attitude about the vertical) changes no measurement but through
    the Earth's rotation of the vertical in inertial space, 4.4e-3 rad a minute at this latitude
    (gyrocompassing): over the first minute, while the level σ falls 60-fold, the heading σ stays
    above 80 % of its initial 0.01 rad, and at 300 s it is still ten times the level σ."""
    epochs, covariances, nav, r_i = stationary
    up = r_i / np.linalg.norm(r_i)
    sigma_bz = np.sqrt(covariances[:, 11, 11])
    assert np.all(sigma_bz[epochs >= 120.0] < 2e-5)
    floor = SIGMAS["ekf_accel_bias_sigma"] * G_SITE * SIGMAS["ekf_accel_scale_factor_sigma"] / math.hypot(
        SIGMAS["ekf_accel_bias_sigma"], G_SITE * SIGMAS["ekf_accel_scale_factor_sigma"])
    assert sigma_bz[-1] > floor
    assert abs(nav.hybridisation.accel_bias_b[0, 2] - ACCEL_BIAS[0, 2]) < 3 * sigma_bz[-1] + 1e-6
    heading = np.sqrt(np.einsum("i,nij,j->n", up, covariances[:, :3, :3], up))
    assert np.all(heading[epochs <= 60.0] > 0.8 * SIGMAS["ekf_initial_attitude_sigma"]), heading
    east = np.cross([0.0, 0.0, 1.0], up)
    east /= np.linalg.norm(east)
    assert heading[-1] > 10 * math.sqrt(east @ covariances[-1, :3, :3] @ east)


# -- the FMU and the scenario
@pytest.fixture(scope="module")
def ekf_window(product_fmus):
    sc = ssp.load(EKF_SCENARIO)
    return dataclasses.replace(sc, stop_time=Fraction(40), components=tuple(
        dataclasses.replace(c, source=Path(product_fmus) / c.source.name) for c in sc.components))


def test_the_batch_engine_runs_the_filter_as_the_fmu_does_bit_for_bit(ekf_window):
    sc = ekf_window
    result = run(dataclasses.replace(sc, seed=sc.seed + 1))
    recorder = LaneRecorder(sc, [1])
    timings = run_lanes(sc, run_seeds(sc.seed, 3), [recorder])
    lane = recorder.result(1, timings)
    assert lane.columns == result.columns and "Strapdown.sigma_attitude_i[1]" in result.columns
    differ = [c for j, c in enumerate(result.columns) if not np.array_equal(lane.values[:, j], result.values[:, j])]
    assert differ == []
    j = result.columns.index("Strapdown.sigma_r_i[1]")
    assert result.values[-1, j] < result.values[result.time.searchsorted(34.0), j]   # the fixes from 35 s on


def test_the_ekf_scenario_runs(tmp_path, product_fmus):
    assert main(["run", str(EKF_SCENARIO), "--stop-time", "40", "--fmus", str(product_fmus),
                 "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "result.csv").is_file()


def test_a_bad_filter_parameter_is_named():
    with pytest.raises(ValueError, match="ekf_position_sigma=-1.0"):
        StrapdownEkfBlock({"ekf_position_sigma": -1.0})
    with pytest.raises(ValueError, match="hybridisation set the uncoupled designs"):
        StrapdownEkfBlock({"hybridisation": "position"})
