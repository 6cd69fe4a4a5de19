"""The Strapdown block: ECI strapdown navigation with GNSS hybridisation, for N runs.

Free of FMI (DESIGN §10); ``strapdown_slave.py`` only copies values. The equations read
as numpy in :mod:`nav_fmu.strapdown_reference`, one function per step below: open it
first; the kernel's comments name those functions. One interval of
all runs is one call of the kernel :func:`step_kernel` (numba, :mod:`insfmu.numerics.jit`: a loop
over the runs with scalar arithmetic, the same machine code for an FMU's one run and a
batch's thousand); the GNSS fixes (1 Hz) are applied in numpy. The
algorithm follows Savage 1998 ("Strapdown inertial navigation integration algorithm
design", *J. Guidance* 21(1) part 1 attitude, 21(2) part 2 velocity and position) in the
inertial frame, with one update per INS interval [t_{k−1}, t_k] from that interval's
corrected increments Δθ_k, Δν_k:

1. **attitude** (part 1): rotation vector φ_k of the interval with coning compensation
   (:mod:`nav_fmu.coning`, order ``coning``), then

       q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}),   q(φ) = (cos |φ|/2, sin(|φ|/2) φ/|φ|),

   normalised (b(t_k) is b(t_{k−1}) turned by φ_k: :mod:`insfmu.physics.attitude` conventions);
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
of a Jacobi master) propagates nothing. Every interval must be the increments' period
(else a gap: samples were missed), but the first may be shorter (the sensor's first
sample, when the epochs it received were offset by its source's lag, as for a 1 ms
truth and a 5 ms sensor under Jacobi coupling: 4, 9, 14 ms): the second interval is then
the period, unless it is a whole multiple of the first, which missed samples would give
too (refused as a gap). The coning and sculling terms of the second interval assume
equal intervals and are off by the first's shortfall, once.

Initialisation (carrier hand-over): the state at the start time is ``initial_r_i``,
``initial_v_i``, ``initial_q_bi`` plus the errors ``initial_r_error_i`` [m],
``initial_v_error_i`` [m/s] (ECI) and ``initial_attitude_error_b`` [rad]: the
navigation body frame is the true one turned by that rotation vector (body axes),
q_b′i = q(−δφ) ⊗ q_bi.

Outputs (ECI, Cartesian): r_i, v_i, dv_i (the propagated velocity change over the last
interval, Δv_sf,i + gravity; GNSS resets excluded), phi_b (the attitude update's rotation
vector φ_k over the last interval, body axes: q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_(k−1))), a_i = dv_i/Δt
(mean over the interval), q_bi, euler (roll, pitch, yaw: :mod:`nav_fmu.euler`), omega_ib_b (below), t,
and the hybridisation diagnostics fixes_used, velocity_updates, last_correction_r,
last_correction_v, fix_latency; loop_iterations (passes of the last interval's loop).
Before the first interval dv_i, phi_b, a_i and omega_ib_b are zero.

**Attitude rate.** The mean ω̄ = ΣΔθ/ΣΔt over the last M = ``rate_window`` intervals
(T = ΣΔt): with quantised increments one interval's Δθ/Δt is off by up to one LSB/Δt —
π·2⁻¹⁵ rad at 200 Hz is 1.1 °/s — while the quantiser's carry bounds the error of the sum
by one LSB, so M intervals give LSB/(M Δt). The mean is the rate at the window's
midpoint, T/2 late; with ``rate_extrapolation`` (off by default; the Aldebaran scenario
sets it) it is carried to the window's end for the two motions that make that lag large
on a launcher that spins about its x axis and turns about axes fixed in inertial space
(:func:`rate_at_window_end`):

* about the spin axis x, linearly by half a window, ω_x(t) = ω̄_x + (ω̄_x(t) − ω̄_x(t − T))/2
  (exact for a constant angular acceleration; its noise is 1.1 times the mean's);
* the transverse part, a turn rate fixed in inertial space that the body axes see
  turning at −ω_x: its window mean is the midpoint value times sinc(ω_x T/2), so it is
  turned by −ω_x T/2 about x and divided by that sinc (exact for a constant spin).

It assumes that vehicle: a transverse rate fixed in the body axes while spinning (a
rotation about a fixed tilted body axis) is turned wrongly, by ω_x T/2 (0.57 °/s for
0.2 rad/s across 2 rad/s at T = 50 ms). What stays: a transverse rate's own change over
half a window, and a step of the rate
(infinite angular acceleration: the mission profile's rate steps at 5 s and 145 s are
followed within one window, T = 50 ms). Over the mission at every tick the error is then
0.22 / 0.15 / 0.11 °/s in roll / pitch / yaw outside those 50 ms (the window mean alone:
0.57 / 1.0 / 0.9 °/s).

Parameters not given take their defaults from ``strapdown.ssv`` beside this module; an
unknown name is an error. Vector parameters are FMI-style elements ``name[1]`` … (a
scalar or one value per run each).

Public: :class:`StrapdownBlock`, :func:`strapdown_tick`, :func:`default_parameters`, :func:`vector_parameter`,
:func:`quat_of_rotation_vector`, the kernels :func:`step_kernel`, :func:`translate_run`,
:func:`rotation_quaternion`, :data:`OUTPUTS`, :data:`DEFAULTS_FILE`.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.fmi.ports import Port, PortArrays
from insfmu.fmi.ssv import read_parameter_set
from insfmu.numerics.jit import kernel
from insfmu.numerics.layout import check_columns, layout, port_layouts
from insfmu.numerics.pairwise import pairwise_sum
from insfmu.physics.attitude import normalised_product, quat_multiply, rotate3
from insfmu.physics.earth import GRAVITY_ORDERS, gravity_i, gravity_point
from nav_fmu.coning import STATE_WIDTH as CONING_WIDTH, ConingSculling, check_order, compensate_run
from nav_fmu.euler import euler_of_quaternion, euler_zyx
from nav_fmu.hybridisation import ENTRY_COLUMNS, EPOCH_TOLERANCE, ROW, Fix, History, Hybridisation

DEFAULTS_FILE = Path(__file__).resolve().parent / "strapdown.ssv"
#: output name → (number of components or None for a scalar, Python kind)
OUTPUTS = {
    "r_i": (3, float), "v_i": (3, float), "dv_i": (3, float), "phi_b": (3, float), "a_i": (3, float),
    "q_bi": (4, float), "euler": (3, float), "omega_ib_b": (3, float), "t": (None, float),
    "fixes_used": (None, int), "velocity_updates": (None, int),
    "last_correction_r": (3, float), "last_correction_v": (3, float), "fix_latency": (None, float),
    "loop_iterations": (None, int),
}
#: the fix inputs, as the Gnss block outputs them
FIX_INPUTS = ("fix_r_i", "fix_v_i", "fix_t", "fix_arrival_t", "fix_count", "fix_valid")

# The step kernel's arrays (StrapdownBlock), with the layouts below: ``state`` (N + 1 rows), a row per run
# (STATE) and a last row ``shared`` (SHARED; one array argument less); ``counters`` (int): the settings
# (SETTING), the counts the kernel keeps (COUNT), then two per run (RUN, from RUNS); the history table
# (:data:`nav_fmu.hybridisation.ROW`); the output arrays (OUT_F, OUT_I).
#: a run's row of ``state``: r, v, g, q_bi, the coning state, then the last M = rate_window Δθ (the rate
#: window's ring buffer) and the last M window means about x (for the extrapolation)
STATE = layout("State", ("r", 3), ("v", 3), ("g", 3), ("q", 4), ("coning", CONING_WIDTH), ("window", 0))
#: the last row of ``state``: the coning coefficients, the loop tolerance, the epoch of the state, the epoch of the
#: first queued GNSS fix (∞: none), the increments' period (their first interval; 0 before it), then the window's
#: M Δt
SHARED = layout("Shared", ("c1", 1), ("c2", 1), ("tolerance", 1), ("epoch", 1), ("next_fix", 1), ("period", 1),
                ("window_dt", 0))
#: ``counters``, the settings (read only): the coning algorithm, the gravity order, the loop's passes at most, the
#: rate window M, the rate extrapolation on
SETTING = layout("Setting", ("code", 1), ("gravity", 1), ("max_iterations", 1), ("window_size", 1),
                 ("extrapolate", 1))
#: ``counters``, the counts: coning intervals stored (≤ 2), intervals into the rate window, the history's
#: [head, count]; then from ``RUNS`` two per run (RUN)
COUNT = layout("Count", ("stored", 1), ("window_count", 1), ("head", 1), ("count", 1), start=SETTING.size)
RUNS = COUNT.size
#: a run's counters: the last fix_count seen, whether this step brought a new fix
RUN = layout("Run", ("last_count", 1), ("new", 1))
_OUT = port_layouts("Strapdown", {name: size for name, (size, _) in OUTPUTS.items()},
                    {name: kind for name, (_, kind) in OUTPUTS.items()})
#: the output columns in the PortArrays flat arrays (checked against the ports' by the block)
OUT_F, OUT_I = _OUT[float], _OUT[int]
# what the step kernel did: an interval (with flags: a new fix arrived, the first queued fix is
# due), or nothing, because the inputs have other shapes, the interval is not the increments'
# period (samples were missed: a gap), t_imu has not advanced (a held input), the history is
# not sized yet, or t_imu went back (or is NaN)
STEPPED, NEW_FIX, FIX_DUE = 0, 1, 2
BAD_INPUTS, GAP, NOT_ADVANCED, NO_HISTORY, BACKWARD = 4, 8, 16, 32, 64
#: relative difference of an interval from the period beyond which it is a gap (the epochs'
#: differences vary by rounding errors, about 1e-12 relative at the mission's end)
PERIOD_TOLERANCE = 1e-6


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


@kernel
def rotation_quaternion(p0: float, p1: float, p2: float) -> tuple[float, float, float, float]:
    """q(φ) = (cos |φ|/2, sin(|φ|/2) φ/|φ|) of φ = (p0, p1, p2); series below |φ| = 1e-4 rad.

    The series sin(x/2)/x = ½ − x²/48 (next term x⁴/3840 < 1e-19 there) keeps full
    precision for tiny rotations.
    """
    angle2 = (p0 * p0 + p1 * p1) + p2 * p2
    angle = math.sqrt(angle2)
    scale = 0.5 - angle2 / 48.0 if angle < 1e-4 else math.sin(0.5 * angle) / angle
    return math.cos(0.5 * angle), scale * p0, scale * p1, scale * p2


@kernel
def _rotation_quaternions(phi: np.ndarray, q: np.ndarray) -> None:
    for m in range(phi.shape[0]):
        q[m, 0], q[m, 1], q[m, 2], q[m, 3] = rotation_quaternion(phi[m, 0], phi[m, 1], phi[m, 2])


def quat_of_rotation_vector(phi: np.ndarray) -> np.ndarray:
    """:func:`rotation_quaternion` of (..., 3) rotation vectors: (..., 4)."""
    phi = np.asarray(phi, dtype=float)
    q = np.empty(phi.shape[:-1] + (4,))
    _rotation_quaternions(phi.reshape(-1, 3), q.reshape(-1, 4))
    return q


@kernel
def translate_run(r0, r1, r2, v0, v1, v2, g0, g1, g2, f0, f1, f2, dt, order, tolerance, max_iterations):
    """One interval of the position-velocity-gravity loop of one run (module docstring,
    step 3) from r, v, g at t_{k−1} and Δv_sf,i = (f0, f1, f2): r, v, g at t_k (9 floats)
    and the passes made. The loop stops when no component of r_k moved by ``tolerance``
    or more (the ∞-norm; NaN never settles)."""
    w0, w1, w2 = v0 + f0, v1 + f1, v2 + f2                      # v_{k−1} + Δv_sf,i
    x0 = r0 + (v0 + 0.5 * (f0 + g0 * dt)) * dt                  # first guess: g(r_k) = g(r_{k−1})
    x1 = r1 + (v1 + 0.5 * (f1 + g1 * dt)) * dt
    x2 = r2 + (v2 + 0.5 * (f2 + g2 * dt)) * dt
    u0, u1, u2 = x0, x1, x2
    h0, h1, h2 = x0, x1, x2
    passes = 0
    for iteration in range(1, max_iterations + 1):
        h0, h1, h2 = gravity_point(x0, x1, x2, order)
        u0 = w0 + 0.5 * (g0 + h0) * dt
        u1 = w1 + 0.5 * (g1 + h1) * dt
        u2 = w2 + 0.5 * (g2 + h2) * dt
        y0 = r0 + 0.5 * (v0 + u0) * dt
        y1 = r1 + 0.5 * (v1 + u1) * dt
        y2 = r2 + 0.5 * (v2 + u2) * dt
        settled = abs(y0 - x0) < tolerance and abs(y1 - x1) < tolerance and abs(y2 - x2) < tolerance
        x0, x1, x2 = y0, y1, y2
        passes = iteration
        if settled:
            break
    return x0, x1, x2, u0, u1, u2, h0, h1, h2, passes


@kernel
def repropagate_kernel(history, slots, order, tolerance, max_iterations):
    """The position-velocity-gravity loop (:func:`translate_run`) run again over the history
    (:attr:`History.table`, a row per entry: ROW, ENTRY_COLUMNS) from the entry ``slots[0]``,
    whose state a fix reset, through ``slots[-1]``: each entry's r, v, g from the one before
    and its own Δv_sf,i over the interval between their epochs, run by run."""
    for j in range(1, slots.shape[0]):
        before, entry = history[slots[j - 1]], history[slots[j]]
        dt = entry[ROW.time] - before[ROW.time]
        for n in range((history.shape[1] - ROW.entries) // ENTRY_COLUMNS.size):
            e = ROW.entries + ENTRY_COLUMNS.size * n
            r, v, g, f = e + ENTRY_COLUMNS.r, e + ENTRY_COLUMNS.v, e + ENTRY_COLUMNS.g, e + ENTRY_COLUMNS.dv
            (entry[r], entry[r + 1], entry[r + 2], entry[v], entry[v + 1], entry[v + 2],
             entry[g], entry[g + 1], entry[g + 2], _) = translate_run(
                before[r], before[r + 1], before[r + 2], before[v], before[v + 1], before[v + 2],
                before[g], before[g + 1], before[g + 2], entry[f], entry[f + 1], entry[f + 2],
                dt, order, tolerance, max_iterations)


@kernel
def rate_at_window_end(w0, w1, w2, s, previous, window_dt, full_windows):
    """The window's mean rate (w0, w1, w2), the rate at its midpoint, carried to its end
    (module docstring, "Attitude rate"): about the spin axis x extrapolated linearly by
    half a window from the mean of the window before (``s[previous]``, replaced by this
    one; not extrapolated until two whole windows are in, ``full_windows``), the
    transverse part turned by −ω_x·T/2 about x and divided by sinc(ω_x·T/2)."""
    before = s[previous] if full_windows else w0
    s[previous] = w0
    half = 0.5 * w0 * window_dt
    gain = 1.0 / (1.0 - half * half / 6.0) if abs(half) < 1e-4 else half / math.sin(half)
    c, si = math.cos(half), math.sin(half)
    return w0 + 0.5 * (w0 - before), gain * (w1 * c + w2 * si), gain * (w2 * c - w1 * si)


@kernel
def _interval(dt, shared, counters):
    """What the interval ``dt`` since the state's epoch is (module docstring, "Time"):
    BACKWARD, NOT_ADVANCED (a held input), GAP (samples missed), or STEPPED; a short first
    interval makes the second the period."""
    if dt < -EPOCH_TOLERANCE or dt != dt:
        return BACKWARD
    if not dt > EPOCH_TOLERANCE:
        return NOT_ADVANCED
    period = shared[SHARED.period]
    if period > 0.0 and abs(dt - period) > PERIOD_TOLERANCE * period:
        ratio = dt / period
        if counters[COUNT.window_count] == 1 and ratio > 1.0 and abs(ratio - round(ratio)) > PERIOD_TOLERANCE * ratio:
            shared[SHARED.period] = dt  # the first interval was a short first sample
        else:
            return GAP
    return STEPPED


@kernel
def _specific_force_increment_i(q0, q1, q2, q3, b0, b1, b2):
    """Δv_sf,i = C_ib(t_{k−1}) Δv_b = q_ib ⊗ Δv_b ⊗ q_ib*, q_ib = q_bi*, written as
    v + 2 q0 (q × v) + 2 q × (q × v) (reference.specific_force_increment_i; :func:`rotate3`)."""
    return rotate3(q0, -q1, -q2, -q3, b0, b1, b2)


@kernel
def _attitude_update(q0, q1, q2, q3, p0, p1, p2):
    """q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}), normalised (reference.attitude_update)."""
    m0, m1, m2, m3 = rotation_quaternion(-p0, -p1, -p2)
    return normalised_product(m0, m1, m2, m3, q0, q1, q2, q3)


@kernel
def _mean_rate(s, window, window_dt, out, o_omega):
    """ω̄ = Σ Δθ over the last M intervals (the ring ``s[STATE.window:]``) / Σ Δt into the
    output row (reference.mean_rate)."""
    for k in range(3):
        total = s[STATE.window + k]
        for j in range(1, window):
            total = total + s[STATE.window + 3 * j + k]
        out[o_omega + k] = total / window_dt


# --- the bookkeeping of an interval, apart from its physics: the state row, the history ring, the outputs, the
# fixes (each run's scalars in; nothing computed but what the outputs define)
@kernel
def _store_state(s, r, v, g, q):
    """The run's state at t_k into its row ``s`` of ``state`` (STATE)."""
    s[STATE.r], s[STATE.r + 1], s[STATE.r + 2] = r
    s[STATE.v], s[STATE.v + 1], s[STATE.v + 2] = v
    s[STATE.g], s[STATE.g + 1], s[STATE.g + 2] = g
    s[STATE.q], s[STATE.q + 1], s[STATE.q + 2], s[STATE.q + 3] = q


