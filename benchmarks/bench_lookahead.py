"""Look-ahead benchmark: the Trajectory block's integration of the next steps, one run.

Times ``TrajectoryBlock._integrate_ahead`` of the default scenario's Trajectory (its
parameters are the defaults, ``trajectory_fmu/aldebaran.ssv``; 5 ms steps, about 2000 steps
of 4 quadrature points a call) at the starts ``--at`` (default 10, 300 and 1500 s: stage 1,
stage 3, the orbit) and prints µs per step, the median of ``--repeats`` calls at each after
one not counted. With ``--save FILE`` or ``--compare FILE`` it then steps the block over the
whole mission (0–3390 s) as the master does and keeps every output row (``.npy``) or checks
them against a saved file bit for bit (as 64-bit integers, so that −0.0 ≠ 0.0): a change
that must not move the numbers is checked against the code before it.

Before against after: run it with each tree first on ``PYTHONPATH``, in turn, and take the
ratios pair by pair (the machines are shared and noisy). Asserts nothing: figures, not tests.

    python benchmarks/bench_lookahead.py [--at T ...] [--repeats R] [--save F | --compare F]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from trajectory_fmu import trajectory
from trajectory_fmu.trajectory import ROW_WIDTH, TrajectoryBlock

STEP = 0.005
MISSION = 3390.0


def per_step(block: TrajectoryBlock, t0: float, repeats: int) -> float:
    """µs per step of integrating ahead from ``t0``: the median of ``repeats`` calls."""
    spent = []
    for k in range(repeats + 1):
        block.clock[trajectory.C_TIME] = t0
        started = time.perf_counter()
        block._integrate_ahead(STEP)
        if k:
            spent.append(time.perf_counter() - started)
    return 1e6 * float(np.median(spent)) / block.clock[trajectory.C_M]


def mission_rows() -> tuple[np.ndarray, float]:
    """Every output row of the block stepped by :data:`STEP` over 0–:data:`MISSION` s, and
    the seconds spent integrating ahead (the first call's loading of the kernels included)."""
    block = TrajectoryBlock({})
    block.outputs_at_start(0.0)
    integrate, spent = block._integrate_ahead, [0.0]

    def timed(h):
        started = time.perf_counter()
        integrate(h)
        spent[0] += time.perf_counter() - started

    block._integrate_ahead = timed
    steps = int(round(MISSION / STEP))
    rows = np.empty((steps + 1, ROW_WIDTH))
    rows[0] = block.row[0]
    for k in range(steps):
        block.step(k * STEP, STEP)
        rows[k + 1] = block.row[0]
    return rows, spent[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--at", type=float, nargs="+", default=[10.0, 300.0, 1500.0], help="starts [s]")
    parser.add_argument("--repeats", type=int, default=40, help="calls timed at each start")
    parser.add_argument("--save", type=Path, help="keep the mission's output rows in this .npy file")
    parser.add_argument("--compare", type=Path, help="compare the mission's output rows with this file")
    args = parser.parse_args()
    block = TrajectoryBlock({})
    block.outputs_at_start(0.0)
    print("µs per step at t0 = " + ", ".join(f"{t0:g} s: {per_step(block, t0, args.repeats):.3f}"
                                            for t0 in args.at))
    if args.save or args.compare:
        rows, spent = mission_rows()
        print(f"the whole mission: {1e6 * spent / (len(rows) - 1):.3f} µs per step integrating ahead")
        if args.save:
            np.save(args.save, rows)
        if args.compare:
            saved = np.load(args.compare)
            differ = np.flatnonzero(np.any(rows.view(np.uint64) != saved.view(np.uint64), axis=1))
            print(f"mission rows {rows.shape}: " + ("bit-identical" if not differ.size else
                  f"{differ.size} DIFFER, the first at t = {differ[0] * STEP:g} s, "
                  f"max |Δ| {np.max(np.abs(rows - saved)):.3g}") + f" to {args.compare}")


if __name__ == "__main__":
    main()
