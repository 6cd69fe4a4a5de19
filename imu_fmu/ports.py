"""The interfaces (:class:`insfmu.fmi.ports.Ports`) of the Mount and ImuSensor blocks.

**Mount** (:class:`imu_fmu.mount.MountBlock`): parameters ``seed`` (the run seed of the
vibration phases, :mod:`insfmu.fmi.seeding`) and every parameter of
``imu_fmu/presets/mount_rigid.ssv`` with that file's value as its start value (rigid,
K = 1, no vibration: the outputs are the inputs bit for bit). Outputs ``f_b[3] omega_ib_b[3] domega_ib_b[3] theta_b[3] nu_b[3] t``: the
signals as felt at the ISA, with the running integrals of the filtered signals and the
epoch passed on; they carry the names the ImuSensor's inputs have. FMI names are unique
within an FMU, so the inputs carry the suffix ``_in`` (connect
``Trajectory.f_b -> Mount.f_b_in``, ``Mount.f_b -> ImuSensor.f_b``).

**ImuSensor** (:class:`imu_fmu.imu_sensor.ImuSensorBlock`), one ISA: parameters
``preset`` (the ISA preset the values start from, :mod:`imu_fmu.presets`), ``seed`` and
every parameter of ``imu_fmu/presets/quasar3000.ssv``. A scenario selects an ISA with
``preset`` or by binding a preset's ``.ssv`` file; parameters it sets override the preset.
Bind the same ``.ssv`` (or ``preset``) to the SensorCorrection: it reads the calibrated
values and "corrected" flags from the same names (:mod:`imu_fmu.calibration`). Inputs
``theta_b[3] nu_b[3] omega_ib_b[3] domega_ib_b[3] f_b[3] t_in`` (``t_in``: the source's
epoch output ``t``); outputs below. The step must be 1/``sample_rate_hz``.
"""
from __future__ import annotations

import numpy as np

from imu_fmu.imu_log import ANGLE_UNITS, ImuLogBlock
from imu_fmu.imu_sensor import ImuSensorBlock, imu_tick
from imu_fmu.mount import (
    OUTPUTS as MOUNT_OUTPUTS, VIBRATING, MountBlock, default_parameters as mount_defaults, mount_tick)
from imu_fmu.presets import fmu_parameters, parameter_domains, resolve_parameters
from insfmu.fmi.domains import boolean, integer, one_of, positive, real, text
from insfmu.fmi.ports import Port, PortArrays, Ports, epoch, flat_inputs
from insfmu.fmi.seeding import SEED
from insfmu.fmi.ticks import Ticks
from insfmu.fmi.units import DEGC, HZ, M_S, M_S2, ONE, RAD, RAD_S, RAD_S2, S

#: the signals between the Trajectory, the Mount and the ImuSensor: (description, unit)
SIGNALS = {"f_b": ("specific force, body [m/s2]", M_S2), "omega_ib_b": ("body angular rate [rad/s]", RAD_S),
           "domega_ib_b": ("body angular acceleration [rad/s2]", RAD_S2),
           "theta_b": ("running integral of omega_ib_b [rad]", RAD), "nu_b": ("running integral of f_b [m/s]", M_S)}
EPOCH_IN = Port(None, float, "epoch of the inputs [s] (the source's t output)", S)
#: the static gain of a mount: it passes the motion (K > 0, 1 for a rigid one), amplified at
#: most as a resonance would be
MOUNT_GAIN = positive(10.0, "a mount's static gain, 1 when rigid; 10 is beyond any mount's")
#: Mount parameter → (unit of a Real or None, description, domain)
MOUNT_PARAMETERS = {
    "rigid": (None, "true: G(s) = K, no dynamics (default)", boolean()),
    "linear_gain": (ONE, "K of the specific-force channel [1]", MOUNT_GAIN),
    "linear_natural_frequency_hz": (HZ, "wn/(2 pi) of the specific-force channel [Hz], > 0", positive()),
    "linear_damping_ratio": (ONE, "zeta of the specific-force channel [1], > 0", positive()),
    "angular_gain": (ONE, "K of the angular channel [1]", MOUNT_GAIN),
    "angular_natural_frequency_hz": (HZ, "wn/(2 pi) of the angular channel [Hz], > 0", positive()),
    "angular_damping_ratio": (ONE, "zeta of the angular channel [1], > 0", positive()),
    "vibration_sine_lines": (None, "engine lines 'f_hz amplitude_g axis t_start_s t_end_s; ...' added to f_b",
                             text("read when the block is built")),
    "vibration_psd": (None, "random vibration PSD break points 'f_hz psd_g2_hz; ...' (log-log), each axis",
                      text("read when the block is built")),
    "vibration_psd_start_s": (S, "random vibration from [s]", real()),
    "vibration_psd_end_s": (S, "random vibration until [s]", real()),
    "vibration_psd_lines": (None, "sinusoids of the random-phase multisine per axis",
                            integer(1, 100000, "each run holds their phases and steps each one")),
}


