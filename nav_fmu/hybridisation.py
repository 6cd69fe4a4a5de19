"""Uncoupled INS-GNSS hybridisation: position resets at the fix epoch, velocity from them.

The three designs of the source (Laguna Benet 2014, §6.5; DESIGN §6), for N runs:

1. **position update** (``position``): the fix measured at t_m arrives at t_u ≥ t_m.
   The INS keeps its history (epochs, position, velocity, gravity and the specific-force
   velocity increment of every interval: :class:`History`); the innovation is taken at
   the fix epoch,

       y = r_fix(t_m) − r_ins(t_m)

   (r_ins at t_m by cubic Hermite interpolation between the two history epochs around
   it, or the epoch itself when t_m is on the INS grid), the position at t_m is reset,
   r_ins(t_m) ← r_ins(t_m) + y, and the translation is re-propagated over the stored
   intervals from t_m to t_u. The attitude does not change (it is not corrected), so
   the stored ECI specific-force increments are still valid and only the
   position-velocity-gravity loop is run again. What stays is the error accumulated
   between t_m and t_u (the latency effect).
2. **modified position update** (``modified``): adds an estimate of that accumulated
   error, extrapolated from the error increase since the last update: assuming the
   previous update (arrival t_u′) left no error, the error grew by y over t_m − t_u′,
   so over the latency t_u − t_m it grows by

       e = y (t_u − t_m) / (t_m − t_u′),   applied correction c = y + e.

   It is exact for an error growing at a constant rate and over-corrects whenever the
   rate drops after the last update — at every velocity update (design 3 changes the
   velocity at t_m, the extrapolation still uses the old rate), after a shock, and on
   GNSS noise, which it amplifies by 1 + (t_u − t_m)/(t_m − t_u′). The source found it
   over-corrects and kept design 1.
3. **velocity update** (``velocity_update``, with 1 or 2): from each fix epoch on or
   after t_v (``t_velocity_update``, 137 s by default), the velocity error is estimated
   from the growth of the position error since the previous fix,

       δv_j = (y_j + s_{j−1}) / (t_m,j − t_m,j−1),

   with s_{j−1} = r_ins − r_fix just after the previous correction (zero for design 1,
   the extrapolation e for design 2); every ``velocity_update_fixes`` (4) estimates
   their mean is added to the velocity at the current fix epoch, before the
   re-propagation.

The velocity fix (``fix_v_i``) is not used by these designs (the source derives the
velocity correction from the position corrections); it is there for the error-state
filter of a later issue. A fix that is not valid is ignored; a fix whose epoch is ahead of the INS (possible
under a Jacobi master) waits until the INS reaches it (source §6.5.1: "the GNSS data
can be saved until the corresponding INS data arrives"). A fix older than the history
is an error that names ``history_duration``.

Runs share the INS epochs; each run has its own fixes, validity and bookkeeping.

Public: :data:`HYBRIDISATION_MODES`, :data:`EPOCH_TOLERANCE`, :data:`ROW`, :data:`ENTRY_COLUMNS`,
:class:`History`, :class:`Fix`,
:class:`Hybridisation`, :func:`hermite_position`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from insfmu.numerics.layout import layout

HYBRIDISATION_MODES = ("free", "position", "modified")
#: two epochs closer than this [s] are the same epoch
EPOCH_TOLERANCE = 1e-9
#: a row of :attr:`History.table`: the epoch, then the runs' entries, ENTRY_COLUMNS.size columns each
ROW = layout("HistoryRow", ("time", 1), ("entries", 0))
#: a run's entry: r_k, v_k, g_k, Δv_sf,k, q_bi(t_k) (the attitude, for the error-state filter: :mod:`nav_fmu.ekf`)
ENTRY_COLUMNS = layout("HistoryEntry", ("r", 3), ("v", 3), ("g", 3), ("dv", 3), ("q", 4))


@dataclass
class Fix:
    """A GNSS fix for N runs: epoch ``t`` (t_m) [s], the epoch it reaches the navigation
    ``arrival`` [s] (earlier than ``t``: on receipt), ECI ``r_i``, ``v_i`` (N, 3),
    ``valid`` (N,)."""

    t: float
    arrival: float
    r_i: np.ndarray
    v_i: np.ndarray
    valid: np.ndarray

    @property
    def due(self) -> float:
        """The INS epoch from which the fix is applied: its epoch, or its arrival if later."""
        return max(self.t, self.arrival)


class History:
    """The last ``capacity`` INS epochs of N runs, in a ring buffer.

    Entry k holds the epoch t_k, the state r_k, v_k, the gravity g_k = g(r_k), the
    ECI specific-force velocity increment Δv_sf,k of the interval (t_{k−1}, t_k] and the
    attitude q_bi(t_k): the views ``t`` (capacity,), ``r``, ``v``, ``g``, ``dv`` (capacity, N, 3)
    and ``q`` (capacity, N, 4) of one array ``table`` (capacity, 1 + 16 N), a row per entry
    (:data:`ROW`): t_k, then each run's r, v, g, Δv_sf, q (:data:`ENTRY_COLUMNS`, from
    ``ROW.entries + ENTRY_COLUMNS.size·n``), so
    that the Strapdown's step kernel pushes an entry in place (into ``table`` and ``index``
    = [head, count]; :meth:`push` is the same from Python).

    Parameters
    ----------
    capacity, n_runs : int
    index : int array (2,), optional
        Where to keep [head, count] (a view of the caller's counters); new by default.
    """

    def __init__(self, capacity: int, n_runs: int, index: np.ndarray | None = None):
        self.capacity = int(capacity)
        self.table = np.zeros((self.capacity, ROW.entries + n_runs * ENTRY_COLUMNS.size))
        self.t = self.table[:, ROW.time]
        self.t[:] = np.nan
        self.data = self.table[:, ROW.entries:].reshape(self.capacity, n_runs, ENTRY_COLUMNS.size)   # a view
        self.r, self.v, self.g, self.dv, self.q = (self.data[..., ENTRY_COLUMNS.span(field)]
                                                   for field in ("r", "v", "g", "dv", "q"))
        self.index = np.zeros(2, dtype=np.int64) if index is None else index
        self.index[:] = (-1, 0)

    @property
    def head(self) -> int:
        """Slot of the newest entry (−1 before the first)."""
        return int(self.index[0])

    @property
    def count(self) -> int:
        return int(self.index[1])

    def push(self, t: float, r: np.ndarray, v: np.ndarray, g: np.ndarray, dv: np.ndarray, q: np.ndarray) -> None:
        head = (self.head + 1) % self.capacity
        self.t[head] = t
        self.r[head] = r
        self.v[head] = v
        self.g[head] = g
        self.dv[head] = dv
        self.q[head] = q
        self.index[:] = (head, min(self.count + 1, self.capacity))

    def slots(self) -> np.ndarray:
        """Slots from the oldest entry to the newest."""
        return (self.head - self.count + 1 + np.arange(self.count)) % self.capacity

    @property
    def newest(self) -> int:
        return self.head

    def fix_slots(self, fix_t: float, now: float, earliest: float | None = None) -> tuple[np.ndarray, int]:
        """The slots oldest first and the index in them of the first epoch at or after the
        fix epoch ``fix_t`` (arrived at ``now``); a fix older than the history (or than
        ``earliest``, a filter's own epoch) refused, naming the parameter to raise."""
        slots = self.slots()
        times = self.t[slots]
        floor = times[0] if earliest is None else max(times[0], earliest)
        if fix_t < floor - EPOCH_TOLERANCE:
            beside = "" if earliest is None else f" or the filter's epoch ({earliest:.9g} s)"
            raise ValueError(f"GNSS fix of epoch t={fix_t:.9g} s arrives at t={now:.9g} s, older than the "
                             f"navigation history ({times[0]:.9g} s to {times[-1]:.9g} s){beside}: raise the "
                             f"strapdown parameter history_duration above the GNSS latency")
        return slots, int(np.searchsorted(times, fix_t - EPOCH_TOLERANCE))


class Hybridisation:
    """Position (and velocity) resets of the INS with GNSS fixes, for N runs.

    Parameters
    ----------
    mode : str
        ``free`` (fixes ignored), ``position`` or ``modified`` (designs 1 and 2).
    velocity_update : bool
        Design 3 on top of the position update.
    t_velocity_update : float
        t_v [s]: fixes with an epoch before it give no velocity estimate.
    velocity_update_fixes : int
        Estimates averaged per velocity update (4 in the source).
    n_runs : int
    t_start : float
        Start of the navigation (the "previous update" of the first fix).
    repropagate : callable
        ``repropagate(history, slots)``: the position-velocity-gravity loop run again over
        the history, from the entry ``slots[0]`` that a fix reset through ``slots[-1]``, in
        place (:meth:`nav_fmu.strapdown.StrapdownBlock.repropagate`).
    gravity : callable
        ``gravity(r) -> g``: the navigation gravity model.
    """

    def __init__(self, mode: str, velocity_update: bool, t_velocity_update: float,
                 velocity_update_fixes: int, n_runs: int, t_start: float,
                 repropagate: Callable, gravity: Callable):
        if mode not in HYBRIDISATION_MODES:
            raise ValueError(f"strapdown parameter hybridisation={mode!r}: valid modes are "
                             f"{', '.join(repr(m) for m in HYBRIDISATION_MODES)}")
        if velocity_update_fixes < 1:
            raise ValueError(f"strapdown parameter velocity_update_fixes={velocity_update_fixes}: "
                             f"give at least 1 fix per velocity update")
        self.mode = mode
        self.velocity_update = bool(velocity_update) and mode != "free"
        self.t_velocity_update = float(t_velocity_update)
        self.velocity_update_fixes = int(velocity_update_fixes)
        self.repropagate = repropagate
        self.gravity = gravity
        self.pending: list[Fix] = []
        n = n_runs
        self.previous_fix_t = np.full(n, np.nan)      # epoch of the last fix used, per run
        self.previous_offset = np.zeros((n, 3))        # s: r_ins − r_fix after that correction
        self.previous_update_t = np.full(n, float(t_start))   # arrival of the last update
        self.estimate_sum = np.zeros((n, 3))
        self.estimate_count = np.zeros(n, dtype=int)
        #: diagnostics, per run
        self.fixes_used = np.zeros(n, dtype=int)
        self.velocity_updates = np.zeros(n, dtype=int)
        self.last_correction_r = np.zeros((n, 3))
        self.last_correction_v = np.zeros((n, 3))
        self.last_latency = np.zeros(n)

    def receive(self, fix: Fix) -> None:
        """Queue a new fix (ignored in ``free`` mode)."""
        if self.mode != "free" and np.any(fix.valid):
            self.pending.append(fix)

    def next_due(self) -> float:
        """The INS epoch from which :meth:`update` has something to do (∞: nothing queued)."""
        return self.pending[0].due if self.pending else math.inf

    def update(self, history: History, now: float) -> bool:
        """Apply the queued fixes whose epoch and arrival the INS has reached
        (:attr:`Fix.due`); True if the state changed."""
        changed = False
        while self.pending and self.pending[0].due <= now + EPOCH_TOLERANCE:
            self._apply(history, self.pending.pop(0), now)
            changed = True
        return changed

    def _apply(self, history: History, fix: Fix, now: float) -> None:
        slots, k = history.fix_slots(fix.t, now)   # slots[k]: the first epoch ≥ t_m
        slot = slots[k]
        if abs(history.t[slot] - fix.t) <= EPOCH_TOLERANCE:
            r_at_fix = history.r[slot]
        else:
            r_at_fix = hermite_position(history, slots[k - 1], slot, fix.t)
        valid = fix.valid[:, None]
        y = np.where(valid, fix.r_i - r_at_fix, 0.0)
        latency = now - fix.t
        extra = np.zeros_like(y)
        if self.mode == "modified":
            growth_time = fix.t - self.previous_update_t
            ok = (growth_time > EPOCH_TOLERANCE)[:, None] & valid
            extra = np.where(ok, y * latency / np.where(growth_time > 0, growth_time, 1.0)[:, None], 0.0)
        correction_r = y + extra
        correction_v = np.zeros_like(y)
        if self.velocity_update and fix.t >= self.t_velocity_update - EPOCH_TOLERANCE:
            span = fix.t - self.previous_fix_t
            estimating = fix.valid & np.isfinite(span) & (span > EPOCH_TOLERANCE)
            estimate = (y + self.previous_offset) / np.where(estimating, span, 1.0)[:, None]
            self.estimate_sum += np.where(estimating[:, None], estimate, 0.0)
            self.estimate_count += estimating
            due = self.estimate_count >= self.velocity_update_fixes
            if np.any(due):
                mean = self.estimate_sum / np.maximum(self.estimate_count, 1)[:, None]
                correction_v = np.where(due[:, None], mean, 0.0)
                self.estimate_sum[due] = 0.0
                self.estimate_count[due] = 0
                self.velocity_updates += due
        # reset at the fix epoch, then re-propagate to now
        history.r[slot] += correction_r
        history.v[slot] += correction_v
        if np.any(correction_r):
            history.g[slot] = self.gravity(history.r[slot])
        self.repropagate(history, slots[k:])
        # bookkeeping, for the runs whose fix was valid
        used = fix.valid
        self.previous_fix_t = np.where(used, fix.t, self.previous_fix_t)
        self.previous_offset = np.where(used[:, None], extra, self.previous_offset)
        self.previous_update_t = np.where(used, now, self.previous_update_t)
        self.fixes_used += used
        self.last_correction_r = np.where(used[:, None], correction_r, self.last_correction_r)
        self.last_correction_v = np.where(used[:, None], correction_v, self.last_correction_v)
        self.last_latency = np.where(used, latency, self.last_latency)


def hermite_position(history: History, before: int, after: int, t: float) -> np.ndarray:
    """Position at ``t`` between two history epochs: cubic Hermite on r and v = ṙ."""
    t0, t1 = history.t[before], history.t[after]
    h = t1 - t0
    s = (t - t0) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return (h00 * history.r[before] + h10 * h * history.v[before]
            + h01 * history.r[after] + h11 * h * history.v[after])
