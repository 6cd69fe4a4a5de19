"""The error-state filter's equations in plain numpy: the reference of its kernels.

Open this module first. :mod:`nav_fmu.ekf` implements the same equations run by run in
scalar arithmetic (numba) for speed; ``tests/test_ekf.py`` runs both on the same inputs
and asserts that they agree. A loosely coupled error-state Kalman filter in the inertial
frame (Groves 2013, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
Systems*, 2nd ed.: ch. 14, §14.2.1 the ECI-frame system model, and the closed-loop
correction; ch. 3 the Kalman filter and the Joseph form), with the error state, all ECI
but the sensor errors (body axes),

    x = (ψ, δv, δr, b_a, b_g, s_a, s_g, δb_r, δb_v, x_g, x_a):
        ψ the attitude error, Ĉ_ib = (I + [ψ×]) C_ib; δv = v̂ − v, δr = r̂ − r;
        b_a, b_g the residual accelerometer and gyro biases, s_a, s_g their residual
        scale factors, per axis (after the corrections the measured specific force and
        rate are f̃ = f + b_a + s_a ⊙ f, ω̃ = ω + b_g + s_g ⊙ ω); δb_r = b̂_r − b_r,
        δb_v = b̂_v − b_v the errors of the estimated GNSS position and velocity errors,
        first-order Gauss-Markov (σ, τ) per ECI axis as the Gnss draws them, 27 states;
        and the ISA's quantisation residues x_g, x_a (body axes, consider states, below), 33.

One function per step:

1. :func:`gravity_gradient`: Γ = ∂g/∂r = μ/|r|³ (3 r̂ r̂ᵀ − I) (point mass; the J2 part,
   1e-3 of it, is left out);
2. :func:`system_matrix`: the F of δẋ = F δx over an INS interval, from the mean ECI
   specific force f = Δv_sf,i / Δt, the attitude Ĉ_ib at the interval's start, and in
   body axes f_b = Ĉ_bi f and the mean rate ω_b:

       ψ̇  = Ĉ_ib (b_g + ω_b ⊙ s_g),
       δv̇ = −[f×] ψ + Γ δr + Ĉ_ib (b_a + f_b ⊙ s_a),
       δṙ = δv,    ḃ_a = w_ba,  ḃ_g = w_bg,  ṡ_a = ṡ_g = 0,  δḃ = −δb/τ + w_b;

3. :func:`transition_matrix` Φ = I + F Δt (first order: Δt = 5 ms, |F Δt| < 1e-3) for the INS
   states, exp(−Δt/τ) for the GNSS errors', and :func:`process_noise` Q = diag(S_g Δt, S_a Δt, 0,
   S_ba Δt, S_bg Δt, 0, 0, σ_r² (1 − φ_r²), σ_v² (1 − φ_v²)) from the white-noise PSDs (isotropic,
   so that Ĉ_ib S Ĉ_ibᵀ = S) and the Gauss-Markov processes' exact discretisation (Gelb 1974,
   *Applied Optimal Estimation*, §3.8);
   :func:`residue_transition` and :func:`quantisation_noise` add the quantisation residues' part
   of Φ and Q (below);
4. :func:`propagate`: P ← Φ P Φᵀ + Q;
5. :func:`update`: a GNSS position and velocity fix, r_fix = r + b_r + w_r, taken as
   z = (r̂ − (r_fix − b̂_r), v̂ − (v_fix − b̂_v)) = (δr + δb_r − w_r, δv + δb_v − w_v),
   H = [[0 0 I 0 0 0 0 I 0 0 0], [0 I 0 0 0 0 0 0 I 0 0]], S = H P Hᵀ + R, K = P Hᵀ S⁻¹ with the
   consider states' rows zero (below), δx̂ = K z, and the
   Joseph form P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ; the normalised innovation
   squared zᵀ S⁻¹ z;
6. :func:`corrected_attitude`: the closed-loop reset Ĉ_ib ← (I − [ψ̂×]) Ĉ_ib, as
   q_bi ← q_bi ⊗ q(ψ̂) (the "to b from i" rule of :mod:`insfmu.physics.attitude`); the
   position and velocity take −δr̂, −δv̂, the bias and scale-factor estimates applied to the
   increments accumulate δb̂, δŝ, the GNSS error estimates take −δb̂_r, −δb̂_v.

**The quantisation residue** (the ISA's integrating outputs with residual carry,
:mod:`imu_fmu.quantisation`: LSB q_g of the angle increments, q_a of the velocity increments).
The k-th output is Δ_k + r_(k−1) − r_k with the residue r_k within ±q/2 per body axis and
r_0 at the hand-over zero or drawn uniform in ±q/2, so the navigation's increment is in error by
r_(k−1) − r_k (body axes): an error the fixes cannot estimate (it is bounded, one LSB over any
window), kept as six **consider states** (Schmidt 1966; Simon 2006, *Optimal State Estimation*,
§7.6: in P and propagated, never updated), x_g, x_a = the gyro and velocity-increment residues r
(body axes), prior variance 0 or q²/12. Over an interval k with the body increments Δθ_b = ω_b Δt
and Δv_b = f_b Δt per axis j, each residue is a first-order Markov sequence whose correlation an
LSB crossing ends,

    φ_j = exp(−6 |Δ_j| / q),    x_k = φ x_(k−1) + w_k,    Var w_j = (1 − φ_j²) q²/12

(stationary variance q²/12, the IEEE 952 quantisation noise Q = q/√12; an increment that
crosses many counts decorrelates it, φ → 0, one that crosses none keeps it, φ = 1). The 6 is the
sawtooth's: a residue uniform in ±q/2 that a steady input advances by δ < q/2 an interval has, m
intervals apart, the correlation E[r_k r_(k+m)] = (q²/12)(1 − 6u + 6u²), u = m δ/q mod 1 (the
periodic Bernoulli polynomial, q² B₂(u)/2), whose slope at u = 0 the Markov sequence's
exp(−6 m δ/q) matches: it grows Var(x_k − x_0) as 2 (1 − φ^m) q²/12 ≈ q m δ, the sawtooth's
(the chance m δ/q of a count, of size q); exp(−|Δ|/q) kept it correlated six times too long.
The navigation's errors take the interval's increment error Ĉ_ib (x_(k−1) − x_k), as a gyro or
accelerometer bias of the same increment would (ψ̇ = Ĉ_ib b_g, δv̇ = Ĉ_ib b_a, step 2):

    ψ_k  += Ĉ_ib ((1 − φ_g) ⊙ x_g,(k−1) − w_g,k),    δv_k += Ĉ_ib ((1 − φ_a) ⊙ x_a,(k−1) − w_a,k).

The sensor errors the filter estimates are in the quantiser's input too: the gyro's
e_g = (b_g + s_g ⊙ ω_b) Δt (body axes) enters as Δ_k + e_g, and what crosses no count stays in the
residue (a bias of 1e-9 rad a sample waits 1e5 samples for its LSB where the body does not turn).
With the residue keeping the share φ of it, x_k = φ ⊙ (x_(k−1) + e_k) + w_k, the increment's error
e_k + x_(k−1) − x_k = (1 − φ) ⊙ (x_(k−1) + e_k) − w_k: the bias and scale-factor columns of ψ's
(δv's) rows take the factor diag(1 − φ), and the residue rows take diag(φ) Δt, diag(φ ⊙ ω_b) Δt
(x_a: diag(φ_a) Δt, diag(φ_a ⊙ f_b) Δt). Without it (the sensor error always seen whole) the
filter took the turns' residue ramps for gyro bias: its gyro-bias NEES was 4.4–5.7 for 3 degrees
of freedom from the coast on, the orbit's attitude part 4.8 (20 runs); with it 2.4–3.3 in
every phase, the orbit's attitude part 3.5 (50 runs, docs/ekf/ekf.md).

So Φ[ψ, x_g] = Ĉ_ib diag(1 − φ_g), Φ[x_g, x_g] = diag(φ_g), Φ[ψ, b_g] = Ĉ_ib diag(1 − φ_g) Δt,
Φ[ψ, s_g] = Ĉ_ib diag((1 − φ_g) ⊙ ω_b) Δt, Φ[x_g, b_g] = diag(φ_g) Δt, Φ[x_g, s_g] = diag(φ_g ⊙ ω_b) Δt
(:func:`residue_transition`, the same for δv, x_a, b_a, s_a with f_b), and Q
(:func:`quantisation_noise`) has Q_xx = diag((1 − φ²) q²/12), Q_ψψ += Ĉ_ib Q_xx Ĉ_ibᵀ and
Q_ψx = −Ĉ_ib Q_xx (one w in both); :func:`residue_decay` the φ of an interval. The fix's gain has
zero rows for them (:func:`update`): the Joseph form holds for any gain, and the consider block
P_xx is left as it was. ψ and δv are then the navigation's whole attitude and velocity error, the
residue included. A zero LSB (no quantiser) is the limit q → 0: φ = 0, no noise, the sensor
errors seen whole; its states stay exactly zero.

Public: the step functions, :data:`SAWTOOTH_SLOPE`, :data:`ESTIMATED`, :data:`MEASURED`, :data:`MEASURED_GNSS`.
"""
from __future__ import annotations

