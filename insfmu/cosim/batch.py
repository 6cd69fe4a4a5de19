"""Batch engine: a scenario's blocks stepped in-process for N runs at once.

The same block code as the FMUs (each component's :class:`insfmu.fmi.ports.Ports`), with the
leading run axis N instead of one FMU instance per run, and no FMI in between. The
schedule is the master's (:mod:`insfmu.cosim.schedule`): the same ticks, Gauss-Seidel order or
Jacobi, sample and hold, the last step cut at the stop time, and the same initialisation
(each component leaves initialisation in order, after its inputs were set from the
components that left before it). Values move between blocks as arrays: an input is a copy
of the source's outputs taken when its component steps, into a :class:`insfmu.fmi.ports.PortArrays`
of the component's inputs (one flat array per kind, as an FMU holds them, so that a block
steps on the same arrays in both engines). Where the blocks declare how, stretches of ticks
run compiled across blocks, Python only between them (:mod:`insfmu.cosim.compiled_ticks`).

Runs ("lanes"): lane k runs with the run seed ``seed_k`` (:func:`run_seeds`); every
component with a ``seed`` parameter the scenario leaves free gets
``component_seed(seed_k, name)`` in lane k, what its FMU, named after the component,
derives from the run seed ``seed_k`` the master sets (:mod:`insfmu.fmi.seeding`), and a bound
``seed`` S gives ``component_seed(S, name)`` in every lane; the blocks draw per-run
streams (:mod:`insfmu.numerics.random_streams`). So lane k and an FMU run of seed ``seed_k``
compute the same numbers (the equality test of issue 7). A component whose draws and
inputs are the same in every lane (no free seed, its sources alike: the Trajectory) is
stepped once, N = 1, and its outputs feed all lanes.

What a batch keeps is decided by the observers given to :func:`run_lanes`, called at each
recorded tick (:class:`LaneRecorder` keeps whole time series of a few lanes;
:mod:`insfmu.study.campaign` reduces every lane on the fly).

Public: :func:`run_lanes`, :func:`run_seeds`, :func:`block_ports`, :func:`plan`, :class:`LaneRecorder`,
:class:`Lanes`, :class:`BatchError`.
"""
from __future__ import annotations

import fnmatch
import importlib
import re
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol, Sequence

import numpy as np
from fmpy import read_model_description

from insfmu.cosim.compiled_ticks import compiled_ticks
from insfmu.cosim.master import Result
from insfmu.cosim.scenario import Component, Scenario
from insfmu.cosim.schedule import READ, make_schedule
from insfmu.fmi.ports import PortArrays, Ports, element_names
from insfmu.fmi.seeding import MAX_SEED, component_seed

#: FMU model name → its block's ports (module:class)
BLOCKS = {"Trajectory": "trajectory_fmu.ports:TrajectoryPorts", "Mount": "imu_fmu.ports:MountPorts",
          "ImuSensor": "imu_fmu.ports:ImuSensorPorts",
          "SensorCorrection": "nav_fmu.ports:SensorCorrectionPorts",
          "Strapdown": "nav_fmu.ports:StrapdownPorts",
          "StrapdownEkf": "nav_fmu.ports:StrapdownEkfPorts", "Gnss": "gnss_fmu.ports:GnssPorts",
          "ImuLog": "imu_fmu.ports:ImuLogPorts", "GnssLog": "gnss_fmu.ports:GnssLogPorts"}
_ELEMENT = re.compile(r"(.+)\[(\d+)\]")


class BatchError(ValueError):
    """A scenario the batch engine cannot run (bad input: exit 2); names the component."""


class BatchFailure(BatchError):
    """A batch that failed while it ran (a block's step raised, outputs went non-finite):
    a failed simulation, exit 1; names the component, the call and the time."""


def run_seeds(seed: int, runs: int) -> list[int]:
    """The run seeds of a batch: seed_k = seed + k, so that lane 0 is the scenario's own
    run and ``insfmu run --seed <seed + k>`` replays lane k through the FMUs."""
    if runs < 1:
        raise BatchError(f"runs={runs}: give at least one run")
    if seed < 0 or seed + runs - 1 > MAX_SEED:
        raise BatchError(f"seed={seed}: the run seeds seed … seed + runs − 1 must lie in [0, {MAX_SEED}] "
                         f"(the FMUs' parameter seed is an FMI Integer)")
    return [seed + k for k in range(runs)]


