"""A cold start's compilation, in parallel: every kernel a scenario's blocks call, compiled
before its first run, one block per process.

numba compiles a kernel the first time it is called, so a chain's first run compiles its
blocks' kernels one after another in the one process that steps them (BENCHMARKS.md,
"Cold start"). The compiled code is cached on disk under a
key of the sources' content (:mod:`insfmu.numerics.jit`), so a process can compile kernels
for another. :func:`compile_kernels` builds each component's block from the scenario's
values in a pool of processes (one component a task, the slowest to compile first) and steps
it twice on zero inputs, its epoch inputs set as an unconnected FMU sets them, with one run
(an FMU, a batch worker of one lane) and with two (a batch worker of more: its inputs are
strided views of the flat port arrays, another array type for numba). That calls every
kernel the block's steps call with the argument types of the real run — a kernel is
compiled for its argument types, not its values, and a step kernel is compiled whole,
every branch — so the run that follows, in this process, in an FMU or in a batch worker,
loads them from the cache.

A signal while the kernels compile (SIGINT, SIGTERM: :func:`insfmu.cosim.interrupts.caught`
records it in ``stop``) ends the pool's processes, whose own handlers are the defaults, and
raises :class:`insfmu.cosim.interrupts.CompilationInterrupted` before any run has started or written anything.

A component's lane counts are compiled one after the other in its task's process, not in
two: numba adds each new signature of a kernel to that kernel's cache index by reading the
index, adding its entry and writing it back, so two processes compiling one kernel for two
argument types at once can each write an index without the other's entry, and the run then
compiles that one again (``tests/test_warmup.py`` failed so about one time in three).

Public: :func:`compile_kernels`.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import TextIO

from insfmu.cosim.batch import plan
from insfmu.cosim.interrupts import CompilationInterrupted, StopRequest
from insfmu.cosim.preflight import block_values, interface
from insfmu.cosim.scenario import Scenario
from insfmu.cosim.schedule import make_schedule
from insfmu.fmi.ports import PortArrays, Ports

#: the blocks whose kernels take longest to compile (BENCHMARKS.md), started first
SLOWEST_FIRST = ("ImuSensor", "SensorCorrection", "Strapdown")
#: how often the pool's progress and the stop request are looked at [s]
POLL = 0.05


def compile_kernels(scenario: Scenario, stream: TextIO, lanes: tuple[int, ...] = (1,),
                    workers: int | None = None, stop: StopRequest | None = None) -> None:
    """Compile the kernels of ``scenario``'s blocks for each lane count of ``lanes`` (1: an
    FMU or a batch of one run; 2: any batch of more, whose inputs are strided views and so
    other argument types) in ``workers`` processes (default: the cores this process may use),
    saying on ``stream`` which block's are done and how long they took. A block that fails on
    zero inputs is named and left to its run, which compiles what is missing itself. If
    ``stop`` records a signal, the compilation ends:
    :class:`insfmu.cosim.interrupts.CompilationInterrupted`."""
    stop = stop or StopRequest()
    schedule = make_schedule(scenario)
    t0, t_stop = float(scenario.start_time), float(scenario.stop_time)
    counts = _lane_counts(scenario, lanes)
    tasks = []   # a component's: (labels, ports, values, assigned, lane counts, t0, h, t_stop)
    for component in scenario.components:
        ports = interface(component)
        if ports is None:
            continue
        values, assigned = block_values(scenario, component, ports)
        h = float(schedule.base_step * schedule.periods[component.name])
        ns = sorted(counts[component.name])
        labels = [component.name if lanes == (1,) else f"{component.name}[{n}]" for n in ns]
        tasks.append((labels, ports, values, assigned, ns, t0, h, t_stop))
    if not tasks:   # no block of ours: nothing of this code to compile
        return
    tasks.sort(key=lambda task: (SLOWEST_FIRST + (task[1].model_name,)).index(task[1].model_name))
    workers = min(len(tasks), workers or len(os.sched_getaffinity(0)))
    started = time.perf_counter()
    print(f"insfmu: {sum(len(task[0]) for task in tasks)} blocks in {workers} process{'es' if workers > 1 else ''}:",
          end="", file=stream, flush=True)
    said = 0
    if workers <= 1:
        for task in tasks:
            if stop.signal:
                break
            said = _report(said, task[0], _compile_lanes(*task[1:]), stream)
    else:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                                   initializer=_default_signals)
        pending, others = {}, set(multiprocessing.active_children())   # the processes not the pool's
        try:
            pending = {pool.submit(_compile_lanes, *task[1:]): task[0] for task in tasks}
            while pending and not stop.signal:
                finished, _ = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
                for done in finished:
                    said = _report(said, pending.pop(done), done.result(), stream)
        finally:
            if pending:   # a signal came (or a task failed): end the pool's processes still compiling
                for process in set(multiprocessing.active_children()) - others:
                    process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
    if stop.signal:
        print(file=stream, flush=True)
        raise CompilationInterrupted(stop.signal)
    print(f"; compiled in {time.perf_counter() - started:.1f} s", file=stream, flush=True)


def _default_signals() -> None:
    """A pool process's handlers: SIGTERM's default (the pool ends it so), SIGINT ignored (a
    terminal's ^C reaches the whole process group; the command that owns the pool decides)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _lane_counts(scenario: Scenario, lanes: tuple[int, ...]) -> dict[str, set[int]]:
    """Per component, the lane counts its block is stepped with in a batch of ``n`` runs for
    each ``n`` of ``lanes``: ``n``, or 1 for a block alike in every run
    (:func:`insfmu.cosim.batch.plan`)."""
    counts: dict[str, set[int]] = {c.name: set() for c in scenario.components}
    for n in lanes:
        blocks = plan(scenario, n) if n > 1 else {}
        for name in counts:
            counts[name].add(blocks[name].n if name in blocks else 1)
    return counts


def _report(said: int, labels: list[str], outcomes: list[tuple[float, str | None]], stream: TextIO) -> int:
    """Say each of a component's lane counts done (``said``: how many were before); the count now."""
    for name, (seconds, failure) in zip(labels, outcomes):
        print(("," if said else "") + (f" {name} {seconds:.1f} s" if failure is None else
                                       f" {name} not ahead ({failure}: its run compiles it)"),
              end="", file=stream, flush=True)
        said += 1
    return said


def _compile_lanes(ports: type[Ports], values: dict, assigned: set, ns: list[int], t0: float, h: float,
                   stop: float) -> list[tuple[float, str | None]]:
    """:func:`_compile_block` for each lane count of ``ns``, one after the other (module docstring)."""
    return [_compile_block(ports, values, assigned, n, t0, h, stop) for n in ns]


def _compile_block(ports: type[Ports], values: dict, assigned: set, n: int, t0: float, h: float,
                   stop: float) -> tuple[float, str | None]:
    """Build ``n`` runs of the block (one seed for all) and step them twice from ``t0`` by
    ``h`` on zero inputs; the CPU time it took and, if the block refused, the reason."""
    started = time.process_time()
    if n > 1 and "seed" in values:
        values = {**values, "seed": [values["seed"]] * n}
    try:
        block = ports(values, assigned, n, t0, stop)
        inputs = PortArrays(ports.inputs, n).views
        for name in ports.epoch_inputs:
            inputs[name][:] = t0
        block.start(inputs)
        for k in range(2):
            for name in ports.epoch_inputs:
                inputs[name][:] = t0 + (k + 1) * h
            block.step(t0 + k * h, h, inputs)
    except Exception as error:   # the run reports it with its context; here it only costs the head start
        return time.process_time() - started, f"{type(error).__name__}: {error}"
    return time.process_time() - started, None
