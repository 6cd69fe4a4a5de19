"""Fixed-step multi-rate co-simulation master over fmpy's ``FMU2Slave``.

The schedule (:mod:`insfmu.cosim.schedule`) says which component steps at which tick; this
module only carries values between the FMUs:

* **initialisation**: parameters and start values are set in initialisation mode; the
  components leave it in Gauss-Seidel order, each after its inputs were set from the
  outputs of the components that left before it;
* **Gauss-Seidel** (default): at a tick, the due components step in order, each reading
  its inputs just before its own step — the outputs of a component that stepped earlier
  in the same tick are already at t + h;
* **Jacobi**: every due component reads its inputs from the values at the tick's start;
* values cross the FMI boundary through preallocated ctypes buffers, by fmpy's raw ctypes
  functions: after each step a component's connected outputs are read into its output
  buffer, laid out destination by destination in the order of the destinations' input
  buffers: a destination's inputs of one type from one source are set straight from that
  slice, and only inputs gathered from several sources are copied (one copy per run);
  an input buffer is set only when its bytes changed; outputs that are only
  recorded are read at the recorded ticks;
* an FMI status above warning stops the run with a :class:`SimulationError` that names
  the component, the call, the time and the component's last log messages; fmi2Discard
  (a step the FMU refused) ends the run the same way, never as a traceback;
* a recorded value that is not finite (NaN, ±inf) fails the run the same way, naming the
  variable and the time of the first one (checked every :data:`FINITE_CHECK_ROWS` rows
  and at the end);
* a signal recorded by :func:`insfmu.cosim.interrupts.caught` ends the run between two ticks
  with :class:`Interrupted` (the rows so far in its ``partial``);
* an FMU is loaded only if its bundled code is the code the process runs
  (:func:`check_fmus`, :mod:`insfmu.fmi.bundles`).
"""
from __future__ import annotations

import ctypes
import logging
import time as wallclock
import zipfile
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave, calloc, fmi2Boolean, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE, fmi2Integer, fmi2Real, fmi2ValueReference, free)
from fmpy.logging import addLoggerProxy

from insfmu.cosim import scratch
from insfmu.cosim.interrupts import StopRequest
from insfmu.cosim.scenario import Component, Scenario, recorded_outputs
from insfmu.cosim.schedule import READ, Schedule, make_schedule
from insfmu.fmi import bundles
from insfmu.fmi.calls import bare_function
from insfmu.fmi.seeding import takes_run_seed

log = logging.getLogger(__name__)

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
#: recorded rows checked for non-finite values at once (a fraction of a µs a row then; the
#: run fails at most this many rows after the first bad value, and names that value)
FINITE_CHECK_ROWS = 256
#: FMI type → (ctypes element, fmpy getter, fmpy setter)
_TYPES = {"Real": (fmi2Real, "fmi2GetReal", "fmi2SetReal"),
          "Integer": (fmi2Integer, "fmi2GetInteger", "fmi2SetInteger"),
          "Boolean": (fmi2Boolean, "fmi2GetBoolean", "fmi2SetBoolean")}


class SimulationError(RuntimeError):
    """An FMU call failed; ``partial`` holds what was recorded up to then."""

    def __init__(self, message: str, partial: "Result | None" = None):
        super().__init__(message)
        self.partial = partial


class Interrupted(SimulationError):
    """The run stopped between two ticks on a signal (``stop`` of :func:`run`);
    ``signal`` is its number."""

    def __init__(self, stop: StopRequest, time: float):
        super().__init__(f"interrupted at t = {time:.9g} s by {stop.name}: every component had stepped to "
                         f"t, the rows recorded up to then are kept")
        self.signal = stop.signal


@dataclass
class Result:
    """What a run recorded: ``values[row, column]`` at ``time[row]``."""

    scenario: Scenario
    schedule: Schedule
    columns: list[str]
    time: np.ndarray
    values: np.ndarray
    step_counts: dict[str, int]
    wall_time: float
    jacobi: bool
    warnings: list[str] = field(default_factory=list)
    startup_time: float = 0.0  #: wall time to instantiate and initialise [s]
    #: with ``run(..., measure=True)``: component → {"do_step", "exchange"} wall seconds
    timings: dict[str, dict[str, float]] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]