import numpy as np

from insfmu.physics.attitude import quat_from_rotvec, quat_multiply, quat_normalise
from insfmu.physics.earth import MU_EARTH

N_STATES = 33
#: the slope at zero lag of a uniform sawtooth residue's correlation per LSB swept (module docstring)
SAWTOOTH_SLOPE = 6.0
#: the states the filter estimates (0:27); the quantisation residues x_g (27:30), x_a (30:33) are consider states
ESTIMATED = 27
#: the states the fix measures, in the order of z: δr (6:9), then δv (3:6); and the GNSS errors' δb_r (21:24),
#: δb_v (24:27)
MEASURED = np.array([6, 7, 8, 3, 4, 5])
MEASURED_GNSS = np.array([21, 22, 23, 24, 25, 26])


def skew(a: np.ndarray) -> np.ndarray:
    """[a×] of (N, 3) vectors: (N, 3, 3)."""
    z = np.zeros(len(a))
    return np.stack([np.stack([z, -a[:, 2], a[:, 1]], -1), np.stack([a[:, 2], z, -a[:, 0]], -1),
                     np.stack([-a[:, 1], a[:, 0], z], -1)], 1)


def gravity_gradient(r_i: np.ndarray) -> np.ndarray:
    """Γ = μ/|r|³ (3 r̂ r̂ᵀ − I), (N, 3, 3) (the gradient of the point-mass field −μ r/|r|³)."""
    norm = np.linalg.norm(r_i, axis=-1)
    unit = r_i / norm[:, None]
    return MU_EARTH / norm[:, None, None] ** 3 * (3.0 * unit[:, :, None] * unit[:, None, :] - np.eye(3))


