"""What is checked before a simulation, by ``insfmu validate``, ``run`` and ``batch`` alike.

A scenario that passes :mod:`insfmu.cosim.ssp` (schema, names, types, connections, record
patterns) is checked here against what the blocks will do with it, so that every bad value
ends with exit code 2 and a message naming the file, ``Component.parameter``, the value and
what would be valid, before any FMU is loaded:

1. **each value in its domain** (:mod:`insfmu.fmi.domains`, declared with the parameter in the
   block's interface): :func:`check_bound` for the values the scenario binds (the message
   names its file and line), :func:`check_override` for a ``--set`` (the message names it);
2. **each block built once from its values** (:func:`check`), as its FMU builds it at
   fmi2ExitInitializationMode: what one parameter cannot say alone (phase times in order,
   a latency below the fix interval, a replay file that exists, has the right columns,
   finite values and increasing times) is refused the same way;
3. **the run's size** (:func:`estimate`): memory and wall time from the schedule, the
   recorded columns and the number of runs, refused above :data:`MEMORY_FRACTION` of the
   machine's memory or :data:`WALL_TIME_LIMIT`, so that a huge stop time or run count is a
   message, not a MemoryError.
4. **the navigation's hand-over state** (:func:`handover_warnings`): a Strapdown whose
   bound initial position, velocity or attitude is far from the truth of the scenario's
   Trajectory at the start time gets a warning naming the distance (the initial errors
   are parameters of their own; a state left at another motion's default is a mistake).

Only FMUs that are insfmu blocks of this code (:data:`insfmu.cosim.batch.BLOCKS`, same variables)
are checked by 1 and 2; another FMU refuses its own values when it is initialised (exit 1).

Public: :func:`check_bound`, :func:`check_override`, :func:`check`, :func:`estimate`,
:func:`handover_warnings`, :class:`Estimate`.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.batch import BLOCKS, BatchError, block_ports
from insfmu.cosim.new_scenario import truth_component
from insfmu.cosim.scenario import Component, Scenario, recorded_outputs
from insfmu.cosim.schedule import make_schedule
from insfmu.fmi.domains import DomainError
from insfmu.fmi.ports import Ports
from insfmu.fmi.seeding import component_seed, takes_run_seed
from nav_fmu.handover import NAVIGATION_MODELS, release_state

#: the largest share of the machine's physical memory a run may be estimated to need
MEMORY_FRACTION = 0.5
#: the longest wall time a run or batch may be estimated to need [s]: a week (the whole
#: mission takes a minute through the FMUs, six on the batch engine at 1000 runs)
WALL_TIME_LIMIT = 7 * 86400.0
#: wall time per tick of the master through the FMUs, per doStep [s] (BENCHMARKS.md: the
#: six-block chain at 55-81 µs per tick; rounded up)
MASTER_SECONDS_PER_STEP = 15e-6
#: wall time of the batch engine per run and IMU sample, on one core [s] (BENCHMARKS.md:
#: 1000 runs of the mission in 343 s on two cores: 1.0 µs)
BATCH_SECONDS_PER_LANE_SAMPLE = 1.2e-6
#: memory of the batch engine per worker and per run [bytes] (BENCHMARKS.md: 505 MiB per
#: worker at 500 runs, 200 MiB at one)
BATCH_BASE_BYTES, BATCH_LANE_BYTES = 256 * 2**20, 2**20
#: the master's memory per tick [bytes]: the tick times as an array (8) and as a list of
#: floats (8 + 24), the recording flags as an array and a list (1 + 8), rounded up
MASTER_BYTES_PER_TICK = 56
#: a bound hand-over state farther than these from the truth at the start time is warned
#: about: position [m], velocity [m/s], attitude [rad]; the state the tools write
#: (:func:`nav_fmu.handover.release_state`) is the truth's to the last bit
HANDOVER_LIMITS = (1.0, 0.01, 1e-4)


def _where(scenario: Scenario, component: Component) -> str:
    origin = scenario.origin or "<scenario>"
    return f"{origin}:{component.line}: component {component.name!r}" if component.line else \
        f"{origin}: component {component.name!r}"


def interface(component: Component) -> type[Ports] | None:
    """The block interface of ``component``'s FMU when it is an insfmu block of this code
    (same model name and variables), else None."""
    try:
        model = ssp.model_description(component.source)
    except Exception:
        return None   # ssp.check has said why already
    if model.modelName not in BLOCKS:
        return None
    try:
        return block_ports(component)
    except BatchError:
        return None   # built from other code: its own FMU checks its values


def check_bound(scenario: Scenario) -> None:
    """Every value the scenario binds lies in its parameter's domain; else :class:`SspError`
    naming the scenario file and line, ``Component.parameter``, the value and the domain."""
    for c in scenario.components:
        ports = interface(c)
        if ports is not None:
            _checked(ports, c.parameters, c.name, _where(scenario, c))


def check_override(scenario: Scenario, component: str, parameter: str, value, text: str) -> None:
    """A ``--set`` value lies in its parameter's domain; else :class:`SspError` naming it."""
    ports = interface(scenario.component(component))
    if ports is not None:
        _checked(ports, {parameter: value}, component, f"--set {text!r}")


