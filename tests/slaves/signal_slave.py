"""Test FMU: y(t) = offset + amplitude·sin(omega·t + phase), sampled at the step's end."""
import math

from insfmu.fmi.slave import BlockSlave


class Signal(BlockSlave):
    description = "Test source: a sine wave sampled at the communication points"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("amplitude", 1.0)
        self.parameter("omega", 1.0, "angular frequency [rad/s]")
        self.parameter("phase", 0.0, "[rad]")
        self.parameter("offset", 0.0)
        self.y = self.output("y")

    def value(self, t: float) -> float:
        p = self.parameters
        return p["offset"] + p["amplitude"] * math.sin(p["omega"] * t + p["phase"])

    def initialise(self):
        self.y[0] = self.value(self.start_time)

    def step(self, t, h):
        self.y[0] = self.value(t + h)
