"""How a block steps inside the batch engine's compiled ticks: its :class:`Ticks` declaration.

The batch engine (:mod:`insfmu.cosim.compiled_ticks`) runs stretches of ticks inside one
compiled function composed from the blocks' declarations; Python runs between the
stretches only. A block that can be stepped so declares, beside its kernel:

* ``kernel``: a compiled function ``kernel(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state)``
  that steps the block over [t, t + h] at tick n, on its flat input arrays ``x_*`` and its
  flat output arrays ``y_*`` (:class:`insfmu.fmi.ports.PortArrays`, one per kind: float,
  int, bool) and the tuple ``state`` of its own arrays. It returns :data:`STEPPED` when the
  step is done, else a status (> 0) that :attr:`Ticks.finish` takes over;
* ``state(first, stop, times, h_base)``: that tuple for the stretch of ticks ``first`` …
  ``stop`` − 1 (``times``: every t_n of the run; ``h_base``: the base step), made again after
  every return to Python (a block may replace its arrays there). What a block needs of
  Python per tick (numpy's exp, say) it computes here for the whole stretch;
* ``finish(status, t, h, inputs)``: Python finishes the step whose kernel returned
  ``status``, as the ports' ``step`` would have (new draws, a table integrated ahead, a GNSS
  fix), so that the numbers are those of the per-tick path, bit for bit; it returns what
  ``step`` returns (the views of the block's output arrays). None (most blocks): the
  kernel changed nothing when it returned a status, and the ports' ``step`` does the step.

A block's ports give their declaration with :meth:`insfmu.fmi.ports.Ports.ticks` (None: this
block, so configured, steps in Python only).

Public: :class:`Ticks`, :data:`STEPPED`, :data:`IN_PYTHON`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

#: what a block's tick kernel returns when it has done the whole step
STEPPED = 0
#: a status for "nothing done, step in Python" (a kernel may return its own statuses instead)
IN_PYTHON = 1


@dataclass(frozen=True)
class Ticks:
    """A block's declaration for the compiled ticks (module docstring)."""

    kernel: Callable
    state: Callable[[int, int, np.ndarray, float], tuple]
    finish: Callable[[int, float, float, Mapping[str, np.ndarray]], object] | None = None
