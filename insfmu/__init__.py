"""insfmu: FMI 2.0 co-simulation FMUs of a launcher's strapdown INS, and their master.

This package is bundled inside every FMU, so importing it must stay cheap and free of
host-only dependencies (fmpy, lxml): submodules import what they need.

Layers, each importing only those below it (tests/test_layers.py checks it):

- ``cli``: the command line, on top;
- ``study``: analysis, report, campaigns, validation and regression;
- ``cosim``: scenarios, the schedule, the fmpy master and the batch engine;
- the block folders ``trajectory_fmu``, ``imu_fmu``, ``nav_fmu``, ``gnss_fmu``;
- ``fmi``: the block interface (ports, domains, units, seeds, parameter sets), the
  pythonfmu adapter, the build and the host's FMI calls;
- ``physics``: the Earth and rotations;
- ``numerics``: compiled kernels, pairwise sums, random streams.
"""
__version__ = "0.1.0"