class MountPorts(Ports):
    model_name = "Mount"
    epoch_inputs = ("t_in",)
    description = "ISA mount: second-order transfer function per axis and vibration environment (insfmu issue 4)"
    inputs = {**{name + "_in": Port(3, float, text + ", vehicle side", unit) for name, (text, unit) in SIGNALS.items()},
              "t_in": EPOCH_IN}
    outputs = {name: Port(size, float, SIGNALS[name][0] + ", at the ISA (filtered)", SIGNALS[name][1]) if name in SIGNALS
               else Port(size, float, "epoch of the outputs [s] (t_in passed on)", S)
               for name, size in MOUNT_OUTPUTS.items()}
    variable_step = True   # the filter is discretised for each interval of the source's epochs

    @classmethod
    def parameters(cls):
        return {"seed": (0, "run seed of the vibration phases: the FMU draws from component_seed(seed, instance name)",
                         None),
                **{name: (value, MOUNT_PARAMETERS[name][1], MOUNT_PARAMETERS[name][0])
                   for name, value in mount_defaults().items()}}

    @classmethod
    def domains(cls):
        return {"seed": SEED, **{name: MOUNT_PARAMETERS[name][2] for name in mount_defaults()}}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        from operator import itemgetter

        values = {name: value for name, value in parameters.items() if name != "seed"}
        self.out = PortArrays(self.outputs, n_runs)
        self.block = MountBlock(values, n_runs=n_runs, seed=parameters["seed"], out=self.out.flat[float])
        self.views = self.out.views
        self._signals = itemgetter(*(name + "_in" for name in SIGNALS))   # step's argument order
        columns = PortArrays(self.inputs, 1).column
        assert all(columns[name + "_in"] == self.out.column[name] for name in SIGNALS), "flat layouts differ"
        self._inputs = self._flat = None

    def start(self, inputs):
        self._bind(inputs)
        self.block.start(epoch(inputs, "t_in"), inputs["f_b_in"], inputs["omega_ib_b_in"], inputs["domega_ib_b_in"],
                         inputs["theta_b_in"], inputs["nu_b_in"])
        return self.views

    def step(self, t, h, inputs):
        if inputs is not self._inputs:
            self._bind(inputs)
        if self._flat is not None:
            self.block.advance_flat(self._flat)
        else:
            self.block.step(epoch(inputs, "t_in"), *self._signals(inputs))
        return self.views

    def ticks(self, inputs):
        block = self.block
        if block.mode & VIBRATING or flat_inputs(inputs, self.inputs) is None:
            return None
        return Ticks(mount_tick, lambda first, stop, times, h_base: block.tick_state())

    def _bind(self, inputs):
        """Step with the one array the inputs are views of when they come from an FMU
        (:func:`insfmu.fmi.ports.flat_inputs`; its layout is the outputs'): one kernel argument
        instead of six. Both engines step an adapter with the same mapping of the same
        arrays at every step, so this is looked at when the mapping changes only."""
        self._inputs = inputs
        flat = flat_inputs(inputs, self.inputs)
        self._flat = None if flat is None else flat[float]


