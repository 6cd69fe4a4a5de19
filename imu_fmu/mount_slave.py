"""Mount FMU: the pythonfmu adapter of :class:`imu_fmu.ports.MountPorts` (its variables,
parameters and defaults are documented in ``imu_fmu/ports.py``). One FMU instance is one run.
"""
from insfmu.fmu_slave import BlockSlave
from imu_fmu.ports import MountPorts


class Mount(BlockSlave):
    ports = MountPorts
    description = MountPorts.description
