"""Master benchmark: the cost of the fmpy master and the pythonfmu boundary, per tick.

Runs chains of the test FMUs (tests/slaves: no physics, a few flops per step) so that
what is measured is the co-simulation machinery itself: the exchange floor every
product chain pays. Prints a table; asserts nothing (figures, not tests).

    make bench            # or: python benchmarks/bench_master.py [--seconds 60]
"""
from __future__ import annotations

import argparse
import platform
import tempfile
from fractions import Fraction
from pathlib import Path

from insfmu.cosim.interrupts import leave
from insfmu.cosim.master import run
from insfmu.cosim.scenario import Component, Connection, Connector, Scenario
from insfmu.fmi.build import build_all

SLAVES = Path(__file__).resolve().parents[1] / "tests" / "slaves"


def chain(fmus: Path, n_gains: int, seconds: int, slow_period: str) -> Scenario:
    """Signal at 200 Hz → n gains at 200 Hz → a counter at ``slow_period``."""
    real = lambda *names: tuple(Connector(n, k, "Real") for n, k in names)  # noqa: E731
    components = [Component("src", fmus / "Signal.fmu", step=Fraction("0.005"), connectors=real(("y", "output")))]
    links = []
    previous = "src"
    for i in range(n_gains):
        name = f"gain{i}"
        components.append(Component(name, fmus / "Gain.fmu", step=Fraction("0.005"),
                                    connectors=real(("u", "input"), ("y", "output"))))
        links.append(Connection(previous, "y", name, "u"))
        previous = name
    components.append(Component("slow", fmus / "Counter.fmu", step=Fraction(slow_period),
                                connectors=real(("u", "input"))))
    links.append(Connection(previous, "y", "slow", "u"))
    return Scenario(f"chain{n_gains}", tuple(components), tuple(links), stop_time=Fraction(seconds),
                    output_interval=Fraction(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=int, default=60, help="simulated time per case [s]")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        fmus = Path(folder)
        build_all(fmus, [SLAVES])
        print(f"master benchmark — {platform.node()}, Python {platform.python_version()}, "
              f"{args.seconds} s simulated at 200 Hz")
        print(f"{'case':24} {'ticks':>8} {'doStep':>8} {'wall [s]':>9} {'µs/tick':>9} {'µs/doStep':>10} "
              f"{'ticks/s':>9}")
        for n_gains in (0, 1, 4):
            result = run(chain(fmus, n_gains, args.seconds, "1"))
            ticks = result.schedule.n_ticks
            calls = sum(result.step_counts.values())
            print(f"{f'signal→{n_gains} gains→1 Hz':24} {ticks:8d} {calls:8d} {result.wall_time:9.3f} "
                  f"{1e6 * result.wall_time / ticks:9.1f} {1e6 * result.wall_time / calls:10.1f} "
                  f"{ticks / result.wall_time:9.0f}")


if __name__ == "__main__":
    main()
    leave(0)  # pythonfmu's library may corrupt the heap at finalisation (insfmu.cli.leave)
