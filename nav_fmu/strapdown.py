"""The Strapdown block: ECI strapdown navigation with GNSS hybridisation, for N runs.

Plain numpy, free of FMI (DESIGN §10); ``strapdown_slave.py`` only copies values. The
algorithm follows Savage 1998 ("Strapdown inertial navigation integration algorithm
design", *J. Guidance* 21(1) part 1 attitude, 21(2) part 2 velocity and position) in the
inertial frame, with one update per INS interval [t_{k−1}, t_k] from that interval's
corrected increments Δθ_k, Δν_k:

1. **attitude** (part 1): rotation vector φ_k of the interval with coning compensation
   (:mod:`nav_fmu.coning`, order ``coning``), then

       q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}),   q(φ) = (cos |φ|/2, sin(|φ|/2) φ/|φ|),

   normalised (b(t_k) is b(t_{k−1}) turned by φ_k: :mod:`insfmu.attitude` conventions);
2. **velocity** (part 2): body increment with rotation and sculling compensation
   Δv_b = Δν + ½ Δθ×Δν + Δv_scul (:mod:`nav_fmu.coning`), rotated to ECI with the
   attitude at the start of the interval, Δv_sf,i = C_ib(t_{k−1}) Δv_b, plus gravity
   truncated at J2 (``gravity_order``; 4 for the J2-vs-J4 comparison) by the trapezoid
   rule;
3. **position** by the trapezoid rule, the position-velocity-gravity loop iterated from
   the previous state (DESIGN §6):

       v_k = v_{k−1} + Δv_sf,i + ½ (g(r_{k−1}) + g(r_k)) Δt,
       r_k = r_{k−1} + ½ (v_{k−1} + v_k) Δt,

   starting from g(r_k) ≈ g(r_{k−1}) and repeated until r_k moves by less than
   ``loop_tolerance`` (at most ``loop_max_iterations`` times; the last g evaluated is
   kept as g(r_k), off by G·tolerance ≈ 1e-15 m/s²). The contraction factor is
   ¼ |∂g/∂r| Δt² ≈ 1e-11, so one or two passes converge;
4. **hybridisation** (:mod:`nav_fmu.hybridisation`): GNSS position resets at the fix
   epoch, velocity updates after t_v; ``free`` for free-inertial navigation.

Time: the increments on the input end at ``t_imu``; the state is at that epoch and
Δt = t_imu − (previous epoch). A step whose ``t_imu`` has not advanced (the first step
of a Jacobi master) propagates nothing.

Initialisation (carrier hand-over): the state at the start time is ``initial_r_i``,
``initial_v_i``, ``initial_q_bi`` plus the errors ``initial_r_error_i`` [m],
``initial_v_error_i`` [m/s] (ECI) and ``initial_attitude_error_b`` [rad]: the
navigation body frame is the true one turned by that rotation vector (body axes),
q_b′i = q(−δφ) ⊗ q_bi.

Outputs (ECI, Cartesian): r_i, v_i, dv_i (the propagated velocity change over the last
interval, Δv_sf,i + gravity; GNSS resets excluded), a_i = dv_i/Δt (mean over the
interval), q_bi, euler (roll, pitch, yaw: :mod:`nav_fmu.euler`), omega_ib_b = ΣΔθ/ΣΔt
over the last ``rate_window`` intervals (the mean rate: with quantised increments one
interval's Δθ/Δt is off by up to one LSB/Δt — π·2⁻¹⁵ rad at 200 Hz is 1.1 °/s — while
the quantiser's carry bounds the error of the sum by one LSB, so M intervals give
LSB/(M Δt), for a lag of about M Δt/2), t, and the hybridisation diagnostics fixes_used,
velocity_updates, last_correction_r, last_correction_v, fix_latency; loop_iterations
(passes of the last interval's loop). Before the first interval dv_i, a_i and omega_ib_b
are zero.

Parameters not given take their defaults from ``strapdown.ssv`` beside this module; an
unknown name is an error. Vector parameters are FMI-style elements ``name[1]`` … (a
scalar or one value per run each).

Public: :class:`StrapdownBlock`, :func:`default_parameters`, :func:`vector_parameter`,
:func:`quat_of_rotation_vector`, :data:`OUTPUTS`, :data:`DEFAULTS_FILE`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.attitude import cross, max_abs, quat_multiply
from insfmu.earth import GRAVITY_ORDERS, gravity_i
from insfmu.ssv import read_parameter_set
from nav_fmu.coning import ConingSculling, check_order
from nav_fmu.euler import euler_zyx
from nav_fmu.hybridisation import EPOCH_TOLERANCE, Fix, History, Hybridisation

DEFAULTS_FILE = Path(__file__).resolve().parent / "strapdown.ssv"
#: output name → (number of components or None for a scalar, Python kind)
OUTPUTS = {
    "r_i": (3, float), "v_i": (3, float), "dv_i": (3, float), "a_i": (3, float),
    "q_bi": (4, float), "euler": (3, float), "omega_ib_b": (3, float), "t": (None, float),
    "fixes_used": (None, int), "velocity_updates": (None, int),
    "last_correction_r": (3, float), "last_correction_v": (3, float), "fix_latency": (None, float),
    "loop_iterations": (None, int),
}
#: the fix inputs, as the Gnss block outputs them
FIX_INPUTS = ("fix_r_i", "fix_v_i", "fix_t", "fix_count", "fix_valid")


def default_parameters() -> dict:
    """A fresh copy of the default parameter set (``strapdown.ssv``)."""
    return read_parameter_set(DEFAULTS_FILE)


def vector_parameter(parameters: Mapping, name: str, size: int, n_runs: int) -> np.ndarray:
    """The elements ``name[1]`` … ``name[size]`` as an (N, size) array."""
    columns = []
    for k in range(1, size + 1):
        value = np.asarray(parameters[f"{name}[{k}]"], dtype=float)
        try:
            columns.append(np.broadcast_to(value, (n_runs,)))
        except ValueError:
            raise ValueError(f"strapdown parameter {name}[{k}] has shape {value.shape}; give a scalar "
                             f"or one value per run ({n_runs},)") from None
    return np.stack(columns, -1)


def quat_of_rotation_vector(phi: np.ndarray) -> np.ndarray:
    """q(φ) = (cos |φ|/2, sin(|φ|/2) φ/|φ|), (N, 4); series below |φ| = 1e-4 rad.

    The series sin(x/2)/x = ½ − x²/48 (next term x⁴/3840 < 1e-19 there) keeps full
    precision for tiny rotations.
    """
    angle2 = (phi * phi).sum(axis=-1, keepdims=True)
    angle = np.sqrt(angle2)
    small = angle < 1e-4
    scale = np.where(small, 0.5 - angle2 / 48.0, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(0.5 * angle), scale * phi], axis=-1)


def _product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """p ⊗ q for (N, 4) arrays (the formula of :func:`insfmu.attitude.quat_multiply`, leaner)."""
    p0, pv, q0, qv = p[:, :1], p[:, 1:], q[:, :1], q[:, 1:]
    out = np.empty_like(q)
    out[:, :1] = p0 * q0 - (pv * qv).sum(axis=1, keepdims=True)
    out[:, 1:] = p0 * qv + q0 * pv + cross(pv, qv)
    return out


def _body_to_inertial(q_bi: np.ndarray, v_b: np.ndarray) -> np.ndarray:
    """C_ib v_b = q_ib ⊗ v_b ⊗ q_ib*, q_ib = q_bi* (as :func:`insfmu.attitude.rotate`)."""
    q0, qv = q_bi[:, :1], -q_bi[:, 1:]
    t = 2.0 * cross(qv, v_b)
    return v_b + q0 * t + cross(qv, t)


class StrapdownBlock:
    """Strapdown INS of N runs.

    Parameters
    ----------
    parameters : mapping
        By name; missing names take the defaults of ``strapdown.ssv``.
    n_runs : int
    t_start : float
        Epoch of the initial state [s] (the master's start time).
    t_stop : float, optional
        End of the run [s], to check ``t_velocity_update`` against.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, t_start: float = 0.0,
                 t_stop: float | None = None):
        defaults = default_parameters()
        unknown = sorted(set(parameters) - set(defaults))
        if unknown:
            raise ValueError(f"unknown strapdown parameter(s) {', '.join(unknown)}; "
                             f"valid names are listed in {DEFAULTS_FILE}")
        p = {**defaults, **parameters}
        self.parameters = p
        self.n_runs = n = int(n_runs)
        self.gravity_order = int(p["gravity_order"])
        if self.gravity_order not in GRAVITY_ORDERS:
            raise ValueError(f"strapdown parameter gravity_order={self.gravity_order}: valid orders are "
                             f"{GRAVITY_ORDERS} (2: J2, the requirement; 4: J2..J4)")
        self.tolerance = float(p["loop_tolerance"])
        if not self.tolerance > 0:
            raise ValueError(f"strapdown parameter loop_tolerance={self.tolerance!r} m: give a positive value")
        self.max_iterations = int(p["loop_max_iterations"])
        if self.max_iterations < 1:
            raise ValueError(f"strapdown parameter loop_max_iterations={self.max_iterations}: give at least 1")
        history_duration = float(p["history_duration"])
        if not history_duration > 0:
            raise ValueError(f"strapdown parameter history_duration={history_duration!r} s: give a positive "
                             f"value, longer than the GNSS latency")
        mode = str(p["hybridisation"])
        velocity_update = bool(p["velocity_update"])
        t_v = float(p["t_velocity_update"])
        if mode != "free" and velocity_update:
            stop = "∞" if t_stop is None else f"{t_stop:.9g}"
            if t_v < t_start - EPOCH_TOLERANCE or (t_stop is not None and t_v > t_stop + EPOCH_TOLERANCE):
                raise ValueError(f"strapdown parameter t_velocity_update={t_v!r} s is outside the run "
                                 f"[{t_start:.9g}, {stop}] s: give a time inside it, or set "
                                 f"velocity_update=false")
        self.coning = ConingSculling(check_order(str(p["coning"])), n)
        self.hybridisation = Hybridisation(mode, velocity_update, t_v, int(p["velocity_update_fixes"]), n,
                                           float(t_start), self.translate, self.gravity)
        self.history_duration = history_duration
        self.rate_window = int(p["rate_window"])
        if self.rate_window < 1:
            raise ValueError(f"strapdown parameter rate_window={self.rate_window}: give at least 1 interval")
        self._window_dtheta = np.zeros((self.rate_window, n, 3))  # the last Δθ_k, ring buffer
        self._window_dt = np.zeros(self.rate_window)
        self._window_count = 0
        self.history: History | None = None   # sized at the first interval, from Δt

        r0 = vector_parameter(p, "initial_r_i", 3, n) + vector_parameter(p, "initial_r_error_i", 3, n)
        v0 = vector_parameter(p, "initial_v_i", 3, n) + vector_parameter(p, "initial_v_error_i", 3, n)
        q0 = vector_parameter(p, "initial_q_bi", 4, n)
        norm = np.linalg.norm(q0, axis=-1, keepdims=True)
        if np.any(norm == 0):
            raise ValueError("strapdown parameters initial_q_bi[1..4] are all zero: give a unit quaternion")
        attitude_error = vector_parameter(p, "initial_attitude_error_b", 3, n)
        self.q_bi = quat_multiply(quat_of_rotation_vector(-attitude_error), q0 / norm)
        self.r_i, self.v_i = r0, v0
        self.g_i = self.gravity(r0)
        self.t = float(t_start)
        self.last_count = np.zeros(n, dtype=int)
        self.outputs = {name: np.zeros((n,) if size is None else (n, size), dtype=kind)
                        for name, (size, kind) in OUTPUTS.items()}
        self._start_history_entry = (self.t, r0.copy(), v0.copy(), self.g_i.copy())
        self._set_outputs(0)

    # -- mechanisation -----------------------------------------------------------------
    def gravity(self, r_i: np.ndarray) -> np.ndarray:
        """Navigation gravity, zonal to ``gravity_order`` (:func:`insfmu.earth.gravity_i`)."""
        return gravity_i(r_i, self.gravity_order)

    def translate(self, r0: np.ndarray, v0: np.ndarray, g0: np.ndarray, dv_sf_i: np.ndarray,
                  dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One interval of the position-velocity-gravity loop (module docstring, step 3)."""
        r, v, g, _ = self._translate(r0, v0, g0, dv_sf_i, dt)
        return r, v, g

    def _translate(self, r0, v0, g0, dv_sf_i, dt):
        """The loop, run by each run until its own r_k settles (a run that has settled keeps
        its values while others iterate: each run gets the numbers it gets alone)."""
        v_free = v0 + dv_sf_i
        r = r0 + (v0 + 0.5 * (dv_sf_i + g0 * dt)) * dt        # first guess: g(r_k) = g(r_{k−1})
        v = g = r
        settled = np.zeros(len(r), bool)
        passes = np.zeros(len(r), int)
        for iteration in range(1, self.max_iterations + 1):
            g_new = self.gravity(r)
            v_new = v_free + 0.5 * (g0 + g_new) * dt
            r_new = r0 + 0.5 * (v0 + v_new) * dt
            moved = max_abs(r_new - r)
            if settled.any():
                keep = settled[:, None]
                r, v, g = np.where(keep, r, r_new), np.where(keep, v, v_new), np.where(keep, g, g_new)
            else:
                r, v, g = r_new, v_new, g_new
            passes = np.where(settled, passes, iteration)
            settled |= moved < self.tolerance
            if settled.all():
                break
        return r, v, g, passes

    # -- the block -----------------------------------------------------------------------
    def outputs_at_start(self) -> dict[str, np.ndarray]:
        """Outputs at the start time (the initial state; zero increments and rates)."""
        return self.outputs

    def step(self, d_theta_b: np.ndarray, d_nu_b: np.ndarray, t_imu: float,
             fix: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Process the increments of the interval ending at ``t_imu`` and any new fix.

        Parameters
        ----------
        d_theta_b, d_nu_b : (N, 3)
            Corrected angle [rad] and velocity [m/s] increments, body axes.
        t_imu : float
            End of their interval [s].
        fix : mapping, optional
            The GNSS inputs :data:`FIX_INPUTS` (arrays with the run axis first, as
            :class:`gnss_fmu.gnss.GnssBlock` outputs them); a fix is new when
            ``fix_count`` changed and is positive.

        Returns
        -------
        dict of arrays, updated in place (:data:`OUTPUTS`).
        """
        t_imu = float(t_imu)
        dt = t_imu - self.t
        iterations = 0
        if dt > EPOCH_TOLERANCE:
            d_theta_b = np.asarray(d_theta_b, dtype=float).reshape(self.n_runs, 3)
            d_nu_b = np.asarray(d_nu_b, dtype=float).reshape(self.n_runs, 3)
            if self.history is None:
                self._make_history(dt)
            phi, dv_b = self.coning.compensate(d_theta_b, d_nu_b)
            dv_sf_i = _body_to_inertial(self.q_bi, dv_b)                 # C_ib(t_{k−1}) Δv_b
            q = _product(quat_of_rotation_vector(-phi), self.q_bi)
            self.q_bi = q / np.sqrt((q * q).sum(axis=-1, keepdims=True))
            v_before = self.v_i
            self.r_i, self.v_i, self.g_i, iterations = self._translate(self.r_i, self.v_i, self.g_i,
                                                                     dv_sf_i, dt)
            self.t = t_imu
            self.history.push(self.t, self.r_i, self.v_i, self.g_i, dv_sf_i)
            out = self.outputs
            out["dv_i"][...] = self.v_i - v_before
            out["a_i"][...] = out["dv_i"] / dt
            slot = self._window_count % self.rate_window
            self._window_dtheta[slot], self._window_dt[slot] = d_theta_b, dt
            self._window_count += 1
            out["omega_ib_b"][...] = self._window_dtheta.sum(axis=0) / self._window_dt.sum()
        if fix is not None:
            self._receive(fix)
        if self.history is not None and self.hybridisation.update(self.history, self.t):
            newest = self.history.newest
            self.r_i = self.history.r[newest].copy()
            self.v_i = self.history.v[newest].copy()
            self.g_i = self.history.g[newest].copy()
        self._set_outputs(iterations)
        return self.outputs

    def _make_history(self, dt: float) -> None:
        capacity = int(np.ceil(self.history_duration / dt)) + 2
        self.history = History(capacity, self.n_runs)
        t0, r0, v0, g0 = self._start_history_entry
        self.history.push(t0, r0, v0, g0, np.zeros_like(r0))

    def _receive(self, fix: Mapping[str, np.ndarray]) -> None:
        count = np.asarray(fix["fix_count"]).reshape(self.n_runs).astype(int)
        new = (count != self.last_count) & (count > 0)
        self.last_count = count
        if not new.any():
            return
        epochs = np.asarray(fix["fix_t"], dtype=float).reshape(self.n_runs)[new]
        if np.ptp(epochs) > EPOCH_TOLERANCE:
            raise ValueError(f"new GNSS fixes of different epochs {sorted(set(epochs))} in one step: the runs "
                             f"of a block share the fix schedule")
        valid = new & np.asarray(fix["fix_valid"]).reshape(self.n_runs).astype(bool)
        self.hybridisation.receive(Fix(float(epochs[0]),
                                       np.asarray(fix["fix_r_i"], dtype=float).reshape(self.n_runs, 3).copy(),
                                       np.asarray(fix["fix_v_i"], dtype=float).reshape(self.n_runs, 3).copy(),
                                       valid))

    def _set_outputs(self, iterations: int) -> None:
        """Copy the state and the diagnostics (dv_i, a_i, omega_ib_b are set by :meth:`step`)."""
        out = self.outputs
        out["r_i"][...] = self.r_i
        out["v_i"][...] = self.v_i
        out["q_bi"][...] = self.q_bi
        out["euler"][...] = euler_zyx(self.q_bi, out["euler"][:, 0])
        out["t"][...] = self.t
        h = self.hybridisation
        out["fixes_used"][...] = h.fixes_used
        out["velocity_updates"][...] = h.velocity_updates
        out["last_correction_r"][...] = h.last_correction_r
        out["last_correction_v"][...] = h.last_correction_v
        out["fix_latency"][...] = h.last_latency
        out["loop_iterations"][...] = iterations