def system_matrix(f_i: np.ndarray, c_ib: np.ndarray, gamma: np.ndarray, f_b: np.ndarray,
                  omega_b: np.ndarray) -> np.ndarray:
    """F (N, 33, 33) of the ECI error state (module docstring, step 2; Groves 2013 §14.2.1,
    with the scale factors of its §14.2.4 as states)."""
    n = len(f_i)
    F = np.zeros((n, N_STATES, N_STATES))
    F[:, 0:3, 12:15] = c_ib
    F[:, 0:3, 18:21] = c_ib * omega_b[:, None, :]
    F[:, 3:6, 0:3] = -skew(f_i)
    F[:, 3:6, 6:9] = gamma
    F[:, 3:6, 9:12] = c_ib
    F[:, 3:6, 15:18] = c_ib * f_b[:, None, :]
    F[:, 6:9, 3:6] = np.eye(3)
    return F


def transition_matrix(F: np.ndarray, dt: float, tau_r: float, tau_v: float) -> np.ndarray:
    """Φ = I + F Δt (Groves 2013 ch. 3, to first order in Δt) for the INS states, exp(−Δt/τ) on
    the GNSS errors' diagonal (F has no entry there)."""
    phi = np.eye(N_STATES) + F * dt
    phi[..., 21:24, 21:24] = np.eye(3) * np.exp(-dt / tau_r)
    phi[..., 24:27, 24:27] = np.eye(3) * np.exp(-dt / tau_v)
    return phi


