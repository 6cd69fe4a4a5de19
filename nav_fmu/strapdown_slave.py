"""Strapdown FMU: the pythonfmu adapter of :class:`nav_fmu.ports.StrapdownPorts` (its variables,
parameters and defaults are documented in ``nav_fmu/ports.py``). One FMU instance is one run.
"""
import insfmu

insfmu.bundled_here(__file__)  # before the imports: see there

from insfmu.fmi.slave import BlockSlave
from nav_fmu.ports import StrapdownPorts


class Strapdown(BlockSlave):
    ports = StrapdownPorts
    description = StrapdownPorts.description
