"""Seeds: every random draw of a run comes from a generator seeded by (run seed, instance name).

The FMU parameter ``seed`` (an Integer, of every FMU that draws) is the **run seed**. The
FMU hands its block ``component_seed(seed, instance name)`` (:meth:`insfmu.fmi.slave.
BlockSlave.block_parameters`), the instance name being the one every FMI host passes to
fmi2Instantiate. So any master gives the same streams from the same scenario file, and
two instances of one FMU draw different streams:

* our master (:mod:`insfmu.cosim.master`) and libcosim name an instance after its SSP component
  (``tests/test_interop.py``); our master sets ``seed`` = the run seed (``insfmu:Run
  seed``, or ``--seed``) on every FMU whose scenario leaves it free, and
  :func:`insfmu.cosim.ssp.save` writes that binding into the file, so a master that ignores
  our annotation (libcosim) still gets it;
* fmpy's ``simulate_fmu`` names the instance after the model identifier (``ImuSensor``)
  and leaves ``seed`` at its start value 0 unless ``start_values={"seed": S}``: its
  streams are those of the component named like the model in a run of seed S (0);
* the batch engine (:mod:`insfmu.cosim.batch`) gives lane k of component C
  ``component_seed(seed_k, C)``, what the FMU named C derives in a run of seed ``seed_k``.

``component_seed`` mixes the run seed with the name through numpy's
:class:`~numpy.random.SeedSequence` (the name enters as its CRC-32, which is stable across
Python versions and processes, unlike ``hash``); the block seeds its per-source streams
(:mod:`insfmu.numerics.random_streams`) with it.
"""
from __future__ import annotations

import zlib

import numpy as np

from insfmu.fmi.domains import integer

#: the largest run seed: the FMU parameter ``seed`` is an FMI Integer (32-bit signed)
MAX_SEED = 2**31 - 1
#: the domain of every block's parameter ``seed`` (:mod:`insfmu.fmi.domains`)
SEED = integer(0, MAX_SEED, "a run seed, a non-negative FMI Integer")


def component_seed(seed: int, name: str) -> int:
    """A non-negative 31-bit seed (it fits an FMI Integer) for component ``name``."""
    state = np.random.SeedSequence([seed & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8"))])
    return int(state.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)


def takes_run_seed(variable) -> bool:
    """Whether an FMU variable (fmpy's ``ScalarVariable``, or None) is the run seed: the
    Integer parameter ``seed``."""
    return variable is not None and variable.name == "seed" and variable.causality == "parameter" \
        and variable.type == "Integer"
