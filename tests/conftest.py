"""Shared fixtures: the test FMUs of tests/slaves, built once per session, and scenario helpers."""
from __future__ import annotations

import os
import sys
from fractions import Fraction
from pathlib import Path

import pytest

from insfmu.build import build_all
from insfmu.scratch import remove as remove_scratch
from insfmu.scenario import Component, Connection, Connector, Scenario

SLAVES = Path(__file__).parent / "slaves"


def pytest_sessionfinish(session, exitstatus):
    session.config._insfmu_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave without the interpreter's finalisation (see insfmu.cli.entry: pythonfmu's
    library may corrupt the heap in its static destructors after Python has finalised,
    turning a green session into exit code 134). Everything is reported by now; the
    session's scratch folder (insfmu.scratch) is removed first, as os._exit does not."""
    status = getattr(config, "_insfmu_exitstatus", None)
    if status is not None:
        remove_scratch()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def fmus_folder(tmp_path_factory, name: str) -> Path:
    """``<session tmp>/fmus/<name>``: inside the fmus/ folder above every test's tmp_path,
    where a scenario may take its FMUs from (insfmu.ssp.source_roots)."""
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
