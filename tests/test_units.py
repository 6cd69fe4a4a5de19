"""Units of the FMU variables (issue 14, item 6): the unit algebra."""
from __future__ import annotations

import math

import pytest

from insfmu import units


def _exponents(**exponents):
    return tuple(exponents.get(base, 0) for base in units.BASE_UNITS)


def test_units_compose_their_names_exponents_and_factors():
    anisoelasticity = units.DEG_H / units.G ** 2
    assert anisoelasticity.name == "deg/h/g2"
    assert anisoelasticity.exponents == _exponents(m=-2, s=3, rad=1)
    assert anisoelasticity.factor == math.pi / 180.0 / 3600.0 / 9.80665 ** 2
    assert (units.PPM / units.DEG_S ** 2).name == "ppm/(deg/s)2"
    assert (units.M_S2 / units.RAD_S ** 2).exponents == _exponents(m=1, rad=-2)
    assert (units.M_S2 / units.RAD_S2).name == "m/s2/(rad/s2)"
    per_degc2 = units.DEG_H / units.PER_DEGC ** 2
    assert (per_degc2.name, per_degc2.exponents, per_degc2.offset) == ("deg/h/degC2", _exponents(s=-1, K=-2, rad=1), 0.0)
    assert (units.DEG_RT_H / units.PER_DEGC).exponents is None   # no SI form stays without one


def test_a_unit_with_an_offset_does_not_combine():
    with pytest.raises(ValueError, match="unit 'degC' has an offset"):
        units.DEG_H / units.DEGC

