"""Chain benchmark: the default scenario through the FMUs, against its exchange floor.

Runs ``scenarios/aldebaran`` over the whole mission (0–3390 s, or ``--seconds``) twice:
as is, and with every component ``hollow`` (the same FMUs, variables and schedule, but
doStep does no physics, only sets the real outputs to the step's end time so that values
cross as often as in the chain: what the co-simulation machinery alone costs). The two
runs take turns in one process (:func:`interleaved`): this machine's speed drifts by
10-30 % over minutes, which two runs one after the other would read as a change of the
ratio. Prints wall time after start-up, IMU samples per
second (one sample = one 200 Hz tick of the chain), the ratio to the floor, start-up
time, the kernels' JIT compilation (a fresh process with an empty kernel cache against
one with it filled), then — from two more runs with a timer around every FMI call — µs
per tick per component split into doStep and exchange (get/set) and the master's own
share (over 0–30 s, ``--split-seconds``), and peak memory. A fresh process fills the
kernel cache before the timed runs, so that they compile nothing. Asserts nothing: figures,
not tests.

    make bench             # or: python benchmarks/bench_chain.py [--seconds S] [--split-seconds S]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import subprocess
import sys
import tempfile
import threading
import time
from fractions import Fraction
from pathlib import Path

from insfmu.cosim import ssp
from insfmu.cosim.interrupts import leave
from insfmu.cosim.master import run

ROOT = Path(__file__).resolve().parents[1]
MISSION = Fraction(3390)


def measure(seconds: Fraction, hollow: bool, fmus: Path | None, timed: bool, progress=None):
    scenario = ssp.load(ROOT / "scenarios" / "aldebaran")
    if fmus is not None:
        scenario = dataclasses.replace(scenario, components=tuple(
            dataclasses.replace(c, source=fmus / c.source.name) for c in scenario.components))
    if hollow:
        scenario = scenario.with_parameters({c.name: {"hollow": True} for c in scenario.components})
    # velocity updates from 137 s need a run that reaches them
    if seconds < 137:
        scenario = scenario.with_parameters({"Strapdown": {"velocity_update": False}})
    return run(dataclasses.replace(scenario, stop_time=seconds), measure=timed, progress=progress)


def interleaved(seconds: Fraction, fmus: Path | None) -> dict[str, tuple[float, object]]:
    """The chain and its floor in one process, each in its own thread, taking turns: they
    hand over at every progress call of the master (200 a run), so that the machine's
    drift over the minutes of the runs falls on both alike. Per path: the seconds it
    stepped (from its first tick on, its start-up excluded) and its Result."""
    kinds = ("chain", "floor")
    turn = {kind: threading.Event() for kind in kinds}
    stepped = dict.fromkeys(kinds, 0.0)
    finished: set[str] = set()
    results: dict[str, object] = {}

    def hand_over(kind: str) -> None:
        other = next((k for k in kinds if k != kind and k not in finished), None)
        if other is not None:
            turn[kind].clear()
            turn[other].set()

    def path(kind: str) -> None:
        resumed = None

        def progress(done, total):
            nonlocal resumed
            if resumed is not None:
                stepped[kind] += time.perf_counter() - resumed
            if done < total:
                hand_over(kind)
                turn[kind].wait()
            resumed = time.perf_counter()

        turn[kind].wait()
        try:
            results[kind] = measure(seconds, kind == "floor", fmus, False, progress)
        except Exception as error:  # re-raised by the main thread
            results[kind] = error
        finished.add(kind)
        hand_over(kind)

    threads = [threading.Thread(target=path, args=(kind,)) for kind in kinds]
    for thread in threads:
        thread.start()
    turn[kinds[0]].set()
    for thread in threads:
        thread.join()
    for result in results.values():
        if isinstance(result, Exception):
            raise result
    return {kind: (stepped[kind], results[kind]) for kind in kinds}


def start_up(fmus: Path | None, cache: str | None) -> float:
    """Wall time of a fresh process that runs the chain for one second with the kernel
    cache ``cache`` (an empty folder: every kernel is compiled; None: the cache this
    process uses, which the run fills if it is empty)."""
    code = ("import sys, time; from fractions import Fraction; from pathlib import Path; "
            "sys.path.insert(0, sys.argv[1]); import bench_chain; started = time.perf_counter(); "
            "bench_chain.measure(Fraction(1), False, None if sys.argv[2] == '-' else Path(sys.argv[2]), False); "
            "print(time.perf_counter() - started); from insfmu.cosim.interrupts import leave; leave(0)")
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), str(fmus or "-")],
                         env={**os.environ, **({} if cache is None else {"INSFMU_CACHE": cache})},
                         capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=Fraction, default=MISSION,
                        help="mission window of the headline runs [s] (default: the whole mission)")
    parser.add_argument("--split-seconds", type=Fraction, default=Fraction(30),
                        help="mission window of the timed runs that split the cost by component [s]")
    parser.add_argument("--fmus", type=Path, help="take the FMUs from this folder (default: fmus/)")
    args = parser.parse_args()
    seconds = args.seconds
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    print(f"chain benchmark — {platform.node()}, Python {platform.python_version()}, commit {commit}, "
          f"scenarios/aldebaran 0–{float(seconds):g} s, one process, one core")
    with tempfile.TemporaryDirectory() as empty:
        cold = start_up(args.fmus, empty)
        warm = start_up(args.fmus, empty)
    print(f"a fresh process running 0–1 s: {cold:.2f} s with an empty kernel cache (every kernel compiled), "
          f"{warm:.2f} s with it filled: JIT compilation ≈ {cold - warm:.2f} s, once per machine")
    start_up(args.fmus, None)  # the timed runs below must find their kernels compiled (a fresh machine has none)
    results = interleaved(seconds, args.fmus)
    ticks = results["chain"][1].schedule.n_ticks
    print("\nchain and floor interleaved in one process (200 turns each; see interleaved()):")
    print(f"{'path':8} {'wall [s]':>9} {'start-up [s]':>13} {'samples/s':>10} {'µs/tick':>8}")
    for kind, (loop, result) in results.items():
        print(f"{kind:8} {loop:9.2f} {result.startup_time:13.2f} {ticks / loop:10.0f} {1e6 * loop / ticks:8.1f}")
    chain, floor = (loop for loop, _ in results.values())
    print(f"ratio to the exchange floor: {chain / floor:.2f} (goal ≤ 1.5); goal ≥ 12,000 samples/s")
    timed = {kind: measure(args.split_seconds, kind == "floor", args.fmus, True) for kind in ("chain", "floor")}
    ticks = timed["chain"].schedule.n_ticks
    print(f"\nsplit by component, 0–{float(args.split_seconds):g} s (runs with a timer around every call, "
          f"which adds its own cost):")
    print(f"{'µs per tick':18} {'doStep':>9} {'exchange':>9} {'floor doStep':>13} {'floor exch.':>12}")
    for name, timing in timed["chain"].timings.items():
        hollow = timed["floor"].timings[name]
        print(f"{name:18} {1e6 * timing['do_step'] / ticks:9.1f} {1e6 * timing['exchange'] / ticks:9.1f} "
              f"{1e6 * hollow['do_step'] / ticks:13.1f} {1e6 * hollow['exchange'] / ticks:12.1f}")
    for kind, result in timed.items():
        spent = sum(t["do_step"] + t["exchange"] for t in result.timings.values())
        loop = result.wall_time - result.startup_time
        print(f"master's own share ({kind}): {1e6 * (loop - spent) / ticks:.1f} µs/tick")
    print(f"peak memory: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
    leave(0)  # pythonfmu's library may corrupt the heap at finalisation (insfmu.cli.leave)