def _label(status: int) -> str:
    return STATUS[status].capitalize() if 0 <= status < len(STATUS) else f"Status{status}"


def _route_log(environment, instance, status, category, message):
    target = _LOG_ROUTES.get(environment)
    if target is not None:
        target.log(status, message)


# fmpy's logger proxy keeps ONE C-level Python logger for the whole process (the last one
# registered): every instance registers this same, never-freed callback, which routes each
# message to its instance through the componentEnvironment pointer.
_LOG_ROUTES: dict[int, "_Instance"] = {}
_LOGGER = fmi2CallbackLoggerTYPE(_route_log)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class _Buffer:
    """Value references and values of one FMI type, as ctypes arrays with a numpy view.
    ``within``: ``(buffer, first)``, the values are elements ``first…`` of another
    buffer's (an input buffer fed by one source aliases that source's output buffer)."""

    def __init__(self, fmi_type: str, vrs: list[int], names: list[str] = (),
                 within: "tuple[_Buffer, int] | None" = None):
        element, self.get_name, self.set_name = _TYPES[fmi_type]
        self.names = list(names)
        self.n = len(vrs)
        self.vr = (fmi2ValueReference * self.n)(*vrs)
        self.item = ctypes.sizeof(element)
        if within is None:
            self.raw = (element * self.n)()
        else:
            self.raw = (element * self.n).from_buffer(within[0].raw, within[1] * self.item)
        self.values = np.ctypeslib.as_array(self.raw) if self.n else np.zeros(0)
        self.sent = b""  # inputs: the bytes last set in the FMU (none yet)