@kernel
def _push_entry(entry, n, r, v, g, dv_sf_i, q):
    """Run n's r_k, v_k, g_k, Δv_sf,k, q_bi(t_k) into the history row ``entry`` (ROW, ENTRY_COLUMNS)."""
    e = ROW.entries + ENTRY_COLUMNS.size * n
    for first, x in ((ENTRY_COLUMNS.r, r), (ENTRY_COLUMNS.v, v), (ENTRY_COLUMNS.g, g), (ENTRY_COLUMNS.dv, dv_sf_i)):
        entry[e + first], entry[e + first + 1], entry[e + first + 2] = x
    o = e + ENTRY_COLUMNS.q
    entry[o], entry[o + 1], entry[o + 2], entry[o + 3] = q


@kernel
def _state_outputs(out, r, v, v_before, phi, q, dt, t_imu):
    """The outputs of the state at t_k into the output row ``out``: r_i, v_i, dv_i = v_k −
    v_{k−1}, phi_b = φ_k, a_i = dv_i/Δt, q_bi, the Euler angles (the previous roll as the hint), t."""
    out[OUT_F.r_i], out[OUT_F.r_i + 1], out[OUT_F.r_i + 2] = r
    out[OUT_F.v_i], out[OUT_F.v_i + 1], out[OUT_F.v_i + 2] = v
    d0, d1, d2 = v[0] - v_before[0], v[1] - v_before[1], v[2] - v_before[2]
    out[OUT_F.dv_i], out[OUT_F.dv_i + 1], out[OUT_F.dv_i + 2] = d0, d1, d2
    out[OUT_F.phi_b], out[OUT_F.phi_b + 1], out[OUT_F.phi_b + 2] = phi
    out[OUT_F.a_i], out[OUT_F.a_i + 1], out[OUT_F.a_i + 2] = d0 / dt, d1 / dt, d2 / dt
    out[OUT_F.q_bi], out[OUT_F.q_bi + 1], out[OUT_F.q_bi + 2], out[OUT_F.q_bi + 3] = q
    e = OUT_F.euler
    out[e], out[e + 1], out[e + 2] = euler_of_quaternion(q[0], q[1], q[2], q[3], out[e])
    out[OUT_F.t] = t_imu