SENSOR_OUTPUTS = {
    "dtheta": Port(3, float, "angle increments of the last sample, body axes, all errors [rad]", RAD),
    "dv": Port(3, float, "velocity increments of the last sample, body axes, all errors [m/s]", M_S),
    "omega_meas": Port(3, float, "dtheta / sample interval [rad/s]", RAD_S),
    "f_meas": Port(3, float, "dv / sample interval [m/s2]", M_S2),
    "temperature_measured": Port(None, float, "ISA temperature as measured, held between readings [degC]", DEGC),
    "temperature_true": Port(None, float, "true ISA temperature [degC]", DEGC),
    "saturated": Port(None, bool, "an axis was clamped to its range in the last sample"),
    "valid": Port(None, bool, "the outputs are a new sample and not a dropout"),
    "t": Port(None, float, "epoch of the end of the last sample [s]", S),
}


class ImuSensorPorts(Ports):
    model_name = "ImuSensor"
    epoch_inputs = ("t_in",)
    description = ("ISA sensor response: IEEE gyro and accelerometer output models, noise, range, "
                   "quantisation (insfmu issue 4)")
    inputs = {**{name: Port(3, float, *SIGNALS[name]) for name in ("theta_b", "nu_b", "omega_ib_b", "domega_ib_b", "f_b")},
              "t_in": EPOCH_IN}
    outputs = SENSOR_OUTPUTS

    @classmethod
    def parameters(cls):
        return fmu_parameters()

    @classmethod
    def domains(cls):
        return parameter_domains()

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        resolved = resolve_parameters({name: parameters[name] for name in assigned if name != "seed"})
        resolved["preset"] = parameters["preset"]
        self.out = PortArrays(self.outputs, n_runs)
        self.block = ImuSensorBlock(resolved, n_runs=n_runs, seed=parameters["seed"], out=self.out)

    def start(self, inputs):
        return self.block.start(epoch(inputs, "t_in"), inputs["theta_b"], inputs["nu_b"], inputs["omega_ib_b"])

    def step(self, t, h, inputs):
        return self.block.sample(epoch(inputs, "t_in"), inputs["theta_b"], inputs["nu_b"], inputs["omega_ib_b"])

    def ticks(self, inputs):
        block = self.block
        if not block.ticks_ahead or flat_inputs(inputs, self.inputs) is None:
            return None
        column = inputs.column
        columns = np.array([column[name][1] for name in ("theta_b", "nu_b", "omega_ib_b", "t_in")], dtype=np.int64)
        return Ticks(imu_tick, lambda *stretch: block.tick_state(columns, *stretch))


#: ImuLog parameter → (start value, unit of a Real or None, description, domain)
IMU_LOG_PARAMETERS = {
    "log_file": ("", None, "IMU log: CSV time, dtheta_x..z, dv_x..z (or omega_x..z, f_x..z) [, temperature, valid, "
                           "saturated] (imu_fmu/imu_log.py); a scenario's path is relative to its .ssd",
                 text("a CSV file, read and checked when the block is built")),
    "log_angle_unit": ("rad", None, "unit of the log's angle columns: rad | deg (per second for rates)",
                       one_of(*ANGLE_UNITS)),
    "log_temperature": (20.0, DEGC, "ISA temperature when the log has no temperature column [degC]",
                        real(-100.0, 200.0, "an ISA's operating temperature")),
}


class ImuLogPorts(Ports):
    model_name = "ImuLog"
    description = "IMU log playback: a recorded log of increments or rates with the ImuSensor's outputs (issue 19)"
    inputs = {}
    outputs = SENSOR_OUTPUTS
    variable_step = True   # a row at every step end is all it needs

    @classmethod
    def parameters(cls):
        return {name: (value, text, unit) for name, (value, unit, text, _) in IMU_LOG_PARAMETERS.items()}

    @classmethod
    def domains(cls):
        return {name: domain for name, (*_, domain) in IMU_LOG_PARAMETERS.items()}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        if not parameters["log_file"]:
            raise ValueError("log_file is empty: bind the IMU log (a CSV file) to play")
        self.out = PortArrays(self.outputs, n_runs)
        self.block = ImuLogBlock(parameters["log_file"], parameters["log_angle_unit"], parameters["log_temperature"],
                                 self.out.views)
        self.start_time = start_time

    def start(self, inputs):
        return self.block.start(self.start_time)

    def step(self, t, h, inputs):
        return self.block.step(t, h)
