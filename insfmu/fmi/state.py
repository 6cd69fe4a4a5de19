"""FMU states as bytes: a pickle of an object graph that keeps numpy views as views.

An FMU's state (fmi2GetFMUstate) is everything a later doStep depends on: the block behind
its ports (numpy arrays, numpy Generators, look-ahead tables, filters, history rings, the
draws in hand), the port arrays, the parameters, the failure flag. The blocks keep named
views into their packed arrays (``PortArrays.views`` into ``flat``, a kernel's state
columns, ...) and write through them, so a copy must keep each view a view of the copy of
its base. ``copy.deepcopy`` and plain ``pickle`` do not: each view becomes an array of its
own. :func:`dumps` pickles a view as its base array (pickled once, whoever refers to it)
with the view's offset, shape, strides and dtype, and :func:`loads` rebuilds it on the
restored base: the relations between arrays inside the graph survive.

Functions and classes are pickled by reference (module and name); a numba kernel by
numba's own reduction, which gives back the same dispatcher in the process that pickled it
(and compiles or loads the same module-level function in another).

Public: :func:`dumps`, :func:`loads`, :class:`StateError`.
"""
from __future__ import annotations

import io
import pickle

import numpy as np


class StateError(ValueError):
    """An object graph that cannot be saved or restored; the message says which part."""


def dumps(graph: object) -> bytes:
    """``graph`` pickled, numpy views as views of their (pickled) base arrays."""
    stream = io.BytesIO()
    try:
        _Pickler(stream, protocol=pickle.HIGHEST_PROTOCOL).dump(graph)
    except (pickle.PicklingError, TypeError, AttributeError) as error:
        raise StateError(f"cannot save the state: {type(error).__name__}: {error}") from None
    return stream.getvalue()


def loads(data: bytes) -> object:
    """The graph :func:`dumps` saved, with fresh arrays (the views on the fresh bases)."""
    try:
        return pickle.loads(data)
    except Exception as error:
        raise StateError(f"cannot restore the state ({len(data)} bytes): {type(error).__name__}: {error}") from None


class _Pickler(pickle.Pickler):
    def reducer_override(self, obj):
        if isinstance(obj, np.ndarray) and isinstance(obj.base, np.ndarray):
            return _view_reduction(obj)
        return NotImplemented


def _view_reduction(view: np.ndarray) -> tuple:
    root = view.base
    while isinstance(root.base, np.ndarray):
        root = root.base
    if type(view) is not np.ndarray or root.dtype.hasobject or view.dtype.hasobject:
        raise StateError(f"cannot save a view of type {type(view).__name__}, dtype {view.dtype} "
                         f"(base dtype {root.dtype}): only plain numeric views are kept as views")
    if not (root.flags.c_contiguous or root.flags.f_contiguous):
        raise StateError(f"cannot save a view {view.shape} of a non-contiguous array {root.shape}: "
                         f"its base is not one block of memory")
    offset = view.__array_interface__["data"][0] - root.__array_interface__["data"][0]
    return _view, (root, offset, view.shape, view.strides, view.dtype, view.flags.writeable)


def _view(root: np.ndarray, offset: int, shape: tuple, strides: tuple, dtype: np.dtype,
          writeable: bool) -> np.ndarray:
    """The view :func:`_view_reduction` described, on the restored ``root``."""
    memory = root.reshape(-1, order="A")   # root is contiguous: a 1-D view in memory order
    view = np.ndarray(shape, dtype, buffer=memory, offset=offset, strides=strides)
    if not writeable:
        view.flags.writeable = False
    return view

