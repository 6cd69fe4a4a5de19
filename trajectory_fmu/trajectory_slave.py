"""Trajectory FMU: the pythonfmu adapter of :class:`trajectory_fmu.ports.TrajectoryPorts` (its variables,
parameters and defaults are documented in ``trajectory_fmu/ports.py``). One FMU instance is one run.
"""
import insfmu

insfmu.bundled_here(__file__)  # before the imports: see there

from insfmu.fmi.slave import BlockSlave
from trajectory_fmu.ports import TrajectoryPorts


class Trajectory(BlockSlave):
    ports = TrajectoryPorts
    description = TrajectoryPorts.description
