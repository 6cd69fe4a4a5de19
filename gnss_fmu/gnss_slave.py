"""Gnss FMU: the pythonfmu adapter of :class:`gnss_fmu.ports.GnssPorts` (its variables,
parameters and defaults are documented in ``gnss_fmu/ports.py``). One FMU instance is one run.
"""
import insfmu

insfmu.bundled_here(__file__)  # before the imports: see there

from gnss_fmu.ports import GnssPorts
from insfmu.fmi.slave import BlockSlave


class Gnss(BlockSlave):
    ports = GnssPorts
    description = GnssPorts.description
