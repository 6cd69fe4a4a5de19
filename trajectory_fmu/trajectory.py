"""The Trajectory block: truth kinematics, specific force and running integrals for N runs.

Plain numpy, free of FMI (DESIGN §10); the slave ``trajectory_slave.py`` only copies its
outputs. The motion is chosen by the String parameter ``motion``:

==================  ============================================================
``aldebaran``       the mission profile (:mod:`trajectory_fmu.aldebaran`)
``stationary``      at rest on the rotating Earth (:class:`~trajectory_fmu.motions.Stationary`)
``rotation``        constant body rate (:class:`~trajectory_fmu.motions.ConstantRotation`)
``coning``          classical coning (:class:`~trajectory_fmu.motions.Coning`)
``sculling``        sculling (:class:`~trajectory_fmu.motions.Sculling`)
``circular_orbit``  Keplerian circular orbit (:class:`~trajectory_fmu.motions.CircularOrbit`)
``replay``          recorded data (:mod:`trajectory_fmu.replay`, file ``replay_file``)
==================  ============================================================

Outputs (arrays with the run axis first, :data:`OUTPUTS`): r_i, v_i, a_i (ECI), q_bi,
omega_ib_b, domega_ib_b, f_b = C_bi (a_i − g(r_i)) with the truth gravity of order
``gravity_order``, theta_b = ∫ω_ib_b dt and nu_b = ∫f_b dt from the start time
(:mod:`trajectory_fmu.increments`), dv_i = v_i(t) − v_i(t − h), the velocity change over
the last step (zero at the start; the reference of the navigation's velocity increment), and
phi_b, the body's turn over the last step as a rotation vector φ, q_bi(t) = q(−φ) ⊗
q_bi(t − h) (:func:`insfmu.physics.attitude.turn_between`; zero at the start; the reference of
the navigation's attitude increment). The quaternion's sign is kept continuous from one
output to the next (q and −q are the same attitude).

Parameters not given take their defaults from ``aldebaran.ssv`` beside this module
(:func:`default_parameters`); an unknown name is an error.

Speed: the truth has no inputs, so the block integrates the next steps ahead
(:meth:`~trajectory_fmu.increments.RunningIntegrals.steps`, about
:data:`LOOKAHEAD_POINTS` quadrature points in one evaluation of the motion) and
tabulates their output rows (the kernel :func:`tabulate_steps`); a step copies one row
into the output array the ports hand it. In the batch engine's compiled ticks
(:mod:`insfmu.fmi.ticks`) that copy is :func:`trajectory_tick`; Python integrates the next
table when it is used up.

Public: :class:`TrajectoryBlock`, :func:`default_parameters`, :func:`make_motion`,
:func:`replay_motion`, :func:`tabulate_steps`, :func:`serve_step`, :func:`trajectory_tick`, :data:`OUTPUTS`, :data:`COLUMNS`, :data:`ROW_WIDTH`,
:data:`DEFAULTS_FILE`, :data:`MOTIONS`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.fmi.ssv import read_parameter_set
from insfmu.numerics.jit import kernel
from insfmu.physics.attitude import turn_between
from insfmu.physics.earth import GRAVITY_ORDERS
from trajectory_fmu.aldebaran import AldebaranProfile
from trajectory_fmu.increments import RunningIntegrals
from trajectory_fmu.motions import (
    CircularOrbit, Coning, ConstantRotation, Kinematics, Motion, Sculling, Stationary, specific_force_b)
from trajectory_fmu.replay import Replay

DEFAULTS_FILE = Path(__file__).resolve().parent / "aldebaran.ssv"
#: output name → number of components
OUTPUTS = {"r_i": 3, "v_i": 3, "a_i": 3, "q_bi": 4, "omega_ib_b": 3, "domega_ib_b": 3,
           "f_b": 3, "theta_b": 3, "nu_b": 3, "dv_i": 3, "phi_b": 3}
#: first column of each output in a row of outputs (:class:`TrajectoryBlock`)
COLUMNS = {name: sum(list(OUTPUTS.values())[:k]) for k, name in enumerate(OUTPUTS)}
#: a row: the outputs, then the epoch t
ROW_WIDTH = sum(OUTPUTS.values()) + 1
R_I, V_I, A_I, Q_BI, OMEGA, DOMEGA, F_B, THETA, NU, DV, PHI = COLUMNS.values()
#: relative difference allowed between a step's start and the previous step's end
STEP_TIME_TOLERANCE = 1e-9
#: the block's clock (float array): the end of the last step (nan before the start), then
#: the steps integrated ahead: the first one's start, their length, how many, the next one
C_TIME, C_T0, C_H, C_M, C_K = range(5)
#: what :func:`serve_step` did: served the step; the step is not the table's next one
#: (integrate ahead, then serve it); the step does not start where the last one ended;
#: no start yet
SERVED, OFF_TABLE, NOT_CONTIGUOUS, NOT_STARTED = range(4)
#: quadrature points integrated ahead in one evaluation of the motion (see increments.py):
#: the evaluation's fixed cost (its numpy and kernel calls) is spread over them (the figures
#: for 2000 and 8000 points: BENCHMARKS.md, session 4).
#: Speed only, to the last bits: numpy's vectorised functions may round an element
#: differently with its place in the array (1.9e-12 relative at most, over 0-400 s of
#: the default scenario, between 2000 and 8000).
LOOKAHEAD_POINTS = 8000
#: at most this many rows (steps × runs) in the table of steps integrated ahead, which
#: takes 8 ROW_WIDTH bytes a row: 140 MiB for the 500 runs of a batch worker
LOOKAHEAD_ROWS = 500_000


def replay_motion(parameters: Mapping, n_runs: int) -> Replay:
    """The replay of ``replay_file`` in the format of ``replay_frame`` and ``replay_angle_unit``,
    the Earth rotation angle ``earth_rotation_angle0`` at t = 0 (one truth for all runs)."""
    angle0 = np.unique(np.asarray(parameters["earth_rotation_angle0"], dtype=float))
    if angle0.size != 1:
        raise ValueError(f"trajectory parameter earth_rotation_angle0: the replay is one truth for all runs, "
                         f"give one value (not {angle0.size} different ones)")
    return Replay(parameters["replay_file"], n_runs, frame=parameters["replay_frame"],
                  angle_unit=parameters["replay_angle_unit"], angle0=float(angle0[0]),
                  attitude_check=bool(parameters["replay_attitude_check"]))


MOTIONS = {
    "aldebaran": AldebaranProfile,
    "stationary": Stationary,
    "rotation": ConstantRotation,
    "coning": Coning,
    "sculling": Sculling,
    "circular_orbit": CircularOrbit,
    "replay": replay_motion,
}


def default_parameters() -> dict:
    """A fresh copy of the default parameter set (``aldebaran.ssv``)."""
    return read_parameter_set(DEFAULTS_FILE)


def make_motion(parameters: Mapping, n_runs: int) -> Motion:
    """The motion named by ``parameters["motion"]``."""
    name = parameters["motion"]
    if name not in MOTIONS:
        raise ValueError(f"trajectory parameter motion={name!r}: valid motions are {', '.join(MOTIONS)}")
    if name == "replay" and not parameters["replay_file"]:
        raise ValueError("motion 'replay' needs the parameter replay_file (a CSV path)")
    return MOTIONS[name](parameters, n_runs)


class TrajectoryBlock:
    """Truth source of the chain for ``n_runs`` runs.

    Parameters
    ----------
    parameters : mapping
        Parameter values by name (scalars shared by all runs, or Real arrays of shape
        (n_runs,)); missing names take the defaults of ``aldebaran.ssv``.
    n_runs : int
    row : array (n_runs, :data:`ROW_WIDTH`), optional
        Where the block keeps its outputs (the ports hand their flat output array): the
        outputs in :data:`OUTPUTS` order, element by element, then the epoch ``t``; the
        block allocates its own when it is not given. ``outputs`` holds the named views.

    Steps are served from a table of the steps integrated ahead (:meth:`_integrate_ahead`):
    a step checks its times and copies one row of the table into ``row``.
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1, row: np.ndarray | None = None):
        defaults = default_parameters()
        unknown = sorted(set(parameters) - set(defaults))
        if unknown:
            raise ValueError(f"unknown trajectory parameter(s) {', '.join(unknown)}; "
                             f"valid names are listed in {DEFAULTS_FILE}")
        self.parameters = {**defaults, **parameters}
        order = int(self.parameters["gravity_order"])
        if order not in GRAVITY_ORDERS:
            raise ValueError(f"gravity_order={order}: valid orders are {GRAVITY_ORDERS}")
        self.n_runs = n_runs
        self.gravity_order = order
        self.motion = make_motion(self.parameters, n_runs)
        self.integrals = RunningIntegrals(self.motion, order, int(self.parameters["quadrature_nodes"]),
                                          float(self.parameters["quadrature_max_interval"]),
                                          int(self.parameters["quadrature_lobatto_nodes"]))
        if row is None:
            row = np.zeros((n_runs, ROW_WIDTH))
        if row.shape != (n_runs, ROW_WIDTH):
            raise ValueError(f"trajectory: the output row has shape {row.shape}, not {(n_runs, ROW_WIDTH)}")
        self.row = row
        self.outputs = {name: row[:, first:first + OUTPUTS[name]] for name, first in COLUMNS.items()}
        self.clock = np.array([np.nan, np.nan, np.nan, 0.0, 0.0])  # C_TIME…C_K
        self._table = np.empty((n_runs, 0, ROW_WIDTH))  # output rows of the steps integrated ahead (N, m, …)

    @property
    def time(self) -> float:
        """End of the last step (set by outputs_at_start; nan before)."""
        return float(self.clock[C_TIME])

    def outputs_at_start(self, t_start: float = 0.0) -> dict[str, np.ndarray]:
        """Outputs at ``t_start``, where the running integrals are zero."""
        kinematics = self.motion.evaluate(t_start)
        self.clock[C_TIME] = float(t_start)
        for name, value in kinematics._asdict().items():
            self.outputs[name][...] = value
        self.outputs["f_b"][...] = specific_force_b(kinematics, self.gravity_order)
        self.outputs["theta_b"][...] = 0.0
        self.outputs["nu_b"][...] = 0.0
        self.outputs["dv_i"][...] = 0.0
        self.outputs["phi_b"][...] = 0.0
        self.row[:, ROW_WIDTH - 1] = self.time
        self.clock[C_M] = 0  # integrate ahead at the first step
        return self.outputs

    def step(self, t: float, h: float) -> dict[str, np.ndarray]:
        """Advance from ``t`` to ``t + h``: outputs at ``t + h`` (the arrays are updated in place).

        The integrals run from the end of the previous step, so that steps neither overlap
        nor leave gaps when ``t`` differs from the previous ``t + h`` by a rounding error;
        a larger difference is an error.
        """
        status = serve_step(self._table, self.clock, self.row, t, h)
        if status == OFF_TABLE:
            self._integrate_ahead(h)
            status = serve_step(self._table, self.clock, self.row, t, h)
        if status == NOT_STARTED:
            raise ValueError("trajectory: call outputs_at_start before the first step")
        if status == NOT_CONTIGUOUS:
            raise ValueError(f"trajectory step starts at t={t!r} but the block is at {self.time!r}; "
                             f"steps must follow each other")
        if status != SERVED:  # the table just integrated must hold the step
            raise RuntimeError(f"trajectory: the steps integrated ahead from {self.time!r} s do not serve "
                               f"[{t!r}, {t + h!r}] s")
        return self.outputs

    def tick_state(self) -> tuple:
        """The ``state`` of :func:`trajectory_tick`: the table of the steps integrated ahead, the clock."""
        return self._table, self.clock

    def _integrate_ahead(self, h: float) -> None:
        """Integrate the next m steps of length ``h`` from ``self.time`` (m as many as
        :data:`LOOKAHEAD_POINTS` quadrature points and :data:`LOOKAHEAD_ROWS` allow, at
        least one, at most up to the end of the motion) and tabulate their outputs (:func:`tabulate_steps`)."""
        points_per_step = self.integrals.points_per_step(h)
        m = int(min(max(LOOKAHEAD_POINTS // points_per_step, 1), max(LOOKAHEAD_ROWS // self.n_runs, 1),
                    np.floor((self.motion.t_end - self.time) / h + 1e-9)))
        if m < 1:
            d_theta, d_nu, kinematics, f_b = self.integrals.step(self.time, self.time + h)
            d_theta, d_nu, f_b = d_theta[:, None], d_nu[:, None], f_b[:, None]
            kinematics = Kinematics(*(x[:, None] for x in kinematics))
            m = 1
        else:
            d_theta, d_nu, kinematics, f_b = self.integrals.steps(self.time, h, m)
        self._table = np.empty((self.n_runs, m, ROW_WIDTH))
        tabulate_steps(self._table, self.row, d_theta, d_nu, *kinematics, f_b)
        self.clock[C_T0:] = self.time, h, m, 0


@kernel
def serve_step(table, clock, row, t, h):
    """The step [t, t + h] from ``table`` (N, m, ROW_WIDTH), the steps integrated ahead:
    if t is the end of the last step (``clock[C_TIME]``, to :data:`STEP_TIME_TOLERANCE`)
    and the table's next step k starts there with length h, ``row`` (N, ROW_WIDTH) ← its
    rows, with the epoch t + h (the step's end as the master gave it) in the last column,
    and the clock moves on. Returns :data:`SERVED`, else what it lacks (nothing changed)."""
    time = clock[C_TIME]
    if not abs(t - time) <= STEP_TIME_TOLERANCE * max(1.0, abs(t)):
        return NOT_STARTED if time != time else NOT_CONTIGUOUS
    k = int(clock[C_K])
    start = clock[C_T0] + clock[C_H] * k
    if not (k < clock[C_M] and h == clock[C_H] and abs(time - start) <= STEP_TIME_TOLERANCE * max(1.0, abs(start))):
        return OFF_TABLE
    epoch = t + h
    clock[C_K], clock[C_TIME] = k + 1, epoch
    for n in range(row.shape[0]):
        for j in range(ROW_WIDTH - 1):
            row[n, j] = table[n, k, j]
        row[n, ROW_WIDTH - 1] = epoch
    return SERVED


@kernel
def trajectory_tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    """:func:`serve_step` as a tick kernel (:mod:`insfmu.fmi.ticks`): ``state`` = (table,
    clock), the outputs' flat float array ``y_f`` the row."""
    return serve_step(state[0], state[1], y_f, t, h)


@kernel(allocates=True)
def tabulate_steps(table, row, d_theta, d_nu, r_i, v_i, a_i, q_bi, omega_ib_b, domega_ib_b, f_b):
    """The output rows (N, m, :data:`ROW_WIDTH`) of m consecutive steps from the outputs
    ``row`` (N, ROW_WIDTH) before them, given each step's increments (Δθ_b, Δν_b) and
    end state (N, m, ...): θ_b and ν_b accumulate the increments one step after the
    other (θ ← θ + Δθ); dv_i = v_i − v_i of the step before, phi_b the turn from the step
    before's attitude (:func:`~insfmu.physics.attitude.turn_between`); the quaternion's sign is
    flipped where it would turn against the step before (q·q_previous < 0), so that it
    stays continuous. The epoch column is left to the step (:func:`serve_step`)."""
    n_runs, m = table.shape[0], table.shape[1]
    previous = np.empty(ROW_WIDTH)
    for n in range(n_runs):
        for j in range(ROW_WIDTH):
            previous[j] = row[n, j]
        for k in range(m):
            for j in range(3):
                table[n, k, R_I + j] = r_i[n, k, j]
                table[n, k, V_I + j] = v_i[n, k, j]
                table[n, k, A_I + j] = a_i[n, k, j]
                table[n, k, OMEGA + j] = omega_ib_b[n, k, j]
                table[n, k, DOMEGA + j] = domega_ib_b[n, k, j]
                table[n, k, F_B + j] = f_b[n, k, j]
                table[n, k, THETA + j] = previous[THETA + j] + d_theta[n, k, j]
                table[n, k, NU + j] = previous[NU + j] + d_nu[n, k, j]
                table[n, k, DV + j] = v_i[n, k, j] - previous[V_I + j]
            dot = ((q_bi[n, k, 0] * previous[Q_BI] + q_bi[n, k, 1] * previous[Q_BI + 1])
                   + q_bi[n, k, 2] * previous[Q_BI + 2]) + q_bi[n, k, 3] * previous[Q_BI + 3]
            for j in range(4):
                table[n, k, Q_BI + j] = -q_bi[n, k, j] if dot < 0 else q_bi[n, k, j]
            table[n, k, PHI], table[n, k, PHI + 1], table[n, k, PHI + 2] = turn_between(
                previous[Q_BI], previous[Q_BI + 1], previous[Q_BI + 2], previous[Q_BI + 3],
                q_bi[n, k, 0], q_bi[n, k, 1], q_bi[n, k, 2], q_bi[n, k, 3])
            for j in range(ROW_WIDTH):
                previous[j] = table[n, k, j]
