"""A parameter's domain: the values a block accepts for it, and why.

Every block parameter is declared with a :class:`Domain` beside its unit and description
(the tables of ``trajectory_fmu/ports.py``, ``imu_fmu/ports.py``, ``imu_fmu/presets.py``,
``nav_fmu/handover.py``, ``nav_fmu/sensor_correction.py``, ``gnss_fmu/ports.py``), and a
block's :meth:`insfmu.fmi.ports.Ports.domains` returns them; a parameter without one cannot be
declared. The same check then runs in two places, with the same message:

* before any simulation, in ``insfmu validate``, ``run`` and ``batch``
  (:mod:`insfmu.cosim.preflight`), on the values the scenario binds and ``--set`` gives;
* in the FMU at fmi2ExitInitializationMode (:class:`insfmu.fmi.slave.BlockSlave`), so that
  another master gets the same refusal.

A domain says what a block can compute with, not what is usual: its bounds are physical
limits (an altitude above the Earth's centre, a rate below what any integration step could
follow), each with its reason in ``why``. What one parameter cannot say alone (phase times
in order, a tolerance against another) the block checks when it is built, which the
preflight does too.

Public: :class:`Domain`, :func:`real`, :func:`positive`, :func:`non_negative`,
:func:`integer`, :func:`one_of`, :func:`boolean`, :func:`text`, :func:`check_values`,
:class:`DomainError`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

_KIND_NAMES = {float: "a finite number", int: "an integer", bool: "a Boolean", str: "a string"}


class DomainError(ValueError):
    """A parameter value outside its domain; the message names the parameter, the value and
    what would be valid."""


@dataclass(frozen=True)
class Domain:
    """The values of one parameter: of Python type ``kind``; for a number, within
    ``low`` … ``high`` (None: unbounded; ``low_open``/``high_open``: the bound excluded);
    ``choices``: the only values allowed (empty: any); ``why``: the reason for the bounds."""

    kind: type
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    why: str = ""

    def contains(self, value) -> bool:
        """Whether ``value`` (as the scenario or the FMU holds it) lies in the domain."""
        if self.kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                return False
        elif self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                return False
        elif not isinstance(value, self.kind):
            return False
        if self.choices:
            return value in self.choices
        return not ((self.low is not None and (value < self.low or (self.low_open and value == self.low)))
                    or (self.high is not None and (value > self.high or (self.high_open and value == self.high))))

    def describe(self, unit: str = "") -> str:
        """What would be valid: "a finite number in (0, 12000] m/s (why)" (``unit`` "1", a
        pure number, is not written)."""
        unit = "" if unit == "1" else unit
        if self.choices:
            text = "one of " + ", ".join(repr(c) if isinstance(c, str) else str(c) for c in self.choices)
        else:
            text = _KIND_NAMES[self.kind]
            if self.low is not None or self.high is not None:
                low = "-inf" if self.low is None else _bound(self.low, self.kind)
                high = "inf" if self.high is None else _bound(self.high, self.kind)
                text += (f" in {'(' if self.low_open or self.low is None else '['}{low}, {high}"
                         f"{')' if self.high_open or self.high is None else ']'}")
                text += f" {unit}" if unit else ""
            elif unit and self.kind is float:
                text += f" (in {unit})"
        return text + (f" ({self.why})" if self.why else "")


def _bound(value: float, kind: type) -> str:
    return str(int(value)) if kind is int else f"{value:g}"


def real(low: float | None = None, high: float | None = None, why: str = "", *,
         low_open: bool = False, high_open: bool = False) -> Domain:
    """A finite Real in [low, high] (None: no bound)."""
    return Domain(float, low, high, low_open, high_open, (), why)


def positive(high: float | None = None, why: str = "") -> Domain:
    """A finite Real in (0, high]."""
    return Domain(float, 0.0, high, True, False, (), why)


def non_negative(high: float | None = None, why: str = "") -> Domain:
    """A finite Real in [0, high]."""
    return Domain(float, 0.0, high, False, False, (), why)


def integer(low: int | None = None, high: int | None = None, why: str = "") -> Domain:
    """An Integer in [low, high]."""
    return Domain(int, low, high, False, False, (), why)


def one_of(*choices, why: str = "") -> Domain:
    """One of ``choices`` (strings or integers, all of one type)."""
    return Domain(type(choices[0]), choices=tuple(choices), why=why)


def boolean(why: str = "") -> Domain:
    """A Boolean: either value."""
    return Domain(bool, why=why)


def text(why: str = "") -> Domain:
    """Any string; ``why`` says who reads it (its format is checked where it is parsed,
    when the block is built)."""
    return Domain(str, why=why)


def check_values(values: Mapping, domains: Mapping[str, Domain], units: Mapping[str, str], owner: str) -> None:
    """Raise :class:`DomainError` for the first of ``values`` outside its domain:
    "``owner``.name = value: give …". ``units``: parameter → unit name, for the message."""
    for name, value in values.items():
        domain = domains.get(name)
        if domain is not None and not domain.contains(value):
            raise DomainError(f"{owner}.{name} = {value!r}: give {domain.describe(units.get(name, ''))}")
