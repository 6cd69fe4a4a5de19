"""ImuLog FMU: the pythonfmu adapter of :class:`imu_fmu.ports.ImuLogPorts` (its variables,
parameters and defaults are documented in ``imu_fmu/ports.py``). One FMU instance is one run.
"""
import insfmu

insfmu.bundled_here(__file__)  # before the imports: see there

from imu_fmu.ports import ImuLogPorts
from insfmu.fmi.slave import BlockSlave


class ImuLog(BlockSlave):
    ports = ImuLogPorts
    description = ImuLogPorts.description
