"""Running scenarios of blocks: the scenario model and its SSP files (``scenario``,
``ssp``), the multi-rate schedule (``schedule``), the fmpy master (``master``), the batch
engine (``batch``), the checks before a run (``preflight``), results and their folders
(``results``, ``outfolder``, ``atomic``), stopping on signals (``interrupts``), scratch
space (``scratch``), progress bars (``progress``). Stands on :mod:`insfmu.fmi`; reaches
the block folders only through the FMUs (and the batch engine's table of ports)."""
