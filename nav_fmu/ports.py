"""The interfaces (:class:`insfmu.fmi.ports.Ports`) of the SensorCorrection and Strapdown blocks.

**SensorCorrection** (:class:`nav_fmu.sensor_correction.SensorCorrectionBlock`) corrects
one or two ISAs (``n_units``). Parameters: the correction settings
(:data:`nav_fmu.sensor_correction.SETTINGS`), ``preset`` and every parameter of
``imu_fmu/presets/quasar3000.ssv`` — bind the same ``.ssv`` file (or ``preset``) as the
ImuSensor(s): the calibrated values, temperature laws and "corrected" flags are read from
the same names. Nothing is random: no ``seed``. Inputs, unit u = 1, 2 (from ImuSensor u):
``dtheta_u[3] dv_u[3] temperature_u saturated_u valid_u``, and ``t_in`` (the ImuSensor's
``t``); the unit-2 inputs are ignored when ``n_units`` = 1.

**Strapdown** (:class:`nav_fmu.strapdown.StrapdownBlock`): every parameter of
``strapdown.ssv`` (the Aldebaran release state and the settings, see
:mod:`nav_fmu.handover`). Inputs ``dtheta_b[3] dv_b[3]`` (corrected increments over the
INS interval that ends at ``t_imu``), ``t_imu``, and the GNSS fix ``fix_r_i[3] fix_v_i[3]
fix_t fix_count fix_valid`` (a new fix when ``fix_count`` changes). Each step processes
the increments on its inputs at their own epoch ``t_imu``, however late they arrive (one
or more steps under Jacobi coupling or libcosim): a ``t_imu`` that has not moved is a held
input (no new interval), one that moved by more than the increments' period is refused
(samples missed: step the Strapdown at the rate of its increments source). A fix is
applied when the state's epoch reaches the fix's epoch ``fix_t``.
"""
from __future__ import annotations

import numpy as np

from imu_fmu.presets import fmu_parameters as isa_parameters, parameter_domains as isa_domains
from insfmu.fmi.ports import Port, PortArrays, Ports, epoch, flat_inputs
from insfmu.fmi.ticks import Ticks
from insfmu.fmi.units import DEGC, M_S, M_S2, ONE, RAD, RAD_S, M, S
from insfmu.numerics.layout import check_columns
from nav_fmu import sensor_correction as correction
from nav_fmu.handover import declarations as strapdown_declarations, domains as strapdown_domains
from nav_fmu.sensor_correction import (
    INPUT_KINDS, INPUTS as CORRECTION_INPUTS, OUTPUT_KINDS, OUTPUTS as CORRECTION_OUTPUTS, SETTING_DECLARATIONS,
    SETTINGS, SensorCorrectionBlock)
from nav_fmu import ekf
from nav_fmu.strapdown import (
    OUTPUTS as STRAPDOWN_OUTPUTS, StrapdownBlock, default_parameters as strapdown_defaults, strapdown_tick)
from nav_fmu.strapdown_ekf import UNCOUPLED, StrapdownEkfBlock

#: input → (description, unit of a Real)
CORRECTION_INPUT_DESCRIPTIONS = {
    **{f"{name}_{u}": (description.format(u=u), unit) for u in (1, 2) for name, (description, unit) in {
        "dtheta": ("raw angle increments of ISA {u} [rad]", RAD),
        "dv": ("raw velocity increments of ISA {u} [m/s]", M_S),
        "temperature": ("measured temperature of ISA {u} [degC]", DEGC),
        "saturated": ("ISA {u} clamped an axis in its last sample", None),
        "valid": ("ISA {u}'s outputs are a new sample, not a dropout", None)}.items()},
    "t_in": ("epoch of the inputs [s] (the ImuSensor's t output)", S)}
#: output → (description, unit of a Real)
CORRECTION_DESCRIPTIONS = {
    "dtheta_b": ("corrected angle increments of the last sample, body axes [rad]", RAD),
    "dv_b": ("corrected velocity increments of the last sample, body axes [m/s]", M_S),
    "omega_b": ("dtheta_b / sample interval [rad/s]", RAD_S), "f_b": ("dv_b / sample interval [m/s2]", M_S2),
    "t": ("epoch of the end of the last sample [s]", S),
    "converged": ("the Newton-Raphson loop reached the tolerance for the units used", None),
    "iterations": ("iterations of the Newton-Raphson loop (worst unit used)", None),
    "unit_failed_1": ("ISA 1 is not used: failed (latched), saturated or not valid", None),
    "unit_failed_2": ("ISA 2 is not used: failed (latched), saturated or not valid", None),
    "units_used": ("ISAs averaged in the outputs", None)}


