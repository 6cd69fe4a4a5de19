"""Test FMU: x(t+h) = x(t) + u·h, exact for the input held constant over the step."""
from insfmu.fmi.slave import BlockSlave


class Integrator(BlockSlave):
    description = "Test integrator of a sample-and-hold input"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("x0", 0.0, "initial state")
        self.u = self.input("u")
        self.x = self.output("x")

    def initialise(self):
        self.x[0] = self.parameters["x0"]

    def step(self, t, h):
        self.x[0] += self.u[0] * h
