"""The thin pythonfmu adapter that every insfmu FMU derives from.

A block (trajectory, mount, sensor, ...) is plain numpy code with a leading run axis and
an FMI-free interface, its :class:`insfmu.fmi.ports.Ports`; its FMU is a :class:`BlockSlave`
that declares one FMI variable per element of that interface, copies inputs into numpy
buffers, calls the ports with N = 1 run and exposes the output buffers. No physics lives
here, and nothing the batch engine would not run too.

Variable naming convention (one for all FMUs, see README "FMU variables"):

* scalars keep their name: ``t_phase``, ``seed``;
* a vector of n components is the FMI structured array ``name[1]`` … ``name[n]``
  (1-based, as Modelica and FMI structured naming do); a quaternion ``q_bi[1]`` is the
  scalar part;
* names carry the frame as a suffix (``r_i``, ``f_b``, ``omega_ib_b``) and datasheet units
  in the name where they are not SI (``gyro_bias_deg_h``).

Epoch inputs (``Ports.epoch_inputs``: the ``t_in`` of a block, the Strapdown's ``t_imu``)
start as NaN, "not connected": a block whose epoch input is still NaN at a step takes the
step's end t + h as the epoch of its inputs, so that an FMU alone (``fmpy.simulate_fmu``)
treats the start values of its inputs as constant inputs sampled at its own steps.

Errors: an exception in the block is caught here, logged with ``fmi2Error`` status and the
``logStatusError`` category (type, message, file and line; to the host's logger even when
it did not set loggingOn) and raised to pythonfmu, which returns fmi2Fatal from that call
(fmi2ExitInitializationMode, fmi2DoStep) and every later one; :mod:`insfmu.fmi.pythonfmu_layer`
says why not fmi2Error, and how the slave survives pythonfmu's exception path.
"""
from __future__ import annotations

import functools
import os
import struct
import sys
import traceback
import uuid
import xml.etree.ElementTree as ET
from typing import Callable

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from insfmu.fmi.ports import Port, PortArrays, Ports, element_names
from insfmu.fmi.pythonfmu_layer import HostLogger, keep_alive
from insfmu.fmi.seeding import component_seed
from insfmu.fmi.state import StateError, dumps, loads
from insfmu.fmi.units import BASE_UNITS, Unit

#: set while ``insfmu build`` builds FMUs: errors in a slave's ``__init__`` then propagate
BUILDING = "INSFMU_BUILDING"
#: one reference to a slave script's namespace per definition of its slave class (see
#: :meth:`BlockSlave.__init_subclass__`)
_NAMESPACES: list[dict] = []
_FMI_TYPE = {float: Real, int: Integer, bool: Boolean, str: String}
_FMI_NAME = {float: "real", int: "integer", bool: "boolean"}


