"""The batch engine's compiled ticks (insfmu.cosim.compiled_ticks) against its per-tick walk:
the same arrays, bit for bit, under Gauss-Seidel and Jacobi coupling, over a window with
GNSS fixes, velocity updates and the temperature bump, so that every block goes back to
Python in it (draws refilled, a table integrated ahead, fixes measured, released and
applied, epochs not foreseen at a Jacobi start). The compiled path against the FMUs:
tests/test_batch.py."""
import dataclasses
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from insfmu.cosim import ssp
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.cosim.compiled_ticks import COLD_COMPILE, SAVED_PER_TICK, worth_compiling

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


def test_a_short_batch_is_not_worth_a_cold_compilation(tmp_path):
    """The rule: compiled ticks when what they save (per tick, and per further run) is more
    than their start-up: nothing once loaded, more when compiled cold."""
    cold = SimpleNamespace(run_ticks=SimpleNamespace(signatures=[]), __file__=str(tmp_path / "chain.py"))
    loaded = SimpleNamespace(run_ticks=SimpleNamespace(signatures=["(...)"]), __file__=cold.__file__)
    ticks = int(COLD_COMPILE / SAVED_PER_TICK)
    assert not worth_compiling(cold, ticks // 2, 1) and worth_compiling(cold, 2 * ticks, 1)
    assert worth_compiling(cold, ticks // 2, 1000)
    assert worth_compiling(loaded, 10, 1)
