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
N's µs per run-tick, in wall time and per CPU (that N's workers' time). ``--walk`` also steps
each N of ``--runs`` on one process walked tick by tick and on compiled ticks, in turn
(``run_lanes``, no campaign around it).
Asserts nothing: figures, not tests.

    make bench             # or: python benchmarks/bench_batch.py [--seconds S] [--runs 1 10 ...] [--full] [--walk]
"""
from __future__ import annotations

import argparse
import dataclasses
import platform
import subprocess
import time
from fractions import Fraction
from pathlib import Path

from insfmu.cosim import ssp
from insfmu.cosim.batch import run_lanes, run_seeds
from insfmu.numerics.jit import CACHE
from insfmu.study.campaign import run_campaign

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
