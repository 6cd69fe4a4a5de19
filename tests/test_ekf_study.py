"""The error-state filter's mission study (issue 18, insfmu/study/ekf_study.py): its truth error
state against the filter's definition of ψ, its NEES and χ² bounds against draws, and the filter
over the whole mission on the batch engine with its covariance symmetric and positive definite
at every covariance epoch."""
import numpy as np
from scipy.spatial.transform import Rotation

from insfmu.cosim import ssp
from insfmu.cosim.batch import run_seeds
from insfmu.physics.attitude import dcm_to_quat, quat_normalise, quat_to_dcm
from insfmu.study import ekf_study
from nav_fmu import ekf, ekf_reference as reference


def test_the_attitude_error_is_the_filters_psi():
    """Ĉ_ib = exp([ψ×]) C_ib made from a known ψ gives ψ back, to O(|ψ|³); the filter's reset
    q_bi ⊗ q(ψ) (nav_fmu/ekf_reference.py) takes that navigation attitude back to the truth."""
    rng = np.random.default_rng(11)
    q_bi = quat_normalise(rng.normal(size=(20, 4)))
    psi = rng.normal(size=(20, 3)) * 1e-3
    c_bi_nav = quat_to_dcm(q_bi) @ np.swapaxes(Rotation.from_rotvec(psi).as_matrix(), 1, 2)   # Ĉ_bi = C_bi exp(−[ψ×])
    q_nav = dcm_to_quat(c_bi_nav)
    angle = np.linalg.norm(psi, axis=1, keepdims=True)
    assert np.all(np.abs(ekf_study.attitude_error_i(q_nav, q_bi) - psi) <= angle ** 3 / 6 + 1e-15)   # ψ (1 − sinθ/θ)
    reset = reference.corrected_attitude(q_nav, psi)
    assert np.max(np.abs(quat_to_dcm(reset) - quat_to_dcm(q_bi))) < 1e-12


def test_the_nees_of_draws_from_the_covariance_keeps_its_chi_square_bounds():
    """Errors drawn from N(0, P): the NEES is χ²(9), mean 9, and the 50-run average lies within
    chi2_bounds(9, 50) in 95 % of 4000 batches (binomial σ 0.34 %: within 1.5 %)."""
    rng = np.random.default_rng(12)
    a = rng.normal(size=(9, 9)) * np.repeat([1e-3, 0.1, 3.0], 3)
    P = a @ a.T + np.diag(np.repeat([1e-7, 1e-3, 1.0], 3))
    runs, batches = 50, 4000
    e = rng.multivariate_normal(np.zeros(9), P, size=runs * batches)
    values = ekf_study.nees(e, np.broadcast_to(P, (len(e), 9, 9)))
    assert abs(values.mean() - 9.0) < 4 * np.sqrt(2 * 9 / len(values))
    low, high = ekf_study.chi2_bounds(9, runs)
    average = values.reshape(batches, runs).mean(axis=1)
    assert abs(np.mean((average >= low) & (average <= high)) - 0.95) < 0.015


def test_the_body_axis_nees_turns_the_error_and_its_covariance_into_the_body_axes():
    """An error drawn in the body axes of a random navigation attitude (scipy's rotations), ψ_b ~
    N(0, diag σ_b²), and turned into ECI with its covariance, ψ = C_ib ψ_b, P = C_ib diag(σ_b²) C_bi:
    body_axis_nees gives back ψ_b,j²/σ_b,j² per axis to 1e-12, and over 20000 draws its mean is 1
    and its median χ²(1)'s, 0.455, on each axis."""
    from scipy.stats import chi2
    rng = np.random.default_rng(13)
    n = 20000
    c_ib = Rotation.random(n, random_state=14).as_matrix()
    sigma_b = np.array([1e-6, 3e-5, 2e-4]) * rng.uniform(0.5, 2.0, size=(n, 3))
    psi_b = rng.normal(size=(n, 3)) * sigma_b
    psi_i = np.einsum("nij,nj->ni", c_ib, psi_b)
    P_i = c_ib @ (sigma_b[:, :, None] ** 2 * np.eye(3)) @ np.swapaxes(c_ib, 1, 2)
    q_nav = dcm_to_quat(np.swapaxes(c_ib, 1, 2))
    values = ekf_study.body_axis_nees(psi_i, P_i, q_nav)
    assert np.allclose(values, (psi_b / sigma_b) ** 2, rtol=1e-9, atol=1e-12)
    assert np.all(np.abs(values.mean(axis=0) - 1.0) < 4 * np.sqrt(2 / n))
    assert np.all(np.abs(np.median(values, axis=0) - chi2.median(1)) < 0.02)