class _Instance:
    """One FMU instance and the buffers the master exchanges with it."""

    def __init__(self, name: str, unzipped: Path, model):
        self.name = name
        self.model = model
        self.variables = {v.name: v for v in model.modelVariables}
        self.messages: deque[str] = deque(maxlen=20)
        self.warnings: list[str] = []
        self.logged_status = 0  # highest status logged during the current call
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _LOGGER
        self.callbacks.allocateMemory = _ALLOCATE
        self.callbacks.freeMemory = _FREE
        self.callbacks.componentEnvironment = id(self)
        addLoggerProxy(ctypes.byref(self.callbacks))
        _LOG_ROUTES[id(self)] = self
        self.fmu = FMU2Slave(guid=model.guid, unzipDirectory=str(unzipped),
                             modelIdentifier=model.coSimulation.modelIdentifier, instanceName=name)
        self.outputs: dict[str, _Buffer] = {}  # connected outputs, read after every step
        self.recorded_only: dict[str, _Buffer] = {}  # read only when a row is recorded
        self.inputs: dict[str, _Buffer] = {}
        #: the inputs gathered from several sources: (to, from) byte views, one per run
        self.transfers: list[tuple[memoryview, memoryview]] = []
        self.reads: list[_Buffer] = []  # set by _wire
        self.writes: list[_Buffer] = []
        # the hot calls (bind_calls): (buffer, function, its arguments) and fmi2DoStep's
        self.read_calls: list[tuple[_Buffer, Callable, tuple]] = []
        self.write_calls: list[tuple[_Buffer, Callable, tuple]] = []
        self.step_call: tuple[Callable, tuple, fmi2Real, fmi2Real] | None = None
        self.steps = 0
        self.clock: dict[str, float] | None = None  # {"do_step", "exchange"} when measured

    def log(self, status: int, message: bytes) -> None:
        self.logged_status = max(self.logged_status, status)
        text = f"[{_label(status).lower()}] {message.decode('utf-8', 'replace')}"
        self.messages.append(text)
        if status == 1:
            self.warnings.append(text)
            log.warning("%s: %s", self.name, text)

    def call(self, what: str, time: float, function: Callable, *args):
        """``function(*args)``; a status above warning, returned or logged during the call,
        raises :class:`SimulationError`."""
        self.logged_status = 0
        result = None
        try:
            result = function(*args)
            returned = 0
        except FMICallException as error:
            returned = error.status
        self._checked(what, time, returned)
        return result

    def _checked(self, what: str, time: float, returned: int) -> None:
        """Raise :class:`SimulationError` if the call returned, or logged during the call,
        a status above warning. (The hot calls of the loop do not reset ``logged_status``:
        it only rises above warning in a call that then fails the run.)"""
        if max(returned, self.logged_status) > 1:
            outcome = f"returned fmi2{_label(returned)}"
            if self.logged_status > max(returned, 1):
                outcome = f"logged fmi2{_label(self.logged_status)} and {outcome}"
            elif returned == 2:
                outcome += " (the FMU refused the step)"
            last = "\n  ".join(self.messages) or "(none)"
            raise SimulationError(f"component {self.name!r}: {what} at t = {time:.9g} s {outcome}; "
                                  f"its last log messages:\n  {last}")

    def free(self) -> None:
        """fmi2FreeInstance, leaving the shared library loaded. fmpy's ``freeInstance`` also
        unloads it (dlclose); pythonfmu's library hosts the slave's Python objects, which
        reference cycles may keep alive until a later garbage collection, so unloading its
        code under them is not safe."""
        if self.fmu.component is not None:
            self.fmu.fmi2FreeInstance(self.fmu.component)
            self.fmu.component = None
        _LOG_ROUTES.pop(id(self), None)

    def measure(self) -> None:
        """From now on, add the wall time of every doStep and exchange to ``self.clock``."""
        self.clock = {"do_step": 0.0, "exchange": 0.0}
        for method, key in (("write_inputs", "exchange"), ("do_step", "do_step"), ("read_outputs", "exchange")):
            def timed(*args, call=getattr(self, method), key=key):
                started = wallclock.perf_counter()
                call(*args)
                self.clock[key] += wallclock.perf_counter() - started
            setattr(self, method, timed)

    def read_recorded(self, time: float):
        """The outputs that are recorded but drive nothing, before a row is recorded."""
        self._read(self.recorded_only.values(), time)

    def bind_calls(self) -> None:
        """The loop's FMI calls, once the instance exists: the FMU's bare C functions
        (:func:`insfmu.fmi.calls.bare_function`) with ctypes arguments built once."""
        component = ctypes.c_void_p(self.fmu.component)

        def bare(name):
            return bare_function(self.fmu, name)

        self.read_calls = [(b, bare(b.get_name), (component, b.vr, ctypes.c_size_t(b.n), b.raw)) for b in self.reads]
        self.write_calls = [(b, bare(b.set_name), (component, b.vr, ctypes.c_size_t(b.n), b.raw)) for b in self.writes]
        t, h = fmi2Real(), fmi2Real()
        no_state_saved = fmi2Boolean(1)  # noSetFMUStatePriorCommunicationPoint: the master never goes back
        self.step_call = (bare("fmi2DoStep"), (component, t, h, no_state_saved), t, h)

    def read_outputs(self, time: float):
        for buffer, function, arguments in self.read_calls:
            status = function(*arguments)
            if status > 1 or self.logged_status > 1:
                self._checked(buffer.get_name, time, status)

    def _read(self, buffers, time: float):
        for buffer in buffers:
            if buffer.n:
                self.call(buffer.get_name, time, getattr(self.fmu, buffer.get_name),
                          self.fmu.component, buffer.vr, buffer.n, buffer.raw)

    def do_step(self, t: float, h: float):
        function, arguments, at, step = self.step_call
        at.value, step.value = t, h
        status = function(*arguments)
        if status > 1 or self.logged_status > 1:
            self._checked("fmi2DoStep", t, status)
        self.steps += 1

    def write_inputs(self, time: float):
        for to, of in self.transfers:
            to[:] = of
        for buffer, function, arguments in self.write_calls:
            # an FMU keeps its inputs: values set already need not cross again (comparing a
            # bytes copy is cheaper than comparing two memoryviews: BENCHMARKS.md)
            now = bytes(buffer.raw)
            if now != buffer.sent:
                status = function(*arguments)
                if status > 1 or self.logged_status > 1:
                    self._checked(buffer.set_name, time, status)
                buffer.sent = now


