"""The Gnss block's interface (:class:`insfmu.fmi.ports.Ports`): every parameter of
``gnss.ssv`` with that file's value as its start value; inputs the truth ``r_i[3]``,
``v_i[3]`` and its epoch ``t`` (connect the Trajectory's outputs of the same names);
outputs ``fix_r_i[3] fix_v_i[3] fix_t fix_arrival_t fix_count fix_valid``
(:class:`gnss_fmu.gnss.GnssBlock`). Step it at ``fix_interval`` or a divisor of it so
that the fix epochs fall on its steps; a step that also divides the latency releases
each fix at its arrival under any master (the shipped scenarios step it at 0.1 s)."""
from __future__ import annotations

from gnss_fmu.gnss import OUTPUTS, PRESETS, GnssBlock, default_parameters, gnss_tick, preset_parameters
from gnss_fmu.gnss_log import GnssLogBlock
from insfmu.fmi.domains import non_negative, one_of, positive, text
from insfmu.fmi.ports import Port, PortArrays, Ports, epoch, flat_inputs
from insfmu.fmi.seeding import SEED
from insfmu.fmi.ticks import Ticks
from insfmu.fmi.units import M_S, M, S

#: output → (description, unit of a Real)
DESCRIPTIONS = {
    "fix_r_i": ("GNSS position fix, ECI [m]", M), "fix_v_i": ("GNSS velocity fix, ECI [m/s]", M_S),
    "fix_t": ("epoch of the fix (the truth epoch it measured) [s]", S),
    "fix_arrival_t": ("epoch at which the fix reaches the navigation: fix_t + latency [s]", S),
    "fix_count": ("fixes released so far (a new fix when it changes)", None),
    "fix_valid": ("the last released fix is valid (false in an outage)", None),
}
#: a GNSS error's standard deviation: a receiver's errors are metres, 10 km is no fix
SIGMA = non_negative(1e4, "a receiver's error is metres; 10 km (or 10 km/s) is no fix")
#: parameter → (unit of a Real or None, description, domain), in the order of gnss.ssv
PARAMETERS = {
    "fix_interval": (S, "fixes at the epochs k * fix_interval (1, 2, 3 s = 1, 0.5, 0.33 Hz) [s]", positive()),
    "latency": (S, "from a fix's epoch to its release, 0 <= latency < fix_interval [s]",
                non_negative(why="below fix_interval, checked when the block is built")),
    "position_white_sigma": (M, "white position error, standard deviation per ECI axis [m]", SIGMA),
    "position_markov_sigma": (M, "first-order Gauss-Markov position error, standard deviation per axis [m]", SIGMA),
    "position_markov_tau": (S, "correlation time of the Gauss-Markov position error [s]", positive()),
    "velocity_white_sigma": (M_S, "white velocity error, standard deviation per axis [m/s]", SIGMA),
    "velocity_markov_sigma": (M_S, "Gauss-Markov velocity error, standard deviation per axis [m/s]", SIGMA),
    "velocity_markov_tau": (S, "correlation time of the Gauss-Markov velocity error [s]", positive()),
    "outages": (None, "outage windows 'start end; start end' in absolute time [s]: a fix of epoch in "
                      "[start, end) is not valid", text("read when the block is built")),
    "seed": (None, "random seed (the master derives it from the run seed and the component name)", SEED),
}


#: the preset parameter: (unit, description, domain)
PRESET = (None, "parameter set the others start from: insfmu (our receiver's errors, gnss.ssv) or source (no "
                "error, the source's study; presets/source.ssv); parameters set beside it override it",
          one_of(*PRESETS))


class GnssPorts(Ports):
    model_name = "Gnss"
    epoch_inputs = ("t",)
    description = "GNSS receiver: fixes of the truth with white + Gauss-Markov errors, latency, outages (insfmu issue 5)"
    inputs = {"r_i": Port(3, float, "true position, ECI [m]", M), "v_i": Port(3, float, "true velocity, ECI [m/s]", M_S),
              "t": Port(None, float, "epoch of the truth inputs [s]", S)}
    outputs = {name: Port(size, kind, *DESCRIPTIONS[name]) for name, (size, kind) in OUTPUTS.items()}
    variable_step = True   # fixes are tagged with the truth's epochs and released at the first step end past their latency

    @classmethod
    def parameters(cls):
        return {"preset": ("insfmu", PRESET[1], PRESET[0]),
                **{name: (value, PARAMETERS[name][1], PARAMETERS[name][0])
                   for name, value in default_parameters().items()}}

    @classmethod
    def domains(cls):
        return {"preset": PRESET[2], **{name: PARAMETERS[name][2] for name in default_parameters()}}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        self.views = self.out.views
        # the preset's values, then those the importer set; the seed always as the FMU derived it
        given = {name: parameters[name] for name in assigned if name != "preset"}
        values = preset_parameters(str(parameters["preset"]), {**given, "seed": parameters["seed"]})
        self.block = GnssBlock(values, n_runs, start_time, outputs=self.views)  # writes into the views

    def start(self, inputs):
        self.block.outputs_at_start(inputs["r_i"], inputs["v_i"], epoch(inputs, "t"))
        return self.views

    def step(self, t, h, inputs):
        self.block.step(inputs["r_i"], inputs["v_i"], epoch(inputs, "t"), t, h)
        return self.views

    def ticks(self, inputs):
        if flat_inputs(inputs, self.inputs) is None:
            return None
        block, column = self.block, inputs.column["t"][1]
        return Ticks(gnss_tick, lambda first, stop, times, h_base: block.tick_state(column))


#: GnssLog parameter → (start value, unit of a Real or None, description, domain)
GNSS_LOG_PARAMETERS = {
    "log_file": ("", None, "GNSS log: CSV time, x, y, z, vx, vy, vz (ECI, SI) [, arrival, valid, sigma_r, sigma_v] "
                           "(gnss_fmu/gnss_log.py); a scenario's path is relative to its .ssd",
                 text("a CSV file, read and checked when the block is built")),
    "latency": (0.0, S, "from a fix's time to its arrival when the log has no arrival column [s]",
                non_negative(why="a fix cannot arrive before it is measured")),
}


class GnssLogPorts(Ports):
    model_name = "GnssLog"
    description = "GNSS log playback: recorded fixes released at their arrival, with the Gnss outputs (issue 19)"
    inputs = {}
    outputs = GnssPorts.outputs
    variable_step = True

    @classmethod
    def parameters(cls):
        return {name: (value, text, unit) for name, (value, unit, text, _) in GNSS_LOG_PARAMETERS.items()}

    @classmethod
    def domains(cls):
        return {name: domain for name, (*_, domain) in GNSS_LOG_PARAMETERS.items()}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        if not parameters["log_file"]:
            raise ValueError("log_file is empty: bind the GNSS log (a CSV file) to play")
        self.out = PortArrays(self.outputs, n_runs)
        self.block = GnssLogBlock(parameters["log_file"], parameters["latency"], self.out.views)
        self.start_time = start_time

    def start(self, inputs):
        return self.block.start(self.start_time)

    def step(self, t, h, inputs):
        return self.block.step(t, h)
