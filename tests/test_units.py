"""Units of the FMU variables (issue 14, item 6): the unit algebra, the datasheet factors
the models use, and names that carry a unit declaring that unit."""
from __future__ import annotations

import importlib
import math
import re

import pytest

from imu_fmu import units as datasheet
from imu_fmu.calibration import COEFFICIENTS
from imu_fmu.imu_sensor import _TRIAD
from imu_fmu.presets import parameter_declarations
from insfmu.cosim.batch import BLOCKS
from insfmu.fmi import units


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


def test_the_units_factors_are_those_the_models_use():
    """The declared unit of every coefficient and triad parameter converts to SI with the
    factor the sensor models multiply it by (imu_fmu.units), bit for bit."""
    assert (units.DEG_H.factor, units.DEG_S.factor, units.PPM.factor, units.URAD.factor, units.UG.factor,
            units.G.factor) == (datasheet.DEG_H, datasheet.DEG_S, datasheet.PPM, datasheet.URAD, datasheet.UG,
                                datasheet.G0)
    expected = {"gyro_k3_ppm_per_deg_s2": datasheet.PPM / datasheet.DEG_S ** 2,
                "gyro_g2_sensitivity_deg_h_per_g2": datasheet.DEG_H / datasheet.G0 ** 2,
                "accel_k3_ug_per_g3": datasheet.UG / datasheet.G0 ** 3, "accel_angular_rate_sensitivity": 1.0}
    assert {c.name: c.factor for c in COEFFICIENTS if c.name in expected} == expected
    declared = parameter_declarations()
    for triad in _TRIAD.values():
        for name, factor in triad.values():
            unit = declared[name][0]
            if unit.exponents is not None:   # the random walks per sqrt(h) have no SI form
                assert unit.factor == factor, name


#: the datasheet-unit suffixes of the parameter names (imu_fmu.units) and the unit each says
SUFFIXES = {"_deg_h": "deg/h", "_deg_s": "deg/s", "_deg_rt_h": "deg/sqrt(h)", "_deg_h_rt_h": "deg/h/sqrt(h)",
            "_ppm": "ppm", "_urad": "urad", "_ug": "ug", "_g": "g", "_m_s_rt_h": "m/s/sqrt(h)",
            "_ug_rt_h": "ug/sqrt(h)", "_ppm_per_deg_s": "ppm/(deg/s)", "_ppm_per_deg_s2": "ppm/(deg/s)2",
            "_deg_h_per_g": "deg/h/g", "_deg_h_per_g2": "deg/h/g2", "_deg_h_per_deg_s2": "deg/h/(deg/s)2",
            "_ug_per_g2": "ug/g2", "_ug_per_g3": "ug/g3", "_rad": "rad", "_m_s": "m/s", "_hz": "Hz", "_s": "s",
            "_c": ("degC", "K")}


def _said(name: str) -> tuple[str, ...] | None:
    """The unit(s) a parameter name says: its longest datasheet suffix, after ``_uncertainty``
    (the same unit) or ``_t1`` … ``_t3`` (per degC^k); None when it says none."""
    per = ""
    base = re.sub(r"_uncertainty$", "", name)
    match = re.fullmatch(r"(.+)_t([123])", base)
    if match:
        base, k = match.group(1), int(match.group(2))
        per = "/degC" + ("" if k == 1 else str(k))
    found = [suffix for suffix in SUFFIXES if base.endswith(suffix)]
    if not found:
        return None
    said = SUFFIXES[max(found, key=len)]
    return tuple(unit + per for unit in ((said,) if isinstance(said, str) else said))


@pytest.mark.parametrize("model", BLOCKS)
def test_names_that_say_a_unit_declare_it(model):
    module, name = BLOCKS[model].split(":")
    ports = getattr(importlib.import_module(module), name)
    checked = 0
    for parameter, (value, description, unit) in ports.parameters().items():
        said = _said(parameter.split("[")[0]) if isinstance(value, float) else None
        if said is not None:
            assert unit.name in said, f"{model}.{parameter}: its name says {said}, its unit is {unit.name}"
            checked += 1
    assert checked or model in ("Trajectory", "Strapdown", "StrapdownEkf", "Gnss", "ImuLog", "GnssLog")