class BlockSlave(Fmi2Slave):
    """Base class of the insfmu slaves: a product FMU names its block's ``ports`` (a
    :class:`~insfmu.fmi.ports.Ports` subclass) and its ``description``, nothing else; the
    variables are declared in the order hollow, parameters, inputs, outputs. (The test
    FMUs of ``tests/slaves`` have no ports: they declare variables with
    :meth:`parameter`, :meth:`input`, :meth:`output`, override :meth:`initialise` and
    define ``step(t, h)``.)"""

    author = "insfmu"
    ports: type[Ports] | None = None

    def __init_subclass__(cls, **kwargs):
        """Guard the subclass's ``__init__`` (run by pythonfmu at fmi2Instantiate): an
        exception there fails the FMU at fmi2ExitInitializationMode (pythonfmu's own path
        would return a null instance and no message). While ``insfmu build``
        builds the FMU it propagates, so that a broken slave is never packaged."""
        super().__init_subclass__(**kwargs)
        # pythonfmu 0.7 (PySlaveInstance.cpp, findClass) re-executes the slave script in
        # its module's namespace at every fmi2Instantiate, then releases a reference to that
        # namespace it never owned (Py_DECREF of PyModule_GetDict's borrowed reference).
        # Each execution defines the slave class again, so one reference kept here per
        # definition balances it. Without it the namespace is freed after a few instances
        # (sooner the fewer functions the script defines) and the next instance crashes.
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _NAMESPACES.append(module.__dict__)
        declare = cls.__init__

        def __init__(self, **arguments):
            try:
                declare(self, **arguments)
            except Exception as error:
                if os.environ.get(BUILDING) or not hasattr(self, "failure"):
                    raise
                self._record("fmi2Instantiate", error)   # raised at fmi2ExitInitializationMode

        cls.__init__ = __init__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.host_logger = HostLogger(kwargs.get("logger"), self.instance_name)
        self.parameters: dict[str, float | int | bool | str] = {}
        self.inputs: dict[str, np.ndarray] = {}
        self.outputs: dict[str, np.ndarray] = {}
        self.failure: str | None = None
        self.assigned: set[str] = set()  # parameters the importer set (the others keep their start value)
        self.units: dict[int, Unit] = {}  # value reference → unit of the Real variables that have one
        self.hollow = False
        self.register_variable(Boolean(
            "hollow", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="benchmark only: doStep does no physics (the exchange floor of make bench)",
            getter=lambda: self.hollow, setter=lambda value: setattr(self, "hollow", bool(value))))
        self.stop_time = None
        self.adapter: Ports | None = None  # the block behind its ports, built at initialisation
        #: what doStep calls, ``(function, inputs)`` for ``function(t, h, inputs)``: the
        #: block's step once it exists, straight (no frame of this class in between)
        self.stepping: tuple[Callable, object] = (self._step_hook, None)
        #: value reference → ("in" or "out", kind, column in the flat arrays of that kind)
        self.element_slots: dict[int, tuple[str, type, int]] = {}
        #: kind → value references → how get_<kind> reads them (:meth:`_read`) and
        #: set_<kind> writes them (:meth:`_write`)
        self.reads: dict[type, dict[tuple, Callable]] = {float: {}, int: {}, bool: {}}
        self.writes: dict[type, dict[tuple, Callable]] = {float: {}, int: {}, bool: {}}
        #: the epoch inputs' (1,) views, NaN until an importer sets them
        self.epoch_views: list[np.ndarray] = []
        self.own_clock = False   # an epoch input was NaN at initialisation
        if self.ports is None:
            return
        undeclared = sorted(set(self.ports.parameters()) - set(self.ports.domains()))
        if undeclared:   # raised at build time: a parameter is declared with its domain
            raise TypeError(f"{self.ports.model_name}: parameter(s) {', '.join(undeclared)} have no domain "
                            f"(insfmu.fmi.domains): declare one beside the unit and description")
        for name, (value, text, unit) in self.ports.parameters().items():
            self.parameter(name, value, text, unit)
        #: the inputs as the ports take them, one run: (1, size) or (1,) views of flat arrays
        self.port_inputs = PortArrays(self.ports.inputs, 1)
        #: the outputs: the slave's own until the block exists, then the block's
        self.port_outputs = PortArrays(self.ports.outputs, 1)
        self.epoch_views = [self.port_inputs.views[name] for name in self.ports.epoch_inputs]
        for view in self.epoch_views:
            view[...] = np.nan
        for side, arrays, ports in (("in", self.port_inputs, self.ports.inputs),
                                    ("out", self.port_outputs, self.ports.outputs)):
            for name, port in ports.items():
                self._register_slots(side, name, port, *arrays.column[name])

    def to_xml(self, model_options=None):
        """The model description, with a GUID derived from the interface (name and
        variables) instead of pythonfmu's random one, so that rebuilding an unchanged
        FMU gives the same GUID; the capabilities of :meth:`_capabilities`, the variables'
        units (:meth:`_add_units`), and a NaN start value written as XML Schema's ``NaN``."""
        interface = self.modelName + "".join(
            f"|{v.name}:{v.value_reference}:{v.causality}:{v.variability}:{type(v).__name__}"
            for v in self.vars.values())
        self.guid = uuid.uuid5(uuid.NAMESPACE_URL, "insfmu:" + interface)
        root = super().to_xml({**self._capabilities(), **(model_options or {})})
        self._add_units(root)
        for element in root.iter("Real"):
            if element.get("start") == "nan":
                element.set("start", "NaN")
        return root

    def _capabilities(self) -> dict[str, bool]:
        """The CoSimulation capabilities of a block's FMU: its state can be got, set and
        serialised (:meth:`_get_fmu_state`); a variable communication step size where the
        block declares it (``Ports.variable_step``). Test slaves keep pythonfmu's defaults."""
        if self.ports is None:
            return {}
        return {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                "canHandleVariableCommunicationStepSize": self.ports.variable_step}

    def _add_units(self, root: ET.Element) -> None:
        """Each Real variable's ``unit`` attribute and the ``UnitDefinitions`` of the units
        used (FMI 2.0: after ``CoSimulation``), with their ``BaseUnit`` where they have an
        SI form. Two units of one name must be the same unit."""
        definitions: dict[str, Unit] = {}
        for element, variable in zip(root.find("ModelVariables"), self.vars.values()):
            unit = self.units.get(variable.value_reference)
            if unit is None:
                continue
            if definitions.setdefault(unit.name, unit) != unit:
                raise ValueError(f"{self.modelName}: variable {variable.name!r} has unit {unit}, another "
                                 f"variable {definitions[unit.name]}: one name, two units")
            element.find("Real").set("unit", unit.name)
        if not definitions:
            return
        table = ET.Element("UnitDefinitions")
        for unit in definitions.values():
            entry = ET.SubElement(table, "Unit", name=unit.name)
            if unit.exponents is not None:
                base = {name: str(e) for name, e in zip(BASE_UNITS, unit.exponents) if e}
                base.update({"factor": repr(unit.factor)} if unit.factor != 1.0 else {})
                base.update({"offset": repr(unit.offset)} if unit.offset else {})
                ET.SubElement(entry, "BaseUnit", base)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, table)

    # -- interface declaration ------------------------------------------------------
    def parameter(self, name: str, default: float | int | bool | str, description: str = "",
                  unit: Unit | None = None) -> None:
        """A fixed parameter; its Python type (float, int, bool, str) sets the FMI type; a
        Real's ``unit``."""
        kind = type(default)
        if kind not in _FMI_TYPE:
            raise TypeError(f"parameter {name!r}: default {default!r} is not float, int, bool or str")
        self.parameters[name] = default

        def setter(value, name=name, kind=kind):
            self.parameters[name] = kind(value)
            self.assigned.add(name)

        variable = _FMI_TYPE[kind](
            name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description=description or None,
            getter=lambda name=name: self.parameters[name], setter=setter)
        self.register_variable(variable)
        self._declare_unit(variable, unit)

    def _declare_unit(self, variable, unit: Unit | None) -> None:
        """Remember a Real variable's unit for :meth:`_add_units`."""
        if unit is not None:
            if not isinstance(variable, Real):
                raise TypeError(f"variable {variable.name!r}: only a Real has a unit, not {unit.name!r}")
            self.units[variable.value_reference] = unit

    def assigned_parameters(self) -> dict[str, float | int | bool | str]:
        """The parameters the importer set, whatever their value (a value set equal to the
        start value is still a choice: a preset must not override it)."""
        return {name: self.parameters[name] for name in self.assigned}

    def input(self, name: str, size: int | None = None, kind: type = float,
              description: str = "", unit: Unit | None = None) -> np.ndarray:
        """An input (Real: continuous, Integer/Boolean: discrete); returns its buffer."""
        buffer = np.zeros(1 if size is None else size, dtype=kind)
        self.inputs[name] = buffer
        self._register_elements(name, size, kind, buffer, Fmi2Causality.input, description, unit)
        return buffer

    def output(self, name: str, size: int | None = None, kind: type = float,
               description: str = "", unit: Unit | None = None) -> np.ndarray:
        """An output (``initial=exact``; Integer/Boolean: discrete); returns its buffer."""
        buffer = np.zeros(1 if size is None else size, dtype=kind)
        self.outputs[name] = buffer
        self._register_elements(name, size, kind, buffer, Fmi2Causality.output, description, unit)
        return buffer

    def _register_slots(self, side: str, name: str, port: Port, kind: type, first: int) -> None:
        """FMI variables of a port's elements, read from and written to the flat arrays of
        ``self.port_inputs`` or ``self.port_outputs`` (``side``: "in" or "out")."""
        convert: Callable = {float: float, int: int, bool: bool}[kind]
        causality = Fmi2Causality.input if side == "in" else Fmi2Causality.output
        variability = Fmi2Variability.continuous if kind is float else Fmi2Variability.discrete
        initial = Fmi2Initial.exact if side == "out" else None
        flat = (lambda: self.port_inputs.flat[kind]) if side == "in" else (lambda: self.port_outputs.flat[kind])
        for k, element in enumerate(element_names(name, port.size)):
            column = first + k

            def getter(column=column):
                return convert(flat()[0, column])

            def setter(value, column=column):
                flat()[0, column] = value

            variable = _FMI_TYPE[kind](element, causality=causality, variability=variability, initial=initial,
                                       description=port.description or None, getter=getter, setter=setter)
            self.register_variable(variable, nested=False)
            self._declare_unit(variable, port.unit)
            self.element_slots[variable.value_reference] = (side, kind, column)

    # -- FMI get/set: one copy per call ------------------------------------------------
    def _read(self, vrs, kind: type) -> Callable[[], list]:
        """How ``get_<kind>(vrs)`` reads, made at its first call and kept in
        ``self.reads[kind]``: ``memoryview.tolist`` of the flat output (or input) columns
        when ``vrs`` are contiguous elements of ports of ``kind`` (a numpy slice's
        ``tolist`` costs about twice as much), numpy indexing when they are scattered, else
        pythonfmu's per-variable getters."""
        columns = self._columns(vrs, kind, None)
        if columns is None:
            read = functools.partial(getattr(Fmi2Slave, f"get_{_FMI_NAME[kind]}"), self, list(vrs))
        elif isinstance(columns[1], slice):
            read = memoryview(columns[0][columns[1]]).tolist
        else:
            read = functools.partial(_take, *columns)
        self.reads[kind][tuple(vrs)] = read
        return read

    def _write(self, vrs, kind: type) -> Callable:
        """How ``set_<kind>(vrs, values)`` writes (``write(*values)``), kept in
        ``self.writes[kind]``: ``struct.pack_into`` the flat input columns when ``vrs`` are
        contiguous elements of input ports of ``kind`` (numpy's conversion of a list costs
        about twice as much), numpy indexing when scattered, else pythonfmu's setters."""
        columns = self._columns(vrs, kind, "in")
        if columns is None:
            fallback = getattr(Fmi2Slave, f"set_{_FMI_NAME[kind]}")
            write = functools.partial(_pythonfmu_set, fallback, self, list(vrs))
        elif isinstance(columns[1], slice):
            target = memoryview(columns[0][columns[1]])
            write = functools.partial(struct.Struct(f"{len(target)}{target.format}").pack_into, target, 0)
        else:
            write = functools.partial(_put, *columns)
        self.writes[kind][tuple(vrs)] = write
        return write

    def _columns(self, vrs, kind: type, side: str | None):
        """``(flat row, columns)`` of ``vrs`` when they all are elements of ports of
        ``kind`` on one side (``side`` None: either), else None (pythonfmu's own path);
        ``columns`` is a slice where they are contiguous."""
        slots = [self.element_slots.get(vr) for vr in vrs]
        sides = {slot[0] for slot in slots if slot is not None}
        if not vrs or len(sides) != 1 or (side is not None and sides != {side}) \
                or not all(slot is not None and slot[1] is kind for slot in slots):
            return None
        arrays = self.port_inputs if sides.pop() == "in" else self.port_outputs
        columns = [slot[2] for slot in slots]
        if columns == list(range(columns[0], columns[0] + len(columns))):
            return arrays.flat[kind][0], slice(columns[0], columns[0] + len(columns))
        return arrays.flat[kind][0], np.array(columns)

    def get_real(self, vrs):
        return (self.reads[float].get(tuple(vrs)) or self._read(vrs, float))()

    def get_integer(self, vrs):
        return (self.reads[int].get(tuple(vrs)) or self._read(vrs, int))()

    def get_boolean(self, vrs):
        return (self.reads[bool].get(tuple(vrs)) or self._read(vrs, bool))()

    def set_real(self, vrs, values):
        (self.writes[float].get(tuple(vrs)) or self._write(vrs, float))(*values)

    def set_integer(self, vrs, values):
        (self.writes[int].get(tuple(vrs)) or self._write(vrs, int))(*values)

    def set_boolean(self, vrs, values):
        (self.writes[bool].get(tuple(vrs)) or self._write(vrs, bool))(*values)

    def _register_elements(self, name, size, kind, buffer, causality, description, unit):
        variability = Fmi2Variability.continuous if kind is float else Fmi2Variability.discrete
        initial = Fmi2Initial.exact if causality == Fmi2Causality.output else None
        convert: Callable = {float: float, int: int, bool: bool}[kind]
        for k, element in enumerate(element_names(name, size)):
            def getter(k=k):
                return convert(buffer[k])

            def setter(value, k=k):
                buffer[k] = value

            variable = _FMI_TYPE[kind](
                element, causality=causality, variability=variability, initial=initial,
                description=description or None, getter=getter, setter=setter)
            self.register_variable(variable, nested=False)
            self._declare_unit(variable, unit)

    # -- the block through its ports ------------------------------------------------
    def block_parameters(self) -> dict[str, float | int | bool | str]:
        """The parameters as the block takes them. The FMU parameter ``seed`` is the run
        seed; the block's is this instance's own, ``component_seed(seed, instance name)``
        (:mod:`insfmu.fmi.seeding`): every host names the instance at fmi2Instantiate, so two
        instances draw different streams under any master."""
        parameters = dict(self.parameters)
        if "seed" in parameters:
            parameters["seed"] = component_seed(parameters["seed"], self.instance_name)
        return parameters

    def initialise(self) -> None:
        """Check the parameters against their domains (:meth:`insfmu.fmi.ports.Ports.check_parameters`:
        the message the preflight gives), build the block from :meth:`block_parameters`; the
        outputs at the start time (an epoch input still NaN, not connected, is the start
        time there)."""
        self.ports.check_parameters(self.parameters, self.instance_name)
        self.adapter = self.ports(self.block_parameters(), set(self.assigned), 1, self.start_time, self.stop_time)
        unset = [view for view in self.epoch_views if np.isnan(view[0])]
        self._clocked(unset, self.start_time, self.adapter.start, self.port_inputs.views)
        self.port_outputs = self.adapter.out  # from now on the FMI getters read the block's arrays
        for reads in self.reads.values():
            reads.clear()
        self.own_clock = bool(unset)   # an input may still be connected later: look at every step
        self._bind_step()

    def _bind_step(self) -> None:
        """What doStep calls, on the current block and input arrays: the block's step
        straight, or through :meth:`_step_own_clock` while an epoch input may be NaN."""
        if self.ports is not None:
            self.epoch_views = [self.port_inputs.views[name] for name in self.ports.epoch_inputs]
        if self.adapter is None:
            self.stepping = (self._step_hook, None)
        else:
            self.stepping = (self._step_own_clock if self.own_clock else self.adapter.step, self.port_inputs.views)

    def _step_own_clock(self, t: float, h: float, inputs) -> None:
        """The block's step, with the epoch inputs still NaN (not connected) at t + h."""
        self._clocked([view for view in self.epoch_views if np.isnan(view[0])], t + h, self.adapter.step,
                      t, h, inputs)

    @staticmethod
    def _clocked(views: list, epoch: float, function: Callable, *args) -> None:
        """``function(*args)`` with the epoch inputs ``views`` at ``epoch``, NaN again after."""
        for view in views:
            view[0] = epoch
        try:
            function(*args)
        finally:
            for view in views:
                view[0] = np.nan

    def _step_hook(self, t: float, h: float, _inputs) -> None:
        """A test slave's step: its own ``step(t, h)``."""
        self.step(t, h)

    # -- FMU state: fmi2GetFMUstate, fmi2SetFMUstate, fmi2(De)SerializeFMUstate ----------
    #: what an FMU state holds: every attribute that changes after fmi2Instantiate (the
    #: block behind its ports holds the rest: its arrays, generators, tables, histories)
    STATE = ("parameters", "assigned", "hollow", "failure", "start_time", "stop_time",
             "adapter", "port_inputs", "port_outputs", "own_clock")

    def _get_fmu_state(self) -> bytes:
        """The state, pickled with its numpy views kept (:mod:`insfmu.fmi.state`).

        pythonfmu 0.7 (PySlaveInstance.cpp) keeps the returned object as the
        fmi2FMUstate (the one reference it owns, released by fmi2FreeFMUstate) and hands
        it to :meth:`_set_fmu_state` and to the static :meth:`_fmu_state_to_bytes`:
        immutable bytes serve every fmi2SetFMUstate of the same state and serialise as
        they are. A failure fails the call (:meth:`_raise`), not the FMU."""
        try:
            return dumps((self.modelName, {name: getattr(self, name) for name in self.STATE}))
        except Exception as error:
            message = f"{self.instance_name}: fmi2GetFMUstate: {type(error).__name__}: {error}"
        self._raise(message)

    def _set_fmu_state(self, state: bytes) -> None:
        """Restore a state of :meth:`_get_fmu_state` (of this FMU or another instance of its
        model, serialised or not): fresh copies of its objects, then the FMI getters and
        setters, the epoch inputs and the step rebound to them. A state that cannot be
        restored fails the call (:meth:`_raise`) and changes nothing."""
        try:
            model, attributes = loads(state)
            if model != self.modelName:
                raise StateError(f"the state is one of {model!r}, not of {self.modelName!r}")
        except Exception as error:
            message = f"{self.instance_name}: fmi2SetFMUstate: {type(error).__name__}: {error}"
        else:
            for name, value in attributes.items():
                setattr(self, name, value)
            self._bind_step()
            for cache in (*self.reads.values(), *self.writes.values()):
                cache.clear()   # their memoryviews and columns are of the arrays replaced
            return
        self._raise(message)

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        """fmi2SerializeFMUstate (pythonfmu calls it on the class, twice: size, then bytes)."""
        return state

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> bytes:
        """fmi2DeSerializeFMUstate: the bytes are the state."""
        return data

    # -- FMI entry points ------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.start_time = start_time
        self.stop_time = stop_time

    def exit_initialization_mode(self):
        if self.failure is not None:
            self._raise(f"{self.instance_name}: cannot initialise after the failure: {self.failure}")
        self._guarded("fmi2ExitInitializationMode", self.initialise)

    def do_step(self, current_time, step_size):
        if self.failure is not None:
            self._raise(f"{self.instance_name}: cannot step after the failure: {self.failure}")
        if self.hollow:  # no physics, but the real outputs change as a block's would: they cross as often
            if self.ports is not None and float in self.port_outputs.flat:
                self.port_outputs.flat[float][...] = current_time + step_size
            return True
        try:  # as _guarded, without its call: this is every step's path
            advance, inputs = self.stepping
            advance(current_time, step_size, inputs)  # the block's step, inputs held over the interval
            return True
        except Exception as error:
            self._record("fmi2DoStep", error)
        self._raise(f"{self.instance_name}: fmi2DoStep: {self.failure}")   # outside the handler: no chained error

    def _guarded(self, call: str, function: Callable, *args) -> None:
        """Run ``function``; an exception ends the FMU (:meth:`_raise`)."""
        try:
            function(*args)
            return
        except Exception as error:
            self._record(call, error)
        self._raise(f"{self.instance_name}: {call}: {self.failure}")

    def _record(self, call: str, error: Exception) -> None:
        """Keep the failure's message (type, text, file and line)."""
        where = traceback.extract_tb(error.__traceback__)[-1]
        self.failure = f"{type(error).__name__}: {error} ({where.filename.rsplit('/', 1)[-1]}:{where.lineno})"

    def _raise(self, message: str) -> None:
        """Log ``message`` as an error, then raise it through pythonfmu (fmi2Fatal)."""
        if self.host_logger.reachable and not self.host_logger.debug_logging():
            self.host_logger.log(int(Fmi2Status.error), "logStatusError", message)
        else:
            self.log(message, Fmi2Status.error, "logStatusError")
        keep_alive(self)
        raise FmuFailure(message)


class FmuFailure(RuntimeError):
    """A failed FMI call of a slave, raised to pythonfmu after its message was logged."""


def _take(row: np.ndarray, columns: np.ndarray) -> list:
    return row[columns].tolist()


def _put(row: np.ndarray, columns: np.ndarray, *values) -> None:
    row[columns] = values


def _pythonfmu_set(setter: Callable, slave: BlockSlave, vrs: list, *values) -> None:
    setter(slave, vrs, list(values))