def process_noise(psd: np.ndarray, markov: np.ndarray, dt: float) -> np.ndarray:
    """Q = diag(S_g I Δt, S_a I Δt, 0, S_ba I Δt, S_bg I Δt, 0, 0, σ_r² (1 − φ_r²) I, σ_v² (1 − φ_v²) I, 0, 0)
    from ``psd`` = (S_g, S_a, S_ba, S_bg) (Groves 2013 ch. 14, from the white-noise PSDs: S_g = N_g²,
    the angle random walk squared; S_a the velocity random walk squared; S_ba, S_bg the bias
    random walks squared) and ``markov`` = (τ_r, σ_r, τ_v, σ_v), φ = exp(−Δt/τ)."""
    s_g, s_a, s_ba, s_bg = psd
    tau_r, sigma_r, tau_v, sigma_v = markov
    return np.diag(np.concatenate([np.repeat([s_g, s_a, 0.0, s_ba, s_bg, 0.0, 0.0], 3) * dt,
                                   np.repeat([sigma_r ** 2 * (1.0 - np.exp(-2.0 * dt / tau_r)),
                                              sigma_v ** 2 * (1.0 - np.exp(-2.0 * dt / tau_v)), 0.0, 0.0], 3)]))


def residue_decay(increment_b: np.ndarray, lsb: float) -> np.ndarray:
    """φ = exp(−6 |Δ|/q) per body axis (N, 3) of an interval's increments ``increment_b`` (N, 3)
    (Δθ_b = ω_b Δt or Δv_b = f_b Δt) for the LSB q (module docstring: 6 = :data:`SAWTOOTH_SLOPE`);
    zeros for q = 0 (the limit)."""
    if lsb == 0.0:
        return np.zeros_like(increment_b)
    return np.exp(-SAWTOOTH_SLOPE * np.abs(increment_b) / lsb)


def residue_transition(phi: np.ndarray, c_ib: np.ndarray, decay_g: np.ndarray, decay_a: np.ndarray, dt: float,
                       omega_b: np.ndarray, f_b: np.ndarray) -> np.ndarray:
    """Φ (N, 33, 33) with the residues' part (module docstring), from :func:`transition_matrix`'s
    ``phi``, the interval's decays φ_g, φ_a (N, 3), its ``dt`` and body rate and specific force
    ``omega_b``, ``f_b`` (N, 3): Φ[ψ, x_g] = Ĉ_ib diag(1 − φ_g), Φ[δv, x_a] = Ĉ_ib diag(1 − φ_a),
    Φ[x_g, x_g] = diag(φ_g), Φ[x_a, x_a] = diag(φ_a); the sensor errors through the quantiser:
    ψ's columns b_g, s_g and δv's b_a, s_a times diag(1 − φ), Φ[x_g, b_g] = diag(φ_g) Δt,
    Φ[x_g, s_g] = diag(φ_g ⊙ ω_b) Δt, Φ[x_a, b_a] = diag(φ_a) Δt, Φ[x_a, s_a] = diag(φ_a ⊙ f_b) Δt."""
    phi = phi.copy()
    for nav, columns, decay in ((0, (12, 18), decay_g), (3, (9, 15), decay_a)):
        for k in columns:
            phi[:, nav:nav + 3, k:k + 3] *= (1.0 - decay)[:, None, :]
    eye = np.eye(3)
    phi[:, 27:30, 12:15] = decay_g[:, :, None] * eye * dt
    phi[:, 27:30, 18:21] = (decay_g * omega_b)[:, :, None] * eye * dt
    phi[:, 30:33, 9:12] = decay_a[:, :, None] * eye * dt
    phi[:, 30:33, 15:18] = (decay_a * f_b)[:, :, None] * eye * dt
    phi[:, 0:3, 27:30] = c_ib * (1.0 - decay_g)[:, None, :]
    phi[:, 3:6, 30:33] = c_ib * (1.0 - decay_a)[:, None, :]
    phi[:, 27:30, 27:30] = decay_g[:, :, None] * np.eye(3)
    phi[:, 30:33, 30:33] = decay_a[:, :, None] * np.eye(3)
    return phi