def _slave_module(source: Path) -> str | None:
    """The module name of a pythonfmu slave (``resources/slavemodule.txt``), else None."""
    with zipfile.ZipFile(source) as archive:
        if "resources/slavemodule.txt" not in archive.namelist():
            return None
        return archive.read("resources/slavemodule.txt").decode().strip()


def _check_script_names(sources: list[Path]) -> None:
    """pythonfmu loads a slave as a module named after its script: two different FMUs
    whose scripts share a name cannot live in one process."""
    seen: dict[str, Path] = {}
    for source in sources:
        module = _slave_module(source)
        if module is None:
            continue
        if module in seen:
            raise bundles.BundleError(
                f"{seen[module]} and {source} are pythonfmu FMUs whose slave scripts share the name "
                f"{module!r}.py; pythonfmu cannot load both in one process: rename one script")
        seen[module] = source


# Each FMU file is extracted once per process, in the process's scratch root (insfmu.cosim.scratch),
# and its folder kept until the process ends:
# pythonfmu imports the slave script once per process (sys.modules), and that module keeps
# using files of the folder it came from, so a later run must find them where they were.
_EXTRACTED: dict[tuple[Path, int, int], Path] = {}


def _unzipped(source: Path) -> Path:
    """The folder where ``source`` is extracted for this process."""
    stat = source.stat()
    key = (source.resolve(), stat.st_mtime_ns, stat.st_size)
    if key not in _EXTRACTED:
        folder = scratch.folder(f"fmu_{source.stem}_")
        extract(str(source), unzipdir=str(folder))
        _EXTRACTED[key] = folder
    return _EXTRACTED[key]


def check_fmus(scenario: Scenario) -> None:
    """Refuse a scenario whose FMUs cannot run their own code in this process: two slave
    scripts of one name or bundled code that differs from what the process already runs
    (:class:`insfmu.fmi.bundles.BundleError`)."""
    sources = sorted({c.source for c in scenario.components})
    _check_script_names(sources)
    bundles.check(sources)


def _recorded_columns(scenario: Scenario, instances: dict[str, _Instance]) -> list[tuple[str, str]]:
    """(component, output) pairs to record: the scenario's patterns, or every output."""
    outputs = [(name, v.name) for name, instance in instances.items()
               for v in instance.model.modelVariables if v.causality == "output" and v.type in _TYPES]
    if not scenario.recorded:
        return outputs
    pairs = {f"{c}.{v}": (c, v) for c, v in outputs}
    chosen, unmatched = recorded_outputs(scenario.recorded, list(pairs))
    if unmatched:
        raise SimulationError(f"recorded variable pattern {unmatched[0]!r} matches no output of any component")
    return [pairs[name] for name in chosen]


def _instantiate(instance: _Instance) -> None:
    try:
        instance.fmu.instantiate(visible=False, callbacks=instance.callbacks, loggingOn=True)
    except FMICallException:
        raise
    except Exception:  # fmpy: "Failed to instantiate model" (a null component)
        raise FMICallException("fmi2Instantiate", 3) from None
    instance.bind_calls()


def _set_parameters(instance: _Instance, values: dict, time: float) -> None:
    fmu = instance.fmu
    for name, value in values.items():
        variable = instance.variables[name]
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean,
                  "String": fmu.setString}[variable.type]
        instance.call(f"fmi2Set{variable.type} of {name!r}", time, setter,
                      [variable.valueReference], [value])


def _parameters(component: Component, instance: _Instance, seed: int) -> dict:
    """The bound parameters, plus the run ``seed`` for an FMU that takes one the scenario
    leaves free (the FMU derives its streams from it and its instance name)."""
    if not takes_run_seed(instance.variables.get("seed")) or "seed" in component.parameters:
        return component.parameters
    return {**component.parameters, "seed": seed}


