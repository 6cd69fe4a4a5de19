"""SSP 1.0 parameter sets (``.ssv``): read and write, with the standard library only.

This module runs inside the FMUs too (a preset shipped with an FMU is an ``.ssv`` file),
so it depends on nothing but :mod:`xml.etree.ElementTree`. Schema validation of whole
scenarios lives in :mod:`insfmu.cosim.ssp`, on the host side.

A parameter set maps a variable name to a typed value::

    {"k": 10.0, "order": 4, "enabled": True, "preset": "quasar3000"}

SSP types and their Python types: ``Real`` ↔ float, ``Integer`` ↔ int, ``Boolean`` ↔ bool,
``String`` ↔ str. ``Enumeration`` is not supported (none of our FMUs has one).

Public functions: :func:`read_parameter_set`, :func:`parse_parameter_set`,
:func:`write_parameter_set`, :func:`parameter_set_element`, :func:`format_value`.
"""
from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSV = "{%s}" % SSV_NS

#: SSP element name → Python type of the value
SSP_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class ParameterSetError(ValueError):
    """A parameter set file or element that cannot be used; the message names where and why."""


def format_value(value: float | int | bool | str) -> tuple[str, str]:
    """Return ``(ssp_type, text)`` for a Python value; floats are written exactly (``repr``)."""
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    if isinstance(value, float):
        return "Real", repr(value)
    if isinstance(value, str):
        return "String", value
    raise TypeError(f"parameter value {value!r} is not a float, int, bool or str")


def _parse_value(type_name: str, text: str | None, where: str) -> float | int | bool | str:
    if text is None:
        raise ParameterSetError(f"{where}: <ssv:{type_name}> has no 'value' attribute")
    try:
        if type_name == "Real":
            return float(text)
        if type_name == "Integer":
            return int(text)
        if type_name == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError
            return text in ("true", "1")
        return text
    except ValueError:
        raise ParameterSetError(
            f"{where}: value {text!r} is not a valid {type_name}"
            + (" (use true/false)" if type_name == "Boolean" else "")
        ) from None


def parse_parameter_set(element: ET.Element, where: str) -> dict[str, float | int | bool | str]:
    """Values of an ``<ssv:ParameterSet>`` element (``where`` names it in error messages)."""
    if element.tag != SSV + "ParameterSet":
        raise ParameterSetError(f"{where}: expected <ssv:ParameterSet>, found <{element.tag}>")
    values: dict[str, float | int | bool | str] = {}
    parameters = element.find(SSV + "Parameters")
    for parameter in [] if parameters is None else parameters.findall(SSV + "Parameter"):
        name = parameter.get("name")
        here = f"{where}, parameter {name!r}"
        if not name:
            raise ParameterSetError(f"{where}: a <ssv:Parameter> has no name")
        if name in values:
            raise ParameterSetError(f"{here}: given twice")
        typed = [child for child in parameter if child.tag.startswith(SSV)]
        if len(typed) != 1 or typed[0].tag[len(SSV):] not in SSP_TYPES:
            raise ParameterSetError(
                f"{here}: needs exactly one of <ssv:Real>, <ssv:Integer>, <ssv:Boolean>, "
                f"<ssv:String>"
            )
        type_name = typed[0].tag[len(SSV):]
        values[name] = _parse_value(type_name, typed[0].get("value"), here)
    return values


def read_parameter_set(path: str | os.PathLike) -> dict[str, float | int | bool | str]:
    """Values of the ``.ssv`` file at ``path``."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise ParameterSetError(f"{path}: parameter set file not found") from None
    except ET.ParseError as error:
        raise ParameterSetError(f"{path}: not well-formed XML ({error})") from None
    return parse_parameter_set(root, str(path))


def parameter_set_element(name: str, values: dict[str, float | int | bool | str]) -> ET.Element:
    """An ``<ssv:ParameterSet>`` element holding ``values`` in their order."""
    root = ET.Element(SSV + "ParameterSet", {"version": "1.0", "name": name})
    parameters = ET.SubElement(root, SSV + "Parameters")
    for key, value in values.items():
        type_name, text = format_value(value)
        parameter = ET.SubElement(parameters, SSV + "Parameter", {"name": key})
        ET.SubElement(parameter, SSV + type_name, {"value": text})
    return root


def write_parameter_set(path: str | os.PathLike, name: str,
                        values: dict[str, float | int | bool | str]) -> None:
    """Write ``values`` as an ``.ssv`` file, atomically (a temporary file then a rename)."""
    ET.register_namespace("ssv", SSV_NS)
    tree = ET.ElementTree(parameter_set_element(name, values))
    ET.indent(tree)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as stream:
            tree.write(stream, encoding="UTF-8", xml_declaration=True)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
