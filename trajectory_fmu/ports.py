"""The Trajectory block's interface (:class:`insfmu.ports.Ports`): every parameter of
``aldebaran.ssv`` with that file's value as its start value, no inputs, the outputs of
:class:`trajectory_fmu.trajectory.TrajectoryBlock` and the epoch ``t`` of the outputs,
which downstream blocks tag their samples with. The block writes its outputs straight
into the ports' flat output array (one row copy per step, no copy per output)."""
from __future__ import annotations

from insfmu.ports import Port, PortArrays, Ports
from trajectory_fmu.trajectory import OUTPUTS, TrajectoryBlock, default_parameters

DESCRIPTIONS = {
    "r_i": "position, ECI [m]", "v_i": "velocity, ECI [m/s]", "a_i": "acceleration, ECI [m/s2]",
    "q_bi": "attitude quaternion ECI to body, scalar first",
    "omega_ib_b": "body angular rate [rad/s]", "domega_ib_b": "body angular acceleration [rad/s2]",
    "f_b": "specific force C_bi (a_i - g), body [m/s2]",
    "theta_b": "running integral of omega_ib_b [rad]", "nu_b": "running integral of f_b [m/s]",
    "dv_i": "velocity change over the last step, ECI [m/s]",
}


class TrajectoryPorts(Ports):
    model_name = "Trajectory"
    description = "Truth trajectory: Aldebaran mission, test motions, replay (insfmu issue 3)"
    inputs = {}
    outputs = {**{name: Port(size, float, DESCRIPTIONS[name]) for name, size in OUTPUTS.items()},
               "t": Port(None, float, "time of the outputs [s]: downstream blocks tag with it")}

    @classmethod
    def parameters(cls):
        return {name: (value, "") for name, value in default_parameters().items()}

    def __init__(self, parameters, assigned, n_runs, start_time, stop_time):
        self.out = PortArrays(self.outputs, n_runs)
        # the block writes its rows (outputs in this order, then t) into the flat array
        self.block = TrajectoryBlock(parameters, n_runs=n_runs, row=self.out.flat[float])
        self.start_time = start_time
        self.views = self.out.views

    def start(self, inputs):
        self.block.outputs_at_start(self.start_time)
        return self.views

    def step(self, t, h, inputs):
        self.block.step(t, h)
        return self.views
