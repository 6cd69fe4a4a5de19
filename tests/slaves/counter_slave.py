"""Test FMU: counts its steps and reports the time it has reached."""
from insfmu.fmi.slave import BlockSlave


class Counter(BlockSlave):
    description = "Test counter of doStep calls"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("seed", 0, "run seed (seed_out: the stream seed derived from it)")
        self.u = self.input("u")
        self.n = self.output("n", kind=int)
        self.t = self.output("t")
        self.seen = self.output("seen", description="input at the last step")
        self.seed_out = self.output("seed_out", kind=int)

    def initialise(self):
        self.t[0] = self.start_time
        self.seed_out[0] = self.block_parameters()["seed"]

    def step(self, t, h):
        self.n[0] += 1
        self.t[0] = t + h
        self.seen[0] = self.u[0]
