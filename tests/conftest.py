"""Shared fixtures: the test FMUs of tests/slaves, built once per session, and scenario helpers."""
from __future__ import annotations

import dataclasses
import os
import sys
from fractions import Fraction
from pathlib import Path

import pytest

from insfmu.cosim.scenario import Component, Connection, Connector, Scenario
from insfmu.cosim.scratch import remove as remove_scratch
from insfmu.fmi.build import build_all

SLAVES = Path(__file__).parent / "slaves"


def pytest_sessionfinish(session, exitstatus):
    session.config._insfmu_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave without the interpreter's finalisation (see insfmu.cli.entry: pythonfmu's
    library may corrupt the heap in its static destructors after Python has finalised,
    turning a green session into exit code 134). Everything is reported by now; the
    session's scratch folder (insfmu.cosim.scratch) is removed first, as os._exit does not."""
    status = getattr(config, "_insfmu_exitstatus", None)
    if status is not None:
        remove_scratch()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def fmus_folder(tmp_path_factory, name: str) -> Path:
    """``<session tmp>/fmus/<name>``: inside the fmus/ folder above every test's tmp_path,
    where a scenario may take its FMUs from (insfmu.cosim.ssp.source_roots)."""
    folder = tmp_path_factory.getbasetemp() / "fmus" / name
    folder.mkdir(parents=True)
    return folder


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> Path:
    """Folder holding Signal, Gain, Integrator, Counter and Faulty .fmu files."""
    dest = fmus_folder(tmp_path_factory, "test")
    build_all(dest, [SLAVES])
    return dest


@pytest.fixture(scope="session")
def product_fmus(tmp_path_factory) -> Path:
    """Folder holding the product FMUs of the four *_fmu folders, built for this session."""
    dest = fmus_folder(tmp_path_factory, "product")
    build_all(dest)
    return dest


def component(fmus: Path, name: str, fmu: str, step: str | None = None, parameters: dict | None = None,
              inputs: tuple[str, ...] = (), outputs: tuple[str, ...] = ()) -> Component:
    """A component of a test FMU with Real connectors."""
    connectors = tuple(Connector(n, "input", "Real") for n in inputs) + \
        tuple(Connector(n, "output", "Real") for n in outputs)
    return Component(name, fmus / f"{fmu}.fmu", step=None if step is None else Fraction(step),
                     parameters=parameters or {}, connectors=connectors)


def link(text: str) -> Connection:
    """``"a.y -> b.u"`` as a Connection."""
    start, end = (part.strip() for part in text.split("->"))
    return Connection(*start.split(".", 1), *end.split(".", 1))


def scenario(components, links=(), stop: str = "1", **kwargs) -> Scenario:
    return Scenario("test", tuple(components), tuple(link(t) for t in links), stop_time=Fraction(stop), **kwargs)


def step_flat_and_separate(adapters, flat, separate, first: bool, t: float, h: float) -> None:
    """Start (``first``) or step two adapters of one block at once: ``adapters[0]`` with
    the views of ``flat`` (a PortArrays of its inputs, as an FMU holds them),
    ``adapters[1]`` with ``separate``, one array per input (as the batch engine holds
    them), given the same values."""
    for name, view in flat.views.items():
        separate[name][...] = view
    for adapter, inputs in zip(adapters, (flat.views, separate)):
        if first:
            adapter.start(inputs)
        else:
            adapter.step(t, h, inputs)


def step_correction(block, t: float, dtheta, dv, temperature, saturated, valid) -> dict:
    """``block.step`` of a SensorCorrectionBlock on the inputs of each unit (item u of each
    sequence is unit u's; with one unit, unit 2's are unit 1's), placed in a PortArrays of
    its INPUTS as an FMU holds them."""
    from insfmu.fmi.ports import Port, PortArrays
    from nav_fmu.sensor_correction import INPUT_KINDS, INPUTS

    arrays = PortArrays({name: Port(size, INPUT_KINDS.get(name, float)) for name, size in INPUTS.items()},
                        block.n_runs)
    for u in (1, 2):
        unit = min(u, block.n_units) - 1
        for name, values in (("dtheta", dtheta), ("dv", dv), ("temperature", temperature),
                             ("saturated", saturated), ("valid", valid)):
            arrays.views[f"{name}_{u}"][...] = values[unit]
    arrays.views["t_in"][...] = t
    return block.step(arrays.flat[float], arrays.flat[bool])


#: Relative tolerance for numbers computed with transcendental functions and compared with
#: numbers another machine computed and committed: numpy dispatches sin, cos, exp, log,
#: power to SIMD variants by CPU (SVML on AVX-512, within 4 ulp), glibc's libm picks FMA
#: variants by CPU, and OpenBLAS picks its kernels (summation order) by CPU, so the last
#: bits of such values are not portable. 1e-9 is some 10⁷ ulp: far above an ulp chain
#: through a closed-form value, far below any change a test or a reader would care about.
ACROSS_MACHINES = 1e-9


def assert_close_tree(found, expected, rel: float = ACROSS_MACHINES, where: str = "") -> None:
    """``found == expected`` for nested dicts, lists, tuples and dataclasses (their compared
    fields), except that two
    floats need only agree to ``rel`` relative (an exact zero stays exact); the message names
    the first place that differs."""
    if dataclasses.is_dataclass(found) and not isinstance(found, type):
        assert type(found) is type(expected), f"{where}: {type(found).__name__} vs {type(expected).__name__}"
        for f in (f for f in dataclasses.fields(found) if f.compare):
            assert_close_tree(getattr(found, f.name), getattr(expected, f.name), rel, f"{where}.{f.name}")
    elif isinstance(found, dict):
        assert isinstance(expected, dict) and list(found) == list(expected), \
            f"{where}: keys {list(found)[:8]} vs {list(expected)[:8] if isinstance(expected, dict) else expected!r}"
        for key in found:
            assert_close_tree(found[key], expected[key], rel, f"{where}[{key!r}]")
    elif isinstance(found, (list, tuple)):
        assert type(found) is type(expected) and len(found) == len(expected), f"{where}: {found!r} vs {expected!r}"
        for k, (a, b) in enumerate(zip(found, expected)):
            assert_close_tree(a, b, rel, f"{where}[{k}]")
    elif isinstance(found, float) and isinstance(expected, float):
        assert abs(found - expected) <= rel * max(abs(found), abs(expected)), \
            f"{where}: {found!r} vs {expected!r} (more than {rel:g} relative apart)"
    else:
        assert found == expected, f"{where}: {found!r} vs {expected!r}"