def _checked(ports: type[Ports], values: dict, owner: str, where: str) -> None:
    try:
        ports.check_parameters(values, owner)
    except DomainError as error:
        raise ssp.SspError(f"{where}: {error}") from None


def check(scenario: Scenario, runs: int | None = None, workers: int = 1) -> "Estimate":
    """Everything a run (``runs`` None: through the FMUs) or a batch of ``runs`` on
    ``workers`` needs before it starts: its size (:func:`estimate`), then every block built
    from its values (:func:`build_blocks`); the estimate."""
    found = estimate(scenario, runs, workers)
    found.refuse_above_limits(scenario)
    build_blocks(scenario)
    return dataclasses.replace(found, warnings=tuple(handover_warnings(scenario)))


#: the hand-over state's parameters and their sizes
HANDOVER_STATE = (("initial_r_i", 3), ("initial_v_i", 3), ("initial_q_bi", 4))


def _vector(values: dict, name: str, n: int) -> np.ndarray:
    return np.array([float(values[f"{name}[{k}]"]) for k in range(1, n + 1)])


def handover_warnings(scenario: Scenario) -> list[str]:
    """A message for each Strapdown block whose hand-over state (``initial_r_i``,
    ``initial_v_i``, ``initial_q_bi``) lies beyond :data:`HANDOVER_LIMITS` of the truth at
    the start time, the truth being the scenario's one Trajectory block; none when there is
    no such pair."""
    source = truth_component(scenario)
    if source is None or interface(source) is None:
        return []
    t0 = float(scenario.start_time)
    truth = release_state(source.parameters, t0)
    messages = []
    for c in scenario.components:
        ports = interface(c)
        if ports is None or ports.model_name not in NAVIGATION_MODELS:
            continue
        values, _ = block_values(scenario, c, ports)
        r_nav, v_nav, q_nav = (_vector(values, name, n) for name, n in HANDOVER_STATE)
        r_true, v_true, q_true = (_vector(truth, name, n) for name, n in HANDOVER_STATE)
        dr, dv = float(np.linalg.norm(r_nav - r_true)), float(np.linalg.norm(v_nav - v_true))
        angle = 2 * math.acos(min(1.0, abs(float(q_nav @ q_true)) / float(np.linalg.norm(q_nav))))
        if dr > HANDOVER_LIMITS[0] or dv > HANDOVER_LIMITS[1] or angle > HANDOVER_LIMITS[2]:
            messages.append(
                f"{_where(scenario, c)}: its hand-over state (initial_r_i, initial_v_i, initial_q_bi) is {dr:.4g} m, "
                f"{dv:.4g} m/s and {math.degrees(angle):.4g}° from the truth of {source.name!r} at t0 = {t0:g} s "
                f"(the initial errors are the parameters initial_r_error_i, initial_v_error_i, "
                f"initial_attitude_error_b); bind the truth's state: `insfmu scenario new DEST --from SCENARIO` "
                f"writes it (nav_fmu.handover.release_state)")
    return messages


def block_values(scenario: Scenario, component: Component, ports: type[Ports]) -> tuple[dict, set[str]]:
    """The parameters the block of ``component`` is built with and the names its importer
    sets, as under :mod:`insfmu.cosim.master` and :class:`insfmu.fmi.slave.BlockSlave`: the start
    values, the bound values over them, the run seed for a ``seed`` left free, and the
    instance's own seed derived from it."""
    values = {name: value for name, (value, _, _) in ports.parameters().items()}
    values.update(component.parameters)
    assigned = set(component.parameters)
    if "seed" in values and "seed" not in component.parameters and takes_run_seed(_variable(component, "seed")):
        values["seed"] = scenario.seed
        assigned.add("seed")
    if "seed" in values:
        values["seed"] = component_seed(values["seed"], component.name)
    return values, assigned