def quantisation_noise(c_ib: np.ndarray, decay_g: np.ndarray, decay_a: np.ndarray, gyro_lsb: float,
                       speed_lsb: float) -> np.ndarray:
    """The residues' process noise (N, 33, 33) over an interval (module docstring): with
    Q_x = diag((1 − φ²) q²/12) (q = ``gyro_lsb`` for x_g, ``speed_lsb`` for x_a), Q[x, x] = Q_x,
    Q[ψ, ψ] = Ĉ_ib Q_xg Ĉ_ibᵀ, Q[ψ, x_g] = −Ĉ_ib Q_xg (and δv, x_a alike), zero elsewhere."""
    Q = np.zeros((len(c_ib), N_STATES, N_STATES))
    for nav, residue, decay, lsb in ((0, 27, decay_g, gyro_lsb), (3, 30, decay_a, speed_lsb)):
        q_x = (1.0 - decay ** 2) * lsb ** 2 / 12.0               # (N, 3)
        c_q = c_ib * q_x[:, None, :]                              # Ĉ Q_x
        Q[:, residue:residue + 3, residue:residue + 3] = q_x[:, :, None] * np.eye(3)
        Q[:, nav:nav + 3, nav:nav + 3] = c_q @ np.swapaxes(c_ib, 1, 2)
        Q[:, nav:nav + 3, residue:residue + 3] = -c_q
        Q[:, residue:residue + 3, nav:nav + 3] = -np.swapaxes(c_q, 1, 2)
    return Q


def propagate(P: np.ndarray, phi: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P ← Φ P Φᵀ + Q, (N, 33, 33)."""
    return phi @ P @ np.swapaxes(phi, 1, 2) + Q


def update(P: np.ndarray, z: np.ndarray, variances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """δx̂ (N, 33), the Joseph-form P (N, 33, 33) and the NIS (N,) of the fix innovations
    ``z`` (N, 6) = (r̂ − r_fix + b̂_r, v̂ − v_fix + b̂_v) with R = diag(``variances``) (module docstring,
    step 5: the fix's white σ_r², σ_v²), the gain's rows of the consider states (27:33) zero."""
    H = np.zeros((6, N_STATES))
    H[np.arange(6), MEASURED] = 1.0
    H[np.arange(6), MEASURED_GNSS] = 1.0
    R = np.diag(variances)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    K[:, ESTIMATED:, :] = 0.0                  # Schmidt: the consider states are not updated
    dx = np.einsum("nij,nj->ni", K, z)
    I_KH = np.eye(N_STATES) - K @ H
    P_new = I_KH @ P @ np.swapaxes(I_KH, 1, 2) + K @ R @ np.swapaxes(K, 1, 2)
    nis = np.einsum("ni,ni->n", z, np.linalg.solve(S, z[..., None])[..., 0])
    return dx, P_new, nis


def corrected_attitude(q_bi: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """q_bi ⊗ q(ψ̂), normalised: Ĉ_ib ← (I − [ψ̂×]) Ĉ_ib exactly for the rotation ψ̂."""
    return quat_normalise(quat_multiply(q_bi, quat_from_rotvec(psi)))
