"""The scenario: which FMUs, how they are wired, their parameters, steps and the run.

Pure data, independent of the file format (:mod:`insfmu.cosim.ssp` reads and writes it as SSP
1.0) and of the way it is run (:mod:`insfmu.cosim.master` over fmpy, later a batch engine).
Step sizes are exact :class:`fractions.Fraction` values read from their decimal text,
so that the schedule's integer arithmetic never sees a binary rounding error.
"""
from __future__ import annotations

import dataclasses
import fnmatch
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

Value = float | int | bool | str


@dataclass(frozen=True)
class Connector:
    """A variable of a component that the scenario names (SSP ``<ssd:Connector>``)."""

    name: str
    kind: str  # input | output | parameter | calculatedParameter | inout
    type: str  # Real | Integer | Boolean | String


@dataclass(frozen=True)
class Component:
    """One FMU instance."""

    name: str
    source: Path  # the FMU file, absolute
    source_text: str = ""  # the source as the scenario wrote it (kept when writing back)
    step: Fraction | None = None  # communication step; None → the base step
    parameters: dict[str, Value] = field(default_factory=dict)
    connectors: tuple[Connector, ...] = ()
    line: int | None = field(default=None, compare=False)  # where the scenario file declares it


@dataclass(frozen=True)
class Connection:
    """``start_element.start_connector`` (an output) drives ``end_element.end_connector``."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    line: int | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass(frozen=True)
class Scenario:
    """A whole co-simulation: components, connections and the experiment."""

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...] = ()
    start_time: Fraction = Fraction(0)
    stop_time: Fraction | None = None
    base_step: Fraction | None = None  # None → greatest common divisor of the steps
    output_interval: Fraction | None = None  # None → the base step
    seed: int = 0
    recorded: tuple[str, ...] = ()  # "Component.variable" patterns (fnmatch); () → all outputs
    origin: Path | None = None  # the file it was read from, for messages

    def component(self, name: str) -> Component:
        for component in self.components:
            if component.name == name:
                return component
        raise KeyError(name)

    def with_parameters(self, overrides: dict[str, dict[str, Value]]) -> "Scenario":
        """A copy with ``{component: {parameter: value}}`` merged over the bound values."""
        components = tuple(
            dataclasses.replace(c, parameters={**c.parameters, **overrides.get(c.name, {})})
            for c in self.components)
        return dataclasses.replace(self, components=components)


def recorded_outputs(patterns: tuple[str, ...], outputs: list[str]) -> tuple[list[str], list[str]]:
    """The ``"Component.variable"`` names of ``outputs`` that the record ``patterns``
    (fnmatch, case-sensitive) choose, in the order of ``outputs``, and the patterns that
    choose none (an error: a pattern that records nothing is a misspelling)."""
    chosen = [name for name in outputs if any(fnmatch.fnmatchcase(name, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(name, p) for name in outputs)]
    return chosen, unmatched
