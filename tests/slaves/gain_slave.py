"""Test FMU: y = k·u, with the input held over the step."""
from insfmu.fmi.slave import BlockSlave


class Gain(BlockSlave):
    description = "Test gain: y = k u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("k", 1.0)
        self.u = self.input("u")
        self.y = self.output("y")

    def initialise(self):
        self.y[0] = self.parameters["k"] * self.u[0]

    def step(self, t, h):
        self.y[0] = self.parameters["k"] * self.u[0]
