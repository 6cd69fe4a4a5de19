"""The batch engine's ticks compiled across blocks: the walk of :meth:`insfmu.cosim.schedule.Schedule.walk`
run inside one compiled function for as many ticks as no block needs Python.

Per tick the batch engine steps every block through its ports (:mod:`insfmu.fmi.ports`), some
µs of Python around each block's kernel; at N = 1 that is most of a tick (BENCHMARKS.md).
Each block declares how it steps without Python (:class:`insfmu.fmi.ticks.Ticks`, from
:meth:`insfmu.fmi.ports.Ports.ticks`: a tick kernel beside its step kernel, its arrays, how
Python finishes a step). :func:`compiled_ticks` composes the declarations of a schedule's
blocks into ``run_ticks``, a loop over the ticks of a stretch that does the schedule's
actions (:meth:`~insfmu.cosim.schedule.Schedule.actions`, as arrays): a READ copies a
block's inputs from its sources' flat output arrays, as the batch's gather does; a STEP
calls the block's tick kernel on the block's own arrays. A kernel that cannot do its step
(draws to refill, a table to integrate ahead, a GNSS fix, an epoch it did not foresee)
returns a status: ``run_ticks`` returns, Python does the step (the block's ``finish``),
and the loop goes on from the next action. Python so runs per stretch (up to the next
recorded row) and per such step, not per tick; the numbers are those of the per-tick path,
bit for bit (tests/test_compiled_ticks.py): the same kernels on the same arrays in the same
order.

``run_ticks`` calls the kernels of the chain's blocks by name, so it is written per chain
(the tick kernels in slot order) as the source of a module in the kernel cache
(:data:`insfmu.numerics.jit.CACHE`) and compiled once per machine and chain, the kernels it
calls compiled into it, for the types it passes them (strided input columns: the
specialisations a batch of several runs uses): 10–20 s of CPU for the default chain
(BENCHMARKS.md, "Compiled ticks"), which only a long batch wins back; until then the batch
walks tick by tick (:func:`worth_compiling`).

Public: :func:`compiled_ticks`, :func:`worth_compiling`, :func:`chain_module`, :func:`gather`.
"""
from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from insfmu.cosim.schedule import READ, Schedule
from insfmu.fmi.ticks import STEPPED
from insfmu.numerics.jit import CACHE, ContentCacheLocator, kernel, mark_compiled

#: the kinds of the flat arrays, in the gathers' rows
KINDS = (float, int, bool)
#: the rule of :func:`worth_compiling` (its figures: BENCHMARKS.md, "Compiled ticks"): what
#: compiling the default chain's ``run_ticks`` cold costs [s of CPU] (the most measured: after
#: the block kernels were compiled for one run; some 10 s once also for several, whose
#: strided inputs take the specialisations ``run_ticks`` calls), and what the compiled ticks
#: save per tick [s], whatever the number of runs (Python's work per tick; per run they step
#: the same kernels)
COLD_COMPILE = 20.0
SAVED_PER_TICK = 20e-6

_TEMPLATE = '''"""The compiled ticks of the chain {chain} (insfmu.cosim.compiled_ticks writes this file)."""
from insfmu.cosim.compiled_ticks import gather
from insfmu.numerics.jit import kernel
{imports}


@kernel
def run_ticks(tick, action, stop, times, counts, kinds, slots, steps_h, gathers, first,
              x_f, x_i, x_b, y_f, y_i, y_b, states, steps):
    """The actions of ticks ``tick`` … ``stop`` − 1 from action ``action`` of the first: ``counts[c]``
    actions at a tick n with n mod cycle = c, each ``kinds[c, j]`` (READ or STEP) of ``slots[c, j]``
    over ``steps_h[c, j]``; ``steps[slot]`` counts the steps. Returns (tick, action, status): at
    (stop, 0) {stepped}, else where a tick kernel returned ``status``."""
    cycle = counts.shape[0]
    while tick < stop:
        c = tick % cycle
        t = times[tick]
        while action < counts[c]:
            slot, h = slots[c, action], steps_h[c, action]
            if kinds[c, action] == {read}:
                gather(slot, gathers, first, x_f, x_i, x_b, y_f, y_i, y_b)
            else:
                status = {stepped}
{dispatch}
                if status != {stepped}:
                    return tick, action, status
                steps[slot] += 1
            action += 1
        action = 0
        tick += 1
    return tick, 0, {stepped}
'''
_CALL = '''                {keyword} slot == {slot}:
                    status = k{slot}(tick, t, h, x_f[{slot}], x_i[{slot}], x_b[{slot}], y_f[{slot}], y_i[{slot}],
                                  y_b[{slot}], states[{slot}])'''