def test_over_the_mission_the_covariance_stays_symmetric_positive_definite():
    """scenarios/aldebaran-ekf over 0–3390 s, one run on the batch engine: at every covariance
    epoch (each fix, and the GNSS gap's carry-forwards) P is symmetric bit for bit and its
    correlation matrix has a positive smallest eigenvalue (the filter also refuses a P whose
    Cholesky factorisation fails, at every update); every NEES and NIS is finite."""
    seeds = run_seeds(ssp.load(ekf_study.SCENARIOS["ekf"]).seed, 1)
    figures = ekf_study.run_design("ekf", seeds)
    assert figures["symmetric"]
    assert figures["min_correlation_eigenvalue"] > 0
    t = figures["epoch_t"]
    assert t[0] < 35.0 and t[-1] > 3389.0      # the GNSS gap's carry-forwards, the fixes to the end
    assert np.all(np.isfinite(figures["nees"])) and np.all(np.isfinite(figures["nis"]))
    assert len(figures["fix_t"]) > 3300        # a fix a second from 35 s on, less the outages


class _GnssErrors:
    """At each covariance epoch: the filter's GNSS position-error estimate against the error the Gnss
    drew (its Gauss-Markov part, gnss_fmu/gnss.py), both normalised by the filter's σ of that state."""

    def __init__(self):
        self.time, self.estimated, self.prior = [], [], []

    def record(self, row, time, lanes):
        f = lanes.blocks["Strapdown"].instance.block.hybridisation
        b = lanes.blocks["Gnss"].instance.block.markov["position"]
        if b is not None and row > 0 and abs(f.t_covariance - time) < 1e-9:
            sigma = np.sqrt(np.diagonal(f.P, axis1=1, axis2=2))[:, ekf.STATES.gnss_r:ekf.STATES.gnss_r + 3]
            self.time.append(time)
            self.estimated.append(np.sqrt(np.mean(((f.gnss_r_error_i - b) / sigma) ** 2)))
            self.prior.append(np.sqrt(np.mean((b / sigma) ** 2)))


def test_the_filter_estimates_the_gnss_gauss_markov_error_the_gnss_drew():
    """scenarios/aldebaran-ekf over 0–600 s, 8 runs: the error of the filter's estimate b̂_r of the
    Gnss's Gauss-Markov position error, over the filter's σ of it, has an RMS over the runs and
    axes near 1 at every covariance epoch from 40 s on (0.6–1.6: 24 samples, correlated in
    time); the error b itself over that σ is well above 1 once the fixes have come (the
    filter's σ is below the Gnss's 2 m because it has estimated b, not because b is small)."""
    from insfmu.cosim.batch import run_lanes
    sc = ekf_study._scenario("ekf", 600.0)
    observer = _GnssErrors()
    run_lanes(sc, run_seeds(sc.seed, 8), [observer])
    t = np.array(observer.time)
    estimated, prior = np.array(observer.estimated), np.array(observer.prior)
    after = t > 40                     # the fixes from 35 s on
    assert np.all((estimated[after] > 0.6) & (estimated[after] < 1.6)), estimated[after].round(2)
    assert np.mean(prior[after]) > 1.3 * np.mean(estimated[after])


def test_the_nees_parts_start_from_the_prior():
    """scenarios/aldebaran-ekf over 0–60 s, 4 runs: at the first covariance epoch (t = 0, before
    any fix) the filter's gyro-bias estimate is zero, so its part is the drawn calibration
    residual over the prior σ (the calibration uncertainty's, nav_fmu/ekf.py): χ²(3) per run,
    the 4-run average within χ²(12)/4's 99.9 % bounds (the units and the truth's axes right);
    the navigation's parts are zero there (the hand-over is exact) and finite and non-negative
    at every epoch."""
    from scipy.stats import chi2
    seeds = run_seeds(ssp.load(ekf_study.SCENARIOS["ekf"]).seed, 4)
    figures = ekf_study.run_design("ekf", seeds, stop_time=60.0)
    parts = figures["nees_parts"]
    assert figures["epoch_t"][0] == 0.0
    assert parts.shape == (len(figures["epoch_t"]), len(ekf_study.PARTS), 4)
    bias = parts[0, ekf_study.PARTS.index("gyro bias")].mean()
    assert chi2.ppf(0.0005, 12) / 4 < bias < chi2.ppf(0.9995, 12) / 4, bias
    assert np.all(parts[0, :3] == 0.0)
    assert np.all(np.isfinite(parts)) and np.all(parts >= 0.0) and np.all(parts[1:, :3] > 0.0)