class SensorCorrectionPorts(Ports):
    model_name = "SensorCorrection"
    epoch_inputs = ("t_in",)
    description = ("Sensor correction: inversion of the ISA output models with the calibrated coefficients "
                   "(Newton-Raphson), dual-ISA averaging and failure isolation (insfmu issue 5)")
    inputs = {name: Port(size, INPUT_KINDS.get(name, float), *CORRECTION_INPUT_DESCRIPTIONS[name])
              for name, size in CORRECTION_INPUTS.items()}
    outputs = {name: Port(size, OUTPUT_KINDS.get(name, float), *CORRECTION_DESCRIPTIONS[name])
               for name, size in CORRECTION_OUTPUTS.items()}

    @classmethod
    def parameters(cls):
        return {**{name: (value, SETTING_DECLARATIONS[name][1], SETTING_DECLARATIONS[name][0])
                   for name, value in SETTINGS.items()},
                **{name: declared for name, declared in isa_parameters().items() if name != "seed"}}

    @classmethod
    def domains(cls):
        return {**{name: SETTING_DECLARATIONS[name][2] for name in SETTINGS},
                **{name: domain for name, domain in isa_domains().items() if name != "seed"}}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        self.block = SensorCorrectionBlock({name: parameters[name] for name in assigned}, n_runs=n_runs, out=self.out)
        self._own = PortArrays(self.inputs, n_runs)   # the kernel's flat inputs, filled from other mappings
        check_columns("SensorCorrection inputs", self._own.column, correction.IN_LAYOUTS)
        self._inputs = self._flat = None
        self._copied = False

    def start(self, inputs):
        self._bind(inputs)
        return self.block.start(epoch(inputs, "t_in"))

    def step(self, t, h, inputs):
        if inputs is not self._inputs:
            self._bind(inputs)
        if self._copied:
            for name, view in self._own.views.items():
                view[...] = inputs[name]
        return self.block.step(*self._flat)

    def ticks(self, inputs):
        if flat_inputs(inputs, self.inputs) is None:
            return None
        block = self.block
        return Ticks(correction.correction_tick, lambda first, stop, times, h_base: block.tick_state())

    def _bind(self, inputs):
        """Step on the flat (float, bool) arrays the inputs are views of when they are a
        PortArrays' (an FMU's, the batch engine's: :func:`insfmu.fmi.ports.flat_inputs`), else on
        the adapter's own, the inputs copied in at every step. Both engines step an adapter
        with the same mapping of the same arrays at every step, so this is looked at when the
        mapping changes only."""
        self._inputs = inputs
        flat = flat_inputs(inputs, self.inputs)
        self._copied = flat is None
        flat = self._own.flat if flat is None else flat
        self._flat = (flat[float], flat[bool])


#: output → (description, unit of a Real)
STRAPDOWN_DESCRIPTIONS = {
    "r_i": ("position, ECI [m]", M), "v_i": ("velocity, ECI [m/s]", M_S),
    "dv_i": ("velocity increment over the last INS interval, ECI [m/s] (GNSS resets excluded)", M_S),
    "phi_b": ("attitude increment over the last INS interval: the attitude update's rotation vector, body axes "
                 "[rad] (corrections excluded)", RAD),
    "a_i": ("acceleration, ECI, mean over the last interval [m/s2]", M_S2),
    "q_bi": ("attitude quaternion ECI to body, scalar first [1]", ONE),
    "euler": ("roll, pitch, yaw of the body w.r.t. the ECI axes, z-y-x sequence [rad]", RAD),
    "omega_ib_b": ("attitude rate, body axes: mean over the last rate_window INS intervals, carried to their end "
                   "with rate_extrapolation [rad/s]", RAD_S),
    "t": ("epoch of the navigation outputs [s]", S),
    "fixes_used": ("GNSS fixes applied so far", None), "velocity_updates": ("GNSS velocity updates so far", None),
    "last_correction_r": ("last position correction, ECI [m]", M),
    "last_correction_v": ("last velocity correction, ECI [m/s]", M_S),
    "fix_latency": ("arrival time minus epoch of the last fix used [s]", S),
    "loop_iterations": ("passes of the position-velocity-gravity loop in the last interval", None),
}


