"""The Gnss block's interface (:class:`insfmu.ports.Ports`): every parameter of
``gnss.ssv`` with that file's value as its start value; inputs the truth ``r_i[3]``,
``v_i[3]`` and its epoch ``t`` (connect the Trajectory's outputs of the same names);
outputs ``fix_r_i[3] fix_v_i[3] fix_t fix_count fix_valid``
(:class:`gnss_fmu.gnss.GnssBlock`). Step it at the INS rate (or any divisor of
``fix_interval``) so that the fix epochs and the latency fall on its steps."""
from __future__ import annotations

from gnss_fmu.gnss import OUTPUTS, GnssBlock, default_parameters
from insfmu.ports import Port, PortArrays, Ports, epoch

DESCRIPTIONS = {
    "fix_r_i": "GNSS position fix, ECI [m]", "fix_v_i": "GNSS velocity fix, ECI [m/s]",
    "fix_t": "epoch of the fix (the truth epoch it measured) [s]",
    "fix_count": "fixes released so far (a new fix when it changes)",
    "fix_valid": "the last released fix is valid (false in an outage)",
}


class GnssPorts(Ports):
    model_name = "Gnss"
    epoch_inputs = ("t",)
    description = "GNSS receiver: fixes of the truth with white + Gauss-Markov errors, latency, outages (insfmu issue 5)"
    inputs = {"r_i": Port(3, float, "true position, ECI [m]"), "v_i": Port(3, float, "true velocity, ECI [m/s]"),
              "t": Port(None, float, "epoch of the truth inputs [s]")}
    outputs = {name: Port(size, kind, DESCRIPTIONS[name]) for name, (size, kind) in OUTPUTS.items()}

    @classmethod
    def parameters(cls):
        return {name: (value, "") for name, value in default_parameters().items()}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        self.views = self.out.views
        self.block = GnssBlock(parameters, n_runs, start_time, outputs=self.views)  # writes into the views

    def start(self, inputs):
        self.block.outputs_at_start(inputs["r_i"], inputs["v_i"], epoch(inputs, "t"))
        return self.views

    def step(self, t, h, inputs):
        self.block.step(inputs["r_i"], inputs["v_i"], epoch(inputs, "t"), t, h)
        return self.views