def run(scenario: Scenario, jacobi: bool = False,
        progress: Callable[[int, int], None] | None = None, measure: bool = False,
        stop: StopRequest | None = None) -> Result:
    """Run ``scenario`` through its FMUs; see the module docstring for the algorithm.
    ``measure``: time each component's doStep and exchange (``Result.timings``);
    ``stop``: looked at between ticks, once its signal is set the run ends with
    :class:`Interrupted` (:func:`insfmu.cosim.interrupts.caught`)."""
    schedule = make_schedule(scenario)
    sources = sorted({c.source for c in scenario.components})
    check_fmus(scenario)
    started = wallclock.perf_counter()
    unzipped = {s: _unzipped(s) for s in sources}
    models = {s: read_model_description(str(s)) for s in sources}
    instances: dict[str, _Instance] = {}
    try:
        for c in scenario.components:
            instances[c.name] = _Instance(c.name, unzipped[c.source], models[c.source])
        if measure:
            for instance in instances.values():
                instance.measure()
        return _simulate(scenario, schedule, instances, jacobi, progress, started, stop or StopRequest())
    finally:
        for instance in instances.values():
            instance.free()


def _wire(scenario: Scenario, instances: dict[str, _Instance], recorded: list[tuple[str, str]]):
    """Allocate every instance's buffers and its input transfers. An input buffer lists a
    component's connected inputs of one type in value-reference order (the FMU's own
    order, so that its setter copies one contiguous block); a source's connected output
    buffer lists, destination by destination, the outputs each destination takes, in that
    destination's order. So the inputs of one type that come from one source are a slice
    of its output buffer, which the input buffer aliases; where they come from several,
    each run from one source is one copy between byte views (a memoryview slice
    assignment, cheaper than ``ctypes.memmove``: BENCHMARKS.md)."""
    def kind(component: str, variable: str) -> str:
        return instances[component].variables[variable].type

    def vr(component: str, variable: str) -> int:
        return instances[component].variables[variable].valueReference

    # destination → type → its incoming connections in value-reference order
    incoming = {name: {k: sorted((c for c in scenario.connections
                                  if c.end_element == name and kind(name, c.end_connector) == k),
                                 key=lambda c: vr(name, c.end_connector)) for k in _TYPES} for name in instances}
    connected = {(c.start_element, c.start_connector) for c in scenario.connections}
    for name, instance in instances.items():
        for k in _TYPES:
            now = [c.start_connector for destination in instances for c in incoming[destination][k]
                   if c.start_element == name]
            later = list(dict.fromkeys(v for c, v in recorded if c == name and kind(c, v) == k
                                       and (c, v) not in connected))
            instance.outputs[k] = _Buffer(k, [vr(name, v) for v in now], now)
            instance.recorded_only[k] = _Buffer(k, [vr(name, v) for v in later], later)
    taken = {(name, k): 0 for name in instances for k in _TYPES}  # outputs handed out so far
    for name, instance in instances.items():
        for k in _TYPES:
            mine = incoming[name][k]
            vrs = [vr(name, c.end_connector) for c in mine]
            sources = {c.start_element for c in mine}
            if len(sources) == 1:  # one source: its outputs for us are our input buffer, no copy
                source = sources.pop()
                instance.inputs[k] = _Buffer(k, vrs, within=(instances[source].outputs[k], taken[source, k]))
                taken[source, k] += len(mine)
                continue
            buffer = instance.inputs[k] = _Buffer(k, vrs)
            runs: list[list] = []  # [source buffer, first element there, first element here, elements]
            for i, c in enumerate(mine):
                out = instances[c.start_element].outputs[k]
                j = taken[c.start_element, k]
                taken[c.start_element, k] += 1
                if runs and runs[-1][0] is out and runs[-1][1] + runs[-1][3] == j and runs[-1][2] + runs[-1][3] == i:
                    runs[-1][3] += 1
                else:
                    runs.append([out, j, i, 1])
            here = memoryview(buffer.raw).cast("B")
            instance.transfers += [(here[i * buffer.item:(i + n) * buffer.item],
                                    memoryview(out.raw).cast("B")[j * out.item:(j + n) * out.item])
                                   for out, j, i, n in runs]
    for instance in instances.values():
        instance.reads = [b for b in instance.outputs.values() if b.n]
        instance.writes = [b for b in instance.inputs.values() if b.n]


