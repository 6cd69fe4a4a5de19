"""The units of the FMU variables, as FMI 2.0 ``UnitDefinitions`` declare them.

A :class:`Unit` is the name a Real variable's ``unit`` attribute gives and its relation
to SI, FMI 2.0's ``BaseUnit``: value_SI = factor · value + offset, in the product of the
SI base units kg, m, s, A, K, mol, cd (and rad) with integer exponents. Each interface
declares its variables' units beside their start values and descriptions (a
:class:`insfmu.fmi.ports.Port`'s ``unit``, the third item of ``Ports.parameters()``), and
the FMU writes the units of its variables into its model description
(:meth:`insfmu.fmi.slave.BlockSlave.to_xml`).

Names follow the Modelica notation (``m/s2``, ``deg/h/g2``, ``ppm/(deg/s)2``); the
datasheet units of the sensor parameters are those of their names (:mod:`imu_fmu.units`
gives the same factors), ``g`` is standard gravity. Derived units come from ``/`` and
``**`` on units (``DEG_H / G ** 2``), which compose the name, exponents and factor; a
coefficient per degree Celsius is per kelvin of difference (:data:`PER_DEGC`, no
offset). A temperature *difference* is in ``K``; ``degC`` is a temperature.

A unit with ``exponents`` None has no SI form in FMI 2.0: the random-walk coefficients
per √h (a half-integer power of the second), and a value whose quantity depends on
another parameter. It is declared without a ``BaseUnit``, which FMI allows.

Public: :class:`Unit`, :data:`BASE_UNITS`, the units below.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: FMI 2.0 BaseUnit exponents, in this order
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit: its ``name``, the exponents of :data:`BASE_UNITS` (None: no SI form),
    ``factor`` and ``offset`` (value_SI = factor · value + offset)."""

    name: str
    exponents: tuple[int, ...] | None = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def __truediv__(self, other: Unit) -> Unit:
        return self._combine(other, -1, f"{self.name}/{_group(other.name)}")

    def __pow__(self, power: int) -> Unit:
        if power == 1:
            return self
        return Unit(f"{_group(self.name)}{power}", None if self.exponents is None else
                    tuple(e * power for e in self.exponents), self.factor ** power, self._no_offset())

    def _combine(self, other: Unit, sign: int, name: str) -> Unit:
        exponents = None if self.exponents is None or other.exponents is None else \
            tuple(a + sign * b for a, b in zip(self.exponents, other.exponents))
        return Unit(name, exponents, self.factor / other.factor, self._no_offset() + other._no_offset())

    def _no_offset(self) -> float:
        if self.offset:
            raise ValueError(f"unit {self.name!r} has an offset: it does not combine with others "
                             f"(use a difference unit, e.g. PER_DEGC or K)")
        return 0.0


def _group(name: str) -> str:
    """``name`` in parentheses when it has a ``/`` outside parentheses."""
    depth = 0
    for char in name:
        depth += {"(": 1, ")": -1}.get(char, 0)
        if char == "/" and depth == 0:
            return f"({name})"
    return name


def _si(name: str, factor: float = 1.0, offset: float = 0.0, **exponents: int) -> Unit:
    unknown = set(exponents) - set(BASE_UNITS)
    if unknown:
        raise ValueError(f"unit {name!r}: {sorted(unknown)} are not FMI base units {BASE_UNITS}")
    return Unit(name, tuple(exponents.get(base, 0) for base in BASE_UNITS), factor, offset)


#: standard gravity [m/s2], the datasheets' g
G0 = 9.80665
_DEG = math.pi / 180.0

ONE = _si("1")                    #: dimensionless
M = _si("m", m=1)
M_S = _si("m/s", m=1, s=-1)
M_S2 = _si("m/s2", m=1, s=-2)
S = _si("s", s=1)
HZ = _si("Hz", s=-1)
RAD = _si("rad", rad=1)
RAD_S = _si("rad/s", rad=1, s=-1)
RAD_S2 = _si("rad/s2", rad=1, s=-2)
DEGC = _si("degC", offset=273.15, K=1)   #: a temperature
K = _si("K", K=1)                        #: a temperature difference
#: per degree Celsius of temperature difference: divide by it (``DEG_H / PER_DEGC ** 2``)
PER_DEGC = _si("degC", K=1)
DEG_H = _si("deg/h", _DEG / 3600.0, rad=1, s=-1)
DEG_S = _si("deg/s", _DEG, rad=1, s=-1)
PPM = _si("ppm", 1e-6)
URAD = _si("urad", 1e-6, rad=1)
UG = _si("ug", 1e-6 * G0, m=1, s=-2)
G = _si("g", G0, m=1, s=-2)
#: random-walk coefficients: √h has no SI form with integer exponents
DEG_RT_H = Unit("deg/sqrt(h)", None)
DEG_H_RT_H = Unit("deg/h/sqrt(h)", None)
M_S_RT_H = Unit("m/s/sqrt(h)", None)
UG_RT_H = Unit("ug/sqrt(h)", None)
#: the same in SI, per √s (the error-state filter's noise densities)
RAD_RT_S = Unit("rad/sqrt(s)", None)
RAD_S_RT_S = Unit("rad/s/sqrt(s)", None)
M_S_RT_S = Unit("m/s/sqrt(s)", None)
M_S2_RT_S = Unit("m/s2/sqrt(s)", None)