def block_ports(component: Component) -> type[Ports]:
    """The ports of ``component``'s FMU, checked against the FMU's variables (an FMU built
    from other code than this insfmu would run other numbers)."""
    if not Path(component.source).is_file():
        raise BatchError(f"component {component.name!r}: its FMU {component.source} does not exist; "
                         f"build the FMUs first (make fmus)")
    try:
        model = read_model_description(str(component.source))
    except Exception as error:
        raise BatchError(f"component {component.name!r}: cannot read {component.source}: {error}") from None
    if model.modelName not in BLOCKS:
        raise BatchError(f"component {component.name!r}: {component.source} is the FMU {model.modelName!r}, "
                         f"not an insfmu block; the batch engine steps {', '.join(BLOCKS)} only "
                         f"(run this scenario with `insfmu run`)")
    module, name = BLOCKS[model.modelName].split(":")
    ports = getattr(importlib.import_module(module), name)
    expected = {"hollow", *ports.parameters(),
                *(e for n, p in {**ports.inputs, **ports.outputs}.items() for e in element_names(n, p.size))}
    actual = {v.name for v in model.modelVariables}
    if expected != actual:
        differ = sorted(expected ^ actual)
        raise BatchError(f"component {component.name!r}: {component.source} has other variables than the "
                         f"{model.modelName} block of this insfmu ({', '.join(differ[:5])}"
                         f"{' …' if len(differ) > 5 else ''}): rebuild the FMUs (make fmus)")
    return ports


def _element(name: str) -> tuple[str, int | None]:
    match = _ELEMENT.fullmatch(name)
    return (match[1], int(match[2]) - 1) if match else (name, None)


def _as_columns(array: np.ndarray) -> np.ndarray:
    """(N,) → (N, 1) view; (N, n) unchanged."""
    return array[:, None] if array.ndim == 1 else array


@dataclass
class _Gather:
    """Copy of source outputs into a block's input: ``inputs[name][:, to] = out[source][:, of]``
    (``into``: the destination, a view of the input when ``to`` is every component)."""

    name: str
    source: "_Block"
    output: str
    to: np.ndarray | slice
    of: np.ndarray | slice
    into: np.ndarray | None = None


@dataclass
class _Block:
    component: Component
    ports: type[Ports]
    n: int                               # lanes stepped: 1 (alike in every lane) or N
    instance: Ports | None = None
    inputs: dict[str, np.ndarray] = field(default_factory=dict)
    columns: dict[str, np.ndarray] = field(default_factory=dict)  # (n, k) views of the inputs
    out: dict[str, np.ndarray] = field(default_factory=dict)
    gathers: list[_Gather] = field(default_factory=list)
    steps: int = 0

    @property
    def name(self) -> str:
        return self.component.name

    def gather(self) -> None:
        for g in self.gathers:
            if g.into is not None:  # the whole vector, in order: one copy (broadcast from a block stepped once)
                np.copyto(g.into, g.source.out[g.output])
            else:
                self.columns[g.name][:, g.to] = _as_columns(g.source.out[g.output])[:, g.of]

    def call(self, what: str, t: float, function: Callable, *args):
        try:
            result = function(*args)
        except Exception as error:   # a refused start is bad input, a failed step a failed run
            kind = BatchError if what == "initialisation" else BatchFailure
            raise kind(f"component {self.name!r}: {what} at t = {t:.9g} s failed: "
                       f"{type(error).__name__}: {error}") from error
        self.out = result  # the block's own output arrays: read only, no copy per step
        return result


@dataclass
class Lanes:
    """What observers see at a recorded tick: each block's current outputs, arrays with
    ``n`` rows (1 for a block alike in every lane: broadcast it)."""

    runs: int
    blocks: dict[str, _Block]
    #: (component, name) → (the block's output array, its broadcast view): made again only
    #: when the block hands another array (numpy's broadcast_to costs some 6 µs a call)
    _views: dict = field(default_factory=dict, repr=False, compare=False)

    def output(self, component: str, name: str) -> np.ndarray:
        """The output ``name`` of ``component`` for every lane, (N, ...) (a read-only broadcast
        view of the block's array, for a block stepped once too)."""
        value = self.blocks[component].out[name]
        kept = self._views.get((component, name))
        if kept is not None and kept[0] is value:
            return kept[1]
        view = np.broadcast_to(value, (self.runs,) + value.shape[1:])
        self._views[(component, name)] = (value, view)
        return view


