"""FMU state (issue 14, item 7): insfmu.fmu_state keeps numpy views as views."""
from __future__ import annotations

import numpy as np
import pytest

from insfmu import fmu_state
from insfmu.ports import PortArrays


def test_views_stay_views_of_the_restored_arrays():
    """A PortArrays' named views, a view of a view, a transposed and a reversed view: after
    the round trip each writes into the restored flat array, and the original is untouched."""
    from insfmu.ports import Port

    arrays = PortArrays({"a": Port(3), "b": Port(None), "n": Port(None, int)}, 2)
    graph = {"arrays": arrays, "inner": arrays.views["a"][:, 1:], "t": arrays.flat[float].T,
             "back": arrays.flat[float][::-1, ::-2]}
    restored = fmu_state.loads(fmu_state.dumps(graph))
    flat = restored["arrays"].flat[float]
    restored["arrays"].views["b"][1] = 5.0
    restored["inner"][0, 0] = 7.0
    restored["t"][0, 1] = 9.0
    restored["back"][0, 0] = 11.0
    assert flat.tolist() == [[0.0, 7.0, 0.0, 0.0], [9.0, 0.0, 0.0, 11.0]]
    assert restored["arrays"].views.flat is restored["arrays"].flat
    assert not arrays.flat[float].any()


def test_numba_kernels_survive_the_round_trip():
    from nav_fmu.strapdown import rotation_quaternion

    assert fmu_state.loads(fmu_state.dumps({"k": rotation_quaternion}))["k"] is rotation_quaternion


def test_a_view_of_a_non_contiguous_array_is_refused_by_name():
    base = np.ndarray((4,), float, buffer=bytearray(64), strides=(16,))   # no owner array of its memory
    with pytest.raises(fmu_state.StateError, match=r"a view \(3,\) of a non-contiguous array \(4,\)"):
        fmu_state.dumps(base[1:])

