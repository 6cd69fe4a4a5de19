"""insfmu.numerics.layout: packed-array offsets from one declaration, as numba compiles them."""
import numpy as np
import pytest
from numba import njit

from insfmu.fmi.ports import Port, PortArrays
from insfmu.numerics import jit
from insfmu.numerics.layout import check_columns, layout, port_layouts

PARTS = layout("Parts", ("epoch", 1), ("axes", 3), ("flag", 1), ("tail", 0))
INNER = layout("Inner", ("a", 2), ("b", 1), start=PARTS.size)


def test_offsets_are_the_running_sum_of_the_widths():
    assert tuple(PARTS) == (0, 1, 4, 5, 5)   # epoch, axes, flag, tail, size
    assert PARTS.axes == 1 and PARTS.size == 5 and PARTS.span("axes") == slice(1, 4)
    assert (INNER.a, INNER.b, INNER.size) == (5, 7, 8)
    columns = np.arange(INNER.size)
    assert list(columns[PARTS.span("axes")]) == [1, 2, 3] and list(columns[INNER.span("a")]) == [5, 6]


@pytest.mark.parametrize("fields, message", [
    ((("a", 1), ("a", 2)), "'a' is repeated"),
    ((("size", 1),), "'size' is repeated, reserved"),
    ((("a", -1),), "field 'a' has width -1"),
    ((("a", 1.5),), "field 'a' has width 1.5"),
    ((("a", True),), "field 'a' has width True"),
    ((("rest", 0), ("a", 1)), "field 'rest' of width 0 .* must be the last"),
])
def test_a_bad_declaration_is_refused_by_name(fields, message):
    with pytest.raises(ValueError, match=f"layout Bad: .*{message}"):
        layout("Bad", *fields)


@njit
def _read(a):
    return a[PARTS.axes + 2] + a[INNER.b] * 100.0 + PARTS.size * 10000.0


def test_a_kernel_reads_the_offsets_as_constants():
    a = np.arange(10.0)
    assert _read(a) == 3.0 + 700.0 + 50000.0


def test_port_layouts_are_where_port_arrays_put_the_ports():
    ports = {"x": Port(3, float), "ok": Port(None, bool), "t": Port(None, float), "n": Port(None, int),
             "y": Port(2, float)}
    layouts = port_layouts("Test", {name: p.size for name, p in ports.items()},
                           {name: p.kind for name, p in ports.items() if p.kind is not float})
    arrays = PortArrays(ports, 2)
    for name, (kind, first) in arrays.column.items():
        assert getattr(layouts[kind], name) == first
    assert layouts[float].size == arrays.flat[float].shape[1] == 6
    check_columns("Test", arrays.column, layouts)
    reordered = PortArrays({"t": ports["t"], **ports}, 2)
    with pytest.raises(ValueError, match="Test: port columns .* are not the kernel's"):
        check_columns("Test", reordered.column, layouts)



def test_the_kernel_cache_key_covers_the_files_of_the_layouts_a_kernel_reads():
    """numba freezes a global layout into the machine code: a layout changed in another
    file must give its readers another cache folder."""
    from imu_fmu import calibration, gyro_model
    assert calibration.GYRO.source == calibration.__file__
    sources = jit._kernel_sources(gyro_model.gyro_axis_error.py_func, set())
    assert calibration.__file__ in sources
