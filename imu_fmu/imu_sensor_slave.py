"""ImuSensor FMU: the pythonfmu adapter of :class:`imu_fmu.ports.ImuSensorPorts` (its variables,
parameters and defaults are documented in ``imu_fmu/ports.py``). One FMU instance is one run.
"""
from insfmu.fmu_slave import BlockSlave
from imu_fmu.ports import ImuSensorPorts


class ImuSensor(BlockSlave):
    ports = ImuSensorPorts
    description = ImuSensorPorts.description