def _variable(component: Component, name: str):
    return {v.name: v for v in ssp.model_description(component.source).modelVariables}.get(name)


def build_blocks(scenario: Scenario) -> None:
    """Build each block once from its values (one run), as its FMU does at
    fmi2ExitInitializationMode; a block that refuses them gives :class:`SspError` naming
    the component and the block's message (cross-parameter rules, replay files)."""
    start = float(scenario.start_time)
    stop = None if scenario.stop_time is None else float(scenario.stop_time)
    for c in scenario.components:
        ports = interface(c)
        if ports is None:
            continue
        values, assigned = block_values(scenario, c, ports)
        try:
            ports(values, assigned, 1, start, stop)
        except Exception as error:   # the block's own refusal, whatever its type: a message, not a traceback
            raise ssp.SspError(f"{_where(scenario, c)}: the {ports.model_name} block refuses its parameters: "
                               f"{type(error).__name__}: {error}") from None


@dataclass(frozen=True)
class Estimate:
    """What a run (or a batch of ``runs``) is estimated to need: ``memory`` [bytes, peak]
    and ``seconds`` of wall time; ``runs`` None for a run through the FMUs. (The disk its
    results need is checked where they go: :class:`insfmu.cosim.outfolder.OutputFolder`.)"""

    runs: int | None
    memory: float
    seconds: float
    warnings: tuple[str, ...] = ()   #: what may be a mistake but runs (:func:`handover_warnings`)

    def refuse_above_limits(self, scenario: Scenario) -> None:
        """:class:`SspError` if the estimate is above a limit: :data:`MEMORY_FRACTION` of
        the physical memory, :data:`WALL_TIME_LIMIT`."""
        what = f"{scenario.origin or scenario.name}: {float(scenario.stop_time - scenario.start_time):g} s" + \
            (f" × {self.runs} runs" if self.runs is not None else "")
        memory = MEMORY_FRACTION * _physical_memory()
        if self.memory > memory:
            raise ssp.SspError(f"{what} would need about {self.memory / 2**30:.3g} GiB of memory; the limit is "
                               f"{memory / 2**30:.3g} GiB ({MEMORY_FRACTION:.0%} of this machine's): shorten the "
                               f"stop time, record less (outputInterval, Record) or run fewer runs")
        if self.seconds > WALL_TIME_LIMIT:
            raise ssp.SspError(f"{what} would take about {self.seconds / 86400:.3g} days; the limit is "
                               f"{WALL_TIME_LIMIT / 86400:g} days: shorten the stop time or run fewer runs")


def _physical_memory() -> float:
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def estimate(scenario: Scenario, runs: int | None = None, workers: int = 1) -> Estimate:
    """The memory and wall time of ``scenario``, from its schedule: through the FMUs
    (``runs`` None) the tick times, the recorded rows × columns (twice: the result copies
    them) and a doStep cost; on the batch engine ``workers`` processes of
    :data:`BATCH_BASE_BYTES` + :data:`BATCH_LANE_BYTES` per run and a cost per run and
    IMU sample."""
    schedule = make_schedule(scenario)
    rows = schedule.n_ticks // schedule.record_every + 2
    if runs is None:
        steps = sum(schedule.step_count(name) for name in schedule.periods)
        columns = _recorded_columns(scenario)
        memory = MASTER_BYTES_PER_TICK * (schedule.n_ticks + 1) + 8.0 * 2 * rows * (columns + 1)
        return Estimate(None, memory, MASTER_SECONDS_PER_STEP * steps)
    per_worker = -(-runs // max(1, workers))
    memory = max(1, workers) * (BATCH_BASE_BYTES + BATCH_LANE_BYTES * per_worker) + 8.0 * (schedule.n_ticks + 1)
    samples = max(schedule.step_count(name) for name in schedule.periods)
    return Estimate(runs, memory, BATCH_SECONDS_PER_LANE_SAMPLE * samples * per_worker)


def _recorded_columns(scenario: Scenario) -> int:
    """How many variables a run records (every output when the scenario names none)."""
    outputs = [f"{c.name}.{v.name}" for c in scenario.components
               for v in ssp.model_description(c.source).modelVariables
               if v.causality == "output" and v.type in ("Real", "Integer", "Boolean")]
    if not scenario.recorded:
        return len(outputs)
    return len(recorded_outputs(scenario.recorded, outputs)[0])

