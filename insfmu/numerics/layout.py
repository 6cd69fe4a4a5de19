"""Layouts of packed arrays: the offset of every named field, from one declaration.

A block's kernel keeps its state in few arrays (each array argument costs at a call, README
"Writing an FMU"). Each array's columns are declared once, in order, as (field, width)
pairs; every offset and the total derive from that declaration:

    CONFIG = layout("Config", ("samples", 1), ("failure_axes", 3), ("draws", len(DRAWS)))

    config[CONFIG.failure_axes + k]       # in a kernel: a constant numba folds
    np.zeros(CONFIG.size, np.int64)       # the array's width
    config[CONFIG.span("draws")] = ...    # in Python: the field's columns

A layout is a named tuple of ints, the offsets of the fields in order and then ``size``
(the total width): numba freezes a global tuple into the machine code as a constant, so
``CONFIG.samples`` costs what a literal does. A field of width 0 marks where a part of
variable width begins (it must be the last). ``start`` places the fields after others
(a layout inside a part of another).

The kernel cache (:mod:`insfmu.numerics.jit`) keys a kernel on the files of the layouts it reads
(``source``), so a layout changed in another module compiles its kernels again.

Public: :func:`layout`, :func:`port_layouts`, :func:`check_columns`.
"""
from __future__ import annotations

import sys
from collections import namedtuple
from typing import Mapping


def layout(name: str, *fields: tuple[str, int], start: int = 0):
    """The layout ``name`` of ``fields`` ((field, width) pairs, in column order) from
    column ``start``: a named tuple of the fields' offsets and ``size`` (the end of the
    last). ValueError for a repeated or reserved name, a width that is not an int >= 0,
    or a width 0 before the last field."""
    names, offsets, widths, offset = [], [], {}, start
    for i, (field, width) in enumerate(fields):
        if field in widths or field == "size" or not field.isidentifier() or field.startswith("_"):
            raise ValueError(f"layout {name}: field name {field!r} is repeated, reserved ('size') or not an "
                             f"identifier")
        if isinstance(width, bool) or not isinstance(width, int) or width < 0:
            raise ValueError(f"layout {name}: field {field!r} has width {width!r}; a width is an int >= 0")
        if width == 0 and i != len(fields) - 1:
            raise ValueError(f"layout {name}: field {field!r} of width 0 (a part of variable width) must be "
                             f"the last")
        names.append(field)
        offsets.append(offset)
        widths[field] = width
        offset += width
    base = namedtuple(f"{name}Offsets", names + ["size"])
    cls = type(name, (base,), {"__slots__": (), "widths": widths, "span": _span,
                               "source": sys._getframe(1).f_globals.get("__file__")})
    return cls(*offsets, offset)


def _span(self, field: str) -> slice:
    """The columns of ``field``: slice(offset, offset + width) (Python only)."""
    first = getattr(self, field)
    return slice(first, first + self.widths[field])


def port_layouts(name: str, sizes: Mapping[str, int | None], kinds: Mapping[str, type]) -> dict[type, tuple]:
    """The layouts of the flat arrays of a :class:`insfmu.fmi.ports.PortArrays` of the ports
    ``sizes`` (name → components, None for a scalar) of ``kinds`` (name → kind, float when
    not named): kind → layout, its fields the ports of that kind in order, as PortArrays
    places them."""
    fields: dict[type, list] = {}
    for port, size in sizes.items():
        fields.setdefault(kinds.get(port, float), []).append((port, 1 if size is None else size))
    return {kind: layout(f"{name}{kind.__name__.capitalize()}", *ports) for kind, ports in fields.items()}


def check_columns(block: str, column: Mapping[str, tuple[type, int]], layouts: Mapping[type, tuple]) -> None:
    """ValueError unless every port of ``column`` (a PortArrays' ``column``: name →
    (kind, first column)) is where ``layouts`` (:func:`port_layouts`) say the kernel writes
    or reads it."""
    wrong = {port: where for port, where in column.items()
             if where[0] not in layouts or getattr(layouts[where[0]], port, None) != where[1]}
    if wrong or len(column) != sum(len(layout.widths) for layout in layouts.values()):
        raise ValueError(f"{block}: port columns {column} are not the kernel's {dict(layouts)}")
