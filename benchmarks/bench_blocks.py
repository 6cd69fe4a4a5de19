"""Block benchmark: each block's step through its ports, one run, as its FMU steps it.

Runs ``scenarios/aldebaran`` through the FMUs over 0–``--seconds`` (default 60 s) in this
process, with every component's step (``BlockSlave.stepping``) wrapped to time the block's step
(``adapter.step``, what doStep adds to the exchange floor) and to record its inputs and
outputs. Then replays each component alone: a fresh block built with the same
parameters is started and stepped with the recorded inputs, placed in a
:class:`insfmu.fmi.ports.PortArrays` as the FMU places them, and its outputs are compared
with the chain's, bit for bit. Prints µs per step in the chain and alone (the fastest of
``--repeats`` replays) and the calls of each step. ``--save FILE`` keeps the capture
(``.npz``); ``--compare FILE`` checks the replayed outputs against a saved capture, so a
change that must not move the numbers can be checked against the code before it.
Asserts nothing: figures, not tests.

    python benchmarks/bench_blocks.py [--seconds S] [--repeats R] [--save F | --compare F]
"""
from __future__ import annotations

import argparse
import dataclasses
import platform
import subprocess
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from insfmu.cosim import ssp
from insfmu.cosim.batch import BLOCKS
from insfmu.cosim.interrupts import leave
from insfmu.cosim.master import run
from insfmu.fmi import slave as fmu_slave
from insfmu.fmi.ports import PortArrays

ROOT = Path(__file__).resolve().parents[1]
KINDS = {"float": float, "int": int, "bool": bool}


@dataclasses.dataclass
class Capture:
    """One component's block: how it was built, and its inputs and outputs at the start
    and after every step (one (steps + 1, n) array per kind)."""

    model: str
    arguments: tuple
    times: list = dataclasses.field(default_factory=list)     # (t, h) of each step
    inputs: dict = dataclasses.field(default_factory=dict)    # kind name → list of rows
    outputs: dict = dataclasses.field(default_factory=dict)
    chain_time: float = 0.0

    def add(self, side: dict, arrays: PortArrays) -> None:
        for kind, array in arrays.flat.items():
            side.setdefault(kind.__name__, []).append(array[0].copy())


def capture_chain(seconds: Fraction) -> dict[str, Capture]:
    """Run the default scenario through the FMUs, recording every block (see module)."""
    captures: dict[str, Capture] = {}
    initialise = fmu_slave.BlockSlave.initialise

    def recording_initialise(slave):
        initialise(slave)
        c = captures[slave.instance_name] = Capture(
            slave.ports.model_name, (slave.block_parameters(), set(slave.assigned), 1, slave.start_time, slave.stop_time))
        c.add(c.inputs, slave.port_inputs)
        c.add(c.outputs, slave.port_outputs)
        step, inputs = slave.stepping

        def recording_step(t, h, inputs):
            c.add(c.inputs, slave.port_inputs)
            started = time.perf_counter()
            step(t, h, inputs)
            c.chain_time += time.perf_counter() - started
            c.times.append((t, h))
            c.add(c.outputs, slave.port_outputs)

        slave.stepping = (recording_step, inputs)

    fmu_slave.BlockSlave.initialise = recording_initialise
    try:
        scenario = ssp.load(ROOT / "scenarios" / "aldebaran")
        if seconds < 137:  # the velocity updates start at 137 s
            scenario = scenario.with_parameters({"Strapdown": {"velocity_update": False}})
        run(dataclasses.replace(scenario, stop_time=seconds))
    finally:
        fmu_slave.BlockSlave.initialise = initialise
    return captures


def ports_class(model: str):
    module, name = BLOCKS[model].split(":")
    return getattr(__import__(module, fromlist=[name]), name)


def replay(c: Capture) -> tuple[float, dict[str, np.ndarray]]:
    """Seconds spent in the block's steps, and its outputs (steps + 1, n) per kind."""
    ports = ports_class(c.model)
    inputs = PortArrays(ports.inputs, 1)
    adapter = ports(*c.arguments)
    rows = {kind: np.asarray(values) for kind, values in c.inputs.items()}

    def place(k):
        for kind, flat in inputs.flat.items():
            flat[0] = rows[kind.__name__][k]

    place(0)
    adapter.start(inputs.views)
    out = {kind.__name__: [flat[0].copy()] for kind, flat in adapter.out.flat.items()}
    spent = 0.0
    for k, (t, h) in enumerate(c.times, start=1):
        place(k)
        started = time.perf_counter()
        adapter.step(t, h, inputs.views)
        spent += time.perf_counter() - started
        for kind, flat in adapter.out.flat.items():
            out[kind.__name__].append(flat[0].copy())
    return spent, {kind: np.asarray(values) for kind, values in out.items()}


def save(captures: dict[str, Capture], path: Path) -> None:
    arrays = {}
    for name, c in captures.items():
        for side in ("inputs", "outputs"):
            for kind, values in getattr(c, side).items():
                arrays[f"{name}/{side}/{kind}"] = np.asarray(values)
    np.savez_compressed(path, **arrays)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=Fraction, default=Fraction(60), help="mission window [s]")
    parser.add_argument("--repeats", type=int, default=3, help="replays per block; the fastest is shown")
    parser.add_argument("--save", type=Path, help="keep the capture in this .npz file")
    parser.add_argument("--compare", type=Path, help="compare the replayed outputs with this saved capture")
    args = parser.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    print(f"block benchmark — {platform.node()}, Python {platform.python_version()}, commit {commit}, "
          f"scenarios/aldebaran 0–{float(args.seconds):g} s, N = 1")
    captures = capture_chain(args.seconds)
    if args.save:
        save(captures, args.save)
    saved = np.load(args.compare) if args.compare else None
    print(f"\n{'µs per step':18} {'steps':>7} {'in the chain':>13} {'alone':>7}  outputs replayed")
    total_chain = total_alone = 0.0
    for name, c in captures.items():
        results = [replay(c) for _ in range(args.repeats)]
        spent = min(r[0] for r in results)
        outputs = results[0][1]
        reference = ({kind: saved[f"{name}/outputs/{kind}"] for kind in outputs} if saved is not None
                     else {kind: np.asarray(values) for kind, values in c.outputs.items()})
        same = all(np.array_equal(outputs[kind], reference[kind], equal_nan=True) for kind in outputs)
        worst = max(float(np.nanmax(np.abs(outputs[kind].astype(float) - reference[kind].astype(float)),
                                    initial=0.0)) for kind in outputs)
        verdict = "bit-identical" if same else f"DIFFER (max |Δ| {worst:.3g})"
        steps = len(c.times)
        total_chain += c.chain_time / steps
        total_alone += spent / steps
        print(f"{name:18} {steps:7d} {1e6 * c.chain_time / steps:13.2f} {1e6 * spent / steps:7.2f}  {verdict}"
              f"{' to ' + str(args.compare) if saved is not None else ' to the chain'}")
    print(f"{'sum per step':18} {'':7} {1e6 * total_chain:13.2f} {1e6 * total_alone:7.2f}")


if __name__ == "__main__":
    main()
    leave(0)  # pythonfmu's library may corrupt the heap at finalisation (insfmu.cli.leave)