@kernel
def _copy(to, to_column, of, of_column, width):
    """``to[n, to_column:+width] = of[n or 0, of_column:+width]``: a block stepped once (one
    row) feeds every lane."""
    one = of.shape[0] == 1
    for n in range(to.shape[0]):
        row = 0 if one else n
        for k in range(width):
            to[n, to_column + k] = of[row, of_column + k]


@kernel
def gather(slot, gathers, first, x_f, x_i, x_b, y_f, y_i, y_b):
    """The READ of ``slot``: its gathers ``gathers[first[slot]:first[slot + 1]]``, rows (kind,
    input column, source slot, output column, width), kind an index of :data:`KINDS`."""
    for g in range(first[slot], first[slot + 1]):
        kind, to_column, source, of_column, width = gathers[g, 0], gathers[g, 1], gathers[g, 2], gathers[g, 3], \
            gathers[g, 4]
        if kind == 0:
            _copy(x_f[slot], to_column, y_f[source], of_column, width)
        elif kind == 1:
            _copy(x_i[slot], to_column, y_i[source], of_column, width)
        else:
            _copy(x_b[slot], to_column, y_b[source], of_column, width)


def worth_compiling(module, n_ticks: int) -> bool:
    """Whether a batch of ``n_ticks`` ticks steps compiled ticks with the ``run_ticks`` of
    ``module`` (:func:`chain_module`): always once it is compiled (in this process, or in the
    kernel cache by an earlier one: loading it costs what fewer than 1,000 ticks save); a cold
    compilation only for a batch whose ticks save more than its :data:`COLD_COMPILE`
    (:data:`SAVED_PER_TICK` each)."""
    if module.run_ticks.signatures or _marker(module).exists():
        return True
    return n_ticks * SAVED_PER_TICK > COLD_COMPILE


def _marker(module) -> Path:
    """The file that says ``module``'s ``run_ticks`` was compiled into the kernel cache: in
    the folder of its compilations there, which the content of its source and of every
    kernel it calls names (:class:`insfmu.numerics.jit.ContentCacheLocator`), so that after
    an edit of a block's kernel the compilation is a cold one again."""
    return Path(ContentCacheLocator(module.run_ticks.py_func, module.__file__).get_cache_path()) / "run_ticks.compiled"


def chain_module(kernels: list[Callable]):
    """The module holding ``run_ticks`` for tick kernels ``kernels`` (slot order): written into
    the kernel cache once (its content names it), imported, its function compiled or loaded
    at its first call."""
    names = [f"{k.py_func.__module__}.{k.py_func.__name__}" for k in kernels]
    imports = "\n".join(f"from {k.py_func.__module__} import {k.py_func.__name__} as k{slot}"
                        for slot, k in enumerate(kernels))
    dispatch = "\n".join(_CALL.format(keyword="if" if slot == 0 else "elif", slot=slot) for slot in range(len(kernels)))
    source = _TEMPLATE.format(chain=", ".join(names), imports=imports, dispatch=dispatch, read=READ, stepped=STEPPED)
    name = f"insfmu_ticks_{hashlib.sha256(source.encode()).hexdigest()[:16]}"
    if name in sys.modules:
        return sys.modules[name]
    path = CACHE.parent / "ticks" / f"{name}.py"
    if not path.is_file() or path.read_text() != source:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{id(source)}.tmp")
        partial.write_text(source)
        partial.replace(path)   # whole, for another process reading it meanwhile
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    return module


def _empty(n: int, kind: type) -> np.ndarray:
    """A block's flat array of a kind it has none of (the loop takes one array per block and kind)."""
    return np.zeros((n, 0), dtype=kind)


