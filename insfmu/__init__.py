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


def bundled_here(script: str) -> None:
    """Let the project's packages find their modules in the ``resources/`` folder of the
    FMU whose slave ``script`` this is, after the folder they were imported from.

    pythonfmu runs every FMU of a process in one interpreter: the packages an FMU loaded
    first stay imported, from its extracted folder, which its importer may since have
    deleted (fmpy's ``simulate_fmu`` does, once it returns). A later FMU that needs a
    module the first one never imported would then fail to import it; each slave script
    calls this first, so the module is found in its own folder (the same code when both
    FMUs come from one build, which :mod:`insfmu.fmi.bundles` checks for our master)."""
    import os
    import sys
    resources = os.path.dirname(os.path.abspath(script))
    for name, module in list(sys.modules.items()):
        path = getattr(module, "__path__", None)
        if path is None or name.split(".")[0] not in ("insfmu", "trajectory_fmu", "imu_fmu", "nav_fmu", "gnss_fmu"):
            continue
        folder = os.path.join(resources, *name.split("."))
        if os.path.isdir(folder) and folder not in path:
            path.append(folder)