class Observer(Protocol):
    def record(self, row: int, time: float, lanes: Lanes) -> None: ...


def _parameters(component: Component, ports: type[Ports], seeds: Sequence[int]):
    """(values, assigned) as the FMU of ``component`` would hand them to its block in
    lanes of run seeds ``seeds`` (one for a block stepped once): start values overridden
    by the scenario's, converted to the parameter's type, and ``seed`` per lane the
    stream seed the FMU named ``component.name`` derives from its run seed: the lane's
    when the scenario leaves ``seed`` free, else the bound one."""
    defaults = ports.parameters()
    unknown = sorted(set(component.parameters) - set(defaults))
    if unknown:
        raise BatchError(f"component {component.name!r}: unknown parameter(s) {', '.join(unknown)}")
    values = {name: value for name, (value, *_) in defaults.items()}
    for name, value in component.parameters.items():
        values[name] = type(values[name])(value)
    assigned = set(component.parameters)
    if "seed" in defaults:
        runs = seeds if "seed" not in component.parameters else [values["seed"]] * len(seeds)
        values["seed"] = [component_seed(s, component.name) for s in runs]
        assigned.add("seed")
    return values, assigned


def plan(scenario: Scenario, runs: int) -> dict[str, _Block]:
    """The blocks in scenario order, each with its lane count (1 for a block alike in
    every run: no free ``seed`` and sources alike) and input buffers."""
    ports = {c.name: block_ports(c) for c in scenario.components}
    sources = {c.name: {k.start_element for k in scenario.connections if k.end_element == c.name}
               for c in scenario.components}
    varies: dict[str, bool] = {}

    def lane_dependent(name: str, visiting=()) -> bool:
        if name not in varies:
            component = next(c for c in scenario.components if c.name == name)
            own = "seed" in ports[name].parameters() and "seed" not in component.parameters
            varies[name] = own or any(lane_dependent(s, visiting + (name,)) for s in sources[name]
                                      if s not in visiting)
        return varies[name]

    blocks = {}
    for c in scenario.components:
        n = runs if lane_dependent(c.name) else 1
        block = _Block(c, ports[c.name], n)
        block.inputs = PortArrays(block.ports.inputs, n).views   # flat per kind, as an FMU holds its inputs
        block.columns = {name: _as_columns(view) for name, view in block.inputs.items()}
        block.out = {name: np.zeros((1,) if port.size is None else (1, port.size), dtype=port.kind)
                     for name, port in block.ports.outputs.items()}
        blocks[c.name] = block
    groups: dict[tuple[str, str, str, str], list[tuple[int, int]]] = {}
    for k in scenario.connections:
        (to_name, to), (of_name, of) = _element(k.end_connector), _element(k.start_connector)
        target, source = blocks[k.end_element], blocks[k.start_element]
        if to_name not in target.ports.inputs or of_name not in source.ports.outputs:
            raise BatchError(f"connection {k}: {target.name}.{to_name} is not an input or "
                             f"{source.name}.{of_name} not an output of the blocks")
        groups.setdefault((target.name, to_name, source.name, of_name), []).append((to or 0, of or 0))
    for (target, to_name, source, of_name), pairs in groups.items():
        to, of = (np.array(x) for x in zip(*sorted(pairs)))
        size = blocks[target].columns[to_name].shape[1]
        full = len(pairs) == size and np.array_equal(to, np.arange(size)) and np.array_equal(of, to)
        blocks[target].gathers.append(_Gather(to_name, blocks[source], of_name, to, of,
                                              blocks[target].inputs[to_name] if full else None))
    return blocks