def _gather_rows(block, slot_of: dict) -> list[tuple[int, int, int, int, int]]:
    """The gathers of ``block`` (:class:`insfmu.cosim.batch._Block`) as rows of :func:`gather`,
    element by element merged into runs of consecutive columns."""
    rows: list[list[int]] = []
    for g in block.gathers:
        kind, to_first = block.inputs.column[g.name]
        of_kind, of_first = g.source.instance.out.column[g.output]
        source = slot_of[g.source.name]
        for to, of in zip(np.atleast_1d(g.to).tolist(), np.atleast_1d(g.of).tolist()):
            row = [KINDS.index(kind), to_first + to, source, of_first + of, 1]
            last = rows[-1] if rows else None
            if last and last[0] == row[0] and last[2] == source and last[1] + last[4] == row[1] \
                    and last[3] + last[4] == row[3]:
                last[4] += 1
            else:
                rows.append(row)
    return [tuple(r) for r in rows]


def compiled_ticks(schedule: Schedule, blocks: dict, jacobi: bool,
                   always: bool = False) -> Callable[[int, int], int] | None:
    """The ``ahead`` of :meth:`Schedule.walk` for the batch engine's ``blocks`` (name →
    :class:`insfmu.cosim.batch._Block`, built and started), or None: when a
    block has no :class:`insfmu.fmi.ticks.Ticks` declaration (it steps in Python only) or
    hands back other output arrays than its ports' own, or, unless ``always``, when the
    batch is too short to pay for them (:func:`worth_compiling`). ``ahead(tick, stop)`` does the
    ticks ``tick`` … ``stop`` − 1 and returns ``stop``."""
    order = list(blocks.values())
    declared = [b.instance.ticks(b.inputs) if b.out is b.instance.out.views else None for b in order]
    if any(d is None for d in declared):
        return None
    module = chain_module([d.kernel for d in declared])
    if not always and not worth_compiling(module, schedule.n_ticks):
        return None
    slot_of = {b.name: slot for slot, b in enumerate(order)}

    def arrays(holder, kind):
        return tuple(holder(b).flat.get(kind, _empty(b.n, kind)) for b in order)

    x_f, x_i, x_b = (arrays(lambda b: b.inputs, kind) for kind in KINDS)
    y_f, y_i, y_b = (arrays(lambda b: b.instance.out, kind) for kind in KINDS)
    rows, first = [], [0]
    for block in order:
        rows += _gather_rows(block, slot_of)
        first.append(len(rows))
    gathers, first = np.array(rows, dtype=np.int64).reshape(-1, 5), np.array(first, dtype=np.int64)

    actions = schedule.actions(jacobi)
    shape = (len(actions), max(len(a) for a in actions))
    counts = np.array([len(a) for a in actions], dtype=np.int64)
    kinds, slots, steps_h = np.zeros(shape, np.int64), np.zeros(shape, np.int64), np.zeros(shape)
    for c, tick_actions in enumerate(actions):
        for j, (kind, name) in enumerate(tick_actions):
            kinds[c, j], slots[c, j] = kind, slot_of[name]
            steps_h[c, j] = float(schedule.periods[name] * schedule.base_step)
    times, h_base = schedule.times(), float(schedule.base_step)
    steps = np.zeros(len(order), np.int64)

    def run(tick: int, action: int, stop: int):
        states = tuple(d.state(tick, stop, times, h_base) for d in declared)
        steps[:] = 0
        result = module.run_ticks(tick, action, stop, times, counts, kinds, slots, steps_h, gathers, first,
                                  x_f, x_i, x_b, y_f, y_i, y_b, states, steps)
        for block, count in zip(order, steps.tolist()):
            block.steps += count
        return result

    def ahead(tick: int, stop: int) -> int:
        action = 0
        while True:
            reached, action, status = run(tick, action, stop)
            if status == STEPPED:
                return stop
            c = reached % len(counts)
            slot = int(slots[c, action])
            block, t, h = order[slot], float(times[reached]), float(steps_h[c, action])
            if declared[slot].finish is None:
                block.call("step", t, block.instance.step, t, h, block.inputs)
            else:
                block.call("step", t, declared[slot].finish, status, t, h, block.inputs)
            block.steps += 1
            tick, action = reached, action + 1

    run(0, 0, 0)   # no tick: run_ticks loaded (or compiled) now, in the start-up
    mark_compiled(_marker(module))
    return ahead