@kernel
def _fix_arrived(counters, n, count):
    """Whether run n's ``fix_count`` brings a new fix (it changed and is positive), kept in its
    RUN counters with the count."""
    run = RUNS + RUN.size * n
    new = count != counters[run + RUN.last_count] and count > 0
    counters[run + RUN.last_count] = count
    counters[run + RUN.new] = new
    return new


@kernel
def step_kernel(d_theta, d_nu, epoch, fix_count, state, counters, history, out_f, out_i):
    """The INS interval of every run (module docstring, steps 1-3) that ends at ``epoch[0]``
    (t_imu), in place; what it did (:data:`STEPPED` with the flags :data:`NEW_FIX`, new
    fixes marked in the runs' RUN.new counters, and :data:`FIX_DUE`; or, changing nothing,
    :data:`BAD_INPUTS` … :data:`NO_HISTORY`).

    Inputs: ``d_theta``, ``d_nu`` (N, 3), ``fix_count`` (N,) (a new fix when it changed and
    is positive). The interval is the epoch's advance since the last one, whatever the master's
    step: an epoch that has not moved is a held input (no new sample), one that moved by other
    than the increments' period means missed samples (:data:`GAP`).
    Per run the physics: the coning/sculling compensation (:func:`nav_fmu.coning.compensate_run`),
    Δv_sf,i = C_ib(t_{k−1}) Δv_b (= q_ib ⊗ Δv_b ⊗ q_ib*, q_ib = q_bi*, as
    :func:`insfmu.physics.attitude.rotate`), q_bi(t_k) = q(−φ_k) ⊗ q_bi(t_{k−1}) normalised, the
    loop (:func:`translate_run`); then the bookkeeping: the state row, the history entry
    (``history``: :attr:`History.table`), the rate window, the outputs (columns OUT_F, OUT_I),
    the fixes. Array layouts: STATE, SHARED, SETTING, COUNT, RUN.
    """
    n_runs = state.shape[0] - 1
    shared = state[n_runs]
    if (d_theta.shape[0] != n_runs or d_theta.shape[1] != 3 or d_nu.shape[0] != n_runs or d_nu.shape[1] != 3
            or fix_count.shape[0] != n_runs or epoch.shape[0] < 1):
        return BAD_INPUTS
    t_imu = epoch[0]
    dt = t_imu - shared[SHARED.epoch]
    status = _interval(dt, shared, counters)
    if status != STEPPED:
        return status
    capacity = history.shape[0]
    if capacity == 0:
        return NO_HISTORY
    code, order = counters[SETTING.code], counters[SETTING.gravity]
    max_iterations, window = counters[SETTING.max_iterations], counters[SETTING.window_size]
    stored = counters[COUNT.stored]
    c1, c2, tolerance = shared[SHARED.c1], shared[SHARED.c2], shared[SHARED.tolerance]
    slot = counters[COUNT.window_count] % window
    shared[SHARED.window_dt + slot] = dt
    window_dt = pairwise_sum(state, n_runs, SHARED.window_dt, window)  # numpy's sum, to the bit
    head = (counters[COUNT.head] + 1) % capacity
    history[head, ROW.time] = t_imu
    coning = state[:, STATE.coning:STATE.coning + CONING_WIDTH]
    extrapolate, full_windows = counters[SETTING.extrapolate] != 0, counters[COUNT.window_count] + 1 >= 2 * window
    entry = history[head]
    new_fixes = 0
    for n in range(n_runs):
        s, out = state[n], out_f[n]
        # the physics, steps 1-3: reference.rotation_vector, reference.body_velocity_increment,
        # reference.specific_force_increment_i, reference.attitude_update, reference.translate
        p0, p1, p2, b0, b1, b2 = compensate_run(code, c1, c2, stored, d_theta, d_nu, coning, n)
        q0, q1, q2, q3 = s[STATE.q], s[STATE.q + 1], s[STATE.q + 2], s[STATE.q + 3]
        dv_sf_i = _specific_force_increment_i(q0, q1, q2, q3, b0, b1, b2)
        q = _attitude_update(q0, q1, q2, q3, p0, p1, p2)
        v_before = (s[STATE.v], s[STATE.v + 1], s[STATE.v + 2])
        (r0, r1, r2, u0, u1, u2, g0, g1, g2, passes) = translate_run(
            s[STATE.r], s[STATE.r + 1], s[STATE.r + 2], v_before[0], v_before[1], v_before[2],
            s[STATE.g], s[STATE.g + 1], s[STATE.g + 2], dv_sf_i[0], dv_sf_i[1], dv_sf_i[2],
            dt, order, tolerance, max_iterations)
        r, v, g = (r0, r1, r2), (u0, u1, u2), (g0, g1, g2)
        # the bookkeeping
        _store_state(s, r, v, g, q)
        _push_entry(entry, n, r, v, g, dv_sf_i, q)
        # the rate window's ring, its mean, carried to its end
        base = STATE.window + 3 * slot
        s[base], s[base + 1], s[base + 2] = d_theta[n, 0], d_theta[n, 1], d_theta[n, 2]
        o = OUT_F.omega_ib_b
        _mean_rate(s, window, window_dt, out, o)
        if extrapolate:
            out[o], out[o + 1], out[o + 2] = rate_at_window_end(
                out[o], out[o + 1], out[o + 2], s, STATE.window + 3 * window + slot, window_dt, full_windows)
        _state_outputs(out, r, v, v_before, (p0, p1, p2), q, dt, t_imu)
        out_i[n, OUT_I.loop_iterations] = passes
        new_fixes += _fix_arrived(counters, n, fix_count[n])
    counters[COUNT.stored] = min(stored + 1, 2)
    counters[COUNT.window_count] += 1
    counters[COUNT.head] = head
    counters[COUNT.count] = min(counters[COUNT.count] + 1, capacity)
    shared[SHARED.epoch] = t_imu
    return (NEW_FIX if new_fixes else STEPPED) | (FIX_DUE if shared[SHARED.next_fix] <= t_imu + EPOCH_TOLERANCE else 0)


