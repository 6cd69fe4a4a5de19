"""Batch-engine benchmark: the default scenario for N runs at once, N = 1, 10, 100, 1000.

Runs ``scenarios/aldebaran`` over a window (``--seconds``, default 0–40 s with velocity
updates from 35 s on, so that the GNSS fixes and the hybridisation are stepped too) as a
campaign (:func:`insfmu.study.campaign.run_campaign`: per-run figures and envelopes reduced on
the fly) on one process for N = 1 and 10 and on both cores for N = 100 and 1000. Prints
wall time (process start to results written), the stepping time of the slowest worker,
aggregated IMU samples per second (one sample = one 200 Hz tick of one run), µs per tick,
peak memory per worker, and the whole mission (678,000 ticks) extrapolated from the
stepping rate — stated as such. ``--full`` also runs the whole mission at N = 1000.
Two 1 s campaigns (N = 1 and 10) and a 1 s batch on compiled ticks run first so that no
timed row compiles kernels (a batch too short to win back a cold compilation of its
compiled ticks walks tick by tick: :func:`insfmu.cosim.compiled_ticks.worth_compiling`); the
CPU that batch took beyond one walked tick by tick is printed: the compiled ticks' start-up,
a cold compilation with an empty ``INSFMU_CACHE`` (the block kernels compiled before it), a
load from the kernel cache else; then issue 17's ratio, N = 1's µs per tick over the largest
N's µs per run-tick, in wall time and per CPU (that N's workers' time); then where N = 1's
tick goes: one more N = 1 campaign with a timer around each call of the compiled ticks, each
block's step in Python (refills, the Trajectory's table integrated ahead, fixes) and each
recorded row's figures. ``--walk`` also steps
each N of ``--runs`` on one process walked tick by tick and on compiled ticks, in turn
(``run_lanes``, no campaign around it).
Asserts nothing: figures, not tests.

    make bench             # or: python benchmarks/bench_batch.py [--seconds S] [--runs 1 10 ...] [--full] [--walk]
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import platform
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

from insfmu.cosim import batch, compiled_ticks, ssp
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.numerics.jit import CACHE
from insfmu.study.campaign import FigureReducer, run_campaign

ROOT = Path(__file__).resolve().parents[1]
MISSION = Fraction(3390)


def scenario(seconds: Fraction):
    sc = ssp.load(ROOT / "scenarios" / "aldebaran")
    if seconds < 137:  # the default velocity updates start at 137 s: bring them into the window
        sc = sc.with_parameters({"Strapdown": {"t_velocity_update": min(35.0, float(seconds) / 2)}})
    return dataclasses.replace(sc, stop_time=seconds)


def row(label: str, runs: int, workers: int, seconds: Fraction) -> float:
    """One campaign's row; its µs per tick of the mission (all runs)."""
    campaign = run_campaign(scenario(seconds), runs, workers=workers)
    ticks = int(seconds * 200)
    stepping = max(t["wall_time"] - t["startup_time"] for t in campaign.worker_timings)
    rate = runs * ticks / stepping
    memory = max(t["peak_memory_mib"] for t in campaign.worker_timings)
    mission = float(MISSION * 200) * runs / rate
    print(f"{label:>6} {workers:>7} {campaign.wall_time:9.2f} {stepping:11.2f} {rate:12,.0f} "
          f"{1e6 * stepping / ticks:9.0f} {memory:9.0f} {mission / 60:12.1f}", flush=True)
    return 1e6 * stepping / ticks


def workers(runs: int) -> int:
    """The campaign's processes for ``runs`` runs: one below 100, both cores from 100 on."""
    return 1 if runs < 100 else 2


def cpu(function) -> float:
    """The CPU seconds of this process that ``function()`` took."""
    started = time.process_time()
    function()
    return time.process_time() - started


class _Timed:
    """``function`` with the seconds of its calls added to ``spent[key]``, its attributes kept
    (a kernel's ``signatures``, ``py_func``)."""

    def __init__(self, function, spent: dict, key):
        self.function, self.spent, self.key = function, spent, key

    def __getattr__(self, name):
        return getattr(self.function, name)

    def __call__(self, *args):
        started = time.perf_counter()
        try:
            return self.function(*args)
        finally:
            self.spent[self.key(*args) if callable(self.key) else self.key] += time.perf_counter() - started


