"""The batch engine's compiled ticks (insfmu.cosim.compiled_ticks) against its per-tick walk:
the same arrays, bit for bit, under Gauss-Seidel and Jacobi coupling, over a window with
GNSS fixes, velocity updates and the temperature bump, so that every block goes back to
Python in it (draws refilled, a table integrated ahead, fixes measured, released and
applied, epochs not foreseen at a Jacobi start). The compiled path against the FMUs:
tests/test_batch.py."""
import dataclasses
import importlib.util
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from insfmu.cosim import compiled_ticks, ssp
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.numerics import jit
from insfmu.numerics.jit import mark_compiled
from trajectory_fmu.trajectory import trajectory_tick

ALDEBARAN = Path(__file__).resolve().parent.parent / "scenarios" / "aldebaran"


class Outputs:
    """Every output of every block at every recorded tick, copied."""

    def __init__(self):
        self.rows = []

    def record(self, row, time, lanes):
        self.rows.append((time, {(name, output): np.array(value) for name, block in lanes.blocks.items()
                                 for output, value in block.out.items()}))


def window(fmus: Path, stop: Fraction, parameters=None):
    """0–stop s of the default scenario, fixes from 0 s on and velocity updates from them,
    every output recorded every 50 ms."""
    sc = ssp.load(ALDEBARAN).with_parameters({"Gnss": {"outages": ""}, "Strapdown": {"t_velocity_update": 0.0},
                                              **(parameters or {})})
    return dataclasses.replace(sc, stop_time=stop, output_interval=Fraction(1, 20), recorded=(), components=tuple(
        dataclasses.replace(c, source=Path(fmus) / c.source.name) for c in sc.components))


def both(sc, runs: int, jacobi: bool):
    """(outputs, timings) of the compiled and of the per-tick walk."""
    found = {}
    for compiled in (True, False):
        outputs = Outputs()
        timings = run_lanes(sc, run_seeds(sc.seed, runs), [outputs], jacobi=jacobi, compiled=compiled)
        found[compiled] = outputs.rows, timings
    return found[True], found[False]


@pytest.mark.parametrize("jacobi", [False, True], ids=["gauss-seidel", "jacobi"])
def test_compiled_ticks_give_the_per_tick_arrays_bit_for_bit(product_fmus, jacobi):
    sc = window(product_fmus, Fraction(5))
    (compiled, timings), (per_tick, expected) = both(sc, 3, jacobi)
    assert timings["compiled"] and not expected["compiled"]
    assert timings["step_counts"] == expected["step_counts"]
    assert len(compiled) == len(per_tick) == 101
    for (time, got), (t, want) in zip(compiled, per_tick):
        assert time == t and got.keys() == want.keys()
        differ = [key for key in want if not np.array_equal(got[key], want[key], equal_nan=True)]
        assert differ == [], f"t = {t}: {differ}"
    final = per_tick[-1][1]
    assert final["Strapdown", "fixes_used"].min() >= 3 and final["Strapdown", "velocity_updates"].min() >= 1
    assert final["ImuSensor", "temperature_true"].max() > 24.0   # the bump's factor is in use


def test_a_block_without_a_declaration_walks_tick_by_tick(product_fmus):
    """A vibrating mount steps in Python only (its vibration is numpy's): the batch walks tick
    by tick, the same numbers."""
    sc = window(product_fmus, Fraction(1, 2), {"Mount": {"vibration_sine_lines": "50 0.1 1 0 10"}})
    (compiled, timings), (per_tick, _) = both(sc, 2, False)
    assert not timings["compiled"]
    assert all(np.array_equal(a[1][key], b[1][key]) for a, b in zip(compiled, per_tick) for key in b[1])


#: measured, not derived from the rule's constants (BENCHMARKS.md, "Compiled ticks"; the default
#: chain over 0–40 s in one process, medians of three): the stepping per tick at one run walked
#: tick by tick and on compiled ticks [s]; the CPU of the chain's run_ticks compiled cold, the
#: most of four [s]; at 1000 runs the two steppings took the same CPU to some 5 %
WALKED, COMPILED, COLD = 33.4e-6, 13.8e-6, 20.3


@pytest.mark.parametrize("ticks", [200, 8_000, 100_000, 4_000_000, 20_000_000],
                         ids=["1 s", "0-40 s", "500 s", "20,000 s", "100,000 s"])
def test_a_cold_compilation_only_for_a_batch_that_wins_it_back(tmp_path, monkeypatch, ticks):
    """The rule against the measured figures, on batches they decide by a factor 2 at least
    either way (a cold cache: no chain compiled)."""
    monkeypatch.setattr(jit, "CACHE", tmp_path / "numba")
    monkeypatch.setattr(compiled_ticks, "CACHE", tmp_path / "numba")
    module = compiled_ticks.chain_module([trajectory_tick])
    wins = ticks * (WALKED - COMPILED) / COLD
    assert not 0.5 < wins < 2, "a case the figures do not decide"
    assert compiled_ticks.worth_compiling(module, ticks) == (wins > 1)


def test_once_compiled_always_until_a_kernel_changes(tmp_path, monkeypatch):
    """A chain an earlier process compiled is worth loading for a batch of any length; an
    edit of one of its kernels makes the next compilation a cold one again."""
    monkeypatch.setattr(jit, "CACHE", tmp_path / "numba")
    monkeypatch.setattr(compiled_ticks, "CACHE", tmp_path / "numba")
    source = tmp_path / "insfmu_test_tick.py"
    source.write_text(TICK.format(status=0))
    spec = importlib.util.spec_from_file_location("insfmu_test_tick", source)
    tick = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "insfmu_test_tick", tick)
    spec.loader.exec_module(tick)
    module = compiled_ticks.chain_module([tick.tick])
    assert not compiled_ticks.worth_compiling(module, 10)
    mark_compiled(compiled_ticks._marker(module))      # what compiled_ticks() does once it is compiled
    assert compiled_ticks.worth_compiling(module, 10)
    source.write_text(TICK.format(status=1))
    assert not compiled_ticks.worth_compiling(module, 10)


TICK = """from insfmu.numerics.jit import kernel


@kernel
def tick(n, t, h, x_f, x_i, x_b, y_f, y_i, y_b, state):
    return {status}
"""
