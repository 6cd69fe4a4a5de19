"""The interface of a block, FMI-free: its parameters, inputs and outputs, and how the
input values reach the block's numpy code.

One :class:`Ports` subclass per block (``trajectory_fmu/ports.py``, ``imu_fmu/ports.py``,
``nav_fmu/ports.py``, ``gnss_fmu/ports.py``) is used by both engines:

* the FMU (:class:`insfmu.fmi.slave.BlockSlave`) declares one FMI variable per element
  from it and steps one instance with N = 1 run;
* the batch engine (:mod:`insfmu.cosim.batch`) steps one instance with N runs, arrays with the
  leading run axis, no FMI in between.

So the two paths run the same lines from the input values on (the equality test of
issue 7 checks it). Inputs and outputs are keyed by the FMU's variable names without the
element index (``f_b_in`` for ``f_b_in[1..3]``); their values are arrays ``(N, size)``,
or ``(N,)`` for a scalar. Time inputs (``t_in``, ``t_imu``, ...) are shared by the runs of a
block: the block reads run 0.

Outputs live in :class:`PortArrays`: one (N, n) array per kind (float, int, bool) with a
named view per output, which the block's kernels write in place and ``start``/``step``
return; the FMU hands FMI getters slices of the flat arrays (one copy per call, not one
Python getter per variable), and its inputs arrive the same way.

Each parameter is declared with its domain (:mod:`insfmu.fmi.domains`), which
:meth:`Ports.check_parameters` checks.

Public: :class:`Port`, :class:`Ports`, :class:`PortArrays`, :class:`PortViews`,
:func:`flat_inputs`, :func:`element_names`, :func:`epoch`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np

from insfmu.fmi.domains import Domain, check_values
from insfmu.fmi.units import Unit

if TYPE_CHECKING:
    from insfmu.fmi.ticks import Ticks


@dataclass(frozen=True)
class Port:
    """One input or output: ``size`` components (None: a scalar) of Python ``kind``; a
    float port's ``unit`` (:mod:`insfmu.fmi.units`)."""

    size: int | None = None
    kind: type = float
    description: str = ""
    unit: Unit | None = None


class PortViews(dict):
    """The named views of a :class:`PortArrays` (name → array), which also carry the
    arrays they view: ``flat`` and ``column`` (see :func:`flat_inputs`)."""

    __slots__ = ("flat", "column")


class PortArrays:
    """A block's outputs (in an FMU, its inputs too) for N runs: ``flat[kind]`` is an
    (N, n) array holding every port of that kind, element by element in FMU variable
    order; ``views[name]`` is the port's (N, size) — or (N,) for a scalar — view of it
    (a :class:`PortViews`); ``column[name]`` is ``(kind, first column)``."""

    def __init__(self, ports: Mapping[str, Port], n_runs: int):
        widths: dict[type, int] = {}
        self.column: dict[str, tuple[type, int]] = {}
        for name, port in ports.items():
            self.column[name] = (port.kind, widths.get(port.kind, 0))
            widths[port.kind] = widths.get(port.kind, 0) + (port.size or 1)
        self.flat = {kind: np.zeros((n_runs, width), dtype=kind) for kind, width in widths.items()}
        self.views = PortViews()
        self.views.flat, self.views.column = self.flat, self.column
        for name, port in ports.items():
            kind, first = self.column[name]
            block = self.flat[kind][:, first:first + (port.size or 1)]
            self.views[name] = block[:, 0] if port.size is None else block


class Ports:
    """A block's interface (class attributes) and its adapter (instance methods).

    Subclasses set ``model_name`` (the FMU's name), ``description``, ``inputs`` and
    ``outputs`` (name → :class:`Port`, in FMU variable order), ``variable_step``, implement
    :meth:`parameters` and the three instance methods; ``__init__`` sets ``self.out``,
    the :class:`PortArrays` that ``start`` and ``step`` return the views of.
    """

    out: PortArrays

    model_name: str = ""
    description: str = ""
    inputs: dict[str, Port] = {}
    outputs: dict[str, Port] = {}
    #: the inputs that carry the epoch of the others (``t_in``): NaN in an FMU until set, the
    #: FMU's own step end then (:mod:`insfmu.fmi.slave`)
    epoch_inputs: tuple[str, ...] = ()
    #: the block steps right with any sequence of step sizes, not only a fixed one (its
    #: FMU declares canHandleVariableCommunicationStepSize)
    variable_step: bool = False

    @classmethod
    def parameters(cls) -> dict[str, tuple[float | int | bool | str, str, Unit | None]]:
        """Parameter name → (start value, description, unit), in FMU variable order; the
        unit (:mod:`insfmu.fmi.units`) of a Real, None for the other types."""
        raise NotImplementedError

    @classmethod
    def domains(cls) -> dict[str, Domain]:
        """Parameter name → its :class:`insfmu.fmi.domains.Domain`, declared beside the
        parameter's unit and description: every parameter has one (a test checks it)."""
        raise NotImplementedError

    @classmethod
    def check_parameters(cls, values: Mapping, owner: str) -> None:
        """:class:`insfmu.fmi.domains.DomainError` for the first of ``values`` (name → value)
        outside its domain, naming it ``owner.name``: what the preflight and the FMU run."""
        units = {name: unit.name for name, (_, _, unit) in cls.parameters().items() if unit is not None}
        check_values(values, cls.domains(), units, owner)

    def __init__(self, parameters: Mapping, assigned: set[str], n_runs: int,
                 start_time: float, stop_time: float | None):
        """Build the block. ``parameters``: every parameter's value (start values where
        the importer set none); ``assigned``: the names the importer set (a preset must
        not override them). A ``seed`` parameter is one integer, or one per run."""
        raise NotImplementedError

    def start(self, inputs: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        """The outputs at the start time, from the inputs at the start time."""
        raise NotImplementedError

    def step(self, t: float, h: float, inputs: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        """Advance from ``t`` to ``t + h`` with the inputs held over the step; the outputs
        at ``t + h`` (arrays the block may update in place later: copy to keep)."""
        raise NotImplementedError

    def ticks(self, inputs: "PortViews") -> "Ticks | None":
        """How the batch engine's compiled ticks step this started block on ``inputs`` (the
        views of a :class:`PortArrays` of :attr:`inputs`): its :class:`insfmu.fmi.ticks.Ticks`,
        or None to be stepped in Python only (the default; a block so configured)."""
        return None


def flat_inputs(inputs: Mapping[str, np.ndarray], ports: Mapping[str, Port]) -> dict[type, np.ndarray] | None:
    """The flat arrays (kind → (N, n)) that ``inputs`` are the views of, when they are the
    :class:`PortViews` of a :class:`PortArrays` of ``ports`` (an FMU's inputs); else None
    (the batch engine's inputs: one array each). A block's kernel can then take one array
    per kind instead of one per input (numba's dispatch costs per array argument)."""
    column = getattr(inputs, "column", None)
    if column is None or column != PortArrays(ports, 0).column:
        return None
    return inputs.flat


def element_names(name: str, size: int | None) -> list[str]:
    """FMI names of a variable: ``[name]`` for a scalar, ``name[1]`` … ``name[size]`` else."""
    return [name] if size is None else [f"{name}[{k}]" for k in range(1, size + 1)]


def epoch(inputs: Mapping[str, np.ndarray], name: str) -> float:
    """A time input, shared by the runs: run 0's value (a float port's)."""
    return inputs[name].item(0)
