"""Test FMU (nav tests): an ideal integrating IMU fed by the Trajectory's running integrals.

Outputs the exact increments over its step, Δθ_b = θ_b(t+h) − θ_b(t), Δν_b = ν_b(t+h) −
ν_b(t), from the Trajectory outputs ``theta_b``, ``nu_b`` and ``t`` (connected to the
inputs of the same names), and ``t_imu``, the epoch at which they end. Stand-in for
ImuSensor + SensorCorrection until those exist. Lives in its own folder so that the
generic test-FMU fixture (tests/slaves/*_slave.py) does not build it.
"""
from insfmu.fmi.slave import BlockSlave


class IdealImu(BlockSlave):
    description = "Test source: exact IMU increments from the truth's running integrals"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.theta = self.input("theta_b", 3)
        self.nu = self.input("nu_b", 3)
        self.t_truth = self.input("t")
        self.d_theta = self.output("dtheta_b", 3)
        self.d_nu = self.output("dv_b", 3)
        self.t_imu = self.output("t_imu")
        self.previous = None

    def initialise(self):
        self.previous = (self.theta.copy(), self.nu.copy())
        self.t_imu[0] = self.t_truth[0]

    def step(self, t, h):
        theta0, nu0 = self.previous
        self.d_theta[:] = self.theta - theta0
        self.d_nu[:] = self.nu - nu0
        self.t_imu[0] = self.t_truth[0]
        self.previous = (self.theta.copy(), self.nu.copy())