def run_lanes(scenario: Scenario, seeds: Sequence[int], observers: Sequence[Observer] = (),
              jacobi: bool = False, progress: Callable[[int, int], None] | None = None,
              compiled: bool | None = None) -> dict:
    """Step ``scenario`` for one lane per run seed in ``seeds``; observers see every
    recorded tick (row 0 at the start time). ``compiled``: run stretches of ticks in
    compiled code where the blocks declare how (:mod:`insfmu.cosim.compiled_ticks`; False:
    tick by tick in Python, the same numbers; None: compiled when the batch is long enough
    to pay for it, :func:`insfmu.cosim.compiled_ticks.worth_compiling`). Returns the run's timings:
    ``wall_time``, ``startup_time`` [s], ``step_counts``, ``lanes_stepped`` (component → 1
    or N), ``compiled`` (whether it ran compiled ticks)."""
    started = wallclock.perf_counter()
    schedule = make_schedule(scenario)
    runs = len(seeds)
    blocks = plan(scenario, runs)
    lanes = Lanes(runs, blocks)
    tick_times = schedule.times().tolist()
    t0, stop = tick_times[0], float(scenario.stop_time)
    for name in schedule.order:
        block = blocks[name]
        values, assigned = _parameters(block.component, block.ports, seeds if block.n == runs else seeds[:1])
        if block.n == 1 and "seed" in values:  # one seed, as an FMU hands it
            values["seed"] = values["seed"][0]
        block.gather()
        block.instance = _build(block, values, assigned, t0, stop)
        block.call("initialisation", t0, block.instance.start, block.inputs)
    for observer in observers:
        observer.record(0, t0, lanes)
    ahead = compiled_ticks(schedule, blocks, jacobi, always=bool(compiled)) if compiled is not False else None
    startup = wallclock.perf_counter() - started
    row = 0

    def record(tick: int) -> None:
        nonlocal row
        row += 1
        for observer in observers:
            observer.record(row, tick_times[tick], lanes)

    for _, t, actions in schedule.walk(blocks, jacobi, schedule.recorded(), record, progress, ahead):
        for kind, block, h in actions:
            if kind == READ:
                block.gather()
            else:
                block.call("step", t, block.instance.step, t, h, block.inputs)
                block.steps += 1
    return {"wall_time": wallclock.perf_counter() - started, "startup_time": startup,
            "step_counts": {name: b.steps for name, b in blocks.items()},
            "lanes_stepped": {name: b.n for name, b in blocks.items()}, "jacobi": jacobi,
            "compiled": ahead is not None}


def _build(block: _Block, values: dict, assigned: set, t0: float, stop: float) -> Ports:
    try:
        return block.ports(values, assigned, block.n, t0, stop)
    except Exception as error:
        raise BatchError(f"component {block.name!r}: initialisation at t = {t0:.9g} s failed: "
                         f"{type(error).__name__}: {error}") from error


def recorded_columns(scenario: Scenario, blocks: dict[str, _Block]) -> list[tuple[str, str, str, int | None]]:
    """(component, FMI name, output, element) of the recorded outputs, in the master's
    column order (:func:`insfmu.cosim.master._recorded_columns`: components in scenario order,
    outputs in FMU variable order, filtered by the scenario's patterns)."""
    columns = []
    for name, block in blocks.items():
        for output, port in block.ports.outputs.items():
            for k, element in enumerate(element_names(output, port.size)):
                columns.append((name, element, output, None if port.size is None else k))
    if scenario.recorded:
        columns = [c for c in columns if any(fnmatch.fnmatchcase(f"{c[0]}.{c[1]}", p) for p in scenario.recorded)]
    return columns


class LaneRecorder:
    """Keeps the recorded columns of a few lanes, as the master records one run."""

    def __init__(self, scenario: Scenario, lanes: Sequence[int]):
        schedule = make_schedule(scenario)
        self.scenario, self.schedule, self.lanes = scenario, schedule, list(lanes)
        self.n_rows = len(schedule.record_ticks())
        self.time = np.empty(self.n_rows)
        self.values = None
        self.columns = None

    def record(self, row: int, time: float, lanes: Lanes) -> None:
        if self.columns is None:
            self.columns = recorded_columns(self.scenario, lanes.blocks)
            self.values = np.empty((len(self.lanes), self.n_rows, len(self.columns)))
        self.time[row] = time
        for j, (component, _, output, k) in enumerate(self.columns):
            value = lanes.output(component, output)
            self.values[:, row, j] = value[self.lanes] if k is None else value[self.lanes, k]

    def result(self, lane: int, timings: dict) -> Result:
        """Lane ``lane`` (a run index given at construction) as a master :class:`Result`."""
        i = self.lanes.index(lane)
        return Result(self.scenario, self.schedule, [f"{c}.{e}" for c, e, _, _ in self.columns],
                      self.time.copy(), self.values[i].copy(), dict(timings["step_counts"]),
                      timings["wall_time"], timings["jacobi"], [], timings["startup_time"])
