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
the last step (zero at the start; the reference of the navigation's velocity increment). The quaternion's sign is kept continuous from one
output to the next (q and −q are the same attitude).

Parameters not given take their defaults from ``aldebaran.ssv`` beside this module
(:func:`default_parameters`); an unknown name is an error.

Public: :class:`TrajectoryBlock`, :func:`default_parameters`, :func:`make_motion`,
:data:`OUTPUTS`, :data:`DEFAULTS_FILE`, :data:`MOTIONS`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from insfmu.earth import GRAVITY_ORDERS
from insfmu.ssv import read_parameter_set
from trajectory_fmu.aldebaran import AldebaranProfile
from trajectory_fmu.increments import RunningIntegrals
from trajectory_fmu.motions import (CircularOrbit, Coning, ConstantRotation, Kinematics, Motion,
                                    Sculling, Stationary, specific_force_b)
from trajectory_fmu.replay import Replay

DEFAULTS_FILE = Path(__file__).resolve().parent / "aldebaran.ssv"
#: output name → number of components
OUTPUTS = {"r_i": 3, "v_i": 3, "a_i": 3, "q_bi": 4, "omega_ib_b": 3, "domega_ib_b": 3,
           "f_b": 3, "theta_b": 3, "nu_b": 3, "dv_i": 3}
#: relative difference allowed between a step's start and the previous step's end
STEP_TIME_TOLERANCE = 1e-9
#: quadrature points integrated ahead in one evaluation of the motion (speed only: see
#: increments.py; a few thousand points cost about as much per call as a few)
LOOKAHEAD_POINTS = 2000
MOTIONS = {
    "aldebaran": AldebaranProfile,
    "stationary": Stationary,
    "rotation": ConstantRotation,
    "coning": Coning,
    "sculling": Sculling,
    "circular_orbit": CircularOrbit,
    "replay": lambda parameters, n_runs: Replay(parameters["replay_file"], n_runs),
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
    """

    def __init__(self, parameters: Mapping, n_runs: int = 1):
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
                                          float(self.parameters["quadrature_max_interval"]))
        self.outputs = {name: np.zeros((n_runs, size)) for name, size in OUTPUTS.items()}
        self.time = np.nan  #: end of the last step (set by outputs_at_start)
        self._ahead = None  # (t0, h, index, steps' results) integrated ahead

    def _set_state(self, kinematics: Kinematics, f_b: np.ndarray) -> None:
        q_previous = self.outputs["q_bi"].copy()
        for name, value in kinematics._asdict().items():
            self.outputs[name][...] = value
        flip = np.sum(self.outputs["q_bi"] * q_previous, axis=-1) < 0
        self.outputs["q_bi"][flip] *= -1
        self.outputs["f_b"][...] = f_b

    def outputs_at_start(self, t_start: float = 0.0) -> dict[str, np.ndarray]:
        """Outputs at ``t_start``, where the running integrals are zero."""
        kinematics = self.motion.evaluate(t_start)
        self.time = float(t_start)
        self.outputs["q_bi"][...] = 0.0
        self._set_state(kinematics, specific_force_b(kinematics, self.gravity_order))
        self.outputs["theta_b"][...] = 0.0
        self.outputs["nu_b"][...] = 0.0
        self.outputs["dv_i"][...] = 0.0
        return self.outputs

    def step(self, t: float, h: float) -> dict[str, np.ndarray]:
        """Advance from ``t`` to ``t + h``: outputs at ``t + h`` (the arrays are updated in place).

        The integrals run from the end of the previous step, so that steps neither overlap
        nor leave gaps when ``t`` differs from the previous ``t + h`` by a rounding error;
        a larger difference is an error.
        """
        if np.isnan(self.time):
            raise ValueError("trajectory: call outputs_at_start before the first step")
        if abs(t - self.time) > STEP_TIME_TOLERANCE * max(1.0, abs(t)):
            raise ValueError(f"trajectory step starts at t={t!r} but the block is at {self.time!r}; "
                             f"steps must follow each other")
        d_theta, d_nu, kinematics, f_b = self._next(h)
        self.time = t + h
        v_before = self.outputs["v_i"].copy()
        self.outputs["theta_b"] += d_theta
        self.outputs["nu_b"] += d_nu
        self._set_state(kinematics, f_b)
        self.outputs["dv_i"][...] = self.outputs["v_i"] - v_before
        return self.outputs

    def _next(self, h: float):
        """The increments and end state of the step of length ``h`` from ``self.time``,
        from the steps integrated ahead when it is the next of them."""
        ahead = self._ahead
        if ahead is not None:
            t0, h0, k, results = ahead
            start = t0 + h0 * k
            if k < results[0].shape[1] and h == h0 and abs(self.time - start) <= STEP_TIME_TOLERANCE * max(1.0, abs(start)):
                self._ahead = (t0, h0, k + 1, results)
                return (results[0][:, k], results[1][:, k], Kinematics(*(x[:, k] for x in results[2])),
                        results[3][:, k])
        points_per_step = self.integrals.points_per_step(h)
        m = int(min(max(LOOKAHEAD_POINTS // points_per_step, 1), np.floor((self.motion.t_end - self.time) / h + 1e-9)))
        if m < 1:
            return self.integrals.step(self.time, self.time + h)
        self._ahead = (self.time, h, 0, self.integrals.steps(self.time, h, m))
        return self._next(h)
