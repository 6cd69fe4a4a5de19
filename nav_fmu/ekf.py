"""A loosely coupled error-state Kalman filter of the Strapdown, in ECI, for N runs (issue 18).

The equations read as numpy in :mod:`nav_fmu.ekf_reference` (open it first): the error
state x = (ψ, δv, δr, b_a, b_g, s_a, s_g, δb_r, δb_v) of 27 states and the ISA's quantisation
residues x_g, x_a (6 consider states, below), its propagation P ← Φ P Φᵀ + Q over each INS
interval, the GNSS position and velocity update in the Joseph form, the closed-loop
correction. Here they run run by run in the kernels :func:`propagate_kernel`,
:func:`update_kernel` and :func:`correct_kernel`, and :class:`ErrorStateFilter` applies
them where the uncoupled designs reset the position (:class:`nav_fmu.hybridisation.Hybridisation`,
the same interface for the Strapdown block):

* **time**: the covariance is kept at an epoch t_P of the Strapdown's history. A fix of
  epoch t_m arriving at t_u ≥ t_m (the latency) is applied when the INS reaches t_u: P is
  propagated over the stored intervals from t_P to the first INS epoch t_k ≥ t_m, the
  innovation taken at t_m (the history's state there, interpolated as the uncoupled
  designs do), the filter updated at t_k (|t_k − t_m| < one INS interval: the fixes of
  the mission lie on the INS grid), the state corrected at t_k and re-propagated over the
  stored intervals to t_u, with the corrected attitude (the stored ECI specific-force
  increments turned by the correction, Δv_sf,i ← (I − [ψ̂×]) Δv_sf,i), and P propagated on
  to t_u. Without fixes (the GNSS gap) P is carried forward at least every half
  ``history_duration``;
* **the closed loop**: position, velocity and attitude are reset at t_k; the bias and
  scale-factor estimates b̂_a, b̂_g, ŝ_a, ŝ_g accumulate the estimated residuals (as do the
  GNSS errors' b̂_r, b̂_v, which stay in the filter) and the
  Strapdown removes them from the corrected increments it receives
  (:class:`nav_fmu.strapdown_ekf.StrapdownEkfBlock`; what arrived over the latency was
  corrected with the previous estimates: an error of the estimate's change times the
  latency, 1e-5 m/s and 1e-8 rad for the Quasar 3000's biases over 0.1 s, left to the
  next fix);
* **the covariance**: symmetric by construction (the kernels compute one triangle and
  mirror it), and positive definite by a Cholesky factorisation at every update; a run
  whose P (or innovation covariance S) is not is an error naming the run and the epoch.

**Noise from the ISA** (:func:`isa_noise`, the defaults of :data:`SETTINGS` from the
Quasar 3000 preset). A coefficient drawn uniformly in ±U per run (DESIGN §5, the
calibration uncertainty) has the variance U²/3; the residual gyro bias and scale factor add
their temperature coefficient times the maximum temperature error (the correction uses
the measured temperature), σ_bg² = (U_bg² + (k_T ΔT_max)²)/3. A rate error drawn uniformly in
±m at every sample of period Δt (the source's "dynamic" model) is white with the variance
m²/3 per sample: the angle random walk of the same angle variance is N² = m² Δt/3, added
to the IEEE 952 ARW N_952² (likewise the accelerometer's, into the VRW); the IEEE rate
random walks K are the bias random walks. The GNSS errors (gnss_fmu: white + first-order
Gauss-Markov per axis) are the Gnss's model: the white part in R, the Gauss-Markov parts b_r, b_v
(σ 2 m, τ 600 s; 0.02 m/s, 60 s) as states (state augmentation for time-correlated measurement
noise, Gelb 1974, *Applied Optimal Estimation*, ch. 4; the discrete model of gnss_fmu, Gelb
§3.8), whose estimates b̂_r, b̂_v are kept by the filter (the fix taken as r_fix − b̂_r, v_fix − b̂_v;
they decay as exp(−Δt/τ) between fixes) rather than fed back to the INS. Treating them as white
instead (R of the summed variance) leaves the filter confident of a position the fixes' 2 m
Markov error, correlated over 600 s, keeps off by that much: over 40–100 s of the mission its
position errors were 3–5 σ (4 runs).

**The ISA's quantisation** (``ekf_gyro_lsb``, ``ekf_speed_lsb``: the LSBs q_g, q_a of the angle
and velocity increments, the Quasar 3000's π·2⁻¹⁵ rad and 0.04572 m/s; zero: no quantiser), as
:mod:`nav_fmu.ekf_reference` derives it: the residue r the quantiser carries (the k-th increment's
error r_(k−1) − r_k, body axes) is six consider states x_g, x_a (Schmidt-Kalman: in P and propagated,
their rows of the gain zero; prior σ ``ekf_initial_gyro_residue_sigma``, ``ekf_initial_speed_residue_sigma``:
0 for an ISA whose r_0 = 0, q/√12 for one whose r_0 is drawn, ImuSensor ``quantiser_residue_drawn``),
each axis a Markov sequence with φ = exp(−6 |Δ_b|/q) over an INS interval of body increment Δ_b (the
slope at zero lag of a sawtooth residue's autocorrelation: an LSB crossing decorrelates it) and the
stationary variance q²/12 (IEEE 952 Q = q/√12); the navigation's ψ, δv take the increment's
error Ĉ_ib (x_(k−1) − x_k), and of the sensor errors the filter estimates (biases, scale factors,
in the quantiser's input too) the share 1 − φ, the residue keeping the rest. ψ and δv are the
navigation's whole error: :meth:`ErrorStateFilter.navigation_covariance` and the σ outputs are P's,
the velocity fix's R is the Gnss's σ_v² alone. A zero LSB leaves its residues exactly zero (φ = 0,
the limit q → 0, no noise): the positive-definiteness checks accept a state known exactly (a zero
row and column).

Public: :data:`SETTINGS`, :data:`OUTPUTS`, :data:`STATES`, :func:`isa_noise`,
:func:`initial_covariance`, :class:`ErrorStateFilter`, the kernels.
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from imu_fmu.units import DEG_H, DEG_H_RT_H, DEG_RT_H, M_S_RT_H, PPM, UG, UG_RT_H
from insfmu.fmi import units as fmi
from insfmu.fmi.domains import positive, real
from insfmu.numerics.jit import kernel
from insfmu.numerics.layout import layout
from insfmu.physics.attitude import normalised_product, rotate3, turn_between
from insfmu.physics.earth import MU_EARTH
from nav_fmu.ekf_reference import SAWTOOTH_SLOPE
from nav_fmu.hybridisation import ENTRY_COLUMNS, EPOCH_TOLERANCE, ROW, Fix, History, hermite_position
from nav_fmu.strapdown import rotation_quaternion

#: the error state: attitude ψ (ECI), velocity δv, position δr (ECI), accelerometer and gyro biases and scale
#: factors (body axes), the GNSS errors' Gauss-Markov states (ECI), and the ISA's quantisation residues (body
#: axes: consider states, never updated; reference module docstring)
STATES = layout("ErrorState", ("psi", 3), ("v", 3), ("r", 3), ("accel_bias", 3), ("gyro_bias", 3),
                ("accel_scale", 3), ("gyro_scale", 3), ("gnss_r", 3), ("gnss_v", 3), ("gyro_residue", 3),
                ("speed_residue", 3))
N_STATES = STATES.size
#: the states the filter estimates; those from here on (the residues) are consider states: their gain is zero
ESTIMATED = STATES.gyro_residue
#: the states the fix measures, in the order of z = (r̂ − r_fix + b̂_r, v̂ − v_fix + b̂_v): z_a = δx[MEASURED[a]] +
#: δx[MEASURED_GNSS[a]] + noise (H: two ones a row)
MEASURED = np.array([STATES.r, STATES.r + 1, STATES.r + 2, STATES.v, STATES.v + 1, STATES.v + 2])
MEASURED_GNSS = np.array([STATES.gnss_r, STATES.gnss_r + 1, STATES.gnss_r + 2,
                          STATES.gnss_v, STATES.gnss_v + 1, STATES.gnss_v + 2])
#: the nonzero 3×3 blocks A of Φ = D (I + A) (row, column of their first element; D diagonal): F Δt's
#: ψ←b_g, δv←ψ, δv←δr, δv←b_a, δr←δv, δv←s_a, ψ←s_g (the sensor errors' columns times diag(1 − φ) of the
#: quantiser's residue), and the residues' ψ←x_g, δv←x_a (Ĉ_ib diag(1 − φ)), x_g←b_g, x_g←s_g, x_a←b_a,
#: x_a←s_a (Δt, diag(ω_b or f_b) Δt; D's φ makes them φ ⊙ ...)
F_BLOCKS = np.array([[STATES.psi, STATES.gyro_bias], [STATES.v, STATES.psi], [STATES.v, STATES.r],
                     [STATES.v, STATES.accel_bias], [STATES.r, STATES.v], [STATES.v, STATES.accel_scale],
                     [STATES.psi, STATES.gyro_scale], [STATES.psi, STATES.gyro_residue],
                     [STATES.v, STATES.speed_residue], [STATES.gyro_residue, STATES.gyro_bias],
                     [STATES.gyro_residue, STATES.gyro_scale], [STATES.speed_residue, STATES.accel_bias],
                     [STATES.speed_residue, STATES.accel_scale]])
#: the rows of those blocks (ψ, δv, δr, x_g, x_a): A P Aᵀ lives in these rows and columns
DYNAMIC = np.zeros(N_STATES, dtype=np.bool_)
DYNAMIC[F_BLOCKS[:, 0, None] + np.arange(3)] = True
#: what update_kernel found: every run's S and P positive definite, else which failed
SPD, S_NOT_SPD, P_NOT_SPD = 0, 1, 2

SPEED_LSB = 0.04572  # m/s: the Quasar 3000's velocity-increment resolution (quasar3000.ssv accel_lsb_m_s)
GYRO_LSB = math.pi * 2.0 ** -15   # rad: its angle-increment resolution (quasar3000.ssv gyro_lsb_rad; DESIGN §5)
#: m/s²/√s: the gravity the J2 navigation leaves out (J3, J4: up to 3e-5 m/s² at 250-800 km) as a bias random
#: walk, that much change over the ~1000 s it takes along the orbit: 3e-5 / √1000
GRAVITY_RW = 3e-5 / math.sqrt(1000.0)

#: the filter's parameters: (name, default, unit, description, domain); defaults from the Quasar 3000 preset
#: and the Gnss defaults (module docstring; tests/test_ekf.py checks them against isa_noise)
SETTINGS: tuple = (
    ("ekf_initial_attitude_sigma", 2e-3, fmi.RAD, "EKF: initial attitude error sigma, per ECI axis [rad]",
     positive()),
    ("ekf_initial_velocity_sigma", 0.5, fmi.M_S, "EKF: initial velocity error sigma, per ECI axis [m/s]", positive()),
    ("ekf_initial_position_sigma", 5.0, fmi.M, "EKF: initial position error sigma, per ECI axis [m]", positive()),
    ("ekf_accel_bias_sigma", 173.0 * UG / math.sqrt(3.0), fmi.M_S2,
     "EKF: initial residual accelerometer bias sigma [m/s2]: the calibration uncertainty U/sqrt(3) (173 ug)",
     positive()),
    ("ekf_gyro_bias_sigma", math.hypot(0.045, 0.0032 * 1.5) * DEG_H / math.sqrt(3.0), fmi.RAD_S,
     "EKF: initial residual gyro bias sigma [rad/s]: sqrt(U^2 + (k_T dT_max)^2 / 3) (0.045 deg/h, 0.0032 deg/h/degC, "
     "1.5 degC)", positive()),
    ("ekf_accel_scale_factor_sigma", 291e-6 / math.sqrt(3.0), fmi.ONE,
     "EKF: initial residual accelerometer scale factor sigma [1]: U/sqrt(3) (291 ppm)", positive()),
    ("ekf_gyro_scale_factor_sigma", math.hypot(13.187, 3.164 * 1.5) * 1e-6 / math.sqrt(3.0), fmi.ONE,
     "EKF: initial residual gyro scale factor sigma [1]: sqrt(U^2 + (k_T dT_max)^2 / 3) (13.187 ppm, 3.164 ppm/degC, "
     "1.5 degC)", positive()),
    ("ekf_gyro_arw", 2.616 * DEG_H * math.sqrt(0.005 / 3.0), fmi.RAD_RT_S,
     "EKF: gyro angle random walk [rad/sqrt(s)]: the dynamic model's m sqrt(dt/3) (2.616 deg/h at 200 Hz) and the "
     "IEEE 952 ARW", real(0.0, None, "a noise density, zero or positive")),
    ("ekf_accel_vrw", 0.0, fmi.M_S_RT_S,
     "EKF: accelerometer velocity random walk [m/s/sqrt(s)] (dynamic model and IEEE 952 VRW; none on the Quasar 3000)",
     real(0.0, None, "a noise density, zero or positive")),
    ("ekf_accel_bias_rw", GRAVITY_RW, fmi.M_S2_RT_S,
     "EKF: accelerometer bias random walk [m/s2/sqrt(s)]: the IEEE 952 RRW and the J3-J4 gravity the J2 navigation "
     "leaves out, summed in variance", real(0.0, None, "a noise density, zero or positive")),
    ("ekf_gyro_bias_rw", 0.0, fmi.RAD_S_RT_S, "EKF: gyro bias random walk [rad/s/sqrt(s)] (IEEE 952 RRW)",
     real(0.0, None, "a noise density, zero or positive")),
    ("ekf_position_sigma", 1.0, fmi.M, "EKF: GNSS position fix white-noise sigma per axis [m] (the Gnss's)",
     positive()),
    ("ekf_velocity_sigma", 0.05, fmi.M_S, "EKF: GNSS velocity fix white-noise sigma per axis [m/s] (the Gnss's)",
     positive()),
    ("ekf_gyro_lsb", GYRO_LSB, fmi.RAD,
     "EKF: the ISA's angle-increment LSB q_g [rad] (quasar3000.ssv gyro_lsb_rad): its residue is a consider state "
     "per body axis, Markov with phi = exp(-6|dtheta_b|/q_g) a step and variance q_g^2/12, whose change is an "
     "attitude error; 0: no quantiser", real(0.0, None, "an LSB, zero (no quantiser) or positive")),
    ("ekf_speed_lsb", SPEED_LSB, fmi.M_S,
     "EKF: the ISA's velocity-increment LSB q_a [m/s] (quasar3000.ssv accel_lsb_m_s): its residue is a consider "
     "state per body axis, Markov with phi = exp(-6|dv_b|/q_a) a step and variance q_a^2/12, whose change is a "
     "velocity error; 0: no quantiser", real(0.0, None, "an LSB, zero (no quantiser) or positive")),
    ("ekf_initial_gyro_residue_sigma", 0.0, fmi.RAD,
     "EKF: prior sigma of the angle-increment residue per body axis [rad]: 0 for an ISA whose quantisers start at "
     "0 with the run, q_g/sqrt(12) for one whose residue is drawn (ImuSensor quantiser_residue_drawn)",
     real(0.0, None, "a standard deviation, zero or positive")),
    ("ekf_initial_speed_residue_sigma", 0.0, fmi.M_S,
     "EKF: prior sigma of the velocity-increment residue per body axis [m/s]: 0 for an ISA whose quantisers start "
     "at 0 with the run, q_a/sqrt(12) for one whose residue is drawn (ImuSensor quantiser_residue_drawn)",
     real(0.0, None, "a standard deviation, zero or positive")),
    ("ekf_gnss_position_markov_sigma", 2.0, fmi.M,
     "EKF: GNSS position error, first-order Gauss-Markov state: stationary sigma per axis [m] (the Gnss's)", positive()),
    ("ekf_gnss_position_markov_tau", 600.0, fmi.S,
     "EKF: GNSS position error, first-order Gauss-Markov state: correlation time [s] (the Gnss's)", positive()),
    ("ekf_gnss_velocity_markov_sigma", 0.02, fmi.M_S,
     "EKF: GNSS velocity error, first-order Gauss-Markov state: stationary sigma per axis [m/s] (the Gnss's)",
     positive()),
    ("ekf_gnss_velocity_markov_tau", 60.0, fmi.S,
     "EKF: GNSS velocity error, first-order Gauss-Markov state: correlation time [s] (the Gnss's)", positive()),
)
DEFAULTS = {name: default for name, default, *_ in SETTINGS}
#: output → (size, description, unit)
OUTPUTS = {
    "sigma_attitude_i": (3, "EKF: attitude error sigma about the ECI axes [rad], the quantisation residue's share "
                            "included", fmi.RAD),
    "sigma_v_i": (3, "EKF: velocity error sigma, ECI [m/s], the quantisation residue's share included", fmi.M_S),
    "sigma_r_i": (3, "EKF: position error sigma, ECI [m]", fmi.M),
    "sigma_accel_bias_b": (3, "EKF: accelerometer bias sigma, body axes [m/s2]", fmi.M_S2),
    "sigma_gyro_bias_b": (3, "EKF: gyro bias sigma, body axes [rad/s]", fmi.RAD_S),
    "sigma_accel_scale_factor_b": (3, "EKF: accelerometer scale factor sigma, body axes [1]", fmi.ONE),
    "sigma_gyro_scale_factor_b": (3, "EKF: gyro scale factor sigma, body axes [1]", fmi.ONE),
    "sigma_gnss_r_i": (3, "EKF: GNSS position error (Gauss-Markov state) sigma, ECI [m]", fmi.M),
    "sigma_gnss_v_i": (3, "EKF: GNSS velocity error (Gauss-Markov state) sigma, ECI [m/s]", fmi.M_S),
    "accel_bias_b": (3, "EKF: accelerometer bias estimate subtracted from dv_b / dt, body axes [m/s2]", fmi.M_S2),
    "gyro_bias_b": (3, "EKF: gyro bias estimate subtracted from dtheta_b / dt, body axes [rad/s]", fmi.RAD_S),
    "accel_scale_factor_b": (3, "EKF: accelerometer scale factor estimate, dv_b corrected by dv_b * (1 - s), body "
                                "axes [1]", fmi.ONE),
    "gyro_scale_factor_b": (3, "EKF: gyro scale factor estimate, dtheta_b corrected by dtheta_b * (1 - s), body "
                               "axes [1]", fmi.ONE),
    "gnss_r_error_i": (3, "EKF: GNSS position error estimate b_r, the fix taken as r_fix - b_r, ECI [m]", fmi.M),
    "gnss_v_error_i": (3, "EKF: GNSS velocity error estimate b_v, the fix taken as v_fix - b_v, ECI [m/s]", fmi.M_S),
    "nis": (None, "EKF: normalised innovation squared of the last fix (chi-square, 6 degrees of freedom) [1]",
            fmi.ONE),
    "covariance_t": (None, "EKF: epoch of the covariance behind the sigma outputs [s]", fmi.S),
}


def isa_noise(isa: Mapping[str, float]) -> dict[str, float]:
    """The ISA-derived settings (``ekf_accel_bias_sigma``, ``ekf_gyro_bias_sigma``, the scale
    factors', ``ekf_gyro_arw``, ``ekf_accel_vrw``, ``ekf_accel_bias_rw`` (with :data:`GRAVITY_RW`),
    ``ekf_gyro_bias_rw``, the LSBs ``ekf_gyro_lsb``, ``ekf_speed_lsb`` and their residues' priors) from
    an ImuSensor parameter set (``imu_fmu/presets/*.ssv`` names and units), by the
    conversions of the module docstring."""
    dt = 1.0 / isa["sample_rate_hz"]
    drawn = 1.0 if isa["quantiser_residue_drawn"] else 0.0   # r_0 uniform in ±q/2, else 0
    return {
        "ekf_accel_bias_sigma": isa["accel_bias_ug_uncertainty"] * UG / math.sqrt(3.0),
        "ekf_gyro_bias_sigma": math.hypot(isa["gyro_bias_deg_h_uncertainty"],
                                          isa["gyro_bias_deg_h_t1"] * isa["temperature_max_error_c"])
        * DEG_H / math.sqrt(3.0),
        "ekf_gyro_arw": math.sqrt((isa["gyro_random_max_deg_h"] * DEG_H) ** 2 * dt / 3.0
                                  + (isa["gyro_arw_deg_rt_h"] * DEG_RT_H) ** 2),
        "ekf_accel_vrw": math.sqrt((isa["accel_random_max_ug"] * UG) ** 2 * dt / 3.0
                                   + (isa["accel_vrw_m_s_rt_h"] * M_S_RT_H) ** 2),
        "ekf_accel_scale_factor_sigma": isa["accel_scale_factor_ppm_uncertainty"] * PPM / math.sqrt(3.0),
        "ekf_gyro_scale_factor_sigma": math.hypot(isa["gyro_scale_factor_ppm_uncertainty"],
                                                  isa["gyro_scale_factor_ppm_t1"] * isa["temperature_max_error_c"])
        * PPM / math.sqrt(3.0),
        "ekf_accel_bias_rw": math.hypot(isa["accel_rrw_ug_rt_h"] * UG_RT_H, GRAVITY_RW),
        "ekf_gyro_bias_rw": isa["gyro_rrw_deg_h_rt_h"] * DEG_H_RT_H,
        "ekf_gyro_lsb": isa["gyro_lsb_rad"],
        "ekf_speed_lsb": isa["accel_lsb_m_s"],
        "ekf_initial_gyro_residue_sigma": isa["gyro_lsb_rad"] / math.sqrt(12.0) * drawn,
        "ekf_initial_speed_residue_sigma": isa["accel_lsb_m_s"] / math.sqrt(12.0) * drawn,
    }


def initial_covariance(settings: Mapping[str, float], n_runs: int) -> np.ndarray:
    """P(t_0) = diag(σ_ψ², σ_v², σ_r², σ_ba², σ_bg², σ_sa², σ_sg², σ_br², σ_bv², σ_xg², σ_xa²), (N, 33, 33):
    the GNSS errors' stationary variances (the Gnss draws b_0 so), the quantisation residues' r_0
    (:mod:`imu_fmu.quantisation`: zero, or drawn with σ q/√12)."""
    sigmas = [settings[f"ekf_{name}"] for name in ("initial_attitude_sigma", "initial_velocity_sigma",
                                                   "initial_position_sigma", "accel_bias_sigma", "gyro_bias_sigma",
                                                   "accel_scale_factor_sigma", "gyro_scale_factor_sigma",
                                                   "gnss_position_markov_sigma", "gnss_velocity_markov_sigma",
                                                   "initial_gyro_residue_sigma", "initial_speed_residue_sigma")]
    return np.broadcast_to(np.diag(np.repeat(np.square(sigmas), 3)), (n_runs, N_STATES, N_STATES)).copy()


# --- the kernels
@kernel
def _dcm_ib(q0, q1, q2, q3, c):
    """C_ib = C_biᵀ of q_bi into ``c`` (3, 3) (v_b = q_bi ⊗ v_i ⊗ q_bi*)."""
    c[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    c[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    c[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    c[1, 0] = 2.0 * (q1 * q2 - q0 * q3)   # C_bi[0, 1]
    c[0, 1] = 2.0 * (q1 * q2 + q0 * q3)   # C_bi[1, 0]
    c[2, 0] = 2.0 * (q1 * q3 + q0 * q2)   # C_bi[0, 2]
    c[0, 2] = 2.0 * (q1 * q3 - q0 * q2)   # C_bi[2, 0]
    c[2, 1] = 2.0 * (q2 * q3 - q0 * q1)   # C_bi[1, 2]
    c[1, 2] = 2.0 * (q2 * q3 + q0 * q1)   # C_bi[2, 1]


@kernel(allocates=True)
def propagate_kernel(P, table, slots, psd, markov, lsb):
    """P ← Φ P Φᵀ + Q over the history intervals of the ordered ``slots`` (rows of a
    :attr:`History.table`: from the entry at P's epoch to the target), in place, every run
    (reference.system_matrix … reference.propagate, reference.residue_transition,
    reference.quantisation_noise); ``psd`` = (S_g, S_a, S_ba, S_bg), ``markov`` = (τ_r, σ_r, τ_v,
    σ_v) of the GNSS error states, ``lsb`` = (q_g, q_a) the quantisers' LSBs. Φ = D (I + A): D =
    diag(1, …, φ_r, φ_v, φ_g, φ_a) the GNSS states' exp(−Δt/τ) and the residues' exp(−6 |Δ_b|/q) per
    body axis (Δθ_b = ω_b Δt, Δv_b = f_b Δt), A = F Δt for the INS states, the sensor errors' columns
    of ψ and δv times diag(1 − φ), Ĉ_ib diag(1 − φ) from the residues into ψ and δv, and the residues'
    rows Δt, diag(ω_b or f_b) Δt on the biases and scale factors (reference.residue_transition);
    with M = A P, Φ P Φᵀ = D (P + M + Mᵀ + M Aᵀ) D, each 3×3 block of A
    (:data:`F_BLOCKS`) applied on its own; then Q, the residues' Q_x = diag((1 − φ²) q²/12) on x,
    Ĉ_ib Q_x Ĉ_ibᵀ on ψ or δv and −Ĉ_ib Q_x between them."""
    n_runs = P.shape[0]
    phi = np.ones(N_STATES)
    A = np.zeros((len(F_BLOCKS), 3, 3))
    M = np.zeros((N_STATES, N_STATES))
    dynamic = DYNAMIC
    c = np.zeros((3, 3))
    q_x = np.zeros(6)
    increments = np.zeros(6)
    s_g, s_a, s_ba, s_bg = psd[0], psd[1], psd[2], psd[3]
    q_g, q_a = lsb[0], lsb[1]
    for n in range(n_runs):
        p = P[n]
        e = ROW.entries + ENTRY_COLUMNS.size * n
        for j in range(1, slots.shape[0]):
            before, after = table[slots[j - 1]], table[slots[j]]
            dt = after[ROW.time] - before[ROW.time]
            phi_r, phi_v = math.exp(-dt / markov[0]), math.exp(-dt / markov[2])
            for a in range(3):
                phi[STATES.gnss_r + a], phi[STATES.gnss_v + a] = phi_r, phi_v
            # F at the interval's start: Ĉ_ib there, the interval's mean specific force, Γ(r)
            q = e + ENTRY_COLUMNS.q
            _dcm_ib(before[q], before[q + 1], before[q + 2], before[q + 3], c)
            d = e + ENTRY_COLUMNS.dv
            f0, f1, f2 = after[d] / dt, after[d + 1] / dt, after[d + 2] / dt
            r = e + ENTRY_COLUMNS.r
            x0, x1, x2 = before[r], before[r + 1], before[r + 2]
            norm = math.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
            mu = MU_EARTH / (norm * norm * norm)
            u = (x0 / norm, x1 / norm, x2 / norm)
            for a in range(3):
                for b in range(3):
                    A[0, a, b] = c[a, b] * dt                                              # ψ ← b_g
                    A[2, a, b] = mu * (3.0 * u[a] * u[b] - (1.0 if a == b else 0.0)) * dt  # δv ← δr
                    A[3, a, b] = c[a, b] * dt                                              # δv ← b_a
                    A[4, a, b] = dt if a == b else 0.0                                     # δr ← δv
            # f_b = Ĉ_bi f
            fb0 = (c[0, 0] * f0 + c[1, 0] * f1) + c[2, 0] * f2
            fb1 = (c[0, 1] * f0 + c[1, 1] * f1) + c[2, 1] * f2
            fb2 = (c[0, 2] * f0 + c[1, 2] * f1) + c[2, 2] * f2
            # Δθ_b = ω_b Δt, the turn between the interval's attitudes
            d0, d1, d2 = turn_between(before[q], before[q + 1], before[q + 2], before[q + 3],
                                      after[q], after[q + 1], after[q + 2], after[q + 3])
            # the residues' φ = exp(−6 |Δ_b|/q) per body axis (0, the limit q → 0: no quantiser) and their noise Q_x
            increments[0], increments[1], increments[2] = d0, d1, d2
            increments[3], increments[4], increments[5] = fb0 * dt, fb1 * dt, fb2 * dt
            for a in range(6):
                q_lsb = q_g if a < 3 else q_a
                decay = math.exp(-SAWTOOTH_SLOPE * abs(increments[a]) / q_lsb) if q_lsb > 0.0 else 0.0
                phi[STATES.gyro_residue + a] = decay                  # x_g, then x_a (speed_residue = gyro_residue + 3)
                q_x[a] = (1.0 - decay * decay) * (q_lsb * q_lsb / 12.0)
            for a in range(3):
                A[5, a, 0], A[5, a, 1], A[5, a, 2] = c[a, 0] * fb0 * dt, c[a, 1] * fb1 * dt, c[a, 2] * fb2 * dt
                A[6, a, 0], A[6, a, 1], A[6, a, 2] = c[a, 0] * d0, c[a, 1] * d1, c[a, 2] * d2
                for b in range(3):                                                         # ψ ← x_g, δv ← x_a
                    A[7, a, b] = c[a, b] * (1.0 - phi[STATES.gyro_residue + b])
                    A[8, a, b] = c[a, b] * (1.0 - phi[STATES.speed_residue + b])
                    # the sensor errors pass the quantiser: its residue keeps the share φ of them
                    A[0, a, b] *= 1.0 - phi[STATES.gyro_residue + b]
                    A[6, a, b] *= 1.0 - phi[STATES.gyro_residue + b]
                    A[3, a, b] *= 1.0 - phi[STATES.speed_residue + b]
                    A[5, a, b] *= 1.0 - phi[STATES.speed_residue + b]
            for a in range(3):     # x ← b, s: Δt, diag(ω_b or f_b) Δt (times D's φ)
                for b in range(3):
                    A[9, a, b] = dt if a == b else 0.0
                    A[11, a, b] = dt if a == b else 0.0
                    A[10, a, b] = 0.0
                    A[12, a, b] = 0.0
            A[10, 0, 0], A[10, 1, 1], A[10, 2, 2] = d0, d1, d2
            A[12, 0, 0], A[12, 1, 1], A[12, 2, 2] = fb0 * dt, fb1 * dt, fb2 * dt
            A[1, 0, 0], A[1, 0, 1], A[1, 0, 2] = 0.0, f2 * dt, -f1 * dt                    # δv ← ψ: −[f×]
            A[1, 1, 0], A[1, 1, 1], A[1, 1, 2] = -f2 * dt, 0.0, f0 * dt
            A[1, 2, 0], A[1, 2, 1], A[1, 2, 2] = f1 * dt, -f0 * dt, 0.0
            # M = A P (rows 0..8)
            M[:, :] = 0.0
            for k in range(len(F_BLOCKS)):
                row, col = F_BLOCKS[k, 0], F_BLOCKS[k, 1]
                for a in range(3):
                    for b in range(3):
                        w = A[k, a, b]
                        for m in range(N_STATES):
                            M[row + a, m] += w * p[col + b, m]
            # P + M + Mᵀ + M Aᵀ, the lower triangle then mirrored
            for i in range(N_STATES):
                for m in range(i + 1):
                    total = p[i, m]
                    if dynamic[i]:
                        total += M[i, m]
                    if dynamic[m]:
                        total += M[m, i]
                    if dynamic[i] and dynamic[m]:
                        for k in range(len(F_BLOCKS)):
                            row, col = F_BLOCKS[k, 0], F_BLOCKS[k, 1]
                            if row <= m < row + 3:
                                for b in range(3):
                                    total += M[i, col + b] * A[k, m - row, b]
                    p[i, m] = total * (phi[i] * phi[m])
            for i in range(N_STATES):
                for m in range(i):
                    p[m, i] = p[i, m]
            for a in range(3):
                p[STATES.gnss_r + a, STATES.gnss_r + a] += markov[1] * markov[1] * (1.0 - phi_r * phi_r)
                p[STATES.gnss_v + a, STATES.gnss_v + a] += markov[3] * markov[3] * (1.0 - phi_v * phi_v)
                p[STATES.psi + a, STATES.psi + a] += s_g * dt
                p[STATES.v + a, STATES.v + a] += s_a * dt
                p[STATES.accel_bias + a, STATES.accel_bias + a] += s_ba * dt
                p[STATES.gyro_bias + a, STATES.gyro_bias + a] += s_bg * dt
            # the residues' noise w: Q_x on x, Ĉ Q_x Ĉᵀ on ψ (δv), −Ĉ Q_x between them (the same w)
            for part in range(2):
                nav, residue = (STATES.psi, STATES.gyro_residue) if part == 0 else (STATES.v, STATES.speed_residue)
                for a in range(3):
                    p[residue + a, residue + a] += q_x[3 * part + a]
                    for b in range(a + 1):          # one triangle, mirrored: symmetric bit for bit
                        total = (c[a, 0] * c[b, 0] * q_x[3 * part] + c[a, 1] * c[b, 1] * q_x[3 * part + 1]) \
                            + c[a, 2] * c[b, 2] * q_x[3 * part + 2]
                        p[nav + a, nav + b] += total
                        if b < a:
                            p[nav + b, nav + a] += total
                    for b in range(3):
                        cross = -c[a, b] * q_x[3 * part + b]
                        p[nav + a, residue + b] += cross
                        p[residue + b, nav + a] += cross


@kernel
def _cholesky(a, L, size):
    """L Lᵀ = a[:size, :size] (lower L); False when a is not positive definite, but for a state
    known exactly: a zero row and column (the residue of a zero LSB, or one that has not moved),
    whose column of L is zero."""
    for i in range(size):
        for j in range(i + 1):
            total = a[i, j]
            for k in range(j):
                total -= L[i, k] * L[j, k]
            if i == j:
                if total == 0.0 and _zero_row(a, i, size):
                    L[i, i] = 0.0
                elif not total > 0.0:
                    return False
                else:
                    L[i, i] = math.sqrt(total)
            elif L[j, j] == 0.0:
                L[i, j] = 0.0
            else:
                L[i, j] = total / L[j, j]
    return True


@kernel
def _zero_row(a, i, size):
    """Whether row i of a[:size, :size] is zero."""
    for m in range(size):
        if a[i, m] != 0.0:
            return False
    return True


@kernel
def _solve(L, b, x, size):
    """x = (L Lᵀ)⁻¹ b."""
    for i in range(size):
        total = b[i]
        for k in range(i):
            total -= L[i, k] * x[k]
        x[i] = total / L[i, i]
    for i in range(size - 1, -1, -1):
        total = x[i]
        for k in range(i + 1, size):
            total -= L[k, i] * x[k]
        x[i] = total / L[i, i]


@kernel(allocates=True)
def update_kernel(P, z, variances, valid, dx, nis, failed):
    """The fix update of every run whose ``valid`` is set (reference.update): δx̂ into ``dx``
    (N, 33; the consider states' gain zero, their δx̂ too), the Joseph-form P in place, the NIS
    into ``nis``; what it found (:data:`SPD`, else :data:`S_NOT_SPD` or :data:`P_NOT_SPD`, the
    first such run in ``failed[0]``). A run not valid keeps its P, δx̂ = 0."""
    n_runs = P.shape[0]
    h, g = MEASURED, MEASURED_GNSS
    S = np.zeros((6, 6))
    L = np.zeros((N_STATES, N_STATES))
    K = np.zeros((N_STATES, 6))
    T = np.zeros((N_STATES, N_STATES))
    column = np.zeros(6)
    x = np.zeros(6)
    for n in range(n_runs):
        for i in range(N_STATES):
            dx[n, i] = 0.0
        if not valid[n]:
            continue
        p = P[n]
        for a in range(6):
            for b in range(6):
                S[a, b] = ((p[h[a], h[b]] + p[h[a], g[b]]) + (p[g[a], h[b]] + p[g[a], g[b]])
                           + (variances[a] if a == b else 0.0))
        if not _cholesky(S, L, 6):
            failed[0] = n
            return S_NOT_SPD
        for i in range(N_STATES):                     # K = P Hᵀ S⁻¹, row by row; zero for the consider states
            if i >= ESTIMATED:
                for a in range(6):
                    K[i, a] = 0.0
                continue
            for a in range(6):
                column[a] = p[i, h[a]] + p[i, g[a]]
            _solve(L, column, x, 6)
            for a in range(6):
                K[i, a] = x[a]
        for a in range(6):
            column[a] = z[n, a]
        _solve(L, column, x, 6)
        total = 0.0
        for a in range(6):
            total += z[n, a] * x[a]
        nis[n] = total
        for i in range(N_STATES):
            total = 0.0
            for a in range(6):
                total += K[i, a] * z[n, a]
            dx[n, i] = total
        for i in range(N_STATES):                     # T = (I − K H) P = P − K (P[h, :] + P[g, :])
            for m in range(N_STATES):
                total = p[i, m]
                for a in range(6):
                    total -= K[i, a] * (p[h[a], m] + p[g[a], m])
                T[i, m] = total
        for i in range(N_STATES):                     # P = T (I − K H)ᵀ + K R Kᵀ, lower triangle
            for m in range(i + 1):
                total = T[i, m]
                for a in range(6):
                    total += K[m, a] * (variances[a] * K[i, a] - (T[i, h[a]] + T[i, g[a]]))
                p[i, m] = total
        for i in range(N_STATES):
            for m in range(i):
                p[m, i] = p[i, m]
        if not _cholesky(p, L, N_STATES):
            failed[0] = n
            return P_NOT_SPD
    return SPD


@kernel(allocates=True)
def positive_definite(P, failed):
    """Whether every run's P is positive definite (Cholesky); the first that is not in ``failed[0]``."""
    L = np.zeros((N_STATES, N_STATES))
    for n in range(P.shape[0]):
        if not _cholesky(P[n], L, N_STATES):
            failed[0] = n
            return False
    return True


@kernel
def correct_kernel(table, slots, dx, valid):
    """The closed-loop reset of every valid run at the entry ``slots[0]`` (reference.corrected_attitude):
    r ← r − δr̂, v ← v − δv̂ there; every entry's attitude from there on q_bi ← q_bi ⊗ q(ψ̂),
    normalised; the later entries' ECI specific-force increments Δv_sf,i ← q(ψ̂)* ⊗ Δv_sf,i ⊗ q(ψ̂),
    (I − [ψ̂×]) Δv_sf,i for the new attitude. The caller re-propagates the translation."""
    for n in range(dx.shape[0]):
        if not valid[n]:
            continue
        e = ROW.entries + ENTRY_COLUMNS.size * n
        first = table[slots[0]]
        for a in range(3):
            first[e + ENTRY_COLUMNS.r + a] -= dx[n, STATES.r + a]
            first[e + ENTRY_COLUMNS.v + a] -= dx[n, STATES.v + a]
        m0, m1, m2, m3 = rotation_quaternion(dx[n, STATES.psi], dx[n, STATES.psi + 1], dx[n, STATES.psi + 2])
        for j in range(slots.shape[0]):
            row = table[slots[j]]
            q = e + ENTRY_COLUMNS.q
            row[q], row[q + 1], row[q + 2], row[q + 3] = normalised_product(
                row[q], row[q + 1], row[q + 2], row[q + 3], m0, m1, m2, m3)
            if j > 0:
                d = e + ENTRY_COLUMNS.dv
                row[d], row[d + 1], row[d + 2] = rotate3(m0, -m1, -m2, -m3, row[d], row[d + 1], row[d + 2])


class ErrorStateFilter:
    """The error-state filter of N runs, in the Strapdown's history (module docstring);
    the interface of :class:`nav_fmu.hybridisation.Hybridisation` (``pending``,
    :meth:`receive`, :meth:`update`, :meth:`next_due` and the diagnostics).

    Parameters
    ----------
    settings : mapping
        :data:`SETTINGS` by name.
    n_runs : int
    t_start : float
        Epoch of the initial covariance (the navigation's start).
    repropagate, gravity : callable
        As for :class:`~nav_fmu.hybridisation.Hybridisation`.
    horizon : float
        P is carried forward when it is this old [s] (half the history kept).
    outputs : mapping
        The block's output views, where the filter writes :data:`OUTPUTS`.
    """

    def __init__(self, settings: Mapping[str, float], n_runs: int, t_start: float, repropagate: Callable,
                 gravity: Callable, horizon: float, outputs: Mapping[str, np.ndarray]):
        unknown = sorted(set(settings) - set(DEFAULTS))
        if unknown:
            raise ValueError(f"unknown EKF parameter(s) {', '.join(unknown)}; valid names: {', '.join(DEFAULTS)}")
        s = {**DEFAULTS, **settings}
        for name, value in s.items():
            low = 0.0 if name.endswith(("_arw", "_vrw", "_rw", "_lsb", "_residue_sigma")) else None
            if not math.isfinite(value) or (value < 0.0 if low == 0.0 else value <= 0.0):
                raise ValueError(f"strapdown parameter {name}={value!r}: give a "
                                 f"{'zero or positive' if low == 0.0 else 'positive'} finite value")
        for residue, lsb in (("ekf_initial_gyro_residue_sigma", "ekf_gyro_lsb"),
                             ("ekf_initial_speed_residue_sigma", "ekf_speed_lsb")):
            if s[residue] > 0.0 and s[lsb] == 0.0:
                raise ValueError(f"strapdown parameter {residue}={s[residue]!r}: a residue's prior needs a quantiser, "
                                 f"and {lsb} is 0 (none); give 0, or the ISA's LSB in {lsb}")
        self.settings = s
        self.repropagate, self.gravity, self.horizon = repropagate, gravity, float(horizon)
        self.P = initial_covariance(s, n_runs)
        self.t_covariance = float(t_start)
        self.psd = np.square([s["ekf_gyro_arw"], s["ekf_accel_vrw"], s["ekf_accel_bias_rw"], s["ekf_gyro_bias_rw"]])
        #: (q_g, q_a): the quantisers' LSBs, of the residue states (module docstring)
        self.lsb = np.array([s["ekf_gyro_lsb"], s["ekf_speed_lsb"]])
        self.variances = np.repeat([s["ekf_position_sigma"] ** 2, s["ekf_velocity_sigma"] ** 2], 3)
        self.markov = np.array([s["ekf_gnss_position_markov_tau"], s["ekf_gnss_position_markov_sigma"],
                                s["ekf_gnss_velocity_markov_tau"], s["ekf_gnss_velocity_markov_sigma"]])
        #: the GNSS error estimates b̂_r, b̂_v at the covariance's epoch (ECI)
        self.gnss_r_error_i = np.zeros((n_runs, 3))
        self.gnss_v_error_i = np.zeros((n_runs, 3))
        self.accel_bias_b = np.zeros((n_runs, 3))
        self.gyro_bias_b = np.zeros((n_runs, 3))
        self.accel_scale_factor_b = np.zeros((n_runs, 3))
        self.gyro_scale_factor_b = np.zeros((n_runs, 3))
        self.dx = np.zeros((n_runs, N_STATES))
        self.pending: list[Fix] = []
        self._failed = np.zeros(1, dtype=np.int64)
        #: diagnostics, per run (the uncoupled designs' names)
        self.fixes_used = np.zeros(n_runs, dtype=int)
        self.velocity_updates = np.zeros(n_runs, dtype=int)
        self.last_correction_r = np.zeros((n_runs, 3))
        self.last_correction_v = np.zeros((n_runs, 3))
        self.last_latency = np.zeros(n_runs)
        self.nis = np.zeros(n_runs)
        self.outputs = outputs
        self._write_outputs()

    def receive(self, fix: Fix) -> None:
        """Queue a new fix."""
        if np.any(fix.valid):
            self.pending.append(fix)

    def next_due(self) -> float:
        """The INS epoch from which :meth:`update` has something to do."""
        due = self.t_covariance + self.horizon
        return min(self.pending[0].due, due) if self.pending else due

    def update(self, history: History, now: float) -> bool:
        """Apply the queued fixes the INS has reached, then carry P to ``now`` if any was
        applied or P is :attr:`horizon` old; True if the state changed."""
        changed = False
        while self.pending and self.pending[0].due <= now + EPOCH_TOLERANCE:
            self._apply(history, self.pending.pop(0), now)
            changed = True
        if changed or now >= self.t_covariance + self.horizon - EPOCH_TOLERANCE:
            self._propagate_to(history, history.slots()[-1])
            self._write_outputs()
            if not positive_definite(self.P, self._failed):
                raise ValueError(f"Strapdown EKF: the covariance of run {int(self._failed[0])} is not positive "
                                 f"definite at t = {now:.9g} s")
        return changed

    def _propagate_to(self, history: History, target: int) -> None:
        """P from its epoch to the history entry in slot ``target``."""
        slots = history.slots()
        times = history.t[slots]
        start = int(np.searchsorted(times, self.t_covariance - EPOCH_TOLERANCE))
        if start >= len(times) or abs(times[start] - self.t_covariance) > EPOCH_TOLERANCE:
            raise ValueError(f"Strapdown EKF: the covariance epoch {self.t_covariance:.9g} s is no longer in the "
                             f"navigation history ({times[0]:.9g} s to {times[-1]:.9g} s): raise the strapdown "
                             f"parameter history_duration")
        end = int(np.flatnonzero(slots == target)[0])
        if end > start:
            propagate_kernel(self.P, history.table, np.ascontiguousarray(slots[start:end + 1]), self.psd,
                             self.markov, self.lsb)
        elapsed = float(history.t[target]) - self.t_covariance   # the GNSS error estimates decay as their states
        self.gnss_r_error_i *= math.exp(-elapsed / self.markov[0])
        self.gnss_v_error_i *= math.exp(-elapsed / self.markov[2])
        self.t_covariance = float(history.t[target])

    def _apply(self, history: History, fix: Fix, now: float) -> None:
        slots, k = history.fix_slots(fix.t, now, self.t_covariance)   # slots[k]: the first epoch ≥ t_m
        slot = slots[k]
        if abs(history.t[slot] - fix.t) <= EPOCH_TOLERANCE:
            r_at_fix, v_at_fix = history.r[slot], history.v[slot]
        else:
            before = slots[k - 1]
            s = (fix.t - history.t[before]) / (history.t[slot] - history.t[before])
            r_at_fix = hermite_position(history, before, slot, fix.t)
            v_at_fix = history.v[before] + s * (history.v[slot] - history.v[before])
        self._propagate_to(history, slot)
        z = np.ascontiguousarray(np.concatenate([r_at_fix - (fix.r_i - self.gnss_r_error_i),
                                                 v_at_fix - (fix.v_i - self.gnss_v_error_i)], axis=-1))
        valid = np.ascontiguousarray(fix.valid, dtype=np.bool_)
        status = update_kernel(self.P, z, self.variances, valid, self.dx, self.nis, self._failed)
        if status != SPD:
            what = "innovation covariance S" if status == S_NOT_SPD else "covariance P"
            raise ValueError(f"Strapdown EKF: the {what} of run {int(self._failed[0])} is not positive definite "
                             f"after the fix of epoch {fix.t:.9g} s")
        later = np.ascontiguousarray(slots[k:])
        correct_kernel(history.table, later, self.dx, valid)
        history.g[slot] = np.where(valid[:, None], self.gravity(history.r[slot]), history.g[slot])
        self.repropagate(history, later)
        self.accel_bias_b += self.dx[:, STATES.span("accel_bias")]
        self.gyro_bias_b += self.dx[:, STATES.span("gyro_bias")]
        self.accel_scale_factor_b += self.dx[:, STATES.span("accel_scale")]
        self.gyro_scale_factor_b += self.dx[:, STATES.span("gyro_scale")]
        self.gnss_r_error_i -= self.dx[:, STATES.span("gnss_r")]   # δb = b̂ − b, as δr = r̂ − r
        self.gnss_v_error_i -= self.dx[:, STATES.span("gnss_v")]
        self.fixes_used += valid
        self.last_correction_r = np.where(valid[:, None], -self.dx[:, STATES.span("r")], self.last_correction_r)
        self.last_correction_v = np.where(valid[:, None], -self.dx[:, STATES.span("v")], self.last_correction_v)
        self.last_latency = np.where(valid, now - fix.t, self.last_latency)

    def navigation_covariance(self) -> np.ndarray:
        """The navigation's error covariance (N, 33, 33) at :attr:`t_covariance`: P itself, whose ψ
        and δv hold the quantisation residue's share (module docstring)."""
        return self.P.copy()

    def _write_outputs(self) -> None:
        out = self.outputs
        variance = np.diagonal(self.P, axis1=1, axis2=2)
        for name, field in (("sigma_attitude_i", "psi"), ("sigma_v_i", "v"), ("sigma_r_i", "r"),
                            ("sigma_accel_bias_b", "accel_bias"), ("sigma_gyro_bias_b", "gyro_bias"),
                            ("sigma_accel_scale_factor_b", "accel_scale"), ("sigma_gyro_scale_factor_b", "gyro_scale"),
                            ("sigma_gnss_r_i", "gnss_r"), ("sigma_gnss_v_i", "gnss_v")):
            out[name][...] = np.sqrt(variance[:, STATES.span(field)])
        for name in ("accel_bias_b", "gyro_bias_b", "accel_scale_factor_b", "gyro_scale_factor_b", "gnss_r_error_i",
                     "gnss_v_error_i"):
            out[name][...] = getattr(self, name)
        out["nis"][...] = self.nis
        out["covariance_t"][...] = self.t_covariance