class StrapdownPorts(Ports):
    model_name = "Strapdown"
    epoch_inputs = ("t_imu",)
    description = ("Strapdown INS in ECI with coning/sculling compensation and GNSS hybridisation "
                   "(insfmu issue 5)")
    inputs = {"dtheta_b": Port(3, float, "angle increment over the INS interval, body [rad]", RAD),
              "dv_b": Port(3, float, "velocity increment over the INS interval, body [m/s]", M_S),
              "t_imu": Port(None, float, "end of the increments' interval [s]", S),
              "fix_r_i": Port(3, float, "GNSS position fix, ECI [m]", M),
              "fix_v_i": Port(3, float, "GNSS velocity fix, ECI [m/s]", M_S),
              "fix_t": Port(None, float, "GNSS fix epoch [s]", S),
              "fix_arrival_t": Port(None, float, "epoch from which the fix may be used (Gnss.fix_arrival_t; "
                                                 "0: on receipt) [s]", S),
              "fix_count": Port(None, int, "fixes released so far"),
              "fix_valid": Port(None, bool, "the fix is valid")}
    outputs = {name: Port(size, kind, *STRAPDOWN_DESCRIPTIONS[name])
               for name, (size, kind) in STRAPDOWN_OUTPUTS.items()}

    @classmethod
    def parameters(cls):
        declared = strapdown_declarations()
        return {name: (value, declared[name][1], declared[name][0]) for name, value in strapdown_defaults().items()}

    @classmethod
    def domains(cls):
        return strapdown_domains()

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        self.block = StrapdownBlock(parameters, n_runs, start_time, stop_time, self.out)   # writes self.out

    def start(self, inputs):
        return self.block.outputs_at_start()

    def step(self, t, h, inputs):
        self.block.advance(inputs["dtheta_b"], inputs["dv_b"], inputs["t_imu"], inputs["fix_count"],
                           inputs)   # the other fix inputs by name
        return self.out.views

    def ticks(self, inputs):
        if flat_inputs(inputs, self.inputs) is None:
            return None
        block, column = self.block, inputs.column
        columns = np.array([column[name][1] for name in ("dtheta_b", "dv_b", "t_imu", "fix_count")], dtype=np.int64)

        def finish(status, t, h, inputs):
            block.finish(status, inputs["dtheta_b"], inputs["dv_b"], inputs["t_imu"], inputs["fix_count"], inputs)
            return self.out.views

        return Ticks(strapdown_tick, lambda first, stop, times, h_base: block.tick_state(columns), finish)


class StrapdownEkfPorts(StrapdownPorts):
    """The Strapdown hybridised by the error-state filter (:mod:`nav_fmu.strapdown_ekf`): the
    Strapdown's inputs, its outputs then the filter's, its parameters but the uncoupled
    designs' then the filter's."""

    model_name = "StrapdownEkf"
    description = ("Strapdown INS in ECI hybridised by a loosely coupled error-state Kalman filter: attitude, "
                   "velocity, position and sensor biases corrected (insfmu issue 18)")
    outputs = {**StrapdownPorts.outputs,
               **{name: Port(size, float, description, unit) for name, (size, description, unit) in ekf.OUTPUTS.items()}}

    @classmethod
    def parameters(cls):
        return {**{name: declared for name, declared in super().parameters().items() if name not in UNCOUPLED},
                **{name: (default, description, unit) for name, default, unit, description, _ in ekf.SETTINGS}}

    @classmethod
    def domains(cls):
        return {**{name: domain for name, domain in super().domains().items() if name not in UNCOUPLED},
                **{name: domain for name, *_, domain in ekf.SETTINGS}}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        self.block = StrapdownEkfBlock({name: parameters[name] for name in self.parameters()}, n_runs, start_time,
                                       stop_time, self.out)

    def ticks(self, inputs):
        """None: no compiled tick. The filter's increments are corrected by its estimates and its
        fixes applied in Python (:meth:`StrapdownEkfBlock.advance`), so the batch engine walks this
        block tick by tick, as the FMU steps it."""
        return None