def split_one_run(seconds: Fraction) -> dict[str, float]:
    """One N = 1 campaign with timers (see the module docstring): µs per tick of each part,
    "the rest" what the timers do not cover (the walk, the compiled ticks' start of each
    stretch, the timers themselves)."""
    spent = collections.defaultdict(float)
    call, record, chain_module = batch._Block.call, FigureReducer.record, compiled_ticks.chain_module
    timed_call = _Timed(call, spent, lambda block, what, *_: f"{block.name} in Python ({what})")

    def timed_module(kernels):
        module = chain_module(kernels)
        if not isinstance(module.run_ticks, _Timed):
            module.run_ticks = _Timed(module.run_ticks, spent, "compiled ticks (kernels, READs, their calls)")
        return module

    batch._Block.call = lambda block, *args: timed_call(block, *args)
    timed_record = _Timed(record, spent, "figures of the recorded rows")
    FigureReducer.record = lambda reducer, *args: timed_record(reducer, *args)
    compiled_ticks.chain_module = timed_module
    try:
        campaign = run_campaign(scenario(seconds), 1, workers=1)
    finally:
        batch._Block.call, FigureReducer.record, compiled_ticks.chain_module = call, record, chain_module
        for module in list(sys.modules.values()):
            if isinstance(getattr(module, "run_ticks", None), _Timed):
                module.run_ticks = module.run_ticks.function
    stepping = campaign.worker_timings[0]["wall_time"] - campaign.worker_timings[0]["startup_time"]
    parts = {k: v for k, v in spent.items() if "initialisation" not in k}
    parts["the rest"] = stepping - sum(parts.values())
    ticks = int(seconds * 200)
    return {k: 1e6 * v / ticks for k, v in sorted(parts.items(), key=lambda kv: -kv[1])}


def walk_against_compiled(runs: int, seconds: Fraction) -> None:
    """One batch of ``runs`` runs walked tick by tick, then one on compiled ticks."""
    sc, ticks = scenario(seconds), int(seconds * 200)
    for compiled in (False, True):
        timings = {}
        spent = cpu(lambda: timings.update(run_lanes(sc, run_seeds(0, runs), compiled=compiled)))
        stepping = timings["wall_time"] - timings["startup_time"]
        print(f"{runs:>6} {'compiled' if timings['compiled'] else 'walked':>9} {stepping:11.2f} "
              f"{1e6 * stepping / ticks:9.1f} {1e6 * stepping / ticks / runs:12.3f} {spent:8.2f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=Fraction, default=Fraction(40), help="mission window [s]")
    parser.add_argument("--runs", type=int, nargs="+", default=[1, 10, 100, 1000])
    parser.add_argument("--full", action="store_true", help="also the whole mission at N = 1000")
    parser.add_argument("--walk", action="store_true", help="also each N walked and on compiled ticks, one process")
    args = parser.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    print(f"batch benchmark — {platform.node()}, Python {platform.python_version()}, commit {commit}, "
          f"scenarios/aldebaran 0–{float(args.seconds):g} s")
    print(f"\n{'N':>6} {'workers':>7} {'wall [s]':>9} {'stepping [s]':>11} {'samples/s':>12} "
          f"{'µs/tick':>9} {'peak MiB':>9} {'mission [min]':>12}")
    for runs in (1, 10):  # compile the kernels first (a fresh machine has none cached); one run's
        run_campaign(scenario(Fraction(1)), runs, workers=1)  # arrays are contiguous, several runs' strided
    one_second = scenario(Fraction(1))
    walked = cpu(lambda: run_lanes(one_second, run_seeds(0, 1), compiled=False))
    start_up = cpu(lambda: run_lanes(one_second, run_seeds(0, 1), compiled=True)) - walked   # and the compiled ticks
    per_tick = {runs: row(str(runs), runs, workers(runs), args.seconds) for runs in args.runs}
    print("samples/s: IMU samples of all runs per second of the slowest worker's stepping; µs/tick: per "
          "tick of the mission (all runs); mission: 0–3390 s extrapolated from that rate")
    most = max(args.runs)
    if 1 in per_tick and most > 1:
        per_run = per_tick[most] / most
        cpu_per_run = workers(most) * per_run   # at most: each worker busy over the slowest one's stepping
        print(f"issue 17's ratio, N = 1's µs/tick over N = {most}'s µs per run-tick: {per_tick[1] / per_run:.1f} "
              f"({per_tick[1]:.1f} / {per_run:.3f}); per CPU, N = {most}'s time its {workers(most)} workers' "
              f"({cpu_per_run:.3f} µs of CPU per run-tick at most): {per_tick[1] / cpu_per_run:.1f}")
    print(f"compiled ticks' start-up: {start_up:.2f} s of CPU (compiled now, or loaded from {CACHE.parent})")
    if 1 in per_tick:
        parts = split_one_run(args.seconds)
        print(f"\nwhere N = 1's tick goes (one more campaign, timed: {sum(parts.values()):.1f} µs/tick)")
        for part, micros in parts.items():
            print(f"  {part:<52} {micros:6.2f} µs/tick")
        if most > 1:
            work = parts.get("compiled ticks (kernels, READs, their calls)", 0.0) + \
                parts.get("Trajectory in Python (step)", 0.0)
            print(f"compiled ticks and the Trajectory's table alone: {work:.2f} µs/tick, "
                  f"{work / cpu_per_run:.1f} × N = {most}'s µs of CPU per run-tick")
    if args.walk:
        print(f"\n{'N':>6} {'ticks':>9} {'stepping [s]':>11} {'µs/tick':>9} {'µs/run-tick':>12} {'CPU [s]':>8}")
        for runs in args.runs:
            walk_against_compiled(runs, args.seconds)
        print("one process; CPU: of the whole batch, its start-up too")
    if args.full:
        print("\nthe whole mission, N = 1000, two workers:")
        row("1000", 1000, workers(1000), MISSION)


if __name__ == "__main__":
    main()
