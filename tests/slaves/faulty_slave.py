"""Test FMU: fails on purpose at t_fail: mode 1 raises, mode 2 refuses the step (discard),
mode 3 raises at initialisation; with FAULTY_FAIL_INIT set in the environment its
``__init__`` raises (parameters are not known there yet)."""
import os

from pythonfmu.enums import Fmi2Status

from insfmu.fmi.slave import BlockSlave


class Faulty(BlockSlave):
    description = "Test FMU that fails at a set time"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("mode", 0, "0 healthy, 1 raise, 2 discard, 3 raise at initialisation")
        self.parameter("t_fail", 1.0, "[s]")
        self.y = self.output("y")
        if os.environ.get("FAULTY_FAIL_INIT"):
            raise RuntimeError("cannot declare the interface")

    def initialise(self):
        if self.parameters["mode"] == 3:
            raise ValueError("parameter t_fail: bad value for the test")

    def do_step(self, current_time, step_size):
        if self.parameters["mode"] == 2 and current_time >= self.parameters["t_fail"]:
            self.log(f"cannot step from t = {current_time}", Fmi2Status.warning)
            return False
        return super().do_step(current_time, step_size)

    def step(self, t, h):
        if self.parameters["mode"] == 1 and t >= self.parameters["t_fail"]:
            raise RuntimeError(f"deliberate failure at t = {t}")
        self.y[0] = t + h