@kernel
def strapdown_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:func:`step_kernel` as a tick kernel (:mod:`insfmu.fmi.ticks`) on the flat inputs
    ``x_f``, ``x_i``: ``state`` = (the input columns of dtheta_b, dv_b, t_imu (float) and
    fix_count (int); the kernel's state, counters, history). Its status: STEPPED, or a fix
    (:data:`NEW_FIX`, :data:`FIX_DUE`, the interval stepped) or a refusal for
    :meth:`StrapdownBlock.finish`."""
    columns = state[0]
    d_theta, d_nu = columns[0], columns[1]
    return step_kernel(x_f[:, d_theta:d_theta + 3], x_f[:, d_nu:d_nu + 3], x_f[:, columns[2]], x_i[:, columns[3]],
                       state[1], state[2], state[3], y_f, y_i)


def _runs_of(values, n_runs: int, size: int | None, dtype) -> np.ndarray:
    """``values`` as an (N, size) or (N,) array of ``dtype``, without a copy if it is one."""
    shape = (n_runs,) if size is None else (n_runs, size)
    if type(values) is np.ndarray and values.dtype == dtype and values.shape == shape:
        return values
    return np.asarray(values).reshape(shape).astype(dtype)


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
    outputs : PortArrays, optional
        Where to write the outputs (:data:`OUTPUTS`, in place; the Ports' arrays); new by
        default.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, t_start: float = 0.0,
                 t_stop: float | None = None, outputs: PortArrays | None = None):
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
        order = check_order(str(p["coning"]))
        self.history_duration = history_duration
        self.rate_window = window = int(p["rate_window"])
        if self.rate_window < 1:
            raise ValueError(f"strapdown parameter rate_window={self.rate_window}: give at least 1 interval")

        # the step kernel's arrays (layouts: STATE, SHARED, SETTING, COUNT, RUN)
        self.kernel_state = np.zeros((n + 1, STATE.window + 4 * window))
        self.state, self.shared = self.kernel_state[:n], self.kernel_state[n, :SHARED.window_dt + window]
        self.r_i, self.v_i, self.g_i, self.q_bi = (self.state[:, STATE.span(field)] for field in ("r", "v", "g", "q"))
        self.counters = np.zeros(RUNS + RUN.size * n, dtype=np.int64)
        self.runs = self.counters[RUNS:].reshape(n, RUN.size)
        self.coning = ConingSculling(order, n, self.state[:, STATE.span("coning")],
                                     self.counters[COUNT.span("stored")])
        self.shared[[SHARED.c1, SHARED.c2, SHARED.tolerance, SHARED.epoch, SHARED.next_fix]] = (
            self.coning.c1, self.coning.c2, self.tolerance, float(t_start), math.inf)
        self.counters[[SETTING.code, SETTING.gravity, SETTING.max_iterations, SETTING.window_size,
                       SETTING.extrapolate]] = (self.coning.code, self.gravity_order, self.max_iterations, window,
                                                bool(p["rate_extrapolation"]))
        self.history: History | None = None   # sized at the first interval, from Δt
        self._history_table = np.zeros((0, ROW.entries + ENTRY_COLUMNS.size * n))   # the kernel's, until then
        self.out = outputs if outputs is not None else PortArrays(
            {name: Port(size, kind) for name, (size, kind) in OUTPUTS.items()}, n)
        self.outputs = self.out.views
        self.out_f, self.out_i = self.out.flat[float], self.out.flat[int]
        check_columns("Strapdown outputs", {name: self.out.column[name] for name in OUTPUTS}, _OUT)
        self.hybridisation = self._hybridisation(p, n, float(t_start))

        r0 = vector_parameter(p, "initial_r_i", 3, n) + vector_parameter(p, "initial_r_error_i", 3, n)
        v0 = vector_parameter(p, "initial_v_i", 3, n) + vector_parameter(p, "initial_v_error_i", 3, n)
        q0 = vector_parameter(p, "initial_q_bi", 4, n)
        norm = np.linalg.norm(q0, axis=-1, keepdims=True)
        if np.any(norm == 0):
            raise ValueError("strapdown parameters initial_q_bi[1..4] are all zero: give a unit quaternion")
        attitude_error = vector_parameter(p, "initial_attitude_error_b", 3, n)
        self.q_bi[...] = quat_multiply(quat_of_rotation_vector(-attitude_error), q0 / norm)
        self.r_i[...], self.v_i[...] = r0, v0
        self.g_i[...] = self.gravity(r0)
        self._start_history_entry = (self.t, r0.copy(), v0.copy(), self.g_i.copy(), self.q_bi.copy())
        out = self.outputs
        out["q_bi"][...] = self.q_bi
        out["euler"][...] = euler_zyx(self.q_bi, out["euler"][:, 0])
        out["t"][...] = self.t
        self._set_state_outputs()

    def _hybridisation(self, p: Mapping, n_runs: int, t_start: float) -> Hybridisation:
        """The GNSS hybridisation of the parameters ``p`` (the uncoupled designs)."""
        t_v = float(p["t_velocity_update"])
        if not math.isfinite(t_v):   # a time past the stop (or before the start) is not an error
            raise ValueError(f"strapdown parameter t_velocity_update={t_v!r} s: give a finite time (the velocity "
                             f"updates start at the first fix past it)")
        return Hybridisation(str(p["hybridisation"]), bool(p["velocity_update"]), t_v,
                             int(p["velocity_update_fixes"]), n_runs, t_start, self.repropagate, self.gravity)

    # -- mechanisation -----------------------------------------------------------------
    def gravity(self, r_i: np.ndarray) -> np.ndarray:
        """Navigation gravity, zonal to ``gravity_order`` (:func:`insfmu.physics.earth.gravity_i`)."""
        return gravity_i(r_i, self.gravity_order)

    def repropagate(self, history: History, slots: np.ndarray) -> None:
        """The history's entries after ``slots[0]`` through ``slots[-1]`` propagated again from
        it (module docstring, step 3; :func:`repropagate_kernel`), each run until its own r_k settles."""
        repropagate_kernel(history.table, np.ascontiguousarray(slots, dtype=np.int64), self.gravity_order,
                           self.tolerance, self.max_iterations)

    # -- the block -----------------------------------------------------------------------
    def outputs_at_start(self) -> dict[str, np.ndarray]:
        """Outputs at the start time (the initial state; zero increments and rates)."""
        return self.outputs

    @property
    def t(self) -> float:
        """Epoch of the navigation state [s]."""
        return float(self.shared[SHARED.epoch])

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
        n = self.n_runs
        count = self.runs[:, RUN.last_count] if fix is None else _runs_of(fix["fix_count"], n, None, np.int64)
        self.advance(_runs_of(d_theta_b, n, 3, np.float64), _runs_of(d_nu_b, n, 3, np.float64),
                     np.array([float(t_imu)]), count, fix)
        return self.outputs

    def advance(self, d_theta_b: np.ndarray, d_nu_b: np.ndarray, t_imu: np.ndarray, fix_count: np.ndarray,
                fix: Mapping[str, np.ndarray] | None) -> None:
        """:meth:`step` on the inputs as the Ports hold them: ``d_theta_b``, ``d_nu_b`` (N, 3)
        and ``fix_count`` (N,) arrays (others are converted), ``t_imu`` an array whose first
        element is the epoch; ``fix`` holds the other fix inputs (read when a fix is new).
        Raises ValueError, changing nothing, on a gap (increments missed) or an epoch that
        went back."""
        self._advance(d_theta_b, d_nu_b, t_imu, fix_count, fix)

    def _advance(self, d_theta_b: np.ndarray, d_nu_b: np.ndarray, t_imu: np.ndarray, fix_count: np.ndarray,
                 fix: Mapping[str, np.ndarray] | None) -> None:
        status = step_kernel(d_theta_b, d_nu_b, t_imu, fix_count, self.kernel_state, self.counters,
                             self._history_table, self.out_f, self.out_i)
        if status != STEPPED:
            self.finish(status, d_theta_b, d_nu_b, t_imu, fix_count, fix)

    def tick_state(self, columns: np.ndarray) -> tuple:
        """The ``state`` of :func:`strapdown_tick`, the inputs at ``columns`` (dtheta_b, dv_b,
        t_imu in the float array, fix_count in the int one)."""
        return columns, self.kernel_state, self.counters, self._history_table

    def finish(self, status: int, d_theta_b: np.ndarray, d_nu_b: np.ndarray, t_imu: np.ndarray,
               fix_count: np.ndarray, fix: Mapping[str, np.ndarray] | None) -> None:
        """What :meth:`advance` does once :func:`step_kernel` returned ``status`` (not
        :data:`STEPPED`) on these inputs: the fixes (NEW_FIX, FIX_DUE: the kernel stepped),
        or the kernel called again, or the error (the kernel did nothing)."""
        n = self.n_runs
        if status == BAD_INPUTS:
            return self._advance(_runs_of(d_theta_b, n, 3, np.float64), _runs_of(d_nu_b, n, 3, np.float64),
                                np.array([float(np.asarray(t_imu).flat[0])]),
                                _runs_of(fix_count, n, None, np.int64), fix)
        if status == NO_HISTORY:
            self._make_history(float(t_imu[0]) - self.t)
            return self._advance(d_theta_b, d_nu_b, t_imu, fix_count, fix)
        if status == GAP:
            period = float(self.shared[SHARED.period])
            raise ValueError(f"Strapdown: t_imu went from {self.t!r} to {float(t_imu[0])!r} s, an interval of "
                             f"{float(t_imu[0]) - self.t!r} s, but the increments cover one period of "
                             f"{period!r} s: samples were missed; step the Strapdown at least every {period!r} s "
                             f"(the rate of its increments source)")
        if status == BACKWARD:
            raise ValueError(f"Strapdown: the input epoch t_imu={float(t_imu[0])!r} s is before the state's "
                             f"epoch {self.t!r} s (or NaN): connect t_imu to the epoch of the increments "
                             f"(SensorCorrection.t)")
        if status == NOT_ADVANCED:
            self.outputs["loop_iterations"][...] = 0
            self.runs[:, RUN.new] = (fix_count != self.runs[:, RUN.last_count]) & (fix_count > 0)
            self.runs[:, RUN.last_count] = fix_count
            new = self.runs[:, RUN.new].any()
        else:
            new = status & NEW_FIX
        if new:
            self._receive(fix)
        hybridisation = self.hybridisation
        if self.history is not None and hybridisation.update(self.history, self.t):
            self._take_newest()
        self.shared[SHARED.next_fix] = hybridisation.next_due()

    def _take_newest(self) -> None:
        """The state from the history's newest entry, after a GNSS update re-propagated it."""
        newest = self.history.newest
        self.r_i[...] = self.history.r[newest]
        self.v_i[...] = self.history.v[newest]
        self.g_i[...] = self.history.g[newest]
        self._set_state_outputs()

    def _make_history(self, dt: float) -> None:
        self.shared[SHARED.period] = dt
        capacity = int(np.ceil(self.history_duration / dt)) + 2
        self.history = History(capacity, self.n_runs, self.counters[COUNT.head:COUNT.count + 1])
        self._history_table = self.history.table
        t0, r0, v0, g0, q0 = self._start_history_entry
        self.history.push(t0, r0, v0, g0, np.zeros_like(r0), q0)

    def _receive(self, fix: Mapping[str, np.ndarray]) -> None:
        """Queue the new fixes (``runs[:, RUN.new]``) with the hybridisation."""
        new = self.runs[:, RUN.new].astype(bool)
        epochs = np.asarray(fix["fix_t"], dtype=float).reshape(self.n_runs)[new]
        if np.ptp(epochs) > EPOCH_TOLERANCE:
            raise ValueError(f"new GNSS fixes of different epochs {sorted(set(epochs))} in one step: the runs "
                             f"of a block share the fix schedule")
        arrival = float(np.max(np.asarray(fix["fix_arrival_t"], dtype=float).reshape(self.n_runs)[new]))
        valid = new & np.asarray(fix["fix_valid"]).reshape(self.n_runs).astype(bool)
        self.hybridisation.receive(Fix(float(epochs[0]), arrival,
                                       np.asarray(fix["fix_r_i"], dtype=float).reshape(self.n_runs, 3).copy(),
                                       np.asarray(fix["fix_v_i"], dtype=float).reshape(self.n_runs, 3).copy(),
                                       valid))

    def _set_state_outputs(self) -> None:
        """Copy the position, velocity and the hybridisation diagnostics (at the start and
        after a GNSS update; the step kernel writes the rest)."""
        out = self.outputs
        out["r_i"][...] = self.r_i
        out["v_i"][...] = self.v_i
        h = self.hybridisation
        out["fixes_used"][...] = h.fixes_used
        out["velocity_updates"][...] = h.velocity_updates
        out["last_correction_r"][...] = h.last_correction_r
        out["last_correction_v"][...] = h.last_correction_v
        out["fix_latency"][...] = h.last_latency