def _record_plan(recorded, instances):
    """(column indices, output values, indices in them) per instance and type."""
    plan = []
    for name, instance in instances.items():
        for buffer in [*instance.outputs.values(), *instance.recorded_only.values()]:
            pairs = [(k, buffer.names.index(v)) for k, (c, v) in enumerate(recorded)
                     if c == name and v in buffer.names]
            if pairs:
                plan.append((np.array([k for k, _ in pairs]), buffer.values, np.array([j for _, j in pairs])))
    return plan


def _simulate(scenario: Scenario, schedule: Schedule, instances: dict[str, _Instance], jacobi: bool,
              progress, started: float, interrupt: StopRequest) -> Result:
    recorded = _recorded_columns(scenario, instances)
    _wire(scenario, instances, recorded)
    plan = _record_plan(recorded, instances)
    # rows also where the components whose epoch t is recorded hold each recorded epoch
    lags = schedule.epoch_lags(jacobi)
    lag = max((lags[c] for c, v in recorded if v == "t"), default=0)
    n_rows = len(schedule.record_ticks(lag))
    times = np.empty(n_rows)
    values = np.empty((n_rows, len(recorded)))
    rows = 0
    checked = 0   # rows found finite so far
    startup = 0.0

    def record(tick: int):
        nonlocal rows
        for instance in instances.values():
            instance.read_recorded(tick_times[tick])
        times[rows] = tick_times[tick]
        for columns, source, index in plan:
            values[rows, columns] = source[index]
        rows += 1
        if rows - checked >= FINITE_CHECK_ROWS:
            check_finite()

    def check_finite():
        """Fail the run at the first recorded value that is not finite (the rows after it
        are dropped): no result is ever computed from NaN."""
        nonlocal rows, checked
        bad = ~np.isfinite(values[checked:rows])
        if bad.any():
            row, column = np.argwhere(bad)[0]
            rows = checked + row + 1
            raise SimulationError(f"the outputs went non-finite: {recorded[column][0]}.{recorded[column][1]} = "
                                  f"{values[rows - 1, column]} at t = {times[rows - 1]:.9g} s (the first recorded "
                                  f"value that is not finite); the run stops there")
        checked = rows

    def result() -> Result:
        return Result(scenario, schedule, [f"{c}.{v}" for c, v in recorded], times[:rows].copy(),
                      values[:rows].copy(), {n: i.steps for n, i in instances.items()},
                      wallclock.perf_counter() - started, jacobi,
                      [f"{n}: {w}" for n, i in instances.items() for w in i.warnings], startup,
                      {n: dict(i.clock) for n, i in instances.items() if i.clock is not None})

    tick_times = schedule.times().tolist()
    t0, stop = tick_times[0], float(scenario.stop_time)
    order = [instances[name] for name in schedule.order]
    try:
        for c in scenario.components:
            instance = instances[c.name]
            instance.call("fmi2Instantiate", t0, _instantiate, instance)
            instance.call("fmi2SetupExperiment", t0, instance.fmu.setupExperiment, None, t0, stop)
            instance.call("fmi2EnterInitializationMode", t0, instance.fmu.enterInitializationMode)
            _set_parameters(instance, _parameters(c, instance, scenario.seed), t0)
            if interrupt.signal:
                raise Interrupted(interrupt, t0)
        for instance in order:
            instance.write_inputs(t0)
            instance.call("fmi2ExitInitializationMode", t0, instance.fmu.exitInitializationMode)
            instance.read_outputs(t0)
        record(0)
        startup = wallclock.perf_counter() - started
        for _, t, actions in schedule.walk(instances, jacobi, schedule.recorded(lag), record, progress):
            if interrupt.signal:
                raise Interrupted(interrupt, t)
            for kind, instance, h in actions:
                if kind == READ:
                    instance.write_inputs(t)
                else:
                    instance.do_step(t, h)
                    instance.read_outputs(t + h)
        check_finite()
        for instance in order:
            instance.call("fmi2Terminate", stop, instance.fmu.terminate)
    except SimulationError as error:
        error.partial = result()
        raise
    return result()
